"""The excitation plan (`vsa2gen excite`) and its recording on a simulated device.

A plan is a pair of motor position references theta1_ref(t), theta2_ref(t) for the device's own
motor position loops (every VSA-II has them), sampled at the log rate:

    theta_i_ref = c(t) + m(t) + (-1)^(i+1) p(t) + d_i(t)

p: the preload, a slow sweep between p_lo and p_hi (the stiffness range: separates r_over_l from
k1, k2); c: a slow wide swing of the link (gravity: mgd); m: a multisine of the common mode, 0.3 to
`f_max` Hz (link inertia M and friction Dq); d_i: one multisine per motor, independent of the other
(motor inertia B, friction D, and k1 apart from k2). Everything starts at rest and fades in over
`ramp` s. Amplitudes fall with frequency so that the deflections stay inside the guard.

`record` runs the plan on the project's independent plant (vsa2gen/sim/plant.c, RK4) with a
discrete motor PD loop at the log rate, 14-bit encoders and noisy torque readings: the simulated
logs of docs/identify.md and of the tests.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import Params
from .logs import Log

ENCODER_BITS = 14


@dataclass(frozen=True)
class PlanSpec:
    """The plan's settings. rate_hz, duration [s]; p_lo, p_hi: preload range [rad]; swing: amplitude of
    the slow link swing [rad]; common, motor: amplitudes [rad] of the common and per-motor multisines at
    1 Hz (they fall as 1/f); f_max [Hz]: highest multisine frequency; ramp [s]; seed: the phases."""

    rate_hz: float = 1000.0
    duration: float = 20.0
    p_lo: float = 0.25
    p_hi: float = 0.85
    swing: float = 0.8
    common: float = 0.05
    motor: float = 0.03
    f_max: float = 15.0
    ramp: float = 1.0
    seed: int = 1

    def __post_init__(self) -> None:
        for name in ("rate_hz", "duration", "p_hi", "f_max", "ramp"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"plan {name} = {v!r} is invalid: must be finite and > 0")
        if not 0 <= self.p_lo < self.p_hi:
            raise ValueError(f"plan p_lo = {self.p_lo!r} is invalid: must be in [0, p_hi = {self.p_hi})")
        if not self.f_max < self.rate_hz / 20:
            raise ValueError(f"plan f_max = {self.f_max} Hz is invalid: must be below rate/20 = {self.rate_hz / 20} Hz")
        if self.duration < 4 * self.ramp:
            raise ValueError(f"plan duration = {self.duration} s is invalid: must be >= 4 ramp = {4 * self.ramp} s")


@dataclass(frozen=True)
class Plan:
    """Sampled references: t [s], theta_ref shape (n, 2) [rad] and its rate and acceleration."""

    spec: PlanSpec
    t: np.ndarray
    theta_ref: np.ndarray
    dtheta_ref: np.ndarray
    ddtheta_ref: np.ndarray


def _multisine(rng: np.random.Generator, freqs: np.ndarray, amp1: float, t: np.ndarray) -> np.ndarray:
    """sum of amp1/f sin(2 pi f t + random phase) and its first two derivatives, shape (3, n)."""
    out = np.zeros((3, t.size))
    for f in freqs:
        a, w, ph = amp1 / f, 2 * math.pi * f, rng.uniform(0, 2 * math.pi)
        out += a * np.array([np.sin(w * t + ph), w * np.cos(w * t + ph), -w * w * np.sin(w * t + ph)])
    return out


def plan(spec: PlanSpec = PlanSpec()) -> Plan:
    """The references of `spec` (deterministic in spec.seed)."""
    rng = np.random.default_rng(spec.seed)
    n = int(round(spec.duration * spec.rate_hz)) + 1
    t = np.arange(n) / spec.rate_hz
    # Smooth fade-in s(t) (C2 quintic over `ramp`), applied to every moving part.
    u = np.clip(t / spec.ramp, 0, 1)
    s = np.array([u**3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2 / spec.ramp,
                  60 * u * (1 - u) * (1 - 2 * u) / spec.ramp**2])
    # Preload: p_lo .. p_hi, two cycles, starting at its mean.
    wp = 2 * math.pi * 2 / spec.duration
    pm, pa = 0.5 * (spec.p_lo + spec.p_hi), 0.5 * (spec.p_hi - spec.p_lo)
    pre = np.array([pm + pa * np.sin(wp * t), pa * wp * np.cos(wp * t), -pa * wp * wp * np.sin(wp * t)])
    wc = 2 * math.pi * 3 / spec.duration
    swing = spec.swing * np.array([np.sin(wc * t), wc * np.cos(wc * t), -wc * wc * np.sin(wc * t)])
    fc = np.geomspace(0.3, spec.f_max, 12)
    common = _multisine(rng, fc, spec.common, t)
    fm = np.geomspace(0.7, spec.f_max, 10)
    motors = [_multisine(rng, fm * rng.uniform(0.9, 1.1, fm.size), spec.motor, t) for _ in range(2)]

    def faded(x: np.ndarray) -> np.ndarray:  # s x with its derivatives (Leibniz)
        return np.array([s[0] * x[0], s[1] * x[0] + s[0] * x[1], s[2] * x[0] + 2 * s[1] * x[1] + s[0] * x[2]])

    # The preload starts at its mean value pm and its sweep fades in.
    pre_f = faded(pre - np.array([[pm], [0.0], [0.0]])) + np.array([[pm], [0.0], [0.0]])
    move = faded(swing + common)
    th = [move + pre_f + faded(motors[0]), move - pre_f + faded(motors[1])]
    return Plan(spec, t, np.column_stack([th[0][0], th[1][0]]), np.column_stack([th[0][1], th[1][1]]),
                np.column_stack([th[0][2], th[1][2]]))


@dataclass(frozen=True)
class Recorder:
    """How a simulated device records: motor PD loop of bandwidth omega [rad/s] (Kp = B omega^2,
    Kd = 2 B omega, on the encoders' angles and their backward differences low-passed at velocity_hz,
    as motor drives do), encoders of `bits` bits per turn, torque readings with white noise of
    tau_noise [torque] (the applied torque is the command), substeps RK4 steps of the plant per period."""

    omega: float = 2 * math.pi * 25
    velocity_hz: float = 100.0
    bits: int = ENCODER_BITS
    tau_noise: float = 1.0
    substeps: int = 10

    @property
    def quantum(self) -> float:
        """One encoder step [rad]."""
        return 2 * math.pi / 2**self.bits


def quantise(x: np.ndarray, quantum: float) -> np.ndarray:
    """x [rad] rounded to the encoder's steps of `quantum` [rad] (a new array)."""
    return np.round(np.asarray(x) / quantum) * quantum


