"""The reference plant (vsa2gen/sim/plant.c and its numpy twin) against physics, scipy and the
independent implementation of eq. (1) (tests/independent_plant.py)."""
import math

import independent_plant
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vsa2gen.params import PAPER
from vsa2gen.sim import accuracy
from vsa2gen.sim.plant import Integrator, Obstacle, Plant, PlantError, spring_terms


def _beta(phi, rl):
    return independent_plant.beta_derivatives(phi, rl)[0]


def test_spring_closed_forms_against_finite_differences() -> None:
    rl, k = 1.75, 500.0
    phi = np.linspace(-1.1, 1.1, 23)
    h = 1e-5  # truncation h^2/6 * (next derivative) stays below 1e-6 relative, round-off below 1e-9
    b0, T, sig, dsig, ddsig = spring_terms(phi, rl, k)
    assert np.allclose(b0, _beta(phi, rl), rtol=0, atol=1e-15)
    # T = d(k beta^2 / 2)/dphi, sigma = dT/dphi, and so on: central differences of the level below.
    P = lambda p: 0.5 * k * _beta(p, rl) ** 2  # noqa: E731
    assert np.allclose(T, (P(phi + h) - P(phi - h)) / (2 * h), rtol=1e-6, atol=1e-7)
    for lo, hi in ((1, 2), (2, 3), (3, 4)):
        f = lambda p, i=lo: spring_terms(p, rl, k)[i]  # noqa: E731
        fd = (f(phi + h) - f(phi - h)) / (2 * h)
        assert np.allclose(spring_terms(phi, rl, k)[hi], fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd)))
    # sigma_inf = k (R/L - 1)^2 / 4 of eq. (3) is the minimum, at phi = 0.
    assert sig[len(phi) // 2] == pytest.approx(0.25 * k * (rl - 1) ** 2, rel=1e-12)
    with pytest.raises(ValueError, match="phi_max"):
        spring_terms(1.22, rl, k)


def test_c_rhs_matches_numpy_rhs(rng) -> None:
    plant = Plant(PAPER, k_scale=(1.05, 0.95), obstacle=Obstacle(0.5, 300.0, 7.0))
    integ = Integrator(plant, np.array([0.9, -0.9, 0, 0, 0, 0]), 1)
    for _ in range(200):
        q = rng.uniform(0.3, 0.7)  # in and out of contact
        x = np.array([q + rng.uniform(0.1, 1.1), q - rng.uniform(0.1, 1.1), q, *rng.normal(0, 2, 3)])
        tau = rng.normal(0, 300, 2)
        xd, tK = integ.rhs(x, tau)
        assert np.allclose(xd, plant.rhs(x, tau), rtol=1e-13, atol=1e-10)
        assert tK == pytest.approx(float(plant.contact_torque(x[2], x[5])), abs=1e-12)


def test_contact_torque_model() -> None:
    ob = Obstacle(1.0, 200.0, 5.0)
    # Kelvin-Voigt inside, nothing outside, never pulling.
    assert ob.torque(1.1, 2.0) == pytest.approx(-(200 * 0.1 + 5 * 2.0))
    assert ob.torque(1.1, -1.0) == pytest.approx(-(200 * 0.1 - 5 * 1.0))
    assert ob.torque(1.1, -10.0) == 0.0
    assert ob.torque(0.9, 5.0) == 0.0
    with pytest.raises(ValueError, match="stiffness"):
        Obstacle(1.0, -1.0)


def _held_torque_run(plant: Plant, x0, n: int, dt: float, n_sub: int, tau_fn):
    """Integrator after n held-torque periods, and the largest |tau_K| seen."""
    it = Integrator(plant, x0, n_sub)
    peak = 0.0
    for k in range(n):
        it.advance(tau_fn(k * dt), dt)
        peak = max(peak, it.peak_tau_K)
    return it, peak


def test_energy_balance_with_friction_and_obstacle() -> None:
    # dE/dt = tau . dtheta - D |dtheta|^2 - Dq dq^2 + tau_K dq: the work integrals accumulated by the
    # same RK4 must balance the energy change of the arm (springs, gravity, inertias).
    p = PAPER.replace(D=0.3)
    plant = Plant(p, k_scale=(1.02, 0.97), obstacle=Obstacle(0.1, 500.0, 3.0))
    x0 = np.array([0.95, -0.95, 0.0, 0, 0, 0])
    hold = plant.holding_torques(x0)
    it, peak = _held_torque_run(plant, x0, 400, 1e-3, 20, lambda t: hold + np.array([60.0, 20.0]) * math.sin(9 * t))
    dE = it.energy() - plant.energy(x0)
    w_in, w_out = it.work
    assert plant.energy(it.x) == pytest.approx(it.energy(), rel=1e-13)
    assert w_out > 0 and abs(w_in) > 0
    assert abs(dE - (w_in - w_out)) < 1e-9 * max(abs(w_in), w_out)
    assert peak > 1.0  # the link did press on the obstacle


def test_rk4_converges_with_order_four() -> None:
    # Large held torques, coarse steps: errors well above round-off.
    plant = Plant(PAPER)
    x0 = np.array([0.95, -0.95, 0.0, 0, 0, 0])
    hold = plant.holding_torques(x0)
    tau = np.array([hold + np.array([150.0, 90.0]) * math.cos(3 * k) for k in range(30)])
    res = accuracy.integrator_study(plant, x0, tau, 2e-3, h_values=(1e-3, 5e-4, 2.5e-4, 1.25e-4))
    errs = [r["max_velocity_error_rad_s"] for r in res["rows"]]
    assert errs[0] > 1e-9  # measurable
    for order in res["observed_order"][:2]:
        assert 3.5 < order < 4.7


def test_contact_onset_time_matches_an_event_locating_solver() -> None:
    ob = Obstacle(0.3, 400.0, 6.0)
    plant = Plant(PAPER, obstacle=ob)
    x0 = np.array([0.95, -0.95, 0.0, 0, 0, 0])
    tau = plant.holding_torques(x0) + np.array([120.0, 120.0])  # both motors push the link up
    it = Integrator(plant, x0, 7)
    dt, t_hit, k = 1e-3, None, 0
    while t_hit is None and k < 2000:
        it.advance(tau, dt)
        t_hit = None if it.t_contact is None else k * dt + it.t_contact
        k += 1
    assert t_hit is not None
    free = Plant(PAPER)
    ev = lambda t, x: x[2] - ob.q_obs  # noqa: E731
    ev.terminal, ev.direction = True, 1
    sol = solve_ivp(lambda t, x: free.rhs(x, tau), (0, 2.0), x0, method="DOP853", rtol=1e-12, atol=1e-14, events=ev)
    assert t_hit == pytest.approx(float(sol.t_events[0][0]), abs=1e-9)


def test_plant_refuses_states_outside_the_domain() -> None:
    plant = Plant(PAPER)
    with pytest.raises(PlantError):
        Integrator(plant, np.array([1.3, -0.9, 0.0, 0, 0, 0]), 1)
    it = Integrator(plant, np.array([1.2, -0.9, 0.0, 0, 0, 0]), 1)
    with pytest.raises(PlantError, match="t = 0.5"):
        for _ in range(100):  # pulling motor 1 out past phi_max
            it.advance(np.array([5000.0, 0.0]), 1e-3, 0.5)
