"""vsa2_reference: eq. (18) with the errata of docs/errata.md, checked without the derivation.

q_d(t) = q_init + (pi/2) / (1 + exp(10 - 4t)) for the paper's motion (a = 4, t_mid = 2.5),
sigma_d = sigma_init - sigma_drop 4 s (1 - s); derivatives against finite differences in t.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

PAPER_MOTION = {"q_init": -0.3, "q_amp": math.pi / 2, "a": 4.0, "t_mid": 2.5, "sigma_init": 2500.0,
                "sigma_drop": 1500.0}


def _rp(**changes: float) -> dict[str, float]:
    return {**PAPER_MOTION, **changes}


def _stencil(g, t: float, h: float) -> np.ndarray:
    return (g(t - 2 * h) - 8 * g(t - h) + 8 * g(t + h) - g(t + 2 * h)) / (12 * h)


@pytest.mark.parametrize("rp", [_rp(), _rp(q_init=1.0, q_amp=-2.0, a=7.0, t_mid=0.3, sigma_drop=0.0),
                                _rp(a=0.5, q_amp=0.2, sigma_init=300.0, sigma_drop=250.0)],
                         ids=["paper", "falling", "slow"])
def test_derivatives_match_finite_differences(lib64, rp) -> None:
    """Each output derivative is the 5-point central difference of the one before it."""
    a = rp["a"]
    h = 1e-3 / a
    q_scale = abs(rp["q_amp"]) * a ** np.arange(1, 5)
    s_scale = max(rp["sigma_drop"], 1.0) * a ** np.arange(1, 3)
    for t in np.linspace(rp["t_mid"] - 8 / a, rp["t_mid"] + 8 / a, 61):
        qd, sd = lib64.reference(rp, t)
        dq = _stencil(lambda s: lib64.reference(rp, s)[0], t, h)
        ds = _stencil(lambda s: lib64.reference(rp, s)[1], t, h)
        assert np.all(np.abs(dq[:4] - qd[1:]) <= 1e-8 * q_scale), (t, dq[:4], qd[1:])
        assert np.all(np.abs(ds[:2] - sd[1:]) <= 1e-8 * s_scale), (t, ds[:2], sd[1:])


def test_paper_motion_closed_form(lib) -> None:
    """Rest-to-rest 90 degrees from q_init; stiffness sigma_init at rest, bounded between
    sigma_init - sigma_drop and sigma_init, lowest at peak speed (t_mid)."""
    rp = PAPER_MOTION
    tol = 1e-12 if lib.precision == "f64" else 1e-6
    ts = np.linspace(0.0, 5.0, 501)
    out = [lib.reference(rp, t) for t in ts]
    qd = np.array([o[0] for o in out])
    sd = np.array([o[1] for o in out])
    s = 1 / (1 + np.exp(10 - 4 * ts))
    np.testing.assert_allclose(qd[:, 0], rp["q_init"] + (np.pi / 2) * s, rtol=0, atol=4 * tol)
    np.testing.assert_allclose(sd[:, 0], rp["sigma_init"] - rp["sigma_drop"] * 4 * s * (1 - s),
                               rtol=4 * tol)
    assert abs(qd[0, 0] - rp["q_init"]) < 1e-4 and abs(qd[-1, 0] - (rp["q_init"] + np.pi / 2)) < 1e-4
    assert np.all(np.abs(qd[[0, -1], 1:]) < 1e-4 * 4 ** np.arange(1, 5))  # at rest at both ends
    assert np.all(np.diff(qd[:, 0]) > 0)
    assert np.all(sd[:, 0] <= rp["sigma_init"] + 1e-9) and np.all(sd[:, 0] >= rp["sigma_init"] - rp["sigma_drop"])
    assert np.argmin(sd[:, 0]) == np.argmax(qd[:, 1]) == 250  # t = 2.5
    assert sd[0, 0] == pytest.approx(rp["sigma_init"], rel=1e-3)


@pytest.mark.parametrize("t", [-1e6, 1e6, -1e30, 1e30, -3.4e38, 3.4e38, -1e300, 1e300])
def test_huge_times_are_finite_rest(lib, t: float) -> None:
    """Far from t_mid the reference is at rest at its start or end: finite, no error.
    (1e300 is inf in float and then rejected as non-finite.)"""
    rp = PAPER_MOTION
    with np.errstate(over="ignore"):
        representable = np.isfinite(lib.dtype(t))
    if not representable:
        rc, (qd, sd) = lib.reference(rp, t, check=False)
        assert rc == -1 and not np.any(qd) and not np.any(sd)
        return
    qd, sd = lib.reference(rp, t)
    assert np.all(np.isfinite(qd)) and np.all(np.isfinite(sd))
    end = rp["q_init"] + (rp["q_amp"] if t > 0 else 0.0)
    assert qd[0] == pytest.approx(end, abs=1e-6)
    assert np.all(qd[1:] == 0) and np.all(sd[1:] == 0)
    assert sd[0] == pytest.approx(rp["sigma_init"], rel=1e-6)
