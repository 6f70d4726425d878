"""The float sin/cos/asin of generated/vsa2.c (VSA2_FAST_MATH) against libm, and the switch back.

tests/c/fast_math_check.c walks the floats of each function's domain (|x| <= pi/2 for sin and
cos, |x| <= 1 for asin, both signs) and measures the error against libm's double result in
units of the last place of the float; outside asin's domain (|x| > 1, inf, NaN) it counts the
results that are not NaN, libm's answer. Every float is a few CPU minutes (4.3e9 evaluations):
`make check-math` runs that (VSA2_FAST_MATH_STRIDE=1); the default suite takes every 127th
float (the prime stride visits every exponent and mantissa pattern class). Bounds: the
exhaustive maxima (docs/bench.md) rounded up.

VSA2_USE_LIBM restores libm: its float object references asinf, the default one does not.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from vsa2gen.paths import generated_dir

HERE = Path(__file__).parent
# Max ulp errors over every float of the domain (make check-math), rounded up.
ULP_BOUND = {"sin": 1.3, "cos": 1.5, "asin": 1.95}


@pytest.fixture(scope="module")
def checker(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    exe = tmp_path_factory.mktemp("fastmath") / "fast_math_check"
    subprocess.run([cc, "-std=c99", "-O2", "-DVSA2_SINGLE_PRECISION", f"-I{generated_dir()}",
                    str(HERE / "c" / "fast_math_check.c"), "-lm", "-o", str(exe)], check=True)
    return exe


def test_against_libm_over_the_domain(checker: Path) -> None:
    stride = int(os.environ.get("VSA2_FAST_MATH_STRIDE", "127"))
    out = subprocess.run([str(checker), str(stride)], capture_output=True, text=True, check=True).stdout
    rows = {r.split()[0]: [float(v) for v in r.split()[1:]] for r in out.splitlines()}
    print(f"\nstride {stride}:\n{out}")
    outside, _, first = rows.pop("asin_outside")
    assert outside == 0, f"asin({first}) is not NaN"
    assert set(rows) == set(ULP_BOUND)
    for name, (ulp, abs_err, at) in rows.items():
        assert ulp <= ULP_BOUND[name], (name, ulp, at)
        assert abs_err < 2e-7, (name, abs_err, at)


def _undefined(obj: Path) -> set[str]:
    out = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


def test_use_libm_switch(tmp_path: Path) -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc or not shutil.which("nm"):
        pytest.skip("no C compiler or nm")
    syms = {}
    for name, extra in (("fast", []), ("libm", ["-DVSA2_USE_LIBM"])):
        obj = tmp_path / f"{name}.o"
        subprocess.run([cc, "-std=c99", "-O2", "-fno-builtin", "-DVSA2_SINGLE_PRECISION", *extra,
                        f"-I{generated_dir()}", "-c", str(generated_dir() / "vsa2.c"), "-o", str(obj)], check=True)
        syms[name] = _undefined(obj)
    assert "asinf" in syms["libm"] and "asinf" not in syms["fast"]
    # The fast build keeps sinf/cosf for arguments beyond pi/2 (q) only.
    assert syms["fast"] <= syms["libm"] | {"sqrtf"}
