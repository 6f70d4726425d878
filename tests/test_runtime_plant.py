"""The runtime's closed-loop harness on the reference plant (vsa2gen/sim/plant.c), and its checks.

`Plant` holds model (6)'s parameters in the paper's units and a Kelvin-Voigt wall at q_wall (pushes
only), and integrates on the reference plant (`Integrator`: fixed-step RK4, the torques held over
each control period, n_sub steps per period, a substep that reaches the wall split there); its
spring is the reference plant's (nothing of vsa2gen's derivation or generated C).
Other runtime tests import `Plant` and `closed_loop` from here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np
import pytest

from vsa2gen.params import Params
from vsa2gen.sim import plant as ref_plant
from vsa2gen.sim.plant import Spring, phi_max


@lru_cache(maxsize=None)
def _spring(rho: float) -> Spring:
    return Spring(rho)


@dataclass(frozen=True)
class Plant:
    """Model (6) parameters in the paper's units, plus an optional compliant wall at q_wall [rad]."""

    rho: float = 1.75
    k1: float = 500.0
    k2: float = 500.0
    B: float = 7.3
    D: float = 0.0
    M: float = 0.1
    Dq: float = 100.0
    mgd: float = 14.715
    q_wall: float = math.inf
    k_wall: float = 0.0
    d_wall: float = 0.0

    def spring(self, phi: float, side: int = 1) -> tuple[float, float, float]:
        """(beta, T, sigma) of side 1 or 2 at deflection phi."""
        try:
            b0, T, sigma, _, _ = _spring(self.rho).terms(phi, self.k1 if side == 1 else self.k2)
        except ValueError as e:
            raise FloatingPointError(f"deflection {phi} outside the four-bar's domain") from e
        return b0, T, sigma

    @cached_property
    def reference(self) -> ref_plant.Plant:
        """This plant as the reference plant's `Plant` (the wall its `Obstacle`)."""
        p = Params(r_over_l=self.rho, k1=self.k1, k2=self.k2, B=self.B, D=self.D, M=self.M, Dq=self.Dq, mgd=self.mgd)
        wall = ref_plant.Obstacle(self.q_wall, self.k_wall, self.d_wall) if math.isfinite(self.q_wall) else None
        return ref_plant.Plant(p, obstacle=wall)

    def integrator(self, x0, n_sub: int) -> ref_plant.Integrator:
        """The reference plant's integrator from x0, n_sub RK4 steps per advance."""
        return ref_plant.Integrator(self.reference, np.asarray(x0, float), n_sub)

    def contact(self, q: float, dq: float) -> float:
        """The wall's torque on the link at q, dq."""
        return float(self.reference.contact_torque(q, dq))

    def rk4(self, x: list[float], tau: tuple[float, float], h: float) -> list[float]:
        """One RK4 step of length h from x with tau held; FloatingPointError when it leaves the domain."""
        integ = self._one_step
        integ.x[:] = x
        try:
            integ.advance(np.array(tau, float), h)
        except ref_plant.PlantError as e:
            raise FloatingPointError(str(e)) from e
        return integ.x.tolist()

    @cached_property
    def _one_step(self) -> ref_plant.Integrator:
        return self.integrator(np.zeros(6), 1)

    def stiffness(self, x: list[float]) -> float:
        return 2 * (self.spring(x[0] - x[2])[2] + self.spring(x[1] - x[2], 2)[2])

    def energy(self, x: list[float]) -> float:
        """Kinetic + spring (k_i beta^2 per side: 2 T_i on the motor is d/dphi of k_i beta^2) + gravity."""
        b1, b2 = self.spring(x[0] - x[2])[0], self.spring(x[1] - x[2])[0]
        return (0.5 * self.B * (x[3] ** 2 + x[4] ** 2) + 0.5 * self.M * x[5] ** 2 + self.k1 * b1 * b1 + self.k2 * b2 * b2
                + self.mgd * (1 - math.cos(x[2])))

    def preload(self, sigma: float) -> float:
        """Symmetric preload p with device stiffness 2 (sigma_1(p) + sigma_2(-p)) = sigma (bisection; it grows with p)."""
        lo, hi = 0.0, phi_max(self.rho) * (1 - 1e-12)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.stiffness([mid, -mid, 0.0]) < sigma else (lo, mid)
        return 0.5 * (lo + hi)


