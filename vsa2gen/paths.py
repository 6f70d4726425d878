"""Where the templates, generated sources and hand-written C live.

In a source checkout they are the top-level folders `templates/`, `generated/`, `c_runtime/`;
an installed wheel carries copies inside the package (see pyproject.toml). The checkout wins
when both exist, so that `make generate` and the tests work on the files being edited.
"""
from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def repo_root() -> Path | None:
    """The source checkout this package runs from, or None for an installed package."""
    root = _PKG.parent
    return root if (root / "pyproject.toml").is_file() and (root / "templates").is_dir() else None


def _find(name: str) -> Path:
    root = repo_root()
    for cand in ((root / name) if root else None, _PKG / name):
        if cand is not None and cand.is_dir():
            return cand
    raise FileNotFoundError(f"vsa2gen data folder {name!r} not found next to {_PKG}")


def template_dir() -> Path:
    return _find("templates")


def generated_dir() -> Path:
    return _find("generated")


def c_runtime_dir() -> Path:
    return _find("c_runtime")
