"""A temporary copy of the package for the one-source tests (a parameter spec, a runtime config field
or a geometry added by editing one file of the copy), and Python runs inside it."""
from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from vsa2gen.paths import repo_root

FOLDERS = ("vsa2gen", "templates", "c_runtime", "arms", "firmware", "generated")


def make(tmp_path_factory: pytest.TempPathFactory, name: str) -> Path:
    """The package's folders and pyproject.toml copied into a fresh folder `name`/repo (skips
    outside a source checkout)."""
    root = repo_root()
    if root is None:
        pytest.skip("needs the source checkout")
    dst = tmp_path_factory.mktemp(name) / "repo"
    for folder in FOLDERS:
        shutil.copytree(root / folder, dst / folder, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(root / "pyproject.toml", dst)
    return dst


def python(copy: Path, script: str, build: Path | None = None) -> str:
    """Run `script` (dedented) with the copy's vsa2gen (and firmware/) first on the path, its cffi
    builds in `build` (default: the copy's build/); its stdout. Fails the test with the output
    when it fails."""
    res = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], cwd=copy, capture_output=True, text=True,
                         env={"PYTHONPATH": f"{copy}:{copy / 'firmware'}", "PATH": "/usr/bin:/bin",
                              "VSA2GEN_BUILD_DIR": str(build or copy / "build")})
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout
