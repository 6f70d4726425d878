"""The design choices of the simulation: what the paper leaves open (docs/simulation.md, *Choices*).

`Design` holds them (units of the preset); `DESIGN` is the one every scenario, the report and the
firmware replay (firmware/record.py) use, printed in every scenario JSON.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .. import compiled, gains
from ..params import Params
from ..runtime import Reference, RuntimeConfig
from .plant import Obstacle

@dataclass(frozen=True)
class Design:
    """This project's choices for what the paper does not give (units of the preset).

    rate_hz: firmware rate [Hz]. track_q_poles/track_s_poles: tracking poles of (13) [1/s]
    (the paper's (-1,-1,-10,-10)/(-10,-10) are kept for Figs. 9-10 and the rate study; at
    1 kHz they give 0.4 rad of sampling error, see rate-study). react_poles, kR, kI: the
    paper's reaction and observer (Figs. 11-14). ref: eq. (18) with errata resolved;
    sigma_init = 3000, sigma_drop = 500 keep sigma_d in [2500, 3000] N mm/rad: far above the
    lowest feasible stiffness 4 sigma(0) = 281 N mm/rad and above the reaction level
    sigma_react = 2000 (the paper's Fig. 12), so the drop is visible, and below 4 sigma(phi_guard).
    obstacle: reached at t = 2.5997 s (q_d(2.6) = 0.9404 rad, the paper's t_K ~ 2.6 s); its
    stiffness (200 N mm/rad, 2 N mm/rad per degree) is soft enough that the springs can hold
    the link against it under the tracking law (contact-stability: from about 300 N mm/rad up the
    law asks for more torque than the springs give within the guard), damping 5 N mm s/rad.
    r_coll: detection threshold [torque], 10^4 above the free-motion residual (matched).
    h_max: largest RK4 step of the plant [s] (accuracy measured in `matched`).
    """

    rate_hz: float = 1000.0
    track_q_poles: tuple[float, ...] = gains.SIMULATION_TRACKING.q
    track_s_poles: tuple[float, ...] = gains.SIMULATION_TRACKING.s
    paper_q_poles: tuple[float, ...] = gains.PAPER_TRACKING.q
    paper_s_poles: tuple[float, ...] = gains.PAPER_TRACKING.s
    react_poles: tuple[float, ...] = gains.PAPER_REACTION
    kR: float = 2e5
    kI: float = 1e3
    ref: Reference = field(default_factory=lambda: Reference(sigma_init=3000.0, sigma_drop=500.0))
    sigma_react: float = 2000.0
    t_drop: float = 0.05
    r_coll: float = 1.0
    tau_max: float = 2000.0
    phi_guard: float = 1.1
    guard_omega: float = 200.0
    obstacle: Obstacle = field(default_factory=lambda: Obstacle(q_obs=0.94, stiffness=200.0, damping=5.0))
    h_max: float = 2e-5
    t_end: float = 5.0

    def config(self, params: Params, rate_hz: float, q_poles: tuple[float, ...] | None = None,
               s_poles: tuple[float, ...] | None = None, **changes: Any) -> RuntimeConfig:
        """The RuntimeConfig of this design for `params` at rate_hz [Hz] with tracking poles q_poles,
        s_poles [1/s] (default the design's), then `changes` (RuntimeConfig fields) applied."""
        kq, ks = gains.tracking_gains(q_poles or self.track_q_poles, s_poles or self.track_s_poles)
        dt = 1.0 / rate_hz
        cfg = RuntimeConfig(params=params, ref=self.ref, dt=dt, kq=kq, ks=ks,
                            kr=gains.reaction_gains(self.react_poles), kR=self.kR, kI=self.kI, r_coll=self.r_coll,
                            sigma_react=self.sigma_react, t_drop=self.t_drop, tau_max=self.tau_max,
                            phi_guard=self.phi_guard, guard_omega=min(self.guard_omega, 0.5 / dt))
        return cfg.replace(**changes) if changes else cfg

    def gains_dict(self, q_poles: tuple[float, ...] | None = None, s_poles: tuple[float, ...] | None = None) -> dict:
        """Poles [1/s] and the gains they give (tracking, reaction, observer), for the JSON."""
        qp, sp = q_poles or self.track_q_poles, s_poles or self.track_s_poles
        kq, ks = gains.tracking_gains(qp, sp)
        return {"track_q_poles_1_s": list(qp), "track_sigma_poles_1_s": list(sp), "kq": list(kq), "ks": list(ks),
                "react_poles_1_s": list(self.react_poles), "kr": list(gains.reaction_gains(self.react_poles)),
                "kR": self.kR, "kI_1_s": self.kI}


DESIGN = Design()

# The second parameter preset the scenarios run next to the chosen one (vsa2gen/params.py).
SECOND_PRESET = "paper-m1"


def reference(ref: Reference, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(qd[5], sd[3]) of eq. (18) at t [s] from the generated vsa2_reference (double)."""
    qd, sd = compiled.load("f64").reference(asdict(ref), t)
    return np.asarray(qd, float), np.asarray(sd, float)
