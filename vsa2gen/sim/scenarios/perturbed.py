"""perturbed (Figs. 15-17): the controller's model has the inertias 30 % high and the plant's springs
+5 % / -5 %; no reaction, the residual low-passed at 50 Hz against a higher threshold. Runs the second
preset by default (the printed data diverge under this perturbation), scans the link inertia, and
shows a 50 times stiffer obstacle."""
from __future__ import annotations

import math
import time
from dataclasses import asdict

import numpy as np

from ... import gains, params as params_mod
from ...params import Params
from ...runtime import RuntimeConfig
from .. import contact, plots
from ..design import DESIGN, SECOND_PRESET, reference
from ..loop import Trace, matched_state, simulate
from ..markdown import fmt, table
from ..options import Options
from ..plant import Obstacle, Plant
from ..plots import Panel, Series
from ..verdicts import Check, judge
from ._common import base, claim, config, law_title, png, progress, run_json, write
from .collision import collision_metrics, collision_panels

NAME = "perturbed"
TITLE = "Figs. 15-17: perturbed model, collision without reaction"
ORDER = 50
OPTIONS = ("rate_hz", "precision", "preset", "law")
METRICS = ("r_final", "tau_K_final", "paper_preset", "stiff_obstacle", "M_scan")
# The report's paper-vs-robust table: (label, metric path; '/' descends, an integer indexes a list).
COMPARE = (("printed data: fault code", "paper_preset/fault_rc"),
           ("printed data: false alarm before contact", "paper_preset/false_alarm_before_contact"),
           ("printed data: in contact at 5 s", "paper_preset/in_contact_at_end"),
           ("printed data: max |dq| last 0.5 s [rad/s]", "paper_preset/max_abs_dq_last_0.5s_rad_s"),
           ("printed data: |r - tau_K|/|tau_K| at 5 s", "paper_preset/r_final_rel_error"),
           ("printed data: free-motion |q - q_d| [rad]", "paper_preset/max_q_error_free_motion_rad"),
           ("second preset: reproduces Figs. 15-17", "reproduces"))

# The perturbation of Figs. 15-17: the controller's (and observer's) model has the link and motor
# inertias 30 % above the plant's, and the plant's springs are +5 % / -5 % on sides 1 / 2.
PERTURB_INERTIA = 1.3
PERTURB_K_SCALE = (1.05, 0.95)
PERTURB_R_FILTER_HZ = 50.0
PERTURB_R_COLL = 50.0


def perturbed_loop(ctx: Options, plant: Plant, model: Params, t_end: float | None = None
                   ) -> tuple[Trace, RuntimeConfig, np.ndarray]:
    """This scenario's closed loop for any plant and controller model: no reaction, r low-passed at
    PERTURB_R_FILTER_HZ against PERTURB_R_COLL, the plant starting matched to the reference at rest
    (its own springs), t_end [s] (default the design's). Returns (trace, runtime config, x0)."""
    cfg = config(ctx, model, reaction_enabled=False, r_filter_hz=PERTURB_R_FILTER_HZ, r_coll=PERTURB_R_COLL)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(plant.params, qd0, sd0, plant.k_scale)
    return simulate(plant, cfg, ctx.precision, t_end or DESIGN.t_end, x0, DESIGN.h_max), cfg, x0


def _perturbed_run(ctx: Options, p: Params, t_end: float | None = None,
                   obstacle: Obstacle | None = None) -> tuple[Trace, Plant, RuntimeConfig, np.ndarray]:
    model = p.replace(M=p.M * PERTURB_INERTIA, B=p.B * PERTURB_INERTIA)
    plant = Plant(p, k_scale=PERTURB_K_SCALE, obstacle=obstacle or DESIGN.obstacle)
    tr, cfg, x0 = perturbed_loop(ctx, plant, model, t_end)
    return tr, plant, cfg, x0


