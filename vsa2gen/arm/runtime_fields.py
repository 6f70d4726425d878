"""The arm runtime's configuration fields (docs/arm.md, "Runtime"): one table that both the C
struct `vsa2_<arm>_runtime_config` (templates/vsa2_arm.h.jinja) and Python's ArmRuntimeConfig
(vsa2gen.arm.runtime) are made from, so the two cannot drift apart.

Field ids (`VSA2_<ARM>_CFG_<NAME>`, what `vsa2_<arm>_runtime_config_check` reports) are the
1-based positions in FIELDS; X0_ID names the initial state of `vsa2_<arm>_runtime_init`.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ArmField:
    """One configuration field. size: "params" (the arm's params struct), "1" (a scalar), "N" or
    "2N" (per joint; 2N = two blocks of N); kind "real" or "int"; range_text: the valid values
    (the C check's rule, in words); unit in brackets in docs."""

    name: str
    size: str
    doc: str
    unit: str
    range_text: str
    kind: str = "real"

    def length(self, n: int) -> int:
        """Number of values for an arm of n joints (0 for the params struct)."""
        return {"params": 0, "1": 1, "N": n, "2N": 2 * n}[self.size]


FIELDS: tuple[ArmField, ...] = (
    ArmField("params", "params", "the arm's parameters (vsa2_<arm>_params)", "",
             "valid parameters (vsa2_<arm>_params_check)"),
    ArmField("dt", "1", "control period", "s", "> 0"),
    ArmField("km", "2N", "motor PD gains {k_p[N], k_d[N]} (e'' + k_d e' + k_p e = 0)", "1/s^2, 1/s", "> 0"),
    ArmField("phi_lim", "2N", "deflection band {phi_lo[N], phi_hi[N]}", "rad", "0 <= phi_lo < phi_hi < phi_max"),
    ArmField("tau_contact_max", "N", "bound on |tau_J| per joint in contact, 0 = the band's largest joint torque "
             "at the joint's stiffness reference", "torque", ">= 0"),
    ArmField("kI", "N", "residual gain per joint", "1/s", "> 0 with kI dt finite"),
    ArmField("r_coll", "N", "detection threshold per joint on the filtered residual", "torque", "> 0"),
    ArmField("r_filter_hz", "N", "residual low-pass cut-off per joint, 0 = off", "Hz", ">= 0"),
    ArmField("q_move", "N", "first move: displacement of each link from its initial position", "rad",
             "finite, |q_move| <= 1e6"),
    ArmField("move_start", "1", "start time of the first move", "s", ">= 0"),
    ArmField("move_duration", "1", "duration of the first move (C4 smoothstep)", "s", "> 0"),
    ArmField("sigma_d", "N", "free-motion stiffness per joint", "torque/rad",
             "S(phi_lo) < sigma_d < S(phi_hi), S(a) = 2 (sigma_1(a) + sigma_2(a))"),
    ArmField("t_start", "1", "bumpless start: the step-0 mismatch of joint torque and stiffness fades over it", "s",
             ">= 0"),
    ArmField("reaction_enabled", "1", "1: react on detection (stiffness drop and retract); 0: detect only", "",
             "0 or 1", "int"),
    ArmField("sigma_react", "N", "stiffness per joint after detection", "torque/rad",
             "S(phi_lo) < sigma_react < S(phi_hi)"),
    ArmField("t_drop", "1", "duration of the stiffness drop (quintic smoothstep)", "s", ">= 0"),
    ArmField("retract", "1", "length of the retract along the residual's direction (2-norm over the joints)",
             "rad", ">= 0 and <= 1e6"),
    ArmField("t_retract", "1", "duration of the retract (C4 smoothstep)", "s", "> 0"),
    ArmField("phi_guard", "N", "deflection guard per joint", "rad", "phi_hi < phi_guard < phi_max"),
    ArmField("guard_omega", "1", "guard bandwidth", "1/s", "> 0 with guard_omega dt <= 0.5"),
    ArmField("tau_max", "N", "motor torque limit per joint", "torque", "> 0"),
    ArmField("safe_damping", "N", "safe output's damping per joint", "torque s/rad", ">= 0 with safe_damping dt <= B"),
    ArmField("safe_rate", "1", "safe output: zero torque once every motor rate is below it", "rad/s", ">= 0"),
)

FIELD_IDS = {f.name: i + 1 for i, f in enumerate(FIELDS)}
X0_ID = len(FIELDS) + 1
