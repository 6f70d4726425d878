"""The commanded-motion limits and the collision detection as one design (docs/runtime.md, "Commands").

The momentum observer's residual r sees every torque the model does not predict as an external
one. With the model's inertias off by a relative error `uncertainty` (Figs. 15-17: 30 % high), a
commanded link acceleration a costs about uncertainty (M + 2 B) a in r: the link's inertia M and
the two motors' B, which follow the link (ddtheta1 + ddtheta2 = 2 ddq + ddphi1 + ddphi2, the
deflections' parts cancelling between the antagonistic sides; at 20 rad/s^2 that is 88 N mm with
the paper preset, above the perturbed scenario's 50 N mm threshold). The jerk adds through the lag
of the motor loops and the observer, as if the acceleration arrived T_JERK later. The rule keeps the
sum below a share `margin` of the detection threshold r_coll:

    uncertainty (M + 2 B) (a_max + T_JERK j_max) <= margin r_coll

so that a commanded motion cannot trip the detection while a contact torque above r_coll still
does (the threshold is unchanged: the 10 ms detection of a real contact is kept). Measured with the
robust law on the perturbed plant at 1 kHz (tests/test_runtime_commands.py): the largest |r_filtered|
of a rest-to-rest move fits r = 3.5 a + 0.34 j [N mm] over (a, j) in {(5.2, 97), (2.4, 93), (5.6, 26)},
i.e. 0.8 uncertainty (M + 2 B) (a + 0.08 j): T_JERK = 0.08 s. The velocity enters r through the
link friction Dq and the position through gravity mgd: the Figs. 15-17 perturbation leaves both
exact, the campaign's random plants do not (Dq x U(0.7, 1.3), mgd x U(0.8, 1.2)): with a friction
error friction_uncertainty the rule gains friction_uncertainty Dq v_max (30 N mm at 1 rad/s for
30 %), and the gravity error gravity_uncertainty mgd a constant share:

    uncertainty (M + 2 B) (a_max + T_JERK j_max) + friction_uncertainty Dq v_max
        + gravity_uncertainty mgd <= margin r_coll

Measured over 100 campaign draws (seed 0) with v_max up to 1.5 rad/s, before this term: a largest
|r_filtered| of 46.6 N mm of 50.
"""
from __future__ import annotations

from dataclasses import dataclass

from .params import PAPER, Params

UNCERTAINTY = 0.3  # the stated inertia error of the model (Figs. 15-17)
R_DESIGN = 50.0    # detection threshold the default limits are designed for [N mm] (perturbed scenario)
MARGIN = 0.6       # share of the threshold a commanded motion may take
T_JERK = 0.08      # [s]: the jerk's share of r, as a lag of the acceleration (measured, above)
J_DEFAULT = 30.0   # default j_max [rad/s^3]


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


def residual_bound(params: Params, a_max: float, j_max: float, uncertainty: float = UNCERTAINTY, v_max: float = 0.0,
                   friction_uncertainty: float = 0.0, gravity_uncertainty: float = 0.0) -> float:
    """The residual [torque] the rule expects from commanded motion at these limits (the friction
    and gravity terms only with their uncertainties, 0 by default: the Figs. 15-17 perturbation)."""
    return (uncertainty * (params.M + 2.0 * params.B) * (a_max + T_JERK * j_max)
            + friction_uncertainty * params.Dq * v_max + gravity_uncertainty * params.mgd)


def a_max_for(params: Params, r_coll: float, j_max: float = J_DEFAULT, uncertainty: float = UNCERTAINTY,
              margin: float = MARGIN) -> float:
    """The rule solved for a_max [rad/s^2] at a given j_max. ValueError naming the argument for a
    non-positive r_coll, uncertainty or margin, a negative j_max, or limits that leave no acceleration."""
    for name, v in (("r_coll", r_coll), ("uncertainty", uncertainty), ("margin", margin)):
        if not v > 0.0:
            raise ValueError(f"{name}={v!r} is invalid: must be > 0")
    if not j_max >= 0.0:
        raise ValueError(f"j_max={j_max!r} is invalid: must be >= 0")
    a = margin * r_coll / (uncertainty * (params.M + 2.0 * params.B)) - T_JERK * j_max
    if not a > 0.0:
        raise ValueError(f"j_max={j_max!r} is invalid: T_JERK j_max must stay below margin r_coll / "
                         f"(uncertainty (M + 2 B)) = {a + T_JERK * j_max:.4g} rad/s^2")
    return a


def design_limits(params: Params = PAPER, r_coll: float = R_DESIGN, uncertainty: float = UNCERTAINTY,
                  margin: float = MARGIN) -> CommandLimits:
    """The defaults: j_max = 30 rad/s^3 and a_max by the rule (4.40 rad/s^2 with the paper preset);
    s_max = 100 j_max (j/s = 10 ms: goals of 1 mrad and more take at most 1.25 times the jerk-limited
    optimum); v_max = 1.5 rad/s; the stiffness at 5000 torque/rad per s and 5e4 per s^2."""
    a = a_max_for(params, r_coll, J_DEFAULT, uncertainty, margin)
    return CommandLimits(v_max=1.5, a_max=a, j_max=J_DEFAULT, s_max=100.0 * J_DEFAULT, sigma_rate_max=5000.0,
                         sigma_acc_max=5e4)


DEFAULTS = design_limits()
