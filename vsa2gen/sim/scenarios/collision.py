"""collision (Figs. 11-14): the link meets a compliant obstacle; detection by the residual, reaction
law (17) and the stiffness drop. Also run with the second preset."""
from __future__ import annotations

import math
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from ... import params as params_mod
from ...params import Params
from ...runtime import RuntimeConfig, fault_names
from .. import plots
from ..design import DESIGN, SECOND_PRESET, reference
from ..loop import Trace, matched_state, simulate
from ..markdown import table
from ..metrics import ideal_residual
from ..options import Options
from ..plant import Obstacle, Plant
from ..plots import Panel, Series
from ..verdicts import Check, judge
from ._common import DEG, base, claim, config, png, run_json, write

NAME = "collision"
TITLE = "Figs. 11-14: collision, detection and reaction"
ORDER = 40
OPTIONS = ("rate_hz", "precision", "preset", "law")
METRICS = ("t_contact_s", "t_detect_s", "peak_contact_torque", "bounce_back_deg", "sigma_final", "q_final_rad",
           "in_contact_at_end", "max_residual_error", "max_residual_error_vs_ideal_observer", "acceptance")
# The report's paper-vs-robust table: (label, metric path; '/' descends, an integer indexes a list).
COMPARE = (("first contact [s]", "t_contact_s"), ("detection [s]", "t_detect_s"), ("sigma at 5 s [N mm/rad]", "sigma_final"),
           ("q at 5 s [rad]", "q_final_rad"), ("in contact at 5 s", "in_contact_at_end"),
           ("bounce [deg]", "bounce_back_deg"))


# The claims' tolerances (the paper gives numbers for Figs. 11 and 12 only; the others are read
# from its sentences: "closely follows", "both return to zero", "at the end they hold the link").
BOUNCE_DEG, BOUNCE_TOL_DEG = 8.0, 2.0  # Fig. 11: "moves the link back by about 8 deg"
SIGMA_REL_TOL = 0.02        # Fig. 12: sigma(5 s) within 2 % of the 2000 N mm/rad it drops to
DETECT_DELAY_S = 0.010      # Fig. 13: detected within 10 ms of the contact
FOLLOW_REL_TOL = 0.2        # Fig. 13: "closely follows": max |r - tau_K| <= 20 % of the peak tau_K
RETURN_REL_TOL = 0.01       # Fig. 13: "both return to zero": |r(end)| <= 1 % of the peak tau_K
REST_DQ = 1e-3              # Fig. 14: at rest = |dq| <= 1e-3 rad/s over the last 0.5 s


def collision_claims(m: dict, sigma_react: float, tau_max: float, k_i: float) -> list[dict]:
    """The claims of Figs. 11-14 from the metrics `m` of collision_metrics (with the acceptance
    flags), each judged against the tolerances above."""
    delay = m["detection_delay_s"]
    peak = m["peak_contact_torque"]
    rel = (lambda v: v / peak if (v is not None and peak) else None)  # noqa: E731
    return [
        claim("Fig. 11", "collision around t_K = 2.6 s; the reaction moves the link back by about 8 deg",
              f"contact at {m['t_contact_s']:.4f} s; link pushed back {m['bounce_back_deg']:.1f} deg from its "
              f"deepest point (rests {m['rest_distance_from_obstacle_deg']:.1f} deg before the obstacle)"
              if m["bounce_back_deg"] is not None else "run stopped",
              judge(Check("bounce-back [deg]", m["bounce_back_deg"], BOUNCE_TOL_DEG, BOUNCE_DEG),
                    note="the obstacle's data are not printed; the bounce depends on them")),
        claim("Fig. 12", "the stiffness drops to 2000 N mm/rad after detection",
              f"sigma at 5 s = {m['sigma_final']:.2f} N mm/rad "
              f"({100 * (m['sigma_final_rel_error_to_react'] or math.nan):.3g} % from {sigma_react:g}); "
              f"within 2 % from t = {m['sigma_settle_time_2pct_s']} s",
              judge(Check("|sigma(5 s) - sigma_react| / sigma_react", m["sigma_final_rel_error_to_react"],
                          SIGMA_REL_TOL))),
        claim("Fig. 13", "the residual closely follows tau_K; both return to zero",
              f"detected {1e3 * (delay if delay is not None else math.nan):.2f} ms after contact, no false alarm: "
              f"{not m['false_alarm_before_contact']}; max |r - tau_K| = {m['max_residual_error']:.3g} N mm (peak "
              f"tau_K {peak:.3g} N mm; the lag of (16) with k_I = {k_i:g}); vs the ideal sampled (16): "
              f"{m['max_residual_error_vs_ideal_observer']:.2e} N mm; r at 5 s = {m['r_final']:.2e}",
              judge(Check("detection delay [s]", delay, DETECT_DELAY_S),
                    Check.condition("no false alarm", not m["false_alarm_before_contact"]),
                    Check("max |r - tau_K| / peak tau_K", rel(m["max_residual_error"]), FOLLOW_REL_TOL),
                    Check("|r(5 s)| / peak tau_K", rel(abs(m["r_final"])), RETURN_REL_TOL),
                    note="r is a first-order filter of tau_K with time constant 1/k_I")),
        claim("Fig. 14", "torques switch at detection; at the end they hold the link against gravity",
              f"max |tau| = {m['max_abs_tau']:.4g} N mm (limit {tau_max:g}); faults {m['faults']}; "
              f"at rest out of contact: {m['acceptance']['at_rest_out_of_contact']} "
              f"(|dq| <= {m['max_abs_dq_last_0.5s_rad_s']:.1e} rad/s over the last 0.5 s)",
              judge(Check.condition("out of contact at 5 s", not m["in_contact_at_end"]),
                    Check("max |dq| over the last 0.5 s [rad/s]", m["max_abs_dq_last_0.5s_rad_s"], REST_DQ))),
    ]


