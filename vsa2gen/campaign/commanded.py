"""The `commanded` campaign (`vsa2gen campaign --scenario commanded`): commanded motion over random
plants around the preset, random limits inside the detection design rule (vsa2gen/command_limits.py)
and random command sequences from a 100 Hz host, no obstacle, the controller keeping the nominal
model, with the perturbed scenario's detection settings (r low-passed at 50 Hz against 50 N mm).

A draw passes with no fault and no detection (there is no contact: any detection is a false alarm)
and the reference within its limits. The campaign JSON counts false alarms and faults separately.
Each draw is a pure function of (seed, index): the plant from draws.draw, then, from the same
draw's generator, the limits and the commands.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__, command_limits
from ..runtime import RuntimeConfig
from ..sim.loop import Command, Trace, matched_state, simulate
from ..sim.scenarios._common import jsonable, params_json
from ..sim.scenarios.perturbed import PERTURB_R_COLL, PERTURB_R_FILTER_HZ
from ..params import Params
from .draws import FACTOR_NAMES, NOMINAL, draw, factors_json, rng
from .execute import Outcome, batch_size
from .summary import SEEDING, influence

if TYPE_CHECKING:  # evaluate imports this module lazily (its dispatch)
    from .evaluate import Spec

T_END = 4.0     # [s] per draw
HOST_HZ = 100.0
CRITERIA = ("no_fault", "no_false_alarm", "limits_held")


# The campaign's plants: inertias x U(0.7, 1.3), Dq x U(0.7, 1.3), mgd x U(0.8, 1.2) (draws.FACTORS).
FRICTION_UNCERTAINTY, GRAVITY_UNCERTAINTY = 0.3, 0.2


def limits(g: np.random.Generator, r_coll: float = PERTURB_R_COLL, nominal: Params = NOMINAL) -> dict[str, float]:
    """Random limits inside the rule (vsa2gen/command_limits.py) for the campaign's plants: of the
    budget margin r_coll, the gravity error takes its share, the friction error a third of the rest
    at v_max, the inertia error the remainder: j_max ~ U(10, 40), a_max and v_max ~ U(0.3, 1) x what
    their shares allow, s_max ~ U(50, 200) j_max, the stiffness's ~ U(0.2, 1) x the defaults."""
    budget = command_limits.MARGIN * r_coll - GRAVITY_UNCERTAINTY * nominal.mgd
    j = float(g.uniform(10.0, 40.0))
    share = 2.0 / 3.0
    a = float(g.uniform(0.3, 1.0)) * command_limits.a_max_for(nominal, r_coll, j, margin=command_limits.MARGIN * share
                                                               * budget / (command_limits.MARGIN * r_coll))
    v = float(g.uniform(0.3, 1.0)) * (1.0 - share) * budget / (FRICTION_UNCERTAINTY * nominal.Dq)
    d = command_limits.DEFAULTS
    return {"v_max": v, "a_max": a, "j_max": j, "s_max": float(g.uniform(50, 200)) * j,
            "sigma_rate_max": float(g.uniform(0.2, 1.0)) * d.sigma_rate_max,
            "sigma_acc_max": float(g.uniform(0.2, 1.0)) * d.sigma_acc_max}


def commands(g: np.random.Generator, dt: float, v_max: float) -> list[Command]:
    """Segments of 0.3-1.2 s, each a goal at rest or a streamed ramp, sent at 100 Hz with +-2 ms jitter
    and 5 % drops; a new segment starts mid-motion of the last one."""
    out, t = [], 0.1
    q = 0.0
    while t < T_END - 0.2:
        seg = float(g.uniform(0.3, 1.2))
        # Stiffness up to 4500: above it the robust law's band (phi_hi = 1.05 rad) leaves too little
        # deflection for the torque of the motion (measured: at 4800 the band limited it, a false alarm).
        goal, sigma = float(g.uniform(-1.2, 1.2)), float(g.uniform(1500.0, 4500.0))
        stream = g.random() < 0.4
        w = float(g.uniform(-0.6, 0.6)) * v_max
        for i in range(int(seg * HOST_HZ)):
            ts = t + i / HOST_HZ
            if g.random() < 0.05:
                continue
            qs, dqs = (q + w * (ts - t), w) if stream else (goal, 0.0)
            if abs(qs) > 1.4:
                qs, dqs = math.copysign(1.4, qs), 0.0
            k = round((ts + float(g.uniform(-2e-3, 2e-3))) / dt)
            out.append(Command(max(k, 0), qs, sigma, dqs))
        q = q + w * seg if stream else goal
        q = max(-1.4, min(1.4, q))
        t += seg
    return sorted(out, key=lambda c: c.k)


def simulate_draw(law: str, rate_hz: float, precision: str, seed: int, index: int, nominal: Params = NOMINAL
                  ) -> tuple[dict, dict, Trace, RuntimeConfig]:
    """Run draw `index` around the device `nominal` (the controller's model): (parameters, limits,
    trace, runtime config)."""
    d = draw(seed, index)
    g = rng(seed, index)
    g.uniform(size=len(FACTOR_NAMES))  # the plant's numbers (draws.draw) come first
    lim = limits(g, nominal=nominal)
    dt = 1.0 / rate_hz
    cfg = RuntimeConfig(params=nominal, law=law, dt=dt, reference="command", reaction_enabled=False,
                        r_filter_hz=PERTURB_R_FILTER_HZ, r_coll=PERTURB_R_COLL, t_watchdog=0.1, **lim)
    plant = d.plant(None, nominal)  # type: ignore[arg-type]
    x0 = matched_state(plant.params, np.zeros(5), np.array([3000.0, 0.0, 0.0]), plant.k_scale)
    tr = simulate(plant, cfg, precision, T_END, x0, commands=commands(g, dt, lim["v_max"]))
    return d.parameters(nominal), lim, tr, cfg


