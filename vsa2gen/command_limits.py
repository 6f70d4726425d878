"""The commanded-motion limits and the collision detection as one design (docs/runtime.md, "Commands").

The momentum observer's residual r sees every torque the model does not predict as an external
one. With the model's inertias off by a relative error `uncertainty` (Figs. 15-17: 30 % high), a
commanded link acceleration a costs about uncertainty (M + 2 B) a in r: the link's inertia M and
the two motors' B, which follow the link (ddtheta1 + ddtheta2 = 2 ddq + ddphi1 + ddphi2, the
deflections' part cancelling between the antagonistic sides). The rule keeps that below a fraction
`margin` of the detection threshold r_coll:

    a_max = margin r_coll / (uncertainty (M + 2 B))

so that a commanded motion cannot trip the detection while a contact torque above r_coll still
does (the threshold itself is unchanged: the 10 ms detection of a real contact is kept). The paper
preset with r_coll = 50 N mm (the perturbed scenario's threshold), 30 % and margin 1/2 gives
5.67 rad/s^2 (at 20 rad/s^2 the error is 88 N mm, above the threshold). Jerk and snap enter r only
through the observer's lag (uncertainty (M + 2 B) j_max / kI: 0.4 N mm at the defaults) and the
velocity not at all (Dq is not among the perturbed terms): their defaults are smoothness choices.
"""
from __future__ import annotations

from dataclasses import dataclass

from .params import PAPER, Params

UNCERTAINTY = 0.3  # the stated inertia error of the model (Figs. 15-17)
R_DESIGN = 50.0    # detection threshold the default limits are designed for [N mm] (perturbed scenario)
MARGIN = 0.5       # share of the threshold a commanded acceleration may take


@dataclass(frozen=True)
class CommandLimits:
    """Limits of the generated reference: |dq_d| <= v_max [rad/s], |ddq_d| <= a_max [rad/s^2],
    |d3q_d| <= j_max [rad/s^3], |d4q_d| <= s_max [rad/s^4], |dsigma_d| <= sigma_rate_max,
    |ddsigma_d| <= sigma_acc_max [torque/rad per s, s^2]."""

    v_max: float
    a_max: float
    j_max: float
    s_max: float
    sigma_rate_max: float
    sigma_acc_max: float


def a_max_for(params: Params, r_coll: float, uncertainty: float = UNCERTAINTY, margin: float = MARGIN) -> float:
    """The rule: the largest commanded link acceleration [rad/s^2] whose inertia-error torque
    uncertainty (M + 2 B) a_max is at most margin r_coll. ValueError naming the argument for a
    non-positive r_coll, uncertainty or margin."""
    for name, v in (("r_coll", r_coll), ("uncertainty", uncertainty), ("margin", margin)):
        if not v > 0.0:
            raise ValueError(f"{name}={v!r} is invalid: must be > 0")
    return margin * r_coll / (uncertainty * (params.M + 2.0 * params.B))


def design_limits(params: Params = PAPER, r_coll: float = R_DESIGN, uncertainty: float = UNCERTAINTY,
                  margin: float = MARGIN) -> CommandLimits:
    """The defaults: a_max by the rule; the others in ratios that keep every level's phase short
    against the next (a/j = 57 ms, j/s = 10 ms: goals of 1 mrad and more take at most 1.25 times
    the jerk-limited optimum) and the velocity at 1.5 rad/s; the stiffness at 5000 torque/rad per s
    and 5e4 per s^2 (a change of 2000 in 0.5 s)."""
    a = a_max_for(params, r_coll, uncertainty, margin)
    return CommandLimits(v_max=1.5, a_max=a, j_max=100.0, s_max=1e4, sigma_rate_max=5000.0, sigma_acc_max=5e4)


DEFAULTS = design_limits()