def record(pl: Plan, device: Params, rec: Recorder = Recorder(), seed: int = 0, name: str = "simulated") -> Log:
    """Run the plan on the simulated `device` (vsa2gen/sim plant) and return its log (what a real
    device's logger would write). RuntimeError if the device leaves its deflection domain."""
    from ..sim.plant import Integrator, Plant, PlantError

    rng = np.random.default_rng(seed)
    dt = 1.0 / pl.spec.rate_hz
    th0 = pl.theta_ref[0]
    x0 = np.array([th0[0], th0[1], 0.0, 0.0, 0.0, 0.0])
    integ = Integrator(Plant(device), x0, rec.substeps)
    kp, kd = device.B * rec.omega**2, 2 * device.B * rec.omega
    n = pl.t.size
    meas = np.empty((n, 3))
    tau = np.empty((n, 2))
    prev = quantise(x0[:2], rec.quantum)
    alpha = math.exp(-2 * math.pi * rec.velocity_hz * dt)
    vel = np.zeros(2)
    for k in range(n):
        m = quantise(integ.x[:3], rec.quantum)
        if k:
            vel = alpha * vel + (1 - alpha) * (m[:2] - prev) / dt
        prev = m[:2]
        u = (device.B * pl.ddtheta_ref[k] + kp * (pl.theta_ref[k] - m[:2]) + kd * (pl.dtheta_ref[k] - vel))
        meas[k], tau[k] = m, u
        try:
            integ.advance(u, dt, pl.t[k])
        except PlantError as e:
            raise RuntimeError(f"the simulated device left its domain: {e}") from None
    noisy = tau + rng.normal(0.0, rec.tau_noise, tau.shape)
    return Log(name, pl.t.copy(), meas[:, 0], meas[:, 1], meas[:, 2], noisy[:, 0], noisy[:, 1])


def random_device(rng: np.random.Generator, nominal: Params) -> Params:
    """A device that differs from `nominal` in every parameter (the calibration's acceptance): r_over_l
    +-3 %, k1 and k2 +-10 % independently, B, M, Dq, mgd +-20 %, D uniform in [0, 1]."""
    u = lambda a: float(rng.uniform(1 - a, 1 + a))  # noqa: E731
    return nominal.replace(r_over_l=nominal.r_over_l * u(0.03), k1=nominal.k1 * u(0.1), k2=nominal.k2 * u(0.1),
                           B=nominal.B * u(0.2), M=nominal.M * u(0.2), Dq=nominal.Dq * u(0.2),
                           mgd=nominal.mgd * u(0.2), D=float(rng.uniform(0.0, 1.0)))


# The runtime's defaults (vsa2gen.runtime.RuntimeConfig) the plan must respect on the device.
PHI_GUARD = 1.1
TAU_MAX = 2000.0


def check_limits(log: Log, device: Params, phi_guard: float = PHI_GUARD, tau_max: float = TAU_MAX) -> dict:
    """The recorded run's largest |deflection| and |torque|; ValueError if beyond the guard or the limit."""
    phi = float(max(np.max(np.abs(log.theta1 - log.q)), np.max(np.abs(log.theta2 - log.q))))
    tau = float(max(np.max(np.abs(log.tau1)), np.max(np.abs(log.tau2))))
    if phi >= phi_guard:
        raise ValueError(f"the plan deflects the device to |phi| = {phi:.3f} rad, beyond the guard {phi_guard} rad: "
                         "lower its preload or amplitudes")
    if tau >= tau_max:
        raise ValueError(f"the plan needs |tau| = {tau:.4g}, beyond the torque limit {tau_max:g}: lower its amplitudes")
    return {"max_abs_phi_rad": phi, "max_abs_tau": tau, "phi_guard_rad": phi_guard, "tau_max": tau_max}


def write_plan(path: "str | Path", pl: Plan) -> None:
    """The plan as CSV: t,theta1_ref,theta2_ref (s, rad), full float precision."""
    data = np.column_stack([pl.t, pl.theta_ref])
    with open(path, "w", newline="") as fh:
        fh.write("t,theta1_ref,theta2_ref\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