def record(index: int, parameters: dict, lim: dict, tr: Trace, cfg: RuntimeConfig) -> dict:
    """The campaign's record of one draw."""
    track = tr.mode == 0
    lv = np.array([lim["v_max"], lim["a_max"], lim["j_max"], lim["s_max"]])
    ratio = float((np.abs(tr.qd_all[track, 1:]).max(0) / lv).max()) if track.any() else 0.0
    r_max = float(np.abs(tr.r_filtered).max())
    ok = {"no_fault": tr.fault_rc == 0 and tr.stopped is None, "no_false_alarm": tr.t_detect is None,
          "limits_held": ratio <= 1 + 1e-9}
    reasons = []
    if not ok["no_fault"]:
        reasons.append(f"fault rc {tr.fault_rc}" + (f", plant left its domain: {tr.stopped}" if tr.stopped else ""))
    if not ok["no_false_alarm"]:
        reasons.append(f"false alarm at t = {tr.t_detect:.3f} s (max |r_filtered| {r_max:.3g} N mm)")
    if not ok["limits_held"]:
        reasons.append(f"a reference derivative at {ratio:.6f} of its limit")
    return {"index": index, "passed": all(ok.values()), "criteria": ok, "reason": "; ".join(reasons),
            "severity": r_max / cfg.r_coll if ok["no_fault"] else 10.0,
            "parameters": {**parameters, "limits": lim},
            "metrics": {"max_abs_r_filtered": r_max, "t_detect_s": tr.t_detect, "fault_rc": tr.fault_rc,
                        "max_limit_ratio": ratio, "rule_bound": command_limits.residual_bound(
                            cfg.params, lim["a_max"], lim["j_max"], v_max=lim["v_max"],
                            friction_uncertainty=FRICTION_UNCERTAINTY, gravity_uncertainty=GRAVITY_UNCERTAINTY), "refused": len(tr.refused)}}


def evaluate(spec: Spec, index: int) -> dict:
    """Draw `index` of a commanded campaign `spec` (evaluate.Spec), run and judged."""
    params, lim, tr, cfg = simulate_draw(spec.law, spec.rate_hz, spec.precision, spec.seed, index, spec.nominal)
    return record(index, params, lim, tr, cfg)


def summarise(spec: Spec, outcome: Outcome) -> dict:
    """The campaign JSON of a commanded campaign: the perturbed campaign's keys (law, draws, seed, rate_hz,
    precision, pass_fraction, criterion_fractions, failures, influence, samples, ...) plus false_alarms
    and faults, counted separately."""
    recs = outcome.records
    n = len(recs)
    fails = [r for r in recs if not r["passed"]]
    res = {
        "scenario": "commanded", "law": spec.law, "draws": n, "seed": spec.seed, "rate_hz": spec.rate_hz,
        "precision": spec.precision, "pass_fraction": (n - len(fails)) / n, "passed": n - len(fails),
        "false_alarms": sum(not r["criteria"]["no_false_alarm"] for r in recs),
        "faults": sum(not r["criteria"]["no_fault"] for r in recs),
        "criterion_fractions": {c: sum(r["criteria"][c] for r in recs) / n for c in CRITERIA},
        "failures": [{"index": r["index"], "parameters": r["parameters"], "reason": r["reason"],
                      "criteria": r["criteria"], "metrics": r["metrics"]} for r in fails],
        "max_abs_r_filtered": max(r["metrics"]["max_abs_r_filtered"] for r in recs),
        "criteria": {"no_fault": "no latched runtime fault and the plant never left its domain",
                     "no_false_alarm": "no detection (there is no obstacle)",
                     "limits_held": "every derivative of q_d within its limit (1e-9 relative) in free motion"},
        "factors": factors_json(), "nominal": params_json(spec.nominal_name, spec.nominal),
        "controller_model": "nominal (the --params device or the preset, whatever the plant draw)",
        "setup": {"scenario": "commanded", "t_end_s": T_END, "host_hz": HOST_HZ, "jitter_s": 2e-3, "drop": 0.05,
                  "r_filter_hz": PERTURB_R_FILTER_HZ, "r_coll": PERTURB_R_COLL, "t_watchdog_s": 0.1,
                  "limits": "inside the rule of vsa2gen/command_limits.py (campaign.commanded.limits)"},
        "seeding": SEEDING + "; then the limits and the commands from the same generator",
        "rerun": f"vsa2gen campaign --scenario commanded --law {spec.law} --seed {spec.seed} --rate {spec.rate_hz:g} "
                 f"--precision {spec.precision} --index I",
        "influence": influence(recs, spec.nominal),
        "samples": {"index": [r["index"] for r in recs], "passed": [r["passed"] for r in recs],
                    "severity": [r["severity"] for r in recs],
                    **{name: [r["parameters"]["factors"][name] for r in recs] for name in FACTOR_NAMES}},
        "draws_per_task": batch_size(n), "version": __version__,
        "wall_s": outcome.wall_s, "workers": outcome.workers,
    }
    return jsonable(res)
