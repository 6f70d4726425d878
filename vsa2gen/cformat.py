"""The layout of the rendered C: the pinned clang-format with the project's style.

Templates write C without aligning anything by hand (continuation lines, parameter lists, macro
columns); `render` passes every rendered .c/.h through `format_c`. The clang-format is the one of
the `clang-format` wheel pinned in requirements.txt and pyproject.toml: another version may lay
out the same code differently, so `format_c` refuses it, and regeneration stays byte-identical.
The static C copied from templates/ (render.STATIC_FILES) is kept in this style itself (a test).
"""
from __future__ import annotations

import functools
import re
import subprocess

# The pinned version (requirements.txt, pyproject.toml; tests/test_cformat.py keeps the three equal).
VERSION = "21.1.2"

# One line per option, as a .clang-format file would have them; 120 columns, 4-space indents, the
# opening brace of a function on its own line, comments left as written.
STYLE: dict[str, object] = {
    "BasedOnStyle": "LLVM",
    "IndentWidth": 4,
    "ContinuationIndentWidth": 4,
    "ColumnLimit": 120,
    "BreakBeforeBraces": "Linux",
    "AlignAfterOpenBracket": "Align",
    "AlignOperands": "Align",
    "AlignTrailingComments": True,
    "AlignConsecutiveMacros": "Consecutive",
    "AlignEscapedNewlines": "DontAlign",
    "BreakBeforeBinaryOperators": "None",
    "BreakBeforeTernaryOperators": True,
    "PointerAlignment": "Right",
    "AllowShortFunctionsOnASingleLine": "None",
    "AllowShortIfStatementsOnASingleLine": "Never",
    "AllowShortBlocksOnASingleLine": "Never",
    "AllowShortEnumsOnASingleLine": False,
    "Cpp11BracedListStyle": True,
    "IndentPPDirectives": "None",
    "SortIncludes": "Never",
    "ReflowComments": False,
    "MaxEmptyLinesToKeep": 2,
}


def style_text() -> str:
    """STYLE as clang-format's inline --style argument."""
    def value(v: object) -> str:
        return ("true" if v else "false") if isinstance(v, bool) else str(v)
    return "{" + ", ".join(f"{k}: {value(v)}" for k, v in STYLE.items()) + "}"


@functools.cache
def executable() -> str:
    """The pinned clang-format binary (the `clang-format` wheel's). RuntimeError naming the wheel
    when it is missing or another version."""
    try:
        from clang_format import get_executable
    except ImportError:
        raise RuntimeError(f"rendering C needs the clang-format wheel: pip install clang-format=={VERSION}") from None
    exe = get_executable("clang-format")
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        raise RuntimeError(f"clang-format ({exe}) does not run: {e}") from None
    m = re.search(r"version (\S+)", out)
    if not m or m.group(1) != VERSION:
        raise RuntimeError(f"clang-format {m.group(1) if m else out.strip()!r} is invalid: rendering needs "
                           f"{VERSION} (pip install clang-format=={VERSION}), whose layout generated/ has")
    return exe


def format_c(text: str, name: str = "file.c") -> str:
    """`text` (C source or header called `name`) laid out by the pinned clang-format in STYLE."""
    res = subprocess.run([executable(), f"--style={style_text()}", f"--assume-filename={name}"],
                         input=text, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"clang-format failed on {name}: {res.stderr.strip()}")
    return res.stdout
