"""The float sin/cos/asin/exp of generated/vsa2.c (VSA2_FAST_MATH) against libm, and the switch back.

tests/c/fast_math_check.c walks the floats of each function's domain (|x| <= pi/2 for sin and
cos, |x| <= 1 for asin, both signs; all 2^32 bit patterns for exp) and measures the error
against libm's double result in units of the last place of the float; for exp, over the
arguments whose result is a normal float, the others having to give exactly +0 (flushed below
FLT_MIN), +inf or NaN; outside asin's domain (|x| > 1, inf, NaN) it counts the results that are
not NaN, libm's answer. Every float is a few CPU minutes (8.6e9 evaluations): `make check-math`
runs that (VSA2_FAST_MATH_STRIDE=1); the default suite takes every 127th float (the prime
stride visits every exponent and mantissa pattern class). Bounds: the exhaustive maxima
(docs/bench.md) rounded up; the fused build (VSA2_USE_FMA=1) is held to the same bounds.

VSA2_USE_LIBM restores libm: its float object references asinf and expf, the default one does not.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from vsa2gen.paths import generated_dir

HERE = Path(__file__).parent
# Max ulp errors over every float of the domain (make check-math), rounded up.
ULP_BOUND = {"sin": 1.3, "cos": 1.5, "asin": 1.95, "exp": 1.0}
# Absolute error bounds; exp's is relative (an ulp is at most 2^-23 of a normal float).
ERR_BOUND = {"sin": 2e-7, "cos": 2e-7, "asin": 2e-7, "exp": ULP_BOUND["exp"] * 2.0 ** -23}


@pytest.fixture(scope="module", params=[0, 1], ids=["unfused", "fused"])
def checker(request, tmp_path_factory) -> Path:
    """The checker built as the library is by default and with VSA2_USE_FMA=1 (the polynomials'
    multiply-adds as C99 fmaf, which the host's libm rounds exactly as a fusing FPU does)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    exe = tmp_path_factory.mktemp("fastmath") / "fast_math_check"
    subprocess.run([cc, "-std=c99", "-O2", "-DVSA2_SINGLE_PRECISION", f"-DVSA2_USE_FMA={request.param}",
                    f"-I{generated_dir()}", str(HERE / "c" / "fast_math_check.c"), "-lm", "-o", str(exe)], check=True)
    return exe


def test_against_libm_over_the_domain(checker: Path) -> None:
    stride = int(os.environ.get("VSA2_FAST_MATH_STRIDE", "127"))
    out = subprocess.run([str(checker), str(stride)], capture_output=True, text=True, check=True).stdout
    rows = {r.split()[0]: [float(v) for v in r.split()[1:]] for r in out.splitlines()}
    print(f"\nstride {stride}:\n{out}")
    outside, _, first = rows.pop("asin_outside")
    assert outside == 0, f"asin({first}) is not NaN"
    wrong, checked, first_wrong = rows.pop("exp_edges")
    # NaN, x > ln FLT_MAX and x < ln FLT_MIN: 48% of the bit patterns
    assert wrong == 0 and checked >= 2 ** 32 * 0.4 / stride, (wrong, checked, first_wrong)
    assert set(rows) == set(ULP_BOUND)
    for name, (ulp, err, at) in rows.items():
        assert ulp <= ULP_BOUND[name], (name, ulp, at)
        assert err < ERR_BOUND[name], (name, err, at)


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
    for name in ("asinf", "expf"):
        assert name in syms["libm"] and name not in syms["fast"], name
    # The fast build keeps sinf/cosf for arguments beyond pi/2 (q) only.
    assert syms["fast"] <= syms["libm"] | {"sqrtf"}


def test_reference_through_exp_saturation(lib32, lib64) -> None:
    """The float reference (inline exp) against the double one (libm) while a (t_mid - t) sweeps
    [-110, 100]: through the flush to 0 below ln FLT_MIN (-87.3) and the overflow to inf above
    ln FLT_MAX (88.7), where 1/(1 + exp) saturates. Each output within 2e-6 of its largest
    magnitude over the sweep (measured: 9.6e-7)."""
    rp = {"q_init": -0.3, "q_amp": math.pi / 2, "a": 4.0, "t_mid": 2.5, "sigma_init": 2500.0,
          "sigma_drop": 1500.0}
    ts = rp["t_mid"] - np.linspace(-110.0, 100.0, 4001) / rp["a"]
    f32, f64 = (np.array([np.concatenate(lib.reference(rp, t)) for t in ts]) for lib in (lib32, lib64))
    scale = np.abs(f64).max(axis=0)
    assert np.all(np.isfinite(f32))
    assert np.all(np.abs(f32 - f64) <= 2e-6 * scale), (np.abs(f32 - f64) / scale).max(axis=0)
