"""`make check-c-sanitize`: the C test cases (fuzz/c_tests.c) and both fuzz targets (fuzz/fuzz_api.c,
fuzz/fuzz_command.c: commands between steps) on pseudo-random inputs and their committed seeds, built
with AddressSanitizer + UndefinedBehaviorSanitizer, in both precisions."""
from __future__ import annotations

import subprocess
from pathlib import Path

import buildlock
import toolcheck

ROOT = Path(__file__).resolve().parent.parent
pytestmark = toolcheck.skip_unless("gcc", "make", "nm", "sanitizers")


def test_c_tests_and_fuzz_inputs_pass_under_asan_ubsan() -> None:
    res = buildlock.make("-s", "-j2", "check-c-sanitize", "FUZZ_RANDOM=5000",
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-4000:]
    # Every case ran in both precisions and found nothing.
    assert "c_tests (float): 0 failed checks" in res.stdout
    assert "c_tests (double): 0 failed checks" in res.stdout
    assert res.stdout.count("5000 random inputs passed") == 4  # two targets, two precisions
    # What ran was instrumented.
    for p in ("f32", "f64"):
        syms = subprocess.run(["nm", ROOT / f"build/check-c/san-{p}/c_tests"], capture_output=True, text=True).stdout
        assert "__asan_init" in syms and "__ubsan_handle" in syms


def test_sanitizers_catch_an_overflow(tmp_path: Path) -> None:
    # The same flags on a planted heap overflow: the run must abort with a sanitizer report
    # (UBSan's object-size check or ASan's redzone, whichever sees it first).
    src = tmp_path / "bad.c"
    src.write_text("#include <stdlib.h>\nint main(void) { int *p = malloc(4 * sizeof *p); int v;\n"
                   "if (!p) return 0; p[4] = 1; v = p[4]; free(p); return v; }\n")
    flags = subprocess.run(["make", "-s", "--no-print-directory", "-f", "mk/check-c.mk", "-f", "-",
                            "print-san-flags"], cwd=ROOT, input="print-san-flags:\n\t@echo $(SAN_FLAGS)\n",
                           capture_output=True, text=True, check=True).stdout.split()
    exe = tmp_path / "bad"
    subprocess.run(["gcc", *flags, str(src), "-o", str(exe)], check=True, capture_output=True)
    res = subprocess.run([exe], capture_output=True, text=True, timeout=60)
    assert res.returncode != 0
    assert "heap-buffer-overflow" in res.stderr or "runtime error: store to address" in res.stderr
