"""The layout of the generated C comes from the pinned clang-format (vsa2gen/cformat.py), not from
hand alignment in the templates."""
from __future__ import annotations

import re
import stat
from pathlib import Path

import pytest

from vsa2gen import cformat, render
from vsa2gen.paths import generated_dir, repo_root, template_dir

ROOT = repo_root()


def test_the_pinned_version_is_the_one_of_requirements_and_pyproject() -> None:
    if ROOT is None:
        pytest.skip("needs the source checkout")
    for name in ("requirements.txt", "pyproject.toml"):
        pins = re.findall(r"clang-format==([\w.]+)", (ROOT / name).read_text())
        assert pins == [cformat.VERSION], (name, pins)


def test_every_generated_file_and_the_static_c_are_in_the_style() -> None:
    """generated/ is a fixed point of format_c (the render passes through it), and so is the static C
    of templates/, which is copied verbatim."""
    for path in sorted(generated_dir().glob("*.[ch]")):
        text = path.read_text()
        assert cformat.format_c(text, path.name) == text, path.name
    for name in render.STATIC_FILES:
        text = (template_dir() / name).read_text()
        assert cformat.format_c(text, name) == text, name


def test_format_c_lays_out_continuations() -> None:
    """A parameter list written with any indentation comes out aligned after the parenthesis, and a
    long expression is wrapped at 120 columns."""
    src = "int f(int aaaa,\n  int b)\n{\n    return aaaa + b;\n}\n"
    assert cformat.format_c(src) == "int f(int aaaa, int b)\n{\n    return aaaa + b;\n}\n"
    args = ", ".join(f"const double argument_{i}[4]" for i in range(6))
    out = cformat.format_c(f"void g({args});\n")
    lines = out.splitlines()
    assert len(lines) > 1 and all(len(line) <= 120 for line in lines), out
    assert all(line.startswith(" " * len("void g(")) for line in lines[1:]), out


def test_no_template_aligns_by_hand() -> None:
    """No padding computed from a name's length ({{ " " * (prefix|length + N) }}) in templates/."""
    for path in sorted(template_dir().glob("*.jinja")):
        assert not re.search(r'" " \* \(', path.read_text()), path.name


def test_another_clang_format_version_is_refused(tmp_path: Path, monkeypatch) -> None:
    """A clang-format of another version lays out differently: rendering names the pinned one."""
    import clang_format

    fake = tmp_path / "clang-format"
    fake.write_text("#!/bin/sh\necho 'clang-format version 17.0.6'\n")
    fake.chmod(fake.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setattr(clang_format, "get_executable", lambda name: str(fake))
    cformat.executable.cache_clear()
    try:
        with pytest.raises(RuntimeError, match=r"clang-format '17.0.6' is invalid: rendering needs 21\.1\.2"):
            cformat.format_c("int x;\n")
    finally:
        cformat.executable.cache_clear()
