"""One version everywhere: vsa2gen.__version__ is the source; the generated header's
VSA2_VERSION macros, `vsa2gen --version` and the installed package's metadata repeat it."""
from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys

import pytest

import vsa2gen
from vsa2gen.paths import generated_dir, repo_root


def _header_version() -> tuple[str, tuple[int, int, int]]:
    text = (generated_dir() / "vsa2.h").read_text()
    parts = tuple(int(re.search(rf"#define VSA2_VERSION_{k} +(\d+)\n", text).group(1))  # type: ignore[union-attr]
                  for k in ("MAJOR", "MINOR", "PATCH"))
    return re.search(r'#define VSA2_VERSION +"([^"]+)"', text).group(1), parts  # type: ignore[union-attr]


def test_header_cli_and_metadata_agree() -> None:
    string, parts = _header_version()
    assert string == vsa2gen.__version__ == ".".join(map(str, parts))
    out = subprocess.run([sys.executable, "-m", "vsa2gen", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"vsa2gen {string}"
    assert importlib.metadata.version("vsa2gen") == string


def test_license_and_changelog() -> None:
    root = repo_root()
    if root is None:
        pytest.skip("not running from a source checkout")
    assert (root / "LICENSE").read_text().startswith("MIT License")
    assert 'license = { text = "MIT" }' in (root / "pyproject.toml").read_text()
    assert f"## {vsa2gen.__version__}" in (root / "CHANGELOG.md").read_text()