def perturbed_metrics(tr: Trace, plant: Plant, cfg: RuntimeConfig) -> dict:
    """collision_metrics plus the free-motion, in-contact and residual numbers of Figs. 15-17."""
    m = collision_metrics(tr, plant, cfg)
    t_c = m["t_contact_s"]
    free = tr.t < (t_c if t_c is not None else math.inf)
    after = (tr.t >= (t_c if t_c is not None else math.inf) + 0.5)
    rf, tk = m["r_final"], m["tau_K_final"]
    tail = tr.t >= tr.t[-1] - 0.5
    first_fault = np.nonzero(tr.mode == 2)[0]
    return {
        "r_final": rf, "tau_K_final": tk, "r_filtered_final": m["r_filtered_final"],
        "r_final_rel_error": abs(rf - tk) / abs(tk) if tk else None,
        "in_contact_at_end": m["in_contact_at_end"], "q_final_rad": m["q_final_rad"],
        "penetration_final_rad": m["q_final_rad"] - plant.obstacle.q_obs,  # type: ignore[union-attr]
        "max_abs_dq_last_0.5s_rad_s": m["max_abs_dq_last_0.5s_rad_s"],
        "tau_K_range_last_0.5s": [float(tr.tau_K[tail].min()), float(tr.tau_K[tail].max())],
        "max_q_error_free_motion_rad": float(np.max(np.abs(tr.x[free, 2] - tr.qd[free]))) if np.any(free) else None,
        "max_sigma_error_free_motion": float(np.max(np.abs(tr.sigma[free] - tr.sigma_d[free]))) if np.any(free) else None,
        "max_sigma_error_after_contact_0.5s": float(np.max(np.abs(tr.sigma[after] - tr.sigma_d[after])))
        if np.any(after) else None,
        "max_abs_r_filtered_before_contact": m["max_abs_residual_before_contact"],
        "t_contact_s": t_c, "t_detect_s": m["t_detect_s"], "detection_delay_s": m["detection_delay_s"],
        "false_alarm_before_contact": m["false_alarm_before_contact"],
        "contact_onsets": m["contact_onsets"], "peak_contact_torque": m["peak_contact_torque"],
        "max_abs_deflection_rad": m["max_abs_deflection_rad"],
        "t_fault_s": float(tr.t[first_fault[0]]) if first_fault.size else None,
        # The safe output after a fault (damping, then zero torque) must keep the plant in its domain.
        "max_abs_deflection_after_fault_rad": float(np.max(np.abs(tr.x[first_fault[0]:, :2] -
                                                              tr.x[first_fault[0]:, 2:3]))) if first_fault.size else None,
        "phi_max_rad": plant.params.phi_max,
        "faults": m["faults"], "fault_rc": m["fault_rc"], "stopped": m["stopped"], "wall_s": tr.wall_s,
    }


PERTURB_REST_TOL = 1e-2  # [rad/s]: "at rest" = |dq| below this over the last 0.5 s


R_FINAL_REL_TOL = 0.05  # Fig. 17: "the final value of r is equal to tau_K": within 5 %
SIGMA_REL_TOL = 0.05    # Fig. 16: "tracked with sufficient accuracy": within 5 % of sigma_init


def fig15_checks(m: dict) -> list[Check]:
    """Figs. 15-17 reproduced: no fault, no false alarm, in contact and at rest at 5 s, r = tau_K (5 %)."""
    return [Check.condition("no fault", m["fault_rc"] == 0 and m["stopped"] is None),
            Check.condition("no false alarm", not m["false_alarm_before_contact"]),
            Check.condition("in contact at 5 s", m["in_contact_at_end"]),
            Check("max |dq| over the last 0.5 s [rad/s]", m["max_abs_dq_last_0.5s_rad_s"], PERTURB_REST_TOL),
            Check("|r(5 s) - tau_K| / |tau_K|", m["r_final_rel_error"], R_FINAL_REL_TOL)]


def _perturbed_ok(m: dict) -> bool:
    return all(c.passed() for c in fig15_checks(m))


M_SCAN = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0)
STIFF_OBSTACLE = 1e4  # [N mm/rad]: the same obstacle 50 times stiffer, to show what the law does there


