"""contact-stability: eigenvalues of the tracking law (13) linearized in contact with a compliant
obstacle, over obstacle stiffness and link inertia, both gain sets; checked against finite
differences through the generated C law and against the growth rate of a closed-loop simulation.
The linearization is of law (13) itself, so runtime options (rate, ...) do not apply.

With --law robust: the robust law has internal state (phi*) and is defined sampled, so the
sampled closed loop itself (runtime + plant over one period, `sim.sampled`) is linearized by
finite differences at the rest state it reaches against each obstacle, for the printed M and the
second preset; checked against the decay of the same loop nudged from that rest state."""
from __future__ import annotations

import time
from dataclasses import asdict, replace

import numpy as np

from ... import compiled, gains, params as params_mod
from ...params import Params
from ...runtime import Reference
from .. import contact, plots
from ..design import DESIGN, SECOND_PRESET
from ..loop import simulate
from ..markdown import fmt, table
from ..options import Options
from ..plant import Obstacle, Plant
from ..plots import Panel, Series
from ..sampled import SampledLoop
from ..verdicts import Check, judge
from ._common import base, claim, config, f3, law_title, png, progress, write

NAME = "contact-stability"
TITLE = "Contact stability of the tracking law (linearized closed loop)"
ORDER = 80
OPTIONS = ("precision", "preset", "law")
METRICS = ("max_real_eig", "printed_M_unstable_from_stiffness", "fd_checks", "simulated_growth")
# The report's paper-vs-robust table: (label, metric path).
COMPARE = (("largest rate at the scenario obstacle, printed M [1/s]", "printed_M_max_real_at_obstacle"),
           (f"the same, second preset [1/s]", "second_preset_max_real_at_obstacle"))

K_GRID = tuple(float(v) for v in np.geomspace(0.1, 1e6, 15))
M_GRID = tuple(float(v) for v in np.geomspace(0.1, 10.0, 9))


def growth_rate(p: Params, q_poles: tuple[float, ...], s_poles: tuple[float, ...], ob: Obstacle, rate: float, precision: str, t_end: float,
                 nudge: float = 1e-8) -> dict:
    """Simulate the runtime's tracking loop (constant reference q_ref = pi/2, sigma_init) from the
    contact equilibrium with q nudged by `nudge` [rad]; fit the exponential rate of the envelope
    (local maxima) of |q - q*| while it is in the linear range [1e-13, 1e-4] rad."""
    ref = Reference(q_init=DESIGN.ref.q_init + DESIGN.ref.q_amp, q_amp=0.0, sigma_init=DESIGN.ref.sigma_init,
                    sigma_drop=0.0)
    kq, ks = gains.tracking_gains(q_poles, s_poles)
    eq = contact.equilibrium(p, kq, ks, ref.q_init, ref.sigma_init, ob)
    if eq is None:
        return {"equilibrium": False}
    cfg = replace(DESIGN, ref=ref).config(p, rate, q_poles, s_poles, reaction_enabled=False, r_coll=1e9)
    x0 = eq.x + np.array([0, 0, nudge, 0, 0, 0])
    tr = simulate(Plant(p, obstacle=ob), cfg, precision, t_end, x0, DESIGN.h_max)
    dev = np.abs(tr.x[:, 2] - eq.x[2])
    peaks = np.nonzero((dev[1:-1] >= dev[:-2]) & (dev[1:-1] >= dev[2:]))[0] + 1
    peaks = peaks[(dev[peaks] > 1e-13) & (dev[peaks] < 1e-4) & (tr.t[peaks] > 0.01)]
    fit = float(np.polyfit(tr.t[peaks], np.log(dev[peaks]), 1)[0]) if len(peaks) >= 4 else None
    return {"equilibrium": True, "nudge_rad": nudge, "fitted_rate_1_s": fit, "peaks_fitted": int(len(peaks)),
            "max_deviation_rad": float(dev.max()), "final_deviation_rad": float(dev[-1]), "fault_rc": tr.fault_rc,
            "rate_hz": rate, "t_end_s": t_end}


ROBUST_SETTLE_S = 6.0  # [s]: the reference has come to rest (q_d within 1e-9 rad of q_init + q_amp)


