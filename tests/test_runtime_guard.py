"""The deflection guard generated from model.py (vsa2gen/guard.py -> generated/vsa2_runtime_config.h's
vsa2_guard_constants and vsa2_k_guard_mid, which c_runtime/rt_safety.c calls), in C through the test
driver tests/c/rt_kernels.c, both precisions, against independent expectations: with tau_i at either
bound, the barrier h'' + 2 w h' + w^2 h is zero on h = phi_guard -/+ phi_i, h'' from the independent
plant's motor equation (tests/independent_plant.py) and, in double, from central differences of h along
the plant's own trajectory under that torque; inside the interval the barrier is positive, outside
negative; and the derivation rejects a motor equation whose bound is not affine in the state."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from independent_plant import Plant, operating_states, spring
from test_runtime_kernels import _lib
from vsa2gen import guard
from vsa2gen.params import PAPER

PRECISIONS = ("f64", "f32")


def _params(rng: np.random.Generator) -> np.ndarray:
    """The paper's parameters, each scaled by a random factor (D > 0 so that its term shows)."""
    p = np.array([PAPER.r_over_l, PAPER.k1, PAPER.k2, PAPER.B, 0.05, PAPER.M, PAPER.Dq, PAPER.mgd])
    return p * rng.uniform(0.7, 1.3, p.size)


def _guard(precision: str, p: np.ndarray, w: float, phi_g: float, x: np.ndarray, aux: np.ndarray):
    ffi, lib, real = _lib(precision)
    ps = ffi.new("vsa2_params *", dict(zip(("r_over_l", "k1", "k2", "B", "D", "M", "Dq", "mgd"), map(float, p))))
    lo, hi, half = ffi.new(f"{real}[2]"), ffi.new(f"{real}[2]"), ffi.new(f"{real}[1]")
    lib.rtk_guard(ps, w, phi_g, ffi.new(f"{real}[]", list(x)), ffi.new(f"{real}[]", list(aux)), lo, hi, half)
    return np.array(list(lo)), np.array(list(hi)), half[0]


def _barrier(plant: Plant, x: np.ndarray, ddq: float, tau: np.ndarray, i: int, s: int, w: float, phi_g: float):
    """h'' + 2 w h' + w^2 h on h = phi_g - s phi_i, ddtheta_i from the independent plant's motor equation
    (tau_i applied, the link acceleration ddq given), and the sizes of its terms."""
    ddth = plant.f(x, tau)[3 + i]
    phi, dphi, ddphi = x[i] - x[2], x[3 + i] - x[5], ddth - ddq
    terms = np.array([-s * ddphi, -2 * w * s * dphi, w * w * (phi_g - s * phi)])
    scale = (abs(tau[i]) + abs(plant.D * x[3 + i]) + 2 * abs(plant.torque(phi, i + 1))) / plant.B + abs(ddq) \
        + np.abs(terms[1:]).sum()
    return terms.sum(), scale


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_guard_bounds_zero_the_barrier_on_the_plant(precision: str) -> None:
    rng = np.random.default_rng(5)
    dt = np.float32 if precision == "f32" else np.float64
    eps = float(np.finfo(dt).eps)
    worst = 0.0
    for _ in range(300):
        p = _params(rng).astype(dt).astype(float)
        plant = Plant.from_values(p)
        x = operating_states(rng, plant.r_over_l, 2)[0] * rng.uniform(0.5, 1.0)
        x[3:] *= rng.uniform(1, 20)
        w, phi_g, ddq = rng.uniform(10, 400), rng.uniform(0.3, 1.2), rng.normal() * 300
        T = [float(spring(x[i] - x[2], plant.r_over_l, plant.k(i + 1))[1]) for i in range(2)]
        x, (w, phi_g, ddq) = x.astype(dt).astype(float), (float(dt(v)) for v in (w, phi_g, ddq))
        aux = np.array([0.0, 0.0, *T, ddq]).astype(dt).astype(float)
        lo, hi, half = _guard(precision, p, w, phi_g, x, aux)
        assert np.all(hi - lo > 0) and half > 0
        for i in range(2):
            for s, bound in ((1, hi), (-1, lo)):
                tau = np.zeros(2)
                tau[i] = bound[i]
                # The plant's spring torque, not the rounded aux: the driver's T is the law's estimate.
                b, scale = _barrier(plant, x, ddq, tau, i, s, w, phi_g)
                worst = max(worst, abs(b) / scale)
                # Inside the interval the barrier holds with margin, outside it fails.
                step = 0.05 * (hi[i] - lo[i])
                tau[i] = bound[i] - s * step
                assert _barrier(plant, x, ddq, tau, i, s, w, phi_g)[0] > 0
                tau[i] = bound[i] + s * step
                assert _barrier(plant, x, ddq, tau, i, s, w, phi_g)[0] < 0
    # A few roundings of the terms (and of T in float: the driver's aux is rounded).
    assert worst < 64 * eps, worst


