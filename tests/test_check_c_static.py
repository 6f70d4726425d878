"""`make check-c` static part: cppcheck, gcc -fanalyzer and -Werror builds are clean.

Each tool is also shown a small file with a planted defect under the same make rules and
flags, which must fail: a clean result then means the checks ran and can see defects.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import buildlock
import toolcheck

ROOT = Path(__file__).resolve().parent.parent
pytestmark = toolcheck.skip_unless("cppcheck", "gcc", "clang", *toolcheck.ARM, "make")

STATIC = ("check-c-cppcheck", "check-c-analyzer", "check-c-werror")


def make(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return buildlock.make("-s", "-j2", *args, capture_output=True, text=True, timeout=timeout)


def test_static_checks_clean() -> None:
    res = make(*STATIC)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]


# Out-of-bounds write (cppcheck), use after free (analyzer), float-to-double promotion (-Werror set),
# each with the diagnostic that must name it.
PLANTED = {
    "check-c-cppcheck": ("void vsa2_bad(void);\nvoid vsa2_bad(void) { int a[4]; a[4] = 1; (void)a; }\n",
                         "arrayIndexOutOfBounds"),
    "check-c-analyzer": ("#include <stdlib.h>\nint vsa2_bad(void);\n"
                         "int vsa2_bad(void) { int *p = malloc(sizeof *p); if (!p) return 0; free(p); return *p; }\n",
                         "analyzer-use-after-free"),
    "check-c-werror": ("double vsa2_bad(float x);\ndouble vsa2_bad(float x) { return x * 2.0; }\n",
                       "double-promotion"),
}


@pytest.mark.parametrize("target", STATIC)
def test_planted_defect_is_reported(tmp_path: Path, target: str) -> None:
    src = tmp_path / "planted.c"
    code, diagnostic = PLANTED[target]
    src.write_text(code)
    res = make(target, f"CHECK_LIB_SRC={src}", "CHECK_HOST_SRC=", f"CHECK_ARM_SRC={src}",
               f"CHECK_BUILD={tmp_path / 'b'}", timeout=300)
    assert res.returncode != 0, f"{target} did not report the planted defect:\n{res.stdout}{res.stderr}"
    assert diagnostic in res.stdout + res.stderr