def _robust_point(ctx: Options, p: Params, K: float, rate: float) -> tuple[SampledLoop, dict]:
    from ..design import reference
    from ..loop import matched_state
    # The design's detection threshold: the robust law's link integrator stops where the residual
    # sees the contact (with detection off, it would push the link through any soft obstacle).
    cfg = config(ctx, p, rate, reaction_enabled=False)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    loop = SampledLoop(Plant(p, obstacle=Obstacle(DESIGN.obstacle.q_obs, K, DESIGN.obstacle.damping)), cfg,
                       ctx.precision, matched_state(p, qd0, sd0), DESIGN.h_max)
    loop.run(ROBUST_SETTLE_S)
    lin = loop.linearize()
    return loop, {"stiffness": K, "max_rate_1_s": lin.max_rate_1_s, "max_abs_eig": float(np.max(np.abs(lin.eigenvalues))),
                  "rest_residual": lin.residual, "q_rest_rad": float(lin.z_eq[2]),
                  "in_contact": bool(lin.z_eq[2] > DESIGN.obstacle.q_obs)}


def _nudged_decay(loop: SampledLoop, t_end: float = 0.35, nudge: float = 1e-4) -> tuple[float | None, float]:
    """The loop nudged by `nudge` [rad] in q at its rest state against the same loop not nudged (the
    rest state is exact only to the reference's last motion): the fitted decay rate [1/s] of their
    difference in q, and how far that difference is from the linearization's prediction J^k dz
    (max over the run, relative to the largest difference)."""
    za = loop.z()
    zb = za.copy()
    za[2] += nudge
    J = loop.linearize().jacobian
    lin = za - zb
    dev, dev_lin = [], []
    for _ in range(int(round(t_end / loop.dt))):
        za, zb = loop.step_map(za), loop.step_map(zb)
        lin = J @ lin
        dev.append(abs(za[2] - zb[2]))
        dev_lin.append(abs(lin[2]))
    d, dl = np.array(dev), np.array(dev_lin)
    t = np.arange(1, len(d) + 1) * loop.dt
    use = (t > 0.15) & (d > 1e-12)  # past the fast modes, above round-off
    fit = float(np.polyfit(t[use], np.log(d[use]), 1)[0]) if use.sum() > 10 else None
    return fit, float(np.max(np.abs(d - dl)) / np.max(d))


def _run_robust(ctx: Options, k_grid: tuple[float, ...]) -> dict:
    pname, p = ctx.params()
    t0 = time.perf_counter()
    rate = DESIGN.rate_hz
    presets = {"printed_M": p, "second_preset": params_mod.preset(SECOND_PRESET)}
    rows: dict[str, list[dict]] = {}
    checks = []
    i_ob = int(np.argmin(np.abs(np.log(np.array(k_grid) / DESIGN.obstacle.stiffness))))
    check_k = {k_grid[i_ob], k_grid[-1]}  # the grid points nearest the scenario obstacle, and the stiffest
    with progress(ctx, "contact-stability (robust)", len(presets) * len(k_grid)) as prog:
        for name, pp in presets.items():
            rows[name] = []
            for K in k_grid:
                loop, row = _robust_point(ctx, pp, K, rate)
                rows[name].append(row)
                if name == "printed_M" and K in check_k:
                    slowest = max(np.log(np.abs(loop.linearize().eigenvalues)) / loop.dt)
                    fit, lin_err = _nudged_decay(loop)
                    checks.append({"stiffness": K, "predicted_slowest_rate_1_s": float(slowest),
                                   "fitted_decay_rate_1_s": fit, "linear_prediction_rel_error": lin_err})
                prog.tick(f"{name} K = {K:g}")
    unstable = {n: next((r["stiffness"] for r in rs if r["max_abs_eig"] >= 1.0), None) for n, rs in rows.items()}
    metrics = {"stiffness_grid": list(k_grid), "rate_hz": rate,
               "printed_M_max_real_at_obstacle": rows["printed_M"][i_ob]["max_rate_1_s"],
               "second_preset_max_real_at_obstacle": rows["second_preset"][i_ob]["max_rate_1_s"],
               "max_real_eig": {n: [[r["max_rate_1_s"] for r in rs]] for n, rs in rows.items()},
               "printed_M_unstable_from_stiffness": {"robust": unstable["printed_M"]},
               "rest_points": rows, "fd_checks": checks,
               "simulated_growth": {"printed_M": checks[0] if checks else {}},
               "wall_s": time.perf_counter() - t0}
    plots.figure(png(ctx, NAME),
                 [Panel("robust law: slowest rate ln|lambda|/dt of the sampled loop in contact", "[1/s]",
                        [Series(np.array(k_grid), np.array([r["max_rate_1_s"] for r in rs]), n, "o-")
                         for n, rs in rows.items()], xlabel="obstacle stiffness K [N mm/rad]", logx=True,
                        hlines=[(0.0, "stability limit")])],
                 law_title(ctx, f"contact stability ({rate:g} Hz, {ctx.precision})"))
    worst = max(r["max_rate_1_s"] for rs in rows.values() for r in rs)
    claims = [claim("(contact)", "the controlled arm is stable in contact with a compliant obstacle",
                    f"robust law, sampled loop linearized at rest against K = {k_grid[0]:g}..{k_grid[-1]:g} N mm/rad: "
                    f"largest rate {worst:.3g} 1/s (printed M and {SECOND_PRESET}); unstable from K = "
                    f"{f3(unstable['printed_M'])} (printed M); a nudge in q decays at "
                    + ", ".join(f"{f3(c['fitted_decay_rate_1_s'])} 1/s (slowest mode {c['predicted_slowest_rate_1_s']:.3g}; "
                                f"within {100 * c['linear_prediction_rel_error']:.2g} % of the linearization, "
                                f"K = {c['stiffness']:g})" for c in checks),
                    judge(Check("robust law: largest rate of the linearized sampled loop [1/s]", worst, 0.0)))]
    res = base(NAME, ctx, pname, p, {}, rate, metrics=metrics, claims=claims, wall_s=metrics["wall_s"])
    return write(ctx, NAME, res)


