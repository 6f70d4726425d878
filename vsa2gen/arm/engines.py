"""The plants an arm scenario can run on, behind one interface: `builtin` (vsa2gen.arm.plant, the
closed-form planar 2-link dynamics by RK4, with a compliant spring-damper contact) and `mujoco`
(vsa2gen.arm.mujoco_plant: the MJCF of the same description, MuJoCo's own contact model).

Both: set_state(x), state() -> x, step(tau, dt) (motor torques held over dt), in_contact(),
contact_torque() (N), first_contact (time of the first sub-step in contact, or None), time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import mjcf, plant
from .description import Arm

ENGINES = ("mujoco", "builtin")


@dataclass(frozen=True)
class Physics:
    """How the plant is integrated: `substeps` steps per control period (RK4 in both engines unless
    `integrator` says otherwise for MuJoCo), link capsule radius [length] for contacts, and the
    builtin contact's stiffness K [force/length] and damping D [force s/length] (MuJoCo uses the
    obstacle's solref/solimp instead)."""

    substeps: int = 4
    integrator: str = "RK4"
    link_radius: float = 0.01
    K_contact: float = 5.0e4
    D_contact: float = 50.0

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or not 1 <= self.substeps <= 100:
            raise ValueError(f"substeps = {self.substeps!r} is invalid: must be an int in [1, 100]")


class BuiltinPlant:
    """vsa2gen.arm.plant.Planar2 (planar 2-link arms only) with a sphere obstacle met by link 2: the
    closest point of link 2's segment, normal force max(0, K delta + D d(delta)/dt), delta the
    penetration into the sphere grown by the link radius (vsa2gen.arm.scenario.Contact)."""

    def __init__(self, arm: Arm, obstacle: mjcf.Obstacle | None, physics: Physics, dt: float):
        from .scenario import Contact  # the builtin contact of the paper-law scenario

        if arm.kind != "planar" or arm.n != 2:
            raise ValueError(f"engine 'builtin' is invalid for arm {arm.name!r} ({arm.kind}, {arm.n} links): it has "
                             "the planar 2-link plant only (vsa2gen.arm.plant.Planar2); use --engine mujoco")
        self.arm, self.n = arm, arm.n
        self.pl = plant.Planar2(arm)
        self.contact = None if obstacle is None else Contact(
            self.pl, np.array(obstacle.centre[:2]), obstacle.radius + physics.link_radius,
            physics.K_contact, physics.D_contact)
        if obstacle is not None and obstacle.centre[2] != 0.0:
            raise ValueError(f"obstacle centre z = {obstacle.centre[2]!r} is invalid for the builtin planar plant: "
                             "must be 0 (the arm's plane)")
        self.h = dt / physics.substeps
        self.substeps = physics.substeps
        self.x = np.zeros(6 * self.n)
        self.time = 0.0
        self.first_contact: float | None = None

    def set_state(self, x: np.ndarray, t: float = 0.0) -> None:
        self.x, self.time, self.first_contact = np.array(x, dtype=float), t, None

    def state(self) -> np.ndarray:
        return self.x.copy()

    def _tau_K(self, s: np.ndarray) -> np.ndarray:
        return np.zeros(2) if self.contact is None else self.contact.torque(s[4:6], s[10:12])[0]

    def step(self, tau: np.ndarray, dt: float) -> None:
        tau = np.asarray(tau, dtype=float)
        f = lambda s: self.pl.xdot(s, tau, self._tau_K(s))  # noqa: E731
        h = self.h
        for _ in range(self.substeps):
            x = self.x
            try:
                k1 = f(x)
                k2 = f(x + 0.5 * h * k1)
                k3 = f(x + 0.5 * h * k2)
                k4 = f(x + h * k3)
            except ValueError:  # asin/sqrt of the plant's spring outside |phi| < phi_max
                raise RuntimeError(f"builtin plant: the deflection left the model's domain |theta_i - q| < phi_max "
                                   f"near t = {self.time:.4f} s") from None
            self.x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
            self.time += h
            if self.first_contact is None and self.in_contact():
                self.first_contact = self.time

    def in_contact(self) -> bool:
        return self.contact is not None and self.contact.closest(self.x[4:6])[0] > 0

    def contact_torque(self) -> np.ndarray:
        return self._tau_K(self.x)


class MujocoEngine:
    """vsa2gen.arm.mujoco_plant.MujocoPlant at timestep dt / substeps, stepped one timestep at a time
    until the first contact (to time it to the timestep), then a control period per call."""

    def __init__(self, arm: Arm, obstacle: mjcf.Obstacle | None, physics: Physics, dt: float):
        from .mujoco_plant import MujocoPlant

        self.arm, self.n = arm, arm.n
        self.plant = MujocoPlant(arm, obstacle, mjcf.Options(timestep=dt / physics.substeps,
                                                             integrator=physics.integrator,
                                                             link_radius=physics.link_radius))
        self.h, self.substeps = dt / physics.substeps, physics.substeps
        self.watch = obstacle is not None
        self.first_contact: float | None = None

    @property
    def time(self) -> float:
        return self.plant.time

    def set_state(self, x: np.ndarray, t: float = 0.0) -> None:
        self.plant.activate()
        self.plant.set_state(x, t)
        self.first_contact = None

    def state(self) -> np.ndarray:
        return self.plant.state()

    def step(self, tau: np.ndarray, dt: float) -> None:
        if self.watch and self.first_contact is None:
            for i in range(self.substeps):
                self.plant.step(tau, self.h)
                if self.plant.in_contact():
                    self.first_contact = self.plant.time
                    if i + 1 < self.substeps:
                        self.plant.step(tau, self.h * (self.substeps - i - 1))
                    return
        else:
            self.plant.step(tau, dt)

    def in_contact(self) -> bool:
        return self.plant.in_contact()

    def contact_torque(self) -> np.ndarray:
        return self.plant.contact_torque()


def make(engine: str, arm: Arm, obstacle: mjcf.Obstacle | None, physics: Physics, dt: float):
    """The plant of `engine` (one of ENGINES)."""
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r} is invalid: must be one of {', '.join(ENGINES)}")
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} is invalid: must be > 0 [s]")
    return (MujocoEngine if engine == "mujoco" else BuiltinPlant)(arm, obstacle, physics, dt)