@dataclass
class Trace:
    """Closed-loop record, one row per control step (state at the step, the torques it wrote)."""

    t: np.ndarray
    x: np.ndarray
    tau: np.ndarray
    rc: np.ndarray
    mode: np.ndarray
    r: np.ndarray
    tau_K: np.ndarray
    detected: np.ndarray
    telemetry: list = field(default_factory=list)


def closed_loop(rt, plant: Plant, x0, n_steps: int, dt: float, n_sub: int = 2, measure=None,
                keep_telemetry: bool = False) -> Trace:
    """Run the runtime against the plant: measure (default identity) -> step -> hold torques dt."""
    integ = plant.integrator(x0, n_sub)
    x = integ.x.tolist()
    rows_x, rows_tau, rcs, modes, rs, tKs, dets, tels = [], [], [], [], [], [], [], []
    c = rt.c
    for _ in range(n_steps):
        xm = x if measure is None else measure(x)
        tau = rt.step(xm)
        rows_x.append(x)
        rows_tau.append(tau)
        rcs.append(rt.rc)
        modes.append(int(c.mode))
        rs.append(float(c.obs.r))
        tKs.append(plant.contact(x[2], x[5]))
        dets.append(int(c.detected))
        if keep_telemetry:
            tels.append(rt.telemetry())
        integ.advance(np.array(tau, float), dt)
        x = integ.x.tolist()
    n = len(rows_x)
    return Trace(np.arange(n) * dt, np.array(rows_x), np.array(rows_tau), np.array(rcs), np.array(modes),
                 np.array(rs), np.array(tKs), np.array(dets), tels)


# ---- checks of the plant itself (so the runtime tests rest on a verified model)

def test_plant_spring_closed_forms_match_finite_differences() -> None:
    p = Plant()
    for phi in (-1.1, -0.6, 0.0, 0.3, 0.9, 1.15):
        e = 1e-6
        dV = (p.k1 * p.spring(phi + e)[0] ** 2 - p.k1 * p.spring(phi - e)[0] ** 2) / (2 * e)
        dT = (p.spring(phi + e)[1] - p.spring(phi - e)[1]) / (2 * e)
        assert dV == pytest.approx(2 * p.spring(phi)[1], rel=1e-7, abs=1e-7)
        assert dT == pytest.approx(p.spring(phi)[2], rel=1e-6)
    # docs/findings.md: lowest device stiffness 4 sigma(0) = 281 N mm/rad, about 2000 at 0.88 rad.
    assert 4 * p.spring(0.0)[2] == pytest.approx(281.25, rel=1e-12)
    assert 4 * p.spring(0.88)[2] == pytest.approx(2000, rel=0.01)


def test_plant_conserves_energy_without_friction_and_input() -> None:
    p = Plant(D=0.0, Dq=0.0, M=1.0)
    x = [0.8, -0.5, 0.1, 1.0, -2.0, 0.5]
    e0 = p.energy(x)
    for _ in range(2000):
        x = p.rk4(x, (0.0, 0.0), 1e-4)
    assert p.energy(x) == pytest.approx(e0, rel=1e-9)


# ---- shared scenario for the runtime tests: the paper's motion (a = 4) moved earlier, t_mid = 1.5 s,
# so that a wall at q = pi/4 (mid-motion) is hit at about 1.5 s; 5 kHz control.
DT = 2e-4
SIGMA_INIT = 3000.0


def scenario_config(runtime_mod, **changes):
    ref = runtime_mod.Reference(q_init=0.0, q_amp=math.pi / 2, a=4.0, t_mid=1.5, sigma_init=SIGMA_INIT,
                                sigma_drop=500.0)
    return runtime_mod.RuntimeConfig(ref=ref, dt=DT).replace(**changes)


def rest_state(plant: Plant, sigma: float = SIGMA_INIT) -> list[float]:
    """At rest at q = 0 with the symmetric preload of device stiffness sigma (gravity torque is 0 there)."""
    p = plant.preload(sigma)
    return [p, -p, 0.0, 0.0, 0.0, 0.0]
