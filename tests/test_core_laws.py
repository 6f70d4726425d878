"""The control laws (12)+(13) and (17) in closed loop with the independent plant model.

- The laws realise v: with tau from vsa2_track/vsa2_react, b + A tau (vsa2_outputs) equals v of
  eq. (13)/(17), typed in here from the paper.
- Feedback linearization with pole placement: the Jacobian of the closed loop
  f(x, tau_law(x)) (tests/independent_plant.py, central differences) at a rest point against gravity
  has exactly the poles given to vsa2gen.gains: q_poles and s_poles for tracking; for the
  reaction law with r = 0, its three poles, s_poles and 0 (position is not fed back).
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

import independent_plant as cp
from vsa2gen import gains, params

OTHER = params.Params(r_over_l=1.4, k1=250.0, k2=310.0, B=2.0, D=0.3, M=1.5, Dq=4.0, mgd=-30.0)
CASES = {"paper": params.PAPER, "other": OTHER}


@pytest.mark.parametrize("name", list(CASES))
def test_laws_realise_v(lib64, rng, name: str) -> None:
    p = CASES[name]
    kq, ks = gains.tracking_gains((-2, -3, -5, -8), (-4, -6))
    kr = gains.reaction_gains((-110, -87, -23))
    n_ok = 0
    for x in cp.operating_states(rng, p.r_over_l, 300):
        y, b, A = lib64.outputs(p, x)
        qd = np.append(x[2] + rng.normal(0, 0.3), rng.normal(0, 2, 4))
        sd = np.array([y[4] + rng.normal(0, 100), *rng.normal(0, 200, 2)])
        r, kR = rng.normal(0, 30), 2e5
        rc, tau = lib64.track(p, kq, ks, x, qd, sd, check=False)
        rc_r, tau_r = lib64.react(p, kr, kR, ks, x, r, sd, check=False)
        assert rc == rc_r and rc in (0, -3)
        if rc:
            continue
        n_ok += 1
        v2 = sd[2] + ks[1] * (sd[1] - y[5]) + ks[0] * (sd[0] - y[4])
        v_track = np.array([qd[4] + sum(kq[i] * (qd[i] - y[i]) for i in range(4)), v2])
        v_react = np.array([-kr[2] * y[3] - kr[1] * y[2] - kr[0] * y[1] + kR * r, v2])
        for t, v in ((tau, v_track), (tau_r, v_react)):
            scale = np.abs(b) + np.abs(A) @ np.abs(t) + np.abs(v)
            cond = np.linalg.cond(A / np.max(np.abs(A), axis=1, keepdims=True))
            assert np.all(np.abs(b + A @ t - v) <= 1e-13 * cond * scale), (x, b + A @ t, v)
    assert n_ok > 250


def _rest_point(p: params.Params, q: float, phi1: float) -> np.ndarray:
    """Rest state at link angle q: phi2 such that 2(T(phi1) + T(phi2)) = mgd sin q."""
    plant = cp.Plant.from_values(p.as_tuple())
    phi2 = brentq(lambda f: 2 * (plant.torque(phi1, 1) + plant.torque(f, 2)) - p.mgd * np.sin(q),
                  -0.99 * p.phi_max, phi1)
    return np.array([q + phi1, q + phi2, q, 0.0, 0.0, 0.0])


def _closed_loop_eigenvalues(p: params.Params, x_star: np.ndarray, law) -> np.ndarray:
    plant = cp.Plant.from_values(p.as_tuple())

    def F(x: np.ndarray) -> np.ndarray:
        return plant.f(x, law(x))

    assert np.linalg.norm(F(x_star)) < 1e-9 * np.linalg.norm(law(x_star))  # a rest point of the loop
    h = 3e-4
    J = np.column_stack([(F(x_star - 2 * h * e) - 8 * F(x_star - h * e) + 8 * F(x_star + h * e)
                          - F(x_star + 2 * h * e)) / (12 * h) for e in np.eye(6)])
    return np.sort_complex(np.linalg.eigvals(J))


# With the paper's data the loop's eigenvectors are nearly parallel (condition number ~7e6:
# the law cancels the link pole -Dq/M = -1000 1/s), so the 1e-10 relative finite-difference
# noise of J shows as ~1e-4 in the eigenvalues; the other parameter set is well conditioned.
RTOL = {"paper": 5e-4, "other": 1e-9}  # measured 1.1e-4 and 5.5e-11


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("q_poles, s_poles", [((-2, -3, -5, -8), (-4, -6)),
                                              ((-3 + 2j, -3 - 2j, -5, -9), (-4 + 1j, -4 - 1j))])
def test_tracking_closed_loop_poles(lib64, name: str, q_poles, s_poles) -> None:
    p = CASES[name]
    kq, ks = gains.tracking_gains(q_poles, s_poles)
    x_star = _rest_point(p, 0.4, 0.6)
    qd = np.array([x_star[2], 0, 0, 0, 0])
    sd = np.array([cp.Plant.from_values(p.as_tuple()).stiffness(x_star), 0, 0])
    eig = _closed_loop_eigenvalues(p, x_star, lambda x: lib64.track(p, kq, ks, x, qd, sd))
    want = np.sort_complex(np.array([*q_poles, *s_poles], complex))
    print(f"\n{name}: max eigenvalue error {np.max(np.abs(eig - want) / np.maximum(np.abs(want), 1)):.2e}")
    np.testing.assert_allclose(eig, want, rtol=RTOL[name], atol=RTOL[name])


@pytest.mark.parametrize("name", list(CASES))
def test_reaction_closed_loop_poles(lib64, name: str) -> None:
    p = CASES[name]
    r_poles, s_poles = (-23.0, -40 + 30j, -40 - 30j), (-12.0, -30.0)
    kr = gains.reaction_gains(r_poles)
    _, ks = gains.tracking_gains((-1, -1, -1, -1), s_poles)
    x_star = _rest_point(p, -0.7, 0.8)
    sd = np.array([cp.Plant.from_values(p.as_tuple()).stiffness(x_star), 0, 0])
    eig = _closed_loop_eigenvalues(p, x_star, lambda x: lib64.react(p, kr, 2e5, ks, x, 0.0, sd))
    want = np.sort_complex(np.array([0.0, *r_poles, *s_poles], complex))
    print(f"\n{name}: max eigenvalue error {np.max(np.abs(eig - want) / np.maximum(np.abs(want), 1)):.2e}")
    np.testing.assert_allclose(eig, want, rtol=RTOL[name], atol=RTOL[name])
