"""contact-sweep: both laws against the scenario obstacle made softer and stiffer (10 to 1e5 N mm/rad,
damping 5 N mm s/rad), with the nominal and the Figs. 15-17 perturbed model, reaction off. The
robust law must settle in every row with its deflections inside the guard; the paper's law is run
on the same rows for comparison."""
from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from ...params import Params
from ...runtime import fault_names
from .. import plots
from ..design import DESIGN, reference
from ..loop import Trace, matched_state, simulate
from ..markdown import table
from ..options import Options
from ..plant import Obstacle, Plant
from ..plots import Panel, Series
from ..verdicts import Check, judge
from ._common import base, claim, config, progress, write
from .perturbed import PERTURB_INERTIA, PERTURB_K_SCALE, PERTURB_R_COLL, PERTURB_R_FILTER_HZ

NAME = "contact-sweep"
TITLE = "Contact sweep: both laws against obstacles of 10 to 1e5 N mm/rad, nominal and perturbed"
ORDER = 85
OPTIONS = ("rate_hz", "precision", "preset")
METRICS = ("rows",)

STIFFNESSES = (10.0, 100.0, 1e3, 1e4, 1e5)  # [N mm/rad]
DAMPING = 5.0  # [N mm s/rad]
LAWS = ("paper", "robust")
REST_TOL = 1e-2  # [rad/s]: settled = |dq| below this over the last 0.5 s, and no fault


def _run(ctx: Options, p: Params, law: str, perturbed: bool, stiffness: float, t_end: float) -> tuple[Trace, dict]:
    model = p.replace(M=p.M * PERTURB_INERTIA, B=p.B * PERTURB_INERTIA) if perturbed else p
    k_scale = PERTURB_K_SCALE if perturbed else (1.0, 1.0)
    filt = {"r_filter_hz": PERTURB_R_FILTER_HZ, "r_coll": PERTURB_R_COLL} if perturbed else {}
    cfg = config(ctx, model, reaction_enabled=False, law=law, **filt)
    plant = Plant(p, k_scale=k_scale, obstacle=Obstacle(DESIGN.obstacle.q_obs, stiffness, DAMPING))
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0, k_scale)
    tr = simulate(plant, cfg, ctx.precision, t_end, x0, DESIGN.h_max)
    tail = tr.t >= tr.t[-1] - 0.5
    faults = int(tr.faults.max())
    settled = (tr.fault_rc == 0 and tr.stopped is None and tr.t[-1] >= t_end - 2 * cfg.dt
               and float(np.max(np.abs(tr.x[tail, 5]))) < REST_TOL)
    row = {"law": law, "perturbed": perturbed, "stiffness": stiffness, "fault_rc": tr.fault_rc,
           "settled": bool(settled),
           "max_abs_deflection_rad": float(np.max(np.abs(tr.x[:, :2] - tr.x[:, 2:3]))),
           "peak_contact_torque": float(np.max(tr.peak_tau_K)), "q_final_rad": float(tr.x[-1, 2]),
           "in_contact_at_end": bool(tr.tau_K[-1] != 0), "tau_K_final": float(tr.tau_K[-1]),
           "max_abs_dq_last_0.5s_rad_s": float(np.max(np.abs(tr.x[tail, 5]))),
           "t_fault_s": float(tr.t[np.argmax(tr.mode == 2)]) if np.any(tr.mode == 2) else None,
           "faults": fault_names(faults), "stopped": tr.stopped, "wall_s": tr.wall_s}
    return tr, row