def run(ctx: Options, k_grid: tuple[float, ...] = K_GRID, m_grid: tuple[float, ...] = M_GRID,
        sim_rate: float = 20000.0, sim_t_end: float = 1.0) -> dict:
    """Eigenvalues of the tracking loop in contact over obstacle stiffness and link inertia, with
    finite-difference and closed-loop checks (robust law: the sampled loop linearized, see the module
    docstring); writes OUT/contact-stability.json and the PNGs."""
    if ctx.law == "robust":
        return _run_robust(ctx, k_grid)
    pname, p = ctx.params()
    t0 = time.perf_counter()
    ob0 = DESIGN.obstacle
    sets = {"default": (DESIGN.track_q_poles, DESIGN.track_s_poles), "paper": (DESIGN.paper_q_poles, DESIGN.paper_s_poles)}
    q_ref = DESIGN.ref.q_init + DESIGN.ref.q_amp
    s_ref = DESIGN.ref.sigma_init
    grids: dict[str, np.ndarray] = {}
    with progress(ctx, "contact-stability", len(sets) * len(m_grid)) as prog:
        for g, (qp, sp) in sets.items():
            kq, ks = gains.tracking_gains(qp, sp)
            Z = np.full((len(m_grid), len(k_grid)), np.nan)
            for i, M in enumerate(m_grid):
                pm = p.replace(M=M)
                for j, K in enumerate(k_grid):
                    pt = contact.analyse(pm, kq, ks, q_ref, s_ref, Obstacle(ob0.q_obs, K, ob0.damping))
                    if pt is not None:
                        Z[i, j] = pt.max_real
                prog.tick(f"{g} M = {M:.3g}")
            grids[g] = Z

    def first_unstable(Z: np.ndarray, i: int) -> float | None:
        js = [j for j in range(len(k_grid)) if np.isfinite(Z[i, j]) and Z[i, j] > 0]
        return k_grid[js[0]] if js else None

    i_p = int(np.argmin(np.abs(np.log(np.array(m_grid) / p.M))))
    # The same at the printed M for an undamped obstacle (docs/findings.md gives both thresholds).
    undamped = {}
    for g, (qp, sp) in sets.items():
        kq, ks = gains.tracking_gains(qp, sp)
        vals = [contact.analyse(p, kq, ks, q_ref, s_ref, Obstacle(ob0.q_obs, K, 0.0)) for K in k_grid]
        undamped[g] = [v.max_real if v is not None else None for v in vals]
    # Independent check: the same Jacobian by finite differences through the generated C law.
    lib = compiled.load("f64")
    checks = []
    for M, K, g in ((p.M, ob0.stiffness, "default"), (p.M, 10.0, "paper"), (1.0, 100.0, "default"), (1.0, ob0.stiffness, "default")):
        qp, sp = sets[g]
        kq, ks = gains.tracking_gains(qp, sp)
        pm = p.replace(M=M)
        ob = Obstacle(ob0.q_obs, K, ob0.damping)
        eq = contact.equilibrium(pm, kq, ks, q_ref, s_ref, ob)
        if eq is None:
            checks.append({"M": M, "stiffness": K, "gains": g, "equilibrium": False})
            continue
        ev = np.sort_complex(np.linalg.eigvals(contact.jacobian_z(pm, kq, ks, eq, ob)))
        f = contact.closed_loop_rhs(lib, pm, kq, ks, q_ref, s_ref, ob)
        evfd = np.sort_complex(np.linalg.eigvals(contact.closed_loop_jacobian_fd(f, eq.x)))
        checks.append({"M": M, "stiffness": K, "gains": g, "equilibrium": True, "tau_K": eq.tau_K,
                       "penetration_rad": eq.penetration, "max_real": float(ev.real.max()),
                       "max_real_fd": float(evfd.real.max()),
                       "max_rel_eig_diff": float(np.max(np.abs(ev - evfd)) / np.max(np.abs(ev))),
                       "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
                       "closed_loop_rhs_at_equilibrium": float(np.max(np.abs(f(eq.x))))})
    sims = {"printed_M": growth_rate(p, *sets["default"], ob0, sim_rate, ctx.precision, sim_t_end),
            "second_preset": growth_rate(params_mod.preset(SECOND_PRESET), *sets["default"], ob0, sim_rate,
                                          ctx.precision, sim_t_end)}
    pt0 = contact.analyse(p, *gains.tracking_gains(*sets["default"]), q_ref, s_ref, ob0)
    pt2 = contact.analyse(params_mod.preset(SECOND_PRESET), *gains.tracking_gains(*sets["default"]), q_ref, s_ref, ob0)
    sims["printed_M"]["predicted_max_real_1_s"] = pt0.max_real if pt0 else None
    sims["second_preset"]["predicted_max_real_1_s"] = pt2.max_real if pt2 else None
    stable_M = [m_grid[i] for i in range(len(m_grid))
                if np.isfinite(grids["default"][i, int(np.argmin(np.abs(np.log(np.array(k_grid) / ob0.stiffness))))])
                and grids["default"][i, int(np.argmin(np.abs(np.log(np.array(k_grid) / ob0.stiffness))))] < 0]
    metrics = {
        "stiffness_grid": list(k_grid), "M_grid": list(m_grid),
        "max_real_eig": {g: [[None if not np.isfinite(v) else float(v) for v in row] for row in Z] for g, Z in grids.items()},
        "printed_M_unstable_from_stiffness": {g: first_unstable(Z, i_p) for g, Z in grids.items()},
        "printed_M_undamped_obstacle_max_real": undamped,
        "printed_M_undamped_unstable_from_stiffness": {
            g: next((K for K, v in zip(k_grid, vals) if v is not None and v > 0), None) for g, vals in undamped.items()},
        "printed_M_max_real_at_obstacle": pt0.max_real if pt0 else None,
        "second_preset_max_real_at_obstacle": pt2.max_real if pt2 else None,
        "smallest_grid_M_stable_at_obstacle_default_gains": min(stable_M) if stable_M else None,
        "fd_checks": checks, "simulated_growth": sims,
        "q_ref_rad": q_ref, "sigma_ref": s_ref, "obstacle": asdict(ob0),
        "wall_s": time.perf_counter() - t0}
    marks = [(ob0.stiffness, p.M, "printed M, scenario obstacle"),
             (ob0.stiffness, params_mod.preset(SECOND_PRESET).M, SECOND_PRESET)]
    for g, Z in grids.items():
        lines = [Series(np.array(k_grid), np.array([Z[i, j] for j in range(len(k_grid))]), f"M = {m_grid[i]:.3g}", "o-", 1)
                 for i in range(0, len(m_grid), 2)]
        plots.heatmap(png(ctx, NAME, f"-{g}" if g != "default" else ""),
                      np.array(k_grid), np.array(m_grid), Z,
                      law_title(ctx, f"max Re(eig) of the tracking loop in contact, {g} gains {sets[g][0]}/{sets[g][1]}"),
                      "obstacle stiffness K [N mm/rad]", "link inertia M [kg m mm]", "max Re [1/s]", marks,
                      [Panel("max Re(eig) vs K", "[1/s]", lines, xlabel="K [N mm/rad]", logx=True,
                             hlines=[(0.0, "")])])
    up = metrics["printed_M_unstable_from_stiffness"]
    sim0 = sims["printed_M"]
    und = metrics["printed_M_undamped_unstable_from_stiffness"]
    g = sim0.get("fitted_rate_1_s")
    claims = [claim("(docs/findings.md)", "with printed M, Dq the tracking law in contact has an eigenvalue with positive real "
                    "part from obstacle stiffness 1 N mm/rad up",
                    f"printed M = {p.M:g}, obstacle damping {ob0.damping:g} N mm s/rad: unstable from K = "
                    f"{f3(up['default'])} (default gains), {f3(up['paper'])} (paper gains) on the grid "
                    f"{k_grid[0]:g}..{k_grid[-1]:g} N mm/rad; undamped obstacle: from K = {f3(und['default'])} "
                    f"(default gains), {f3(und['paper'])} (paper gains); at the scenario obstacle max Re = "
                    f"{metrics['printed_M_max_real_at_obstacle']:.4g} 1/s, closed-loop simulation at {sim_rate:g} Hz grows "
                    f"at {f3(g)} 1/s; {SECOND_PRESET}: max Re = {f3(metrics['second_preset_max_real_at_obstacle'])} 1/s; "
                    f"analytic vs finite-difference eigenvalues: max rel. difference "
                    f"{max(c.get('max_rel_eig_diff', 0) for c in checks):.1e}",
                    judge(Check("unstable from K [N mm/rad], paper gains", up["paper"], 1.0),
                          Check("unstable from K [N mm/rad], default gains", up["default"], 1.0),
                          note="with the obstacle's damping; the threshold differs from the finding's"))]
    res = base("contact-stability", ctx, pname, p, {g: DESIGN.gains_dict(*v) for g, v in sets.items()}, None,
               metrics=metrics, claims=claims, wall_s=metrics["wall_s"])
    return write(ctx, "contact-stability", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    if res.get("law") == "robust":
        return [""] + table(["K [N mm/rad]"] + list(m["rest_points"]),
                            [[k] + [rs[i]["max_rate_1_s"] for rs in m["rest_points"].values()]
                             for i, k in enumerate(m["stiffness_grid"])])
    sims = m["simulated_growth"]
    out += ["", "Largest real part of the closed-loop eigenvalues [1/s] (default gains; rows M [kg m mm], columns "
            "obstacle stiffness [N mm/rad]; '-' = no contact equilibrium inside |phi| < phi_max):", ""]
    ks = m["stiffness_grid"]
    out += table(["M \\ K"] + [fmt(k, ".3g") for k in ks],
                 [[fmt(M, ".3g")] + [fmt(v, ".3g") if v is not None else "-" for v in row]
                  for M, row in zip(m["M_grid"], m["max_real_eig"]["default"])])
    out += ["", "Analytic Jacobian vs finite differences through the generated C law:", ""]
    out += table(["M", "K", "gains", "tau_K* [N mm]", "max Re analytic", "max Re FD", "max rel. eig. diff"],
                 [(c["M"], c["stiffness"], c["gains"], c.get("tau_K"), c.get("max_real"), c.get("max_real_fd"),
                   c.get("max_rel_eig_diff")) for c in m["fd_checks"]])
    out += ["", "Closed-loop simulation (runtime at "
            f"{fmt(sims['printed_M'].get('rate_hz'))} Hz) nudged from the equilibrium: fitted envelope rate "
            f"{fmt(sims['printed_M'].get('fitted_rate_1_s'), '.4g')} 1/s vs predicted "
            f"{fmt(sims['printed_M'].get('predicted_max_real_1_s'), '.4g')} 1/s (printed M); "
            f"{SECOND_PRESET}: fitted {fmt(sims['second_preset'].get('fitted_rate_1_s'), '.4g')} vs predicted "
            f"{fmt(sims['second_preset'].get('predicted_max_real_1_s'), '.4g')} 1/s (deviation "
            f"{fmt(sims['second_preset'].get('nudge_rad'), '.0e')} -> {fmt(sims['second_preset'].get('final_deviation_rad'), '.2e')} rad).",
            "", "![](contact-stability-paper.png)"]
    return out
