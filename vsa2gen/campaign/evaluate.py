"""One draw of a campaign: the `perturbed` scenario's closed loop with the draw's plant and the
nominal controller model, and the pass criteria.

A draw passes when, at the end of the 5 s run: no fault (no latched runtime fault, the plant
never left its domain), the link is in contact with the obstacle, it is at rest (|dq| below
PERTURB_REST_TOL over the last 0.5 s, the perturbed scenario's rest test) and the residual
matches the contact torque, |r - tau_K| <= R_TOL |tau_K|. A run that stopped early meets none
of the criteria at 5 s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import runtime
from ..runtime import RuntimeConfig
from ..sim.design import DESIGN
from ..sim.loop import Trace
from ..sim.options import Options
from ..sim.plant import Plant
from ..sim.scenarios.perturbed import PERTURB_REST_TOL, perturbed_loop, perturbed_metrics
from ..params import Params
from .draws import NOMINAL, NOMINAL_PRESET, Draw, draw

LAWS = tuple(runtime.LAWS)  # "paper", "robust" (RuntimeConfig.law)
SCENARIOS = ("perturbed", "commanded")  # the draw's setup (campaign.commanded for the second)
PLANTS = ("draws", "nominal", "perturbed")  # the commanded scenario's plants (campaign.commanded)
R_TOL = 0.05  # |r - tau_K| <= R_TOL |tau_K| at 5 s
CRITERIA = ("no_fault", "in_contact_at_5s", "at_rest_at_5s", "r_within_5pct_of_tau_K")
# The metrics of a draw kept in the campaign JSON (all of perturbed_metrics is in the --index JSON).
KEPT_METRICS = ("fault_rc", "faults", "t_fault_s", "stopped", "in_contact_at_end", "q_final_rad",
                "max_abs_dq_last_0.5s_rad_s", "r_final", "tau_K_final", "r_final_rel_error",
                "max_q_error_free_motion_rad", "t_contact_s", "false_alarm_before_contact")


@dataclass(frozen=True)
class Spec:
    """What a campaign runs: the control law, the control rate [Hz], the controller's precision, the seed,
    the nominal device (the controller's model; the draws scale it), named by nominal_name (a preset or a
    parameter file), the scenario of its draws ("perturbed", or "commanded": campaign.commanded) and, for
    the commanded scenario, its plant (campaign.commanded.PLANTS: "draws", "nominal", "perturbed")."""

    law: str = "robust"
    rate_hz: float = DESIGN.rate_hz
    precision: str = "f64"
    seed: int = 0
    nominal: Params = NOMINAL
    nominal_name: str = NOMINAL_PRESET
    scenario: str = "perturbed"
    plant: str = "draws"

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f"law {self.law!r} is invalid: must be one of {', '.join(LAWS)}")
        if self.scenario not in SCENARIOS:
            raise ValueError(f"scenario {self.scenario!r} is invalid: must be one of {', '.join(SCENARIOS)}")
        if self.plant not in PLANTS or (self.plant != "draws" and self.scenario != "commanded"):
            raise ValueError(f"plant {self.plant!r} is invalid: must be one of {', '.join(PLANTS)} with the commanded "
                             "scenario, draws with the perturbed one")
        draw(self.seed, 0)  # ValueError naming a bad seed
        self.options()  # rate and precision checks (Options names the bad one)

    def options(self) -> Options:
        """The scenario options of every draw (no progress display: draws run on workers)."""
        return Options(rate_hz=self.rate_hz, precision=self.precision, law=self.law, progress=False)


def simulate_draw(spec: Spec, index: int) -> tuple[Draw, Trace, Plant, RuntimeConfig, np.ndarray]:
    """Run draw `index`: (draw, trace, plant, runtime config, x0)."""
    d = draw(spec.seed, index)
    plant = d.plant(DESIGN.obstacle, spec.nominal)
    tr, cfg, x0 = perturbed_loop(spec.options(), plant, spec.nominal)
    return d, tr, plant, cfg, x0


def criteria(m: dict) -> dict[str, bool]:
    """The pass criteria (module docstring) from perturbed_metrics."""
    ran = m["stopped"] is None
    rel = m["r_final_rel_error"]
    return {
        "no_fault": bool(ran and m["fault_rc"] == 0 and m["t_fault_s"] is None),
        "in_contact_at_5s": bool(ran and m["in_contact_at_end"]),
        "at_rest_at_5s": bool(ran and m["max_abs_dq_last_0.5s_rad_s"] < PERTURB_REST_TOL),
        "r_within_5pct_of_tau_K": bool(ran and rel is not None and rel <= R_TOL),
    }


def reason(m: dict, ok: dict[str, bool]) -> str:
    """Why a draw failed, one clause per failed criterion with its number ('' if it passed)."""
    out = []
    if m["stopped"] is not None:
        out.append(f"plant left its domain: {m['stopped']}")
    if m["t_fault_s"] is not None or m["fault_rc"] != 0:
        out.append(f"fault {'+'.join(m['faults']) or m['fault_rc']} at t = {m['t_fault_s']:.3f} s"
                   if m["t_fault_s"] is not None else f"fault rc {m['fault_rc']}")
    if m["stopped"] is None:
        if not ok["in_contact_at_5s"]:
            out.append(f"not in contact at 5 s (q = {m['q_final_rad']:.4f} rad, obstacle {DESIGN.obstacle.q_obs:g})")
        if not ok["at_rest_at_5s"]:
            out.append(f"not at rest: max |dq| over the last 0.5 s = {m['max_abs_dq_last_0.5s_rad_s']:.3g} rad/s "
                       f"(limit {PERTURB_REST_TOL:g})")
        if not ok["r_within_5pct_of_tau_K"] and ok["in_contact_at_5s"]:
            rel = m["r_final_rel_error"]
            out.append(f"|r - tau_K| = {100 * rel:.3g} % of |tau_K| at 5 s (r = {m['r_final']:.4g}, "
                       f"tau_K = {m['tau_K_final']:.4g} N mm)" if rel is not None else "tau_K = 0 at 5 s")
    return "; ".join(out)


def severity(m: dict) -> float:
    """A continuous badness of a draw for ranking the parameters' influence: for a run in contact
    without fault, the larger ratio of |dq| (last 0.5 s) and |r - tau_K|/|tau_K| to their limits
    (> 1 fails); out of contact 100 + the |dq| ratio; with a fault or an early stop 1000 + 5 s -
    t_fault (earlier is worse)."""
    t_bad = m["t_fault_s"]
    if m["stopped"] is not None or t_bad is not None or m["fault_rc"] != 0:
        return 1e3 + DESIGN.t_end - (t_bad if t_bad is not None else 0.0)
    rel = m["r_final_rel_error"]
    if not m["in_contact_at_end"] or rel is None:
        return 1e2 + m["max_abs_dq_last_0.5s_rad_s"] / PERTURB_REST_TOL
    return float(max(m["max_abs_dq_last_0.5s_rad_s"] / PERTURB_REST_TOL, rel / R_TOL))


def record(index: int, d: Draw, m: dict, nominal: Params = NOMINAL) -> dict:
    """The campaign's record of one draw (plain Python values: it travels back from the workers)."""
    ok = criteria(m)
    passed = all(ok.values())
    return {"index": index, "passed": passed, "criteria": ok, "reason": reason(m, ok), "severity": severity(m),
            "parameters": d.parameters(nominal), "metrics": {k: m[k] for k in KEPT_METRICS}}


def evaluate(spec: Spec, index: int) -> dict:
    """Draw `index` of the campaign `spec`, run and judged: its record (see `record`)."""
    if spec.scenario == "arm-collision":  # an arm_collision.ArmSpec
        from . import arm_collision
        return arm_collision.evaluate(spec, index)  # type: ignore[arg-type]
    if spec.scenario == "commanded":
        from . import commanded
        return commanded.evaluate(spec, index)
    d, tr, plant, cfg, _ = simulate_draw(spec, index)
    return record(index, d, perturbed_metrics(tr, plant, cfg), spec.nominal)


def evaluate_batch(spec: Spec, indices: tuple[int, ...]) -> list[dict]:
    """The records of several draws (one Dask task)."""
    return [evaluate(spec, i) for i in indices]
