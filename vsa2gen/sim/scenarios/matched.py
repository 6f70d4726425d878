"""matched (Figs. 5-8): free motion from a matched initial state, both precisions, and the plant's accuracy."""
from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any

import numpy as np

from ...params import Params
from ...runtime import RuntimeConfig, fault_names
from .. import accuracy, plots
from ..design import DESIGN, reference
from ..loop import Trace, matched_state, simulate
from ..markdown import fmt, table
from ..metrics import tracking_errors
from ..options import Options
from ..plant import Plant
from ..plots import Panel, Series
from ..verdicts import Check, judge
from ._common import base, claim, config, law_title, png, run_json, write

NAME = "matched"
TITLE = "Figs. 5-8: free motion from a matched initial state"
ORDER = 20
OPTIONS = ("rate_hz", "precision", "preset", "law")
METRICS = ("max_q_error_rad", "max_sigma_error", "f64", "f32", "integrator", "energy_balance_rel_error")
# "The error stays zero": sampled at 1 kHz it cannot be zero; these bound the sampling's error.
Q_TOL, SIGMA_TOL = 1e-3, 1.0  # [rad], [N mm/rad]
GAP_RAD = 0.1  # "theta1 != theta2 throughout": at least 0.1 rad between the motors (A far from singular)
# The report's paper-vs-robust table: (label, metric path; '/' descends, an integer indexes a list).
COMPARE = (("max |q - q_d| [rad]", "max_q_error_rad"), ("max |sigma - sigma_d| [N mm/rad]", "max_sigma_error"),
           ("float: max |q - q_d| [rad]", "f32/max_q_error_rad"))


def matched_run(ctx: Options, p: Params, rate: float, precision: str, q_poles: tuple[float, ...] | None = None,
                s_poles: tuple[float, ...] | None = None,
                t_end: float | None = None) -> tuple[Trace, Plant, RuntimeConfig, np.ndarray]:
    """One free-motion run from the matched initial state (runtime options of ctx; rate and precision given)."""
    cfg = config(ctx, p, rate, q_poles, s_poles)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0)
    plant = Plant(p)
    return simulate(plant, cfg, precision, t_end or DESIGN.t_end, x0, DESIGN.h_max), plant, cfg, x0


