"""Gain design by pole placement for the linear parts of the control laws (13) and (17).

After the feedback linearization (12) the closed loop is a chain of four integrators from v1
to q and one of two from v2 to sigma. With (13) the tracking errors obey
    e_q'''' + k_q3 e_q''' + k_q2 e_q'' + k_q1 e_q' + k_q0 e_q = 0,
    e_s'' + k_s1 e_s' + k_s0 e_s = 0,
and with (17) the link velocity obeys s^3 + k_q3 s^2 + k_q2 s + k_q1 (the position itself is
left free: the arm comes to rest wherever the reaction ends). So the gains are the
coefficients of the monic polynomials with the chosen poles [1/s] as roots.

Every function returns coefficients lowest order first, which is the order of the C API:
kq = (k_q0, k_q1, k_q2, k_q3) for s^4 + k_q3 s^3 + k_q2 s^2 + k_q1 s + k_q0, ks = (k_s0, k_s1),
kr = (k_q1, k_q2, k_q3) for s^3 + k_q3 s^2 + k_q2 s + k_q1. Units: k_qi in 1/s^(4-i) in both
laws, k_si in 1/s^(2-i).

    >>> tracking_gains((-1, -1, -10, -10), (-10, -10))   # the paper's Figs. 9-10
    ((100.0, 220.0, 141.0, 22.0), (100.0, 20.0))
    >>> reaction_gains((-110, -87, -23))                 # the paper's Figs. 11-14
    (220110.0, 14101.0, 220.0)

The named pole sets below are the defaults everything uses (the runtime's RuntimeConfig, the
simulation's Design, the arm scenario, the bench); each says where it is the default and why.
"""
from __future__ import annotations

import cmath
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

# Relative tolerance for matching a complex pole with its conjugate.
_CONJ_RTOL = 1e-9


def hurwitz_coefficients(poles: Iterable[complex], name: str, order: int) -> tuple[float, ...]:
    """Coefficients (c_0, ..., c_{order-1}) of prod(s - p) = s^order + c_{order-1} s^(order-1)
    + ... + c_0, lowest order first.

    poles: `order` finite numbers with negative real parts; non-real ones in conjugate pairs
    (each pair's members equal up to a relative 1e-9). Raises ValueError naming `name`.
    """
    try:
        ps = [complex(p) for p in poles]
    except TypeError:
        raise ValueError(f"{name} must be a sequence of {order} numbers (poles in 1/s)") from None
    if len(ps) != order:
        raise ValueError(f"{name} must have exactly {order} poles, got {len(ps)}")
    for p in ps:
        if not (cmath.isfinite(p) and p.real < 0):
            raise ValueError(f"{name}: pole {_fmt(p)} is invalid: every pole must be finite with real part < 0 "
                             "(Hurwitz)")
    unmatched = [p for p in ps if p.imag != 0]
    while unmatched:
        p = unmatched.pop(0)
        j = next((i for i, c in enumerate(unmatched)
                  if abs(c - p.conjugate()) <= _CONJ_RTOL * abs(p)), None)
        if j is None:
            raise ValueError(f"{name}: complex pole {_fmt(p)} has no conjugate partner {_fmt(p.conjugate())}; "
                             "complex poles must come in conjugate pairs (real gains)")
        unmatched.pop(j)
    coeffs = np.poly(np.array(ps, dtype=complex))  # highest order first, leading 1
    return tuple(float(c) for c in np.real(coeffs[:0:-1]))


def tracking_gains(q_poles: Sequence[complex], s_poles: Sequence[complex]
                   ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Gains of (13): kq (4, for the position chain) and ks (2, for the stiffness chain) that
    place the tracking-error poles at q_poles (4 values) and s_poles (2 values), in 1/s."""
    return hurwitz_coefficients(q_poles, "q_poles", 4), hurwitz_coefficients(s_poles, "s_poles", 2)


def reaction_gains(poles: Sequence[complex]) -> tuple[float, ...]:
    """Gains kr = (k_q1, k_q2, k_q3) of (17): the link velocity dq under the reaction law has the
    poles `poles` (3 values, 1/s); k_R, the gain on the residual, is chosen separately."""
    return hurwitz_coefficients(poles, "poles", 3)


@dataclass(frozen=True)
class TrackingPoles:
    """Closed-loop poles [1/s] of the tracking law (13): q for the position chain (4), s for the
    stiffness chain (2)."""

    q: tuple[float, ...]
    s: tuple[float, ...]

    def gains(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(kq, ks) of tracking_gains."""
        return tracking_gains(self.q, self.s)


# The paper's tracking poles (Figs. 9-10). Default: none; the simulation runs them for the figures
# they come from and in the rate study. The law is continuous-time and these poles are slow for a
# sampled loop: 0.39 rad of peak error at 1 kHz, 9e-3 rad at 50 kHz (docs/simulation.md).
PAPER_TRACKING = TrackingPoles((-1.0, -1.0, -10.0, -10.0), (-10.0, -10.0))
# Default: the firmware runtime (RuntimeConfig, at 10 kHz), the arm scenario (arm2-collision) and
# the bench. Why: the paper's poles track poorly when sampled; these track the reference (18)
# closely at 10 kHz while keeping the law's torques and the arm's stiffness channel moderate.
FIRMWARE_TRACKING = TrackingPoles((-20.0, -20.0, -30.0, -30.0), (-30.0, -30.0))
# Default: the 1-dof simulation at 1 kHz (sim.design.Design). Why: at 1 kHz they give 1.2e-4 rad
# (f64) of peak error on the matched motion and stay below 1e-3 rad down to 170 Hz (rate-study).
SIMULATION_TRACKING = TrackingPoles((-30.0, -30.0, -50.0, -50.0), (-50.0, -50.0))
# The paper's reaction poles (Figs. 11-14) of the link velocity under (17). Default: everywhere
# (runtime, simulation, arm scenario).
PAPER_REACTION = (-110.0, -87.0, -23.0)


# Robust law (vsa2gen.robust): poles of each motor's position loop [1/s]. Default: the runtime
# (RuntimeConfig.km) and the simulation. Why (-60, -60):
# critically damped, 60 rad/s is five times the motors' own spring frequency sqrt(2 sigma/B)
# ~ 12 rad/s at 2000 N mm/rad and low enough that velocities differenced from 14-bit encoders at
# 10 kHz (noise ~ 4 rad/s) keep the link within 6e-3 rad; 100 rad/s or faster fails that at 10 kHz
# (docs/robust.md has the scan).
ROBUST_MOTOR_POLES = (-60.0, -60.0)


def motor_gains(poles: Sequence[complex]) -> tuple[float, ...]:
    """Gains km = (k_p, k_d) of the robust law's motor loops, e'' + k_d e' + k_p e = 0 with the
    poles `poles` (2 values, 1/s): k_p [1/s^2], k_d [1/s]."""
    return hurwitz_coefficients(poles, "motor poles", 2)


def _fmt(p: complex) -> str:
    return f"{p.real:g}" if p.imag == 0 else f"{p.real:g}{p.imag:+g}j"
