"""Generated C against CasADi's own numeric evaluation of the same Functions (derive.kernels()).

Every public function is called at thousands of states across the operating region
(|phi_i| <= 0.95 phi_max, antagonistic and arbitrary signs, random q and velocities, random
gains and references; tests/core_accuracy.sample), for two parameter sets and several seeds. The
reference is CasADi in double at the inputs rounded to the library's precision (parameters and
state rounded first), so the number measured is the arithmetic error of the build, not the
quantisation of its inputs.

The error is per output entry relative to the size of what the entry is built from: |c - ref| / E
with E the first-order running error bound of CasADi's instruction graph over the unit roundoff
(tests/core_accuracy.py; for the laws' tau = A^-1 w it includes the errors of A and w and the 2x2
solve's own). A plain relative error is unbounded where terms cancel: with the paper's
Dq/M = 1000 1/s, ddq and d3q are small differences of large terms (Dq dq / M vs. the spring
torques), near phi_max the derivatives of beta grow like (1 - u^2)^(-7/2) with
u = (R/L) sin(phi/2), and 2x2 solves amplify by cond(A). The worst case of this ratio over each
kernel's whole domain is measured by tests/core_accuracy.py (a dense random sweep plus random walks
from the worst samples, tests/core_accuracy.json); every seed here must stay within MARGIN times it
(at least MARGIN unit roundoffs).

For the laws the singular-test decision (row-scaled |det| < VSA2_SINGULAR_TOL, vsa2.h) is
recomputed in numpy from CasADi's A and must agree, and a SINGULAR law returns zero outputs.
"""
from __future__ import annotations

import functools
import json

import core_accuracy as acc
import numpy as np
import pytest

from vsa2gen import compiled, derive

N_STATES = 1500
SEEDS = (20091011, 1, 2)
MARGIN = 4.0
ACCURACY = json.loads(acc.RESULT.read_text())


@functools.cache
def _errors(precision: str, preset: str, seed: int) -> tuple[dict[str, np.ndarray], list]:
    """Every output's error at one seed's samples (cached: the tests below share one evaluation)."""
    lib = compiled.load(precision)
    kern = {k.name: k.function for k in derive.kernels()}
    singular: list = []
    s = acc.sample(np.random.default_rng(seed), preset, N_STATES)
    return acc.errors(lib, kern, preset, s, singular), singular


def _check(lib, preset: str, seed: int, names, record_property) -> None:
    errs, _ = _errors(lib.precision, preset, seed)
    for name in names:
        e = errs[name][~np.isnan(errs[name])]
        worst, measured = float(np.max(e)), ACCURACY[lib.precision]["outputs"][name]["worst"]
        # Floor of one unit roundoff: an output measured exact here (double phi_max is one libm asin)
        # may be an ulp off with another libm.
        bound = MARGIN * max(measured, float(np.finfo(lib.dtype).eps) / 2)
        record_property(f"{lib.precision}:{preset}:{seed}:{name}", worst)
        print(f"\n{lib.precision} {preset} seed {seed} {name}: worst {worst:.3g} over {e.size} samples "
              f"(measured over the domain {measured:.3g})")
        assert worst <= bound, (name, worst, measured)


CASES = pytest.mark.parametrize("preset,seed", [(p, s) for p in acc.PRESETS for s in SEEDS])


@CASES
def test_outputs(lib, preset: str, seed: int, record_property) -> None:
    _check(lib, preset, seed, ("outputs.y", "outputs.b", "outputs.A"), record_property)