def run(ctx: Options, t_end: float | None = None, m_scan: tuple[float, ...] = M_SCAN,
        stiff: float = STIFF_OBSTACLE) -> dict:
    """Figs. 15-17: perturbed model, no reaction; writes OUT/perturbed.json and .png (t_end [s]
    shortens it, m_scan the link inertias [kg m mm] scanned)."""
    t0 = time.perf_counter()
    pname = ctx.preset or SECOND_PRESET
    p = params_mod.preset(pname)
    tr, plant, cfg, x0 = _perturbed_run(ctx, p, t_end)
    m = perturbed_metrics(tr, plant, cfg)
    paper_tr = None
    paper_m = None
    if pname != "paper":
        paper_tr, pplant, pcfg, _ = _perturbed_run(ctx, params_mod.PAPER, t_end)
        paper_m = perturbed_metrics(paper_tr, pplant, pcfg)
    ob = DESIGN.obstacle
    trk, plk, cfk, _ = _perturbed_run(ctx, p, t_end, Obstacle(ob.q_obs, stiff, ob.damping))
    stiff_m = {"stiffness": stiff, **perturbed_metrics(trk, plk, cfk)}
    kq, ks = gains.tracking_gains(DESIGN.track_q_poles, DESIGN.track_s_poles)
    scan = []
    with progress(ctx, "perturbed: M scan", len(m_scan)) as prog:
        for M in m_scan:
            trs, pls, cfs, _ = _perturbed_run(ctx, params_mod.PAPER.replace(M=M), t_end)
            ms = perturbed_metrics(trs, pls, cfs)
            nominal = contact.analyse(params_mod.PAPER.replace(M=M), kq, ks, DESIGN.ref.q_init + DESIGN.ref.q_amp,
                                      DESIGN.ref.sigma_init, ob)
            scan.append({"M": M, "reproduces": _perturbed_ok(ms),
                         "nominal_contact_max_real_1_s": nominal.max_real if nominal else None, **{k: ms[k] for k in (
                "max_q_error_free_motion_rad", "false_alarm_before_contact", "in_contact_at_end",
                "max_abs_dq_last_0.5s_rad_s", "r_final", "tau_K_final", "r_final_rel_error", "t_fault_s", "fault_rc")}})
            prog.tick(f"M = {M:g}")
    ok_m = [s["M"] for s in scan if s["reproduces"]]
    metrics = {**m, "reproduces": _perturbed_ok(m), "rest_tolerance_rad_s": PERTURB_REST_TOL,
               "paper_preset": paper_m, "stiff_obstacle": stiff_m, "M_scan": scan,
               "smallest_M_in_scan_that_reproduces": min(ok_m) if ok_m else None,
               "perturbation": {"model_inertia_factor": PERTURB_INERTIA, "plant_k_scale": list(PERTURB_K_SCALE),
                                "r_filter_hz": PERTURB_R_FILTER_HZ, "r_coll": PERTURB_R_COLL, "reaction": False},
               "acceptance": {"r_final_within_5pct_of_tau_K": m["r_final_rel_error"] is not None
                              and m["r_final_rel_error"] < R_FINAL_REL_TOL},
               "wall_s": time.perf_counter() - t0}
    panels = collision_panels(tr, plant.obstacle, cfg, f"({pname}, perturbed, no reaction)",  # type: ignore[arg-type]
                               ("Fig. 15", "Fig. 16", "Fig. 17", "torques"), filtered=True)
    if paper_tr is not None:
        panels.append(Panel("printed data (preset paper), same perturbation", "q [rad]",
                            [Series(paper_tr.t, paper_tr.qd, "q_d", "k--"), Series(paper_tr.t, paper_tr.x[:, 2], "q")],
                            hlines=[(DESIGN.obstacle.q_obs, "obstacle")],
                            vlines=[(paper_m["t_fault_s"], "fault")] if paper_m and paper_m["t_fault_s"] else []))
    plots.figure(png(ctx, NAME), panels, law_title(ctx, f"perturbed: inertias x{PERTURB_INERTIA} in the model, "
                 f"springs x{PERTURB_K_SCALE}, {ctx.rate:g} Hz, {ctx.precision}"), ncols=2)
    pm = paper_m
    st = stiff_m
    sig_rel = (m["max_sigma_error_after_contact_0.5s"] or math.nan) / DESIGN.ref.sigma_init
    if pm and not _perturbed_ok(pm) and metrics["reproduces"]:
        v15 = (f"NOT reproduced with the printed data; partly with {pname}: in contact and at rest with r = tau_K, "
               f"but only because the obstacle is soft enough for the springs to hold the law's push: the link "
               f"sinks {m['penetration_final_rad']:.2f} rad into it (no 'slight bounce'); against K = {stiff:g} it "
               f"stays in contact without settling (|dq| up to {st['max_abs_dq_last_0.5s_rad_s']:.2g} rad/s, "
               f"faults {st['faults']})")
    else:
        v15 = judge(*fig15_checks(m))
    claims = [
        claim("Fig. 15", "after the collision the link bounces slightly and stays in contact",
              (f"printed data: {'fault ' + str(pm['faults']) + ' at t = ' + format(pm['t_fault_s'], '.3f') + ' s, ' if pm and pm['t_fault_s'] is not None else ''}"
               f"free-motion error {pm['max_q_error_free_motion_rad']:.3g} rad"
               + (f", plant left its domain ({pm['stopped']})" if pm["stopped"] else "") + "; " if pm else "")
              + f"{pname}: in contact at 5 s: {m['in_contact_at_end']}, |dq| <= {m['max_abs_dq_last_0.5s_rad_s']:.1e} rad/s, "
              f"penetration {m['penetration_final_rad']:.3f} rad, free-motion error {m['max_q_error_free_motion_rad']:.3g} rad",
              v15),
        claim("Fig. 16", "the stiffness profile is tracked with sufficient accuracy after the collision",
              f"{pname}: |sigma - sigma_d| <= {m['max_sigma_error_free_motion']:.3g} N mm/rad before contact, "
              f"{m['max_sigma_error_after_contact_0.5s']:.4g} N mm/rad ({100 * sig_rel:.1f} % of sigma_init) from "
              "0.5 s after contact (the contact torque couples into the stiffness channel)",
              judge(Check("max |sigma - sigma_d| from 0.5 s after contact / sigma_init", sig_rel, SIGMA_REL_TOL),
                    note="the contact torque couples into the stiffness channel")),
        claim("Fig. 17", "r (50 Hz low-pass) detects the collision (higher threshold needed); r(5 s) = tau_K",
              f"{pname}: max |r_f| before contact {m['max_abs_r_filtered_before_contact']:.3g} N mm (threshold "
              f"{PERTURB_R_COLL:g}), detected {1e3 * (m['detection_delay_s'] or math.nan):.1f} ms after contact; "
              f"r(5 s) = {m['r_final']:.4g}, tau_K(5 s) = {m['tau_K_final']:.4g} N mm "
              f"(|r - tau_K|/|tau_K| = {100 * (m['r_final_rel_error'] or math.nan):.3g} %)",
              judge(Check("|r(5 s) - tau_K| / |tau_K|", m["r_final_rel_error"], R_FINAL_REL_TOL))),
    ]
    res = base("perturbed", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
               obstacle=asdict(DESIGN.obstacle), sigma_init=DESIGN.ref.sigma_init, r_coll=PERTURB_R_COLL,
               reference=asdict(DESIGN.ref), run=run_json(tr, plant, cfg, x0), wall_s=metrics["wall_s"])
    return write(ctx, "perturbed", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    keys = ("r_final", "tau_K_final", "r_final_rel_error", "in_contact_at_end", "max_abs_dq_last_0.5s_rad_s",
            "penetration_final_rad", "max_q_error_free_motion_rad", "max_sigma_error_free_motion",
            "max_sigma_error_after_contact_0.5s", "max_abs_r_filtered_before_contact", "t_contact_s",
            "t_detect_s", "t_fault_s", "faults", "stopped")
    pp = m.get("paper_preset") or {}
    st = m.get("stiff_obstacle") or {}
    out += [""] + table(["metric", res["params"]["preset"], "paper (printed data)",
                         f"{res['params']['preset']}, obstacle K = {fmt(st.get('stiffness'))}"],
                        [(k, m.get(k), pp.get(k), st.get(k)) for k in keys])
    out += ["", "Link-inertia scan (printed data with only M changed, same perturbation):", ""]
    out += table(["M [kg m mm]", "reproduces", "nominal contact max Re [1/s]", "free-motion q error [rad]",
                  "false alarm", "in contact at 5 s", "max |dq| last 0.5 s", "r(5 s)", "tau_K(5 s)", "fault at [s]"],
                 [(s["M"], s["reproduces"], s["nominal_contact_max_real_1_s"], s["max_q_error_free_motion_rad"],
                   s["false_alarm_before_contact"], s["in_contact_at_end"], s["max_abs_dq_last_0.5s_rad_s"],
                   s["r_final"], s["tau_K_final"], s["t_fault_s"]) for s in m["M_scan"]])
    return out