def collision_metrics(tr: Trace, plant: Plant, cfg: RuntimeConfig) -> dict:
    """Contact, detection, reaction and rest numbers of a run with an obstacle (module docstring)."""
    ob = plant.obstacle
    assert ob is not None
    t_c = tr.onsets[0] if tr.onsets else None
    in_contact = tr.tau_K != 0
    ok = tr.stopped is None
    before = tr.t < (t_c if t_c is not None else math.inf)
    det_k = np.nonzero(tr.mode == 1)[0]
    t_det = tr.t_detect
    after = tr.t >= (t_c if t_c is not None else math.inf)
    q_peak = float(np.max(tr.x[after, 2])) if np.any(after) else math.nan
    tail = tr.t >= tr.t[-1] - 0.5
    r_ideal = ideal_residual(tr, cfg.kI)
    sig_rel = abs(tr.sigma[-1] - cfg.sigma_react) / cfg.sigma_react
    out_2 = np.nonzero(np.abs(tr.sigma - cfg.sigma_react) > 0.02 * cfg.sigma_react)[0]
    return {
        "t_contact_s": t_c,
        "t_detect_s": t_det,
        "detection_delay_s": (t_det - t_c) if (t_det is not None and t_c is not None) else None,
        "false_alarm_before_contact": bool(t_det is not None and (t_c is None or t_det < t_c)),
        "max_abs_residual_before_contact": float(np.max(np.abs(tr.r_filtered[before]))) if np.any(before) else None,
        "contact_onsets": len(tr.onsets),
        "contact_duration_s": float(np.count_nonzero(in_contact) * tr.dt),
        "peak_contact_torque": float(np.max(tr.peak_tau_K)),
        "q_peak_rad": q_peak,
        "bounce_back_deg": (q_peak - float(tr.x[-1, 2])) / DEG if ok else None,
        "rest_distance_from_obstacle_deg": (ob.q_obs - float(tr.x[-1, 2])) / DEG,
        "sigma_final": float(tr.sigma[-1]),
        "sigma_final_rel_error_to_react": sig_rel if bool(det_k.size) else None,
        "sigma_settle_time_2pct_s": float(tr.t[out_2[-1]]) if (det_k.size and out_2.size) else None,
        "q_final_rad": float(tr.x[-1, 2]),
        "dq_final_rad_s": float(tr.x[-1, 5]),
        "max_abs_dq_last_0.5s_rad_s": float(np.max(np.abs(tr.x[tail, 5]))),
        "in_contact_at_end": bool(in_contact[-1]),
        "max_residual_error": float(np.max(np.abs(tr.r - tr.tau_K))),
        "max_residual_error_vs_ideal_observer": float(np.max(np.abs(tr.r - r_ideal))),
        "r_final": float(tr.r[-1]), "r_filtered_final": float(tr.r_filtered[-1]), "tau_K_final": float(tr.tau_K[-1]),
        "max_abs_tau": float(np.max(np.abs(tr.tau))),
        "max_abs_deflection_rad": float(np.max(np.abs(tr.x[:, :2] - tr.x[:, 2:3]))),
        "faults": fault_names(int(tr.faults.max())), "fault_rc": tr.fault_rc, "stopped": tr.stopped,
        "wall_s": tr.wall_s,
    }


def collision_run(ctx: Options, p: Params, t_end: float | None = None, **changes: Any
                  ) -> tuple[Trace, Plant, RuntimeConfig, np.ndarray]:
    """One run against the design's obstacle from the matched initial state, runtime options
    of ctx then `changes`: (trace, plant, config, x0)."""
    cfg = config(ctx, p, **changes)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0)
    plant = Plant(p, obstacle=DESIGN.obstacle)
    return simulate(plant, cfg, ctx.precision, t_end or DESIGN.t_end, x0, DESIGN.h_max), plant, cfg, x0