def run(ctx: Options, t_end: float | None = None, stiffnesses: tuple[float, ...] = STIFFNESSES) -> dict:
    """Both laws x (nominal, perturbed) x stiffnesses [N mm/rad], each t_end [s] (default 5 s); writes
    OUT/contact-sweep.{json,png} and returns the JSON dict (metrics.rows: one row per run)."""
    t0 = time.perf_counter()
    pname, p = ctx.params()
    t_end = t_end or DESIGN.t_end
    rows, traces = [], {}
    total = len(LAWS) * 2 * len(stiffnesses)
    with progress(ctx, "contact-sweep", total) as prog:
        for law in LAWS:
            for perturbed in (False, True):
                for k in stiffnesses:
                    tr, row = _run(ctx, p, law, perturbed, k, t_end)
                    rows.append(row)
                    traces[(law, perturbed, k)] = tr
                    prog.tick(f"{law}, {'perturbed' if perturbed else 'nominal'}, K = {k:g}")
    rob = [r for r in rows if r["law"] == "robust"]
    ok = all(r["settled"] and r["fault_rc"] == 0 and r["max_abs_deflection_rad"] <= DESIGN.phi_guard for r in rob)
    paper_ok = [r["stiffness"] for r in rows if r["law"] == "paper" and r["settled"]]
    metrics = {"rows": rows, "damping": DAMPING, "phi_guard": DESIGN.phi_guard, "rest_tolerance_rad_s": REST_TOL,
               "acceptance": {"robust_settled_in_every_row_within_phi_guard": ok}, "wall_s": time.perf_counter() - t0}
    panels = []
    for law in LAWS:
        for perturbed in (False, True):
            panels.append(Panel(f"{law} law, {'perturbed' if perturbed else 'nominal'}: q", "q [rad]",
                                [Series(traces[(law, perturbed, k)].t, traces[(law, perturbed, k)].x[:, 2], f"K = {k:g}")
                                 for k in stiffnesses], hlines=[(DESIGN.obstacle.q_obs, "obstacle")], ylim=(-0.1, 1.8)))
    for perturbed in (False, True):
        panels.append(Panel(f"max |phi_i| vs obstacle stiffness ({'perturbed' if perturbed else 'nominal'})",
                            "max |phi_i| [rad]",
                            [Series(np.array(stiffnesses), np.array([r["max_abs_deflection_rad"] for r in rows
                                                                     if r["law"] == law and r["perturbed"] == perturbed]),
                                    law, "o-") for law in LAWS],
                            xlabel="obstacle stiffness [N mm/rad]", logx=True,
                            hlines=[(DESIGN.phi_guard, "phi_guard")]))
    plots.figure(ctx.out_dir / "contact-sweep.png", panels,
                 f"contact sweep ({pname}, {ctx.rate:g} Hz, {ctx.precision}, reaction off), laws paper and robust",
                 ncols=2)
    worst = max(rob, key=lambda r: r["max_abs_deflection_rad"])
    claims = [claim("Sect. V (contact)", "the controlled arm stays in contact with the obstacle at rest",
                    f"robust law: {sum(r['settled'] for r in rob)}/{len(rob)} rows settled, largest deflection "
                    f"{worst['max_abs_deflection_rad']:.3f} rad (guard {DESIGN.phi_guard:g}); paper's law settled "
                    f"only at K = {', '.join(f'{k:g}' for k in paper_ok) or 'none'}",
                    judge(Check("robust law: rows settled without fault", sum(r["settled"] and r["fault_rc"] == 0
                                                                              for r in rob), len(rob), at_least=True),
                          Check("robust law: largest deflection [rad]", worst["max_abs_deflection_rad"], DESIGN.phi_guard)))]
    res = base(NAME, ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
               obstacle=asdict(DESIGN.obstacle), reference=asdict(DESIGN.ref), wall_s=metrics["wall_s"])
    return write(ctx, NAME, res)


def details(res: dict) -> list[str]:
    """The report's table of every row."""
    return [""] + table(["law", "perturbed", "K [N mm/rad]", "settled", "fault_rc", "max |phi_i| [rad]",
                         "peak tau_K [N mm]", "q(5 s) [rad]", "faults"],
                        [(r["law"], r["perturbed"], r["stiffness"], r["settled"], r["fault_rc"],
                          r["max_abs_deflection_rad"], r["peak_contact_torque"], r["q_final_rad"],
                          ", ".join(r["faults"])) for r in res["metrics"]["rows"]])