def run(ctx: Options, t_end: float | None = None, integrator_window: tuple[float, float] = (2.4, 2.6)) -> dict:
    """Figs. 5-8: free motion from the matched state in both precisions and the plant's accuracy;
    writes OUT/matched.json and .png (t_end [s] shortens it)."""
    pname, p = ctx.params()
    t0 = time.perf_counter()
    runs: dict[str, Any] = {}
    traces = {}
    for prec in dict.fromkeys((ctx.precision, "f64", "f32")):
        tr, plant, cfg, x0 = matched_run(ctx, p, ctx.rate, prec, t_end=t_end)
        eq, es = tracking_errors(tr)
        traces[prec] = tr
        runs[prec] = {"max_q_error_rad": eq, "max_sigma_error": es, "wall_s": tr.wall_s, "fault_rc": tr.fault_rc,
                      "max_abs_residual": float(np.max(np.abs(tr.r)))}
    tr = traces[ctx.precision]
    eq, es = tracking_errors(tr)
    dE = float(tr.energy[-1] - tr.energy[0])
    dW = float(tr.work[-1, 0] - tr.work[-1, 1])
    phimax = p.phi_max
    defl = np.abs(tr.x[:, :2] - tr.x[:, 2:3])
    k0, k1 = (int(round(t / tr.dt)) for t in integrator_window)
    k1 = min(k1, len(tr.t) - 1)
    integ = accuracy.integrator_study(plant, tr.x[k0], tr.tau[k0:k1], tr.dt)
    f32, f64 = runs["f32"], runs["f64"]
    metrics = {
        "max_q_error_rad": eq, "max_sigma_error": es,
        "rms_q_error_rad": float(np.sqrt(np.mean((tr.x[:, 2] - tr.qd) ** 2))),
        "max_abs_tau": float(np.max(np.abs(tr.tau))),
        "max_abs_tau_J": float(np.max(np.abs(2 * np.column_stack([tr.tau_J1, tr.tau_J2])))),
        "max_abs_residual": float(np.max(np.abs(tr.r))),
        "max_abs_deflection_rad": float(defl.max()), "phi_max_rad": phimax,
        "min_deflection_gap_rad": float(np.min(np.abs(tr.x[:, 0] - tr.x[:, 1]))),
        "energy_change": dE, "net_work_in": dW,
        "energy_balance_rel_error": abs(dE - dW) / max(abs(tr.work[-1, 0]), abs(tr.work[-1, 1]), 1e-300),
        "faults": fault_names(int(tr.faults.max())),
        "f64": f64, "f32": f32,
        "f32_over_f64_q_error": f32["max_q_error_rad"] / f64["max_q_error_rad"],
        "f32_over_f64_sigma_error": f32["max_sigma_error"] / f64["max_sigma_error"],
        "acceptance": {"q_error_below_1e-3_rad_f64": f64["max_q_error_rad"] < Q_TOL,
                       "sigma_error_below_1_f64": f64["max_sigma_error"] < SIGMA_TOL,
                       "f32_within_2x": f32["max_q_error_rad"] < 2e-3 and f32["max_sigma_error"] < 2.0},
        "integrator": integ,
        "wall_s": time.perf_counter() - t0,
    }
    t = tr.t
    panels = [
        Panel("Fig. 5: position q (matched initial state)", "q [rad]",
              [Series(t, tr.qd, "q_d", "k--"), Series(t, tr.x[:, 2], "q")]),
        Panel("q - q_d", "[rad]", [Series(t, tr.x[:, 2] - tr.qd, ctx.precision)]
              + ([Series(traces["f32"].t, traces["f32"].x[:, 2] - traces["f32"].qd, "f32", "-")]
                 if ctx.precision != "f32" else [])),
        Panel("Fig. 6: stiffness sigma", "sigma [N mm/rad]",
              [Series(t, tr.sigma_d, "sigma_d", "k--"), Series(t, tr.sigma, "sigma")]),
        Panel("Fig. 7: motor torques", "tau [N mm]",
              [Series(t, tr.tau[:, 0], "tau1"), Series(t, tr.tau[:, 1], "tau2")]),
        Panel("Fig. 8: deflection torques", "tau_J [N mm]",
              [Series(t, 2 * tr.tau_J1, "2 T(phi1)"), Series(t, 2 * tr.tau_J2, "2 T(phi2)")]),
    ]
    plots.figure(png(ctx, NAME), panels, law_title(
        ctx, f"matched: {ctx.rate:g} Hz, {ctx.precision}, poles {DESIGN.track_q_poles}/{DESIGN.track_s_poles}"))
    claims = [
        claim("Figs. 5-6", "matched initial state: the error stays zero (perfect reproduction)",
              f"peak |q - q_d| = {eq:.2e} rad, |sigma - sigma_d| = {es:.3g} N mm/rad at {ctx.rate:g} Hz "
              f"({ctx.precision}); f64 {f64['max_q_error_rad']:.2e} / f32 {f32['max_q_error_rad']:.2e} rad "
              "(sampling, not the law: see rate-study)",
              judge(Check("f64 peak |q - q_d| [rad]", f64["max_q_error_rad"], Q_TOL),
                    Check("f64 peak |sigma - sigma_d| [N mm/rad]", f64["max_sigma_error"], SIGMA_TOL))),
        claim("Figs. 7-8", "torques bounded, theta1 != theta2 throughout (A never singular)",
              f"max |tau| = {metrics['max_abs_tau']:.4g} N mm, max |tau_J| = {metrics['max_abs_tau_J']:.4g} N mm, "
              f"min |theta1 - theta2| = {metrics['min_deflection_gap_rad']:.3f} rad",
              judge(Check("min |theta1 - theta2| [rad]", metrics["min_deflection_gap_rad"], GAP_RAD, at_least=True))),
    ]
    res = base("matched", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
               run=run_json(tr, plant, config(ctx, p), tr.x[0]), reference=asdict(DESIGN.ref),
               wall_s=metrics["wall_s"])
    return write(ctx, "matched", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    integ = m["integrator"]
    out += ["", f"f64: peak |q - q_d| = {fmt(m['f64']['max_q_error_rad'], '.3e')} rad, |sigma - sigma_d| = "
            f"{fmt(m['f64']['max_sigma_error'], '.3g')} N mm/rad; f32: {fmt(m['f32']['max_q_error_rad'], '.3e')} rad, "
            f"{fmt(m['f32']['max_sigma_error'], '.3g')} N mm/rad (ratio {fmt(m['f32_over_f64_q_error'], '.3g')}). "
            f"Energy balance of the plant over the run: |dE - W_net| / W = {fmt(m['energy_balance_rel_error'], '.2e')}. "
            f"Free-motion residual (the false-alarm floor): max |r| = {fmt(m['max_abs_residual'], '.3g')} N mm.",
            "", f"Plant integrator (RK4 of plant.c) against {integ['reference']}, replaying {integ['samples']} samples "
            f"of this run (t = 2.4-2.6 s, the fastest part; reference took {fmt(integ['reference_wall_s'], '.2f')} s):", ""]
    out += table(["RK4 step h [s]", "max position error [rad]", "max velocity error [rad/s]"],
                 [(r["h_s"], r["max_position_error_rad"], r["max_velocity_error_rad_s"]) for r in integ["rows"]])
    out += ["", "Observed order per halving (velocities): " + ", ".join(fmt(o, ".2f") for o in integ["observed_order"])
            + " (4 until round-off at about 1e-13 rad/s). The runs use h = "
            f"{fmt(res['run']['h_max_s'])} s ({res['run']['rk4_substeps']} substeps per sample)."]
    return out