def collision_panels(tr: Trace, ob: Obstacle, cfg: RuntimeConfig, label: str, figs: tuple[str, ...],
                      filtered: bool = False) -> list[Panel]:
    """The four panels of Figs. 11-14 (or 15-17): q, sigma, tau_K with r, motor torques."""
    t = tr.t
    vl = [(tr.onsets[0], "contact")] if tr.onsets else []
    if tr.t_detect is not None:
        vl.append((tr.t_detect, "detection"))
    rr = tr.r_filtered if filtered else tr.r
    # After a detection with reaction the paper's law (17) holds q_d at the detection pose, the robust
    # law retracts along its path (docs/robust.md); detect-only runs keep tracking.
    qd_label = "q_d"
    if cfg.reaction_enabled and tr.t_detect is not None:
        qd_label = "q_d (retract path after detection)" if cfg.law == "robust" else "q_d (frozen at detection)"
    return [
        Panel(f"{figs[0]}: position q {label}", "q [rad]",
              [Series(t, tr.qd, qd_label, "k--"), Series(t, tr.x[:, 2], "q")],
              hlines=[(ob.q_obs, "obstacle")], vlines=vl),
        Panel(f"{figs[1]}: stiffness sigma {label}", "sigma [N mm/rad]",
              [Series(t, tr.sigma_d, "sigma_d", "k--"), Series(t, tr.sigma, "sigma")], vlines=vl),
        Panel(f"{figs[2]}: collision torque tau_K and residual r{' (50 Hz low-pass)' if filtered else ''}",
              "[N mm]", [Series(t, tr.tau_K, "tau_K"), Series(t, rr, "r_filtered" if filtered else "r", "--")],
              vlines=vl),
        Panel(f"{figs[3]}: motor torques {label}", "tau [N mm]",
              [Series(t, tr.tau[:, 0], "tau1"), Series(t, tr.tau[:, 1], "tau2")], vlines=vl),
    ]


def run(ctx: Options, t_end: float | None = None) -> dict:
    """Figs. 11-14: writes OUT/collision.json and .png and returns the JSON dict (t_end [s] shortens it)."""
    pname, p = ctx.params()
    t0 = time.perf_counter()
    tr, plant, cfg, x0 = collision_run(ctx, p, t_end)
    m = collision_metrics(tr, plant, cfg)
    second = None
    if pname != SECOND_PRESET:
        tr2, plant2, cfg2, _ = collision_run(ctx, params_mod.preset(SECOND_PRESET), t_end)
        second = {"preset": SECOND_PRESET, **collision_metrics(tr2, plant2, cfg2)}
    delay = m["detection_delay_s"]
    metrics = {**m, "second_preset": second,
               "acceptance": {
                   "detected_within_10ms": delay is not None and 0 <= delay <= DETECT_DELAY_S,
                   "no_false_alarm": not m["false_alarm_before_contact"],
                   "sigma_within_2pct_of_react": m["sigma_final_rel_error_to_react"] is not None
                   and m["sigma_final_rel_error_to_react"] < SIGMA_REL_TOL,
                   "at_rest_out_of_contact": (not m["in_contact_at_end"]) and m["max_abs_dq_last_0.5s_rad_s"] < REST_DQ},
               "wall_s": time.perf_counter() - t0}
    panels = collision_panels(tr, plant.obstacle, cfg, "(collision and reaction)",  # type: ignore[arg-type]
                               ("Fig. 11", "Fig. 12", "Fig. 13", "Fig. 14"))
    zoom = Panel("zoom on the contact: tau_K, r and the ideal observer (16)", "[N mm]",
                 [Series(tr.t, tr.tau_K, "tau_K"), Series(tr.t, tr.r, "r", "--"),
                  Series(tr.t, ideal_residual(tr, cfg.kI), "ideal r (16)", ":")],
                 xlim=((m["t_contact_s"] or 2.5) - 0.01, (m["t_contact_s"] or 2.5) + 0.08))
    plots.figure(png(ctx, NAME), panels + [zoom],
                 f"collision: law {ctx.law}, preset {pname}, {ctx.rate:g} Hz, {ctx.precision}, obstacle K = "
                 f"{DESIGN.obstacle.stiffness:g} N mm/rad at {DESIGN.obstacle.q_obs:g} rad", ncols=2)
    claims = collision_claims(metrics, cfg.sigma_react, cfg.tau_max, cfg.kI)
    res = base("collision", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
               obstacle={**asdict(DESIGN.obstacle), "q_obs_unit": "rad", "stiffness_unit": "N mm/rad",
                         "damping_unit": "N mm s/rad"},
               sigma_init=DESIGN.ref.sigma_init, r_coll=cfg.r_coll, reference=asdict(DESIGN.ref),
               run=run_json(tr, plant, cfg, x0), wall_s=metrics["wall_s"])
    return write(ctx, "collision", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    keys = ("t_contact_s", "t_detect_s", "detection_delay_s", "peak_contact_torque", "bounce_back_deg",
            "rest_distance_from_obstacle_deg", "sigma_final", "q_final_rad", "in_contact_at_end",
            "max_residual_error", "max_residual_error_vs_ideal_observer", "max_abs_residual_before_contact",
            "contact_duration_s", "max_abs_deflection_rad", "faults")
    sec = m.get("second_preset") or {}
    out += [""] + table(["metric", res["params"]["preset"], sec.get("preset", "")],
                        [(k, m.get(k), sec.get(k)) for k in keys])
    return out