@CASES
@pytest.mark.parametrize("law", ["track", "react"])
def test_law(lib, preset: str, seed: int, law: str, record_property) -> None:
    """tau of vsa2_track/vsa2_react against numpy.linalg.solve of the CasADi A and w; the singular
    test's decision recomputed from A; aux (vsa2_*_aux) against the kernel's aux output."""
    _, singular = _errors(lib.precision, preset, seed)
    eps = float(np.finfo(lib.dtype).eps)
    tol = 1e-3 if lib.precision == "f32" else 1e-4  # VSA2_SINGULAR_TOL (vsa2.h: stricter in float)
    rows = [r for r in singular if r[0] == f"{law}.tau"]
    n_ok = 0
    for _, rc, det, tau, aux in rows:
        # Decisions within a relative hair of the threshold may go either way in rounding.
        if abs(det - tol) > tol * 1e3 * eps:
            assert rc == (-3 if det < tol else 0), (rc, det)
        if rc == 0:
            n_ok += 1
        else:
            assert rc == acc.E_SINGULAR and not np.any(tau) and not np.any(aux)
    assert n_ok >= 0.95 * len(rows)
    _check(lib, preset, seed, (f"{law}.tau", "laws.aux"), record_property)


@CASES
def test_spring_reference_phi_max(lib, preset: str, seed: int, record_property) -> None:
    _check(lib, preset, seed, ("spring.s", "reference.qd", "reference.sd", "phi_max"), record_property)


def test_a_wrong_term_is_caught(lib64, kernels) -> None:
    """A law output off by one term of its sum is far beyond the bound: the measure can fail."""
    s = acc.sample(np.random.default_rng(5), "paper", 50)
    pv = np.array(acc.PRESETS["paper"].as_tuple())
    ref, E = acc.evaluate(kernels["outputs"], {"p": pv, "x": s["X"]})
    got = np.array([lib64.outputs(pv, x)[1] for x in s["X"]])
    wrong = got.copy()
    wrong[:, 0] += pv[7] / pv[5]  # one extra gravity term mgd / M in ddq
    assert np.max(acc.ratio(got, ref["b"], E["b"])) <= MARGIN * ACCURACY["f64"]["outputs"]["outputs.b"]["worst"]
    assert np.min(acc.ratio(wrong, ref["b"], E["b"])) > 1e6 * ACCURACY["f64"]["outputs"]["outputs.b"]["worst"]


def test_accuracy_measurement_is_the_documented_one() -> None:
    """README.md quotes tests/core_accuracy.json (2 significant digits, in units of u)."""
    from pathlib import Path
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    for prec in ("f64", "f32"):
        u = float(np.finfo(np.float32 if prec == "f32" else np.float64).eps) / 2
        worst = max(r["worst"] for r in ACCURACY[prec]["outputs"].values())
        assert f"{worst / u:.2g} u" in readme, prec
    assert f"{ACCURACY['f32']['samples_per_preset']:,}" in readme


def test_laws_aux_match_the_plain_laws(lib) -> None:
    """vsa2_track_aux/vsa2_react_aux return the plain laws' codes and torques bit for bit, and the
    same aux (it depends on the state only); its accuracy is checked in test_law."""
    s = acc.sample(np.random.default_rng(3), "paper", 300)
    r = {k: acc.round_to(v, lib.dtype) for k, v in s.items()}
    pv = acc.round_to(acc.PRESETS["paper"].as_tuple(), lib.dtype)
    for i in range(300):
        x, kq, ks, qd, sd = r["X"][i], r["kq"][i], r["ks"][i], r["qd"][i], r["sd"][i]
        rc, tau = lib.track(pv, kq, ks, x, qd, sd, check=False)
        rc_aux, (tau_aux, aux) = lib.track_aux(pv, kq, ks, x, qd, sd, check=False)
        rc_r, tau_r = lib.react(pv, r["kr"][i], r["kR"][i], ks, x, r["r"][i], sd, check=False)
        rc_raux, (tau_raux, aux_r) = lib.react_aux(pv, r["kr"][i], r["kR"][i], ks, x, r["r"][i], sd, check=False)
        assert (rc, rc_r) == (rc_aux, rc_raux) and np.array_equal(tau, tau_aux) and np.array_equal(tau_r, tau_raux)
        if rc == 0 and rc_r == 0:
            assert np.array_equal(aux, aux_r)
