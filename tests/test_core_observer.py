"""The momentum residual (vsa2_observer_init/step/update) on simulated collisions.

The plant is tests/independent_plant.py (model (6)) with a known external torque tau_K(t), a
Gaussian bump, and smooth motor torques. The observer gets the state at the end of each
sample and the mean motor torque over it (closed form), which is what a zero-order-hold
controller applies. The expectations, both independent of the C:
- continuous: r(t) of dr/dt = k_I (tau_K - r), integrated together with the plant;
- discrete, as documented in vsa2.h: rbar_k = alpha rbar_{k-1} + (1 - alpha) m_k with
  alpha = exp(-k_I dt) and m_k the mean of tau_K over sample k (closed form via erf).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import erf

import independent_plant as cp
from vsa2gen import params

OTHER = params.Params(r_over_l=1.4, k1=250.0, k2=310.0, B=2.0, D=0.3, M=1.5, Dq=4.0, mgd=-30.0)
CASES = {"paper": params.PAPER, "other": OTHER}
T_END = 0.6


class Bump:
    """tau_K(t) = amp exp(-((t - t0)/w)^2), with its exact mean over an interval."""

    def __init__(self, amp: float, t0: float = 0.25, w: float = 0.04):
        self.amp, self.t0, self.w = amp, t0, w

    def __call__(self, t: float) -> float:
        return self.amp * math.exp(-(((t - self.t0) / self.w) ** 2))

    def mean(self, ta: np.ndarray, tb: np.ndarray) -> np.ndarray:
        z = lambda t: erf((t - self.t0) / self.w)  # noqa: E731
        return self.amp * self.w * math.sqrt(math.pi) / 2 * (z(tb) - z(ta)) / (tb - ta)


@lru_cache(maxsize=None)
def _simulate(p: params.Params, kI: float, tau_K_amp: float, seed: int = 5):
    """Plant from rest at a preload, smooth torques, bump tau_K; augmented with the exact
    residual ODE. Returns (dense solution, torque, bump, plant)."""
    plant = cp.Plant.from_values(p.as_tuple())
    x0, tau0 = cp.preload_state(plant, 0.5)
    tau = cp.SmoothTorque.random(np.random.default_rng(seed), tau0, 0.2 * abs(tau0[0]))
    bump = Bump(tau_K_amp * abs(tau0[0]))

    def rhs(t, z):
        return np.append(plant.f(z[:6], tau(t), bump(t)), kI * (bump(t) - z[6]))

    sol = solve_ivp(rhs, (0, T_END), np.append(x0, 0.0), method="LSODA", rtol=1e-11, atol=1e-11,
                    dense_output=True, max_step=0.01)
    assert sol.success
    return sol, tau, bump, plant


def _run_observer(lib, p, sol, tau, kI: float, dt: float, use_update: bool = False):
    """Residual from the C observer at t_k = k dt, k = 1..n, and those times."""
    n = int(round(T_END / dt))
    t = dt * np.arange(n + 1)
    obs = lib.observer(p, kI, dt, sol.sol(0.0)[:6])
    r = np.empty(n)
    for k in range(1, n + 1):
        tau_mean = tau.mean(t[k - 1], t[k])
        x = sol.sol(t[k])[:6]
        if use_update:
            ph = (p.B * (x[3] + x[4]) + p.M * x[5], p.Dq * x[5] + p.D * (x[3] + x[4]) + p.mgd * np.sin(x[2]))
            r[k - 1] = obs.update(ph, tau_mean)
        else:
            r[k - 1] = obs.step(x, tau_mean)
    return t[1:], r


def _discrete_reference(bump: Bump, kI: float, dt: float, t: np.ndarray) -> np.ndarray:
    alpha = math.exp(-kI * dt)
    m = bump.mean(t - dt, t)
    out, rb = np.empty_like(t), 0.0
    for k, mk in enumerate(m):
        rb = alpha * rb + (1 - alpha) * mk
        out[k] = rb
    return out


@pytest.fixture(scope="module", params=list(CASES))
def collision(request):
    p = CASES[request.param]
    kI = 100.0
    sol, tau, bump, _ = _simulate(p, kI, tau_K_amp=0.5)
    return p, kI, sol, tau, bump


def test_residual_follows_first_order_filter(lib64, collision) -> None:
    """dr/dt = kI (tau_K - r): C residual against the exact continuous one, converging as dt
    -> 0, and against the documented discretisation to O(dt^2)."""
    p, kI, sol, tau, bump = collision
    errs = []
    for dt in (4e-3, 2e-3, 1e-3, 5e-4):
        t, r = _run_observer(lib64, p, sol, tau, kI, dt)
        r_exact = sol.sol(t)[6]
        errs.append(np.max(np.abs(r - r_exact)) / bump.amp)
        # The documented update is exact for tau_K constant over each sample; what remains is
        # the trapezoid rule for h = Dq dq + D(dth1 + dth2) + mgd sin q, O(dt^2).
        assert np.max(np.abs(r - _discrete_reference(bump, kI, dt, t))) <= 2e-4 * bump.amp * (dt / 1e-3) ** 2
    print(f"\nobserver ({p.r_over_l}): max |r - r_exact| / amp for dt = 4, 2, 1, 0.5 ms: "
          + ", ".join(f"{e:.2e}" for e in errs))
    # Second order: the uniform sample mean and the exponential weight of the exact solution
    # agree in their first moment, (1 - alpha) dt/2 = kI dt^2/2 + O(dt^3).
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios
    assert errs[-1] < 1e-4
    assert np.max(np.abs(sol.sol(np.linspace(0, T_END, 200))[6])) > 0.3 * bump.amp  # the bump was seen


def test_update_matches_step(lib64, collision) -> None:
    """vsa2_observer_update with (p_sum, h) from eq. (14) equals vsa2_observer_step."""
    p, kI, sol, tau, _ = collision
    _, r_step = _run_observer(lib64, p, sol, tau, kI, 1e-3)
    _, r_upd = _run_observer(lib64, p, sol, tau, kI, 1e-3, use_update=True)
    np.testing.assert_allclose(r_upd, r_step, rtol=0, atol=1e-9 * np.max(np.abs(r_step)))


@pytest.mark.parametrize("kIdt", [2.5, 5.0, 50.0])
def test_stable_beyond_euler_limit(lib, kIdt: float) -> None:
    """kI dt > 2 (where forward Euler of (16) diverges): the residual stays bounded by the
    collision torque, follows the documented discrete filter and returns to ~0 after it."""
    p = CASES["other"]
    dt = 2e-3
    kI = kIdt / dt
    sol, tau, bump, _ = _simulate(p, 100.0, tau_K_amp=0.5)  # its r_exact (kI = 100) is not used
    t, r = _run_observer(lib, p, sol, tau, kI, dt)
    assert np.all(np.isfinite(r))
    tol = 1e-4 if lib.precision == "f64" else 2e-4  # measured 2.4e-5 (f64), 2.6e-5 (f32)
    assert np.max(np.abs(r)) <= (1 + tol) * bump.amp
    assert np.max(np.abs(r - _discrete_reference(bump, kI, dt, t))) <= tol * bump.amp
    assert abs(r[-1]) <= tol * bump.amp


@pytest.mark.parametrize("name", list(CASES))
def test_zero_in_free_motion(lib, name: str) -> None:
    """tau_K = 0: the residual stays at the level of the O(dt^2) quadrature error."""
    p = CASES[name]
    sol, tau, bump, _ = _simulate(p, 100.0, tau_K_amp=0.0)
    t, r = _run_observer(lib, p, sol, tau, 100.0, 1e-3)
    scale = np.max(np.abs(tau.c))  # preload torque
    # Measured: 3.3e-7 (paper), 1.8e-8 (other) of the preload torque in f64; 4.1e-7 and
    # 1.1e-7 in f32.
    assert np.max(np.abs(r)) <= 2e-6 * scale
