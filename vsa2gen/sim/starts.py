"""Random bumpless starts with a push during the start: the robust law's start offsets and a
collision detected before they have faded (docs/runtime.md, "One step" and "Soak").

Each case starts the arm at rest at q = 0 with the symmetric preload of a random stiffness, the
reference (18) starting `offset` away from it (the bumpless start fades that mismatch out over
t_start), and pushes the link with a constant external torque for a while during the start
(plant.c's tau_ext: a person or a tool, which the runtime sees only through its residual). The
closed loop is the runtime compiled with cffi and the C plant (RK4); per case the result is the
runtime's fault code, whether and when it detected the push, and the largest deflection of the
true plant. `tests/test_runtime_starts.py` runs 400 cases per precision.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import runtime
from ..params import PAPER, Params
from .plant import Integrator, Plant, PlantError, preload_for_stiffness


@dataclass(frozen=True)
class StartCase:
    """sigma0: stiffness of the initial preload [torque/rad]; offset: q(0) - q_d(0) [rad]; push:
    external link torque [torque] held over [t_push, t_push + duration) [s]."""

    sigma0: float
    offset: float
    push: float
    t_push: float
    duration: float


def random_cases(n: int, seed: int, max_offset: float = 0.5, max_push: float = 300.0,
                 t_start: float = 0.5) -> list[StartCase]:
    """n cases: sigma0 in [2000, 4000], |offset| <= max_offset, 100 <= |push| <= max_push,
    pushes that begin inside the start (0.02 s .. 0.9 t_start) and last 0.05 .. 0.6 s."""
    rng = np.random.default_rng(seed)
    cols = (rng.uniform(2000.0, 4000.0, n), rng.uniform(-max_offset, max_offset, n),
            rng.uniform(100.0, max_push, n) * rng.choice((-1.0, 1.0), n), rng.uniform(0.02, 0.9 * t_start, n),
            rng.uniform(0.05, 0.6, n))
    return [StartCase(*(float(c[i]) for c in cols)) for i in range(n)]


def run_case(rl: runtime.RuntimeLib, case: StartCase, cfg: runtime.RuntimeConfig, t_end: float,
             p: Params = PAPER, h_max: float = 1e-4) -> dict:
    """One closed-loop run of case under cfg (its ref's q_init is set from the offset) for t_end [s].
    Returns fault_rc (0 if none latched), k_detect (None if not detected), max_abs_phi [rad]
    (phi_max when the plant left the model's domain) and min_phi1, max_phi2 [rad] (the sides)."""
    pre = preload_for_stiffness(case.sigma0, p, p.k1, p.k2)
    x0 = np.array([pre, -pre, 0.0, 0.0, 0.0, 0.0])
    cfg = cfg.replace(ref=replace(cfg.ref, q_init=-case.offset))
    rt = rl.runtime(cfg, x0)
    dt = cfg.dt
    integ = Integrator(Plant(p), x0, max(1, int(math.ceil(dt / h_max - 1e-9))))
    xs, c = integ.x, rt.c
    k_on, k_off = int(round(case.t_push / dt)), int(round((case.t_push + case.duration) / dt))
    mx, lo1, hi2 = 0.0, math.inf, -math.inf
    for k in range(int(round(t_end / dt))):
        if k == k_on:
            integ.push(case.push)
        elif k == k_off:
            integ.push(0.0)
        tau = rt.step(xs)
        try:
            integ.advance(tau, dt)
        except PlantError:
            mx = p.phi_max
            break
        phi1, phi2 = xs[0] - xs[2], xs[1] - xs[2]
        mx, lo1, hi2 = max(mx, abs(phi1), abs(phi2)), min(lo1, phi1), max(hi2, phi2)
    return {"fault_rc": int(c.fault_rc), "k_detect": int(c.k_detect) if c.detected else None, "max_abs_phi": mx,
            "min_phi1": lo1, "max_phi2": hi2}