def test_the_guard_bound_zeroes_the_barrier_along_the_plant_trajectory() -> None:
    """Double: tau held at the upper bound of motor 1 (motor 2 at the lower of its own), the plant
    integrated from x over +-e by RK4 with the link acceleration its own (no contact), h'' and h' by
    central differences of h(t), Richardson-extrapolated: h'' + 2 w h' + w^2 h = 0 at t = 0."""
    rng = np.random.default_rng(9)
    for _ in range(20):
        p = _params(rng)
        plant = Plant.from_values(p)
        x = operating_states(rng, plant.r_over_l, 2)[0] * 0.8
        w, phi_g = rng.uniform(20, 300), rng.uniform(0.4, 1.1)
        T = [float(plant.torque(x[i] - x[2], i + 1)) for i in range(2)]
        ddq = float(plant.f(x, np.zeros(2))[5])  # the link's acceleration does not depend on tau
        lo, hi, _ = _guard("f64", p, w, phi_g, x, np.array([0.0, 0.0, *T, ddq]))
        tau = np.array([hi[0], lo[1]])

        def rk4(x0: np.ndarray, e: float) -> np.ndarray:
            k1 = plant.f(x0, tau)
            k2 = plant.f(x0 + e / 2 * k1, tau)
            k3 = plant.f(x0 + e / 2 * k2, tau)
            k4 = plant.f(x0 + e * k3, tau)
            return x0 + e / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

        def differences(e: float, i: int, s: int) -> tuple[float, float, float]:
            h = [phi_g - s * (v[i] - v[2]) for v in (rk4(x, -e), x, rk4(x, e))]
            return (h[2] - 2 * h[1] + h[0]) / e**2, (h[2] - h[0]) / (2 * e), h[1]

        for i, s in ((0, 1), (1, -1)):
            # Richardson: the central differences' e^2 error terms cancel.
            (a2, a1, h), (b2, b1, _) = differences(4e-5, i, s), differences(2e-5, i, s)
            ddh, dh = (4 * b2 - a2) / 3, (4 * b1 - a1) / 3
            scale = abs(ddh) + abs(2 * w * dh) + w * w * abs(h) + 1.0
            assert abs(ddh + 2 * w * dh + w * w * h) < 1e-6 * scale


def test_the_derivation_is_the_motor_equation_and_checks_its_form() -> None:
    """The coefficients are the model's (B ddq, w^2 B q, ...: evaluated, not read), and a motor equation
    whose bound is not affine in the state is refused."""
    b = guard.barrier()
    cs = {c.column: c for c in guard.coefficients(b)}
    assert (cs["ddq"].param, cs["tau_J"].literal, cs["theta"].sign, cs["theta"].field) == ("B", 2.0, -1, "c_q")
    f = ca.Function("f", [b.model.p, b.w], [ca.vertcat(cs["q"].expr, cs["dq"].expr, cs["dtheta"].expr)])
    pv = np.array([1.75, 500, 500, 7.3, 0.2, 0.1, 100, 14.7])
    np.testing.assert_allclose(np.array(f(pv, 50.0)).ravel(), [2500 * 7.3, 100 * 7.3, 0.2 - 100 * 7.3], rtol=1e-15)
    assert [n for n, _ in guard.fields()] == ["c_q", "c_dq", "c_dtheta", "half", "inv_m"]
    bent = guard.Barrier(b.model, b.T, b.ddq, b.w, b.phi_guard, b.lo, (b.hi[0] + b.model.x[2] ** 2, b.hi[1]))
    with pytest.raises(ValueError, match="not affine"):
        guard.coefficients(bent)
