"""The `commanded` campaign (`vsa2gen campaign --scenario commanded`): commanded motion with random
limits inside the detection design rule (vsa2gen/command_limits.py) and random command sequences from
a 100 Hz host, no obstacle. The plant (`--plant`, PLANTS): `draws`, random plants around the preset,
the controller keeping the nominal model, with the perturbed scenario's detection settings (r
low-passed at 50 Hz against 50 N mm); `nominal`, the plant is the controller's model, the runtime's
default detection settings; `perturbed`, the Figs. 15-17 perturbation (the model's inertias 30 % above
the plant's, the plant's springs +5 % / -5 %) with the perturbed scenario's detection settings.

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
from ..sim.plant import Plant
from ..sim.scenarios.perturbed import PERTURB_INERTIA, PERTURB_K_SCALE, PERTURB_R_COLL, PERTURB_R_FILTER_HZ
from ..params import Params
from .draws import FACTOR_NAMES, NOMINAL, draw, factors_json, rng
from .evaluate import PLANTS  # --plant (module docstring); "draws" is the default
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


def plant_setup(kind: str, nominal: Params, index: int, seed: int) -> tuple[Plant, Params, dict, dict]:
    """The plant of a draw for `--plant kind` (PLANTS) around the device `nominal`: (plant, the
    controller's model, the runtime config's detection fields, the plant's values and factors for the
    JSON: factors relative to `nominal`, in draws.FACTORS order)."""
    if kind == "draws":
        d = draw(seed, index)
        return d.plant(None, nominal), nominal, detection(kind), d.parameters(nominal)  # type: ignore[arg-type]
    k = PERTURB_K_SCALE if kind == "perturbed" else (1.0, 1.0)
    model = nominal.replace(M=nominal.M * PERTURB_INERTIA, B=nominal.B * PERTURB_INERTIA) if kind == "perturbed" \
        else nominal
    factors = {name: 1.0 for name in FACTOR_NAMES}
    factors.update(k1=k[0], k2=k[1])
    values = {"k1": nominal.k1 * k[0], "k2": nominal.k2 * k[1], "B": nominal.B, "M": nominal.M, "Dq": nominal.Dq,
              "D": nominal.D, "mgd": nominal.mgd, "factors": factors,
              "model_inertia_factor": PERTURB_INERTIA if kind == "perturbed" else 1.0}
    return Plant(nominal, k_scale=k), model, detection(kind), values


def detection(kind: str) -> dict[str, float]:
    """The detection fields of the runtime config for `--plant kind`: the perturbed scenario's, or
    (nominal plant) the runtime's defaults."""
    if kind == "nominal":
        d = RuntimeConfig()
        return {"r_filter_hz": d.r_filter_hz, "r_coll": d.r_coll}
    return {"r_filter_hz": PERTURB_R_FILTER_HZ, "r_coll": PERTURB_R_COLL}


def simulate_draw(law: str, rate_hz: float, precision: str, seed: int, index: int, nominal: Params = NOMINAL,
                  plant_kind: str = "draws") -> tuple[dict, dict, Trace, RuntimeConfig, Params]:
    """Run draw `index` around the device `nominal` with the plant of `plant_kind` (PLANTS): (parameters,
    limits, trace, runtime config). The limits and commands depend on (seed, index) only, so the three
    plants of one index see the same command sequence. The last item: the device the limits' rule is
    applied to (`nominal`: with the Figs. 15-17 perturbation the model's 30 % inertia error is the rule's)."""
    if plant_kind not in PLANTS:
        raise ValueError(f"plant {plant_kind!r} is invalid: must be one of {', '.join(PLANTS)}")
    g = rng(seed, index)
    g.uniform(size=len(FACTOR_NAMES))  # the plant's numbers (draws.draw) come first
    plant, model, detection, values = plant_setup(plant_kind, nominal, index, seed)
    lim = limits(g, nominal=nominal)  # the rule's inertia error is relative to the device (the plant)
    dt = 1.0 / rate_hz
    cfg = RuntimeConfig(params=model, law=law, dt=dt, reference="command", reaction_enabled=False,
                        t_watchdog=0.1, **detection, **lim)
    x0 = matched_state(plant.params, np.zeros(5), np.array([3000.0, 0.0, 0.0]), plant.k_scale)
    tr = simulate(plant, cfg, precision, T_END, x0, commands=commands(g, dt, lim["v_max"]))
    return values, lim, tr, cfg, nominal


def record(index: int, parameters: dict, lim: dict, tr: Trace, cfg: RuntimeConfig, rule: Params) -> dict:
    """The campaign's record of one draw; `rule`: the device of the limits' rule (simulate_draw)."""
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
                            rule, lim["a_max"], lim["j_max"], v_max=lim["v_max"],
                            friction_uncertainty=FRICTION_UNCERTAINTY, gravity_uncertainty=GRAVITY_UNCERTAINTY), "refused": len(tr.refused)}}


def evaluate(spec: Spec, index: int) -> dict:
    """Draw `index` of a commanded campaign `spec` (evaluate.Spec), run and judged."""
    params, lim, tr, cfg, rule = simulate_draw(spec.law, spec.rate_hz, spec.precision, spec.seed, index,
                                               spec.nominal, spec.plant)
    return record(index, params, lim, tr, cfg, rule)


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
        "plant": spec.plant,
        "controller_model": ("the Figs. 15-17 model: the inertias of the --params device or the preset x "
                             f"{PERTURB_INERTIA}" if spec.plant == "perturbed" else
                             "nominal (the --params device or the preset, whatever the plant draw)"),
        "setup": {"scenario": "commanded", "plant": spec.plant, "t_end_s": T_END, "host_hz": HOST_HZ, "jitter_s": 2e-3,
                  "drop": 0.05, **detection(spec.plant), "t_watchdog_s": 0.1,
                  "limits": "inside the rule of vsa2gen/command_limits.py (campaign.commanded.limits)"},
        "seeding": SEEDING + "; then the limits and the commands from the same generator",
        "rerun": f"vsa2gen campaign --scenario commanded --plant {spec.plant} --law {spec.law} --seed {spec.seed} "
                 f"--rate {spec.rate_hz:g} "
                 f"--precision {spec.precision} --index I",
        # A fixed plant (nominal, perturbed) has no factor to rank.
        "influence": influence(recs, spec.nominal) if spec.plant == "draws" else [],
        "samples": {"index": [r["index"] for r in recs], "passed": [r["passed"] for r in recs],
                    "severity": [r["severity"] for r in recs],
                    **{name: [r["parameters"]["factors"][name] for r in recs] for name in FACTOR_NAMES}},
        "draws_per_task": batch_size(n), "version": __version__,
        "wall_s": outcome.wall_s, "workers": outcome.workers,
    }
    return jsonable(res)
