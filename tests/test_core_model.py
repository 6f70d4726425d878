"""Independent checks of the generated outputs (no reuse of vsa2gen's derivation).

The expectations come from tests/independent_plant.py (model (6) typed in from the paper, beta's
derivatives by sympy, T and sigma by the closed forms of docs/errata.md) and from finite
differences: in time along trajectories simulated with scipy, and along the vector field
f(x, tau) in state space, whose slopes in tau give A and whose value at tau = 0 gives b.
All C calls are double precision.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import independent_plant as cp
from vsa2gen import params

OTHER = params.Params(r_over_l=1.4, k1=250.0, k2=310.0, B=2.0, D=0.3, M=1.5, Dq=4.0, mgd=-30.0)
CASES = {"paper": params.PAPER, "other": OTHER}


def _stencil(g, h: float):
    """Fourth-order central difference of g at 0 with step h."""
    return (g(-2 * h) - 8 * g(-h) + 8 * g(h) - g(2 * h)) / (12 * h)


# ---- one side of the transmission: closed forms of docs/errata.md

def test_plant_beta_derivatives_by_complex_step() -> None:
    """The reference itself: each sympy derivative b_n is the complex-step derivative of b_{n-1}."""
    phi = np.linspace(-0.97, 0.97, 41) * cp.phi_max(1.75)
    h = 1e-30
    for n in range(1, 5):
        cs = np.imag(cp.beta_derivatives(phi + 1j * h, 1.75)[n - 1]) / h
        np.testing.assert_allclose(cp.beta_derivatives(phi, 1.75)[n], cs, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", list(CASES))
def test_spring_closed_forms(lib64, name: str) -> None:
    """vsa2_spring against sigma = k(b1^2 + b0 b2), sigma' = k(3 b1 b2 + b0 b3),
    sigma'' = k(3 b2^2 + 4 b1 b3 + b0 b4), T = k b0 b1, with k = k1 or k2 by side."""
    p = CASES[name]
    phi = np.linspace(-0.99, 0.99, 397) * p.phi_max
    for side, k in ((1, p.k1), (2, p.k2)):
        got = np.array([lib64.spring(p, side, f) for f in phi]).T
        want = cp.spring(phi, p.r_over_l, k)
        for i in range(5):
            np.testing.assert_allclose(got[i], want[i], rtol=1e-11, atol=1e-11 * np.max(np.abs(want[i])))
    for bad in (0, 3, -1):
        rc, s = lib64.spring(p, bad, 0.1, check=False)
        assert rc == -2 and not np.any(s)
    with pytest.raises(TypeError, match="side"):
        lib64.spring(p, 1.0, 0.1)


@pytest.mark.parametrize(("rl", "k"), [(1.75, 500.0), (1.2, 3.0), (4.0, 1e4)])
def test_stiffness_at_zero_deflection(lib64, rl: float, k: float) -> None:
    """sigma(0) = k beta'(0)^2 = 0.25 k (R/L - 1)^2 (sigma_inf); T(0) = 0, sigma'(0) = 0."""
    p = params.PAPER.replace(r_over_l=rl, k=k)
    s = lib64.spring(p, 1, 0.0)
    assert s[2] == pytest.approx(0.25 * k * (rl - 1) ** 2, rel=1e-14)
    assert s[0] == s[1] == s[3] == 0.0


def test_device_stiffness_at_symmetric_preload(lib64) -> None:
    """docs/findings.md: 281 N mm/rad at p = 0, about 2000 at 0.88 rad, 5000 at 1.02 rad,
    unbounded towards phi_max. Measured: 281.25, 1986.3 at 0.88, 5105.2 at 1.02; 2000 is
    reached at p = 0.8813 and 5000 at p = 1.0176."""
    P = params.PAPER

    def device(p: float) -> float:
        return float(lib64.outputs(P, [p, -p, 0, 0, 0, 0])[0][4])

    assert device(0.0) == pytest.approx(281.25, rel=1e-14)
    ps = np.linspace(0, 0.999 * P.phi_max, 200)
    sig = np.array([device(p) for p in ps])
    np.testing.assert_allclose(sig, 4 * cp.spring(ps, P.r_over_l, P.k1)[2], rtol=1e-12)
    assert np.all(np.diff(sig) > 0) and sig[-1] > 1e6
    print(f"\nsymmetric preload: sigma(0) = {device(0):.2f}, sigma(0.88) = {device(0.88):.1f}, "
          f"sigma(1.02) = {device(1.02):.1f} N mm/rad")
    p2000 = brentq(lambda p: device(p) - 2000, 0, 1.2)
    p5000 = brentq(lambda p: device(p) - 5000, 0, 1.2)
    print(f"sigma = 2000 at p = {p2000:.4f} rad, 5000 at p = {p5000:.4f} rad")
    assert abs(p2000 - 0.88) < 0.005 and abs(p5000 - 1.02) < 0.005


@pytest.mark.parametrize("name", list(CASES))
def test_stiffness_sign_convention(lib64, rng, name: str) -> None:
    """sigma = -d tau_J/dq > 0 with tau_J = 2(T(phi1) + T(phi2)), by finite difference in q
    at fixed motor positions (T from vsa2_spring, sigma from vsa2_outputs)."""
    p = CASES[name]
    for x in cp.operating_states(rng, p.r_over_l, 200, frac=0.9):
        def tau_J(dq: float) -> float:
            return 2 * (lib64.spring(p, 1, x[0] - x[2] - dq)[1] + lib64.spring(p, 2, x[1] - x[2] - dq)[1])

        sigma = lib64.outputs(p, x)[0][4]
        assert sigma > 0
        assert -_stencil(tau_J, 1e-4) == pytest.approx(sigma, rel=1e-8)


# ---- outputs against model (6): directional derivatives in state space, slopes in tau

@pytest.mark.parametrize("name", list(CASES))
def test_outputs_against_vector_field(lib64, rng, name: str) -> None:
    """ddq = f_6(x); d3q, dsigma = derivative of ddq, sigma along f(x, tau), the same for
    every tau; (d4q, ddsigma)(tau) = derivative of (d3q, dsigma) along f(x, tau), whose value
    at tau = 0 is b and whose slopes in tau are the columns of A."""
    p = CASES[name]
    plant = cp.Plant.from_values(p.as_tuple())
    scale = 2 * max(abs(plant.torque(0.6 * p.phi_max, 1)), 1.0)  # torque step [torque]
    for x in cp.operating_states(rng, p.r_over_l, 150, frac=0.9):
        y, b, A = lib64.outputs(p, x)
        assert y[0] == x[2] and y[1] == x[5]
        assert y[2] == pytest.approx(plant.f(x, (0.0, 0.0))[5], rel=1e-12, abs=1e-12 * abs(plant.f(x, (0, 0))).max())
        assert y[4] == pytest.approx(plant.stiffness(x), rel=1e-12)

        def along(tau) -> np.ndarray:
            f = plant.f(x, tau)
            h = 1e-4 / np.max(np.abs(f))  # state step of at most 1e-4 (rad, rad/s)
            return _stencil(lambda s: lib64.outputs(p, x + s * f)[0][[2, 3, 4, 5]], h)

        taus = [np.zeros(2), np.array([scale, 0.0]), np.array([0.0, scale]), rng.normal(0, scale, 2)]
        d = [along(t) for t in taus]
        for di in d:  # (d3q, dsigma) do not depend on tau (relative degree 4 and 2)
            np.testing.assert_allclose(di[[0, 2]], y[[3, 5]], rtol=1e-6, atol=1e-7 * np.abs(y[[3, 5]]).max())
        top = np.array([di[[1, 3]] for di in d])  # (d4q, ddsigma) for each tau
        A_fd = np.column_stack([(top[1] - top[0]) / scale, (top[2] - top[0]) / scale])
        assert np.linalg.norm(top[0] - b) <= 1e-6 * max(np.linalg.norm(b), np.linalg.norm(A) * scale)
        assert np.linalg.norm(A_fd - A) <= 1e-6 * np.linalg.norm(A)
        np.testing.assert_allclose(top[3], b + A @ taus[3], rtol=1e-6,
                                   atol=1e-6 * (np.abs(b) + np.abs(A) @ np.abs(taus[3])).max())


# ---- outputs against finite differences in time along simulated trajectories

@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("deflections", [(0.6, -0.6), (0.7, 0.25)], ids=["antagonistic", "same-sign"])
def test_outputs_along_trajectories(lib64, name: str, deflections) -> None:
    """Free motion of model (6) under smooth torques (scipy LSODA, rtol 1e-12): the time
    derivative of each output (5-point central difference of the C outputs along the
    trajectory) equals the next output, and d4q, ddsigma equal b + A tau(t)."""
    p = CASES[name]
    plant = cp.Plant.from_values(p.as_tuple())
    rng = np.random.default_rng(hash(deflections) % 2**32)
    q0 = 0.3
    x0 = np.array([q0 + deflections[0], q0 + deflections[1], q0, 0.0, 0.0, 0.0])
    tau0 = 2 * np.array([plant.torque(deflections[0], 1), plant.torque(deflections[1], 2)])
    tau = cp.SmoothTorque.random(rng, tau0, 0.3 * np.max(np.abs(tau0)))
    sol = solve_ivp(lambda t, x: plant.f(x, tau(t)), (0, 0.5), x0, method="LSODA",
                    rtol=1e-12, atol=1e-13, dense_output=True)
    assert sol.success
    xs = sol.sol(np.linspace(0, 0.5, 101))
    assert np.max(np.abs(xs[:2] - xs[2])) < 0.9 * p.phi_max  # stays in the model's domain

    def outputs_at(t: float) -> tuple[np.ndarray, np.ndarray]:
        y, b, A = lib64.outputs(p, sol.sol(t))
        return y, b + A @ tau(t)

    got, want = [], []
    for t in np.linspace(0.05, 0.45, 41):
        d = _stencil(lambda s: outputs_at(t + s)[0], 1e-4)
        y, top = outputs_at(t)
        got.append(d[[0, 1, 2, 3, 4, 5]])
        want.append([y[1], y[2], y[3], top[0], y[5], top[1]])
    err = np.max(np.abs(np.array(got) - want), axis=0) / np.max(np.abs(want), axis=0)
    # (dq, ddq, d3q, d4q, dsigma, ddsigma); measured max (paper, same-sign): 7e-11, 3e-10,
    # 2e-8, 2.3e-6, 2e-10, 2e-10. The d4q bound is the ODE solution's accuracy: the paper's
    # link pole -Dq/M = -1000 1/s amplifies state errors in the higher derivatives.
    tol = np.array([1e-8, 1e-8, 1e-6, 2e-5, 1e-8, 1e-8])
    assert np.all(err <= tol), err
