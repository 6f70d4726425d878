"""initial-error (Figs. 9-10): 10 deg and 50 N mm/rad of initial error, against the continuous-time
linear error dynamics the exact linearization promises."""
from __future__ import annotations

import time
from dataclasses import asdict

import numpy as np

from ...runtime import fault_names
from .. import plots
from ..design import DESIGN, reference
from ..loop import matched_state, simulate
from ..markdown import table
from ..metrics import tracking_errors
from ..options import Options
from ..plant import Plant
from ..plots import Panel, Series
from ..verdicts import Check, judge
from ._common import DEG, base, claim, config, law_title, png, progress, run_json, write

NAME = "initial-error"
TITLE = "Figs. 9-10: initial error 10 deg and 50 N mm/rad"
ORDER = 30
OPTIONS = ("rate_hz", "precision", "preset", "law")
METRICS = ("max_q_error_rad", "max_sigma_error", "runs")
# The report's paper-vs-robust table: (label, metric path; '/' descends, an integer indexes a list).
COMPARE = (("max |q - q_d| after 1 s [rad]", "max_q_error_rad"), ("max |sigma - sigma_d| after 1 s", "max_sigma_error"))

INITIAL_Q_ERROR = 10 * DEG
INITIAL_SIGMA_ERROR = 50.0

RECOVERED_Q_RAD = 1e-2  # Figs. 9-10 "recover the reference": within 0.01 rad after the 1 s transient

def linear_error(coeffs: tuple[float, ...], e0: tuple[float, ...], t: np.ndarray) -> np.ndarray:
    """Error of the exactly linearized continuous-time loop: e^(n) + c_{n-1} e^(n-1) + ... + c_0 e = 0
    (coefficients lowest order first, as the gains) from e(0), e'(0), ... = e0, at the uniform times t."""
    from scipy.linalg import expm

    n = len(coeffs)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -np.asarray(coeffs, float)
    step = expm(A * (t[1] - t[0]))
    out = np.empty(len(t))
    z = np.asarray(e0, float)
    for i in range(len(t)):
        out[i] = z[0]
        z = step @ z
    return out


def run(ctx: Options, t_end: float | None = None, high_rate: float = 20000.0) -> dict:
    """Figs. 9-10: recovery from an initial error; writes OUT/initial-error.json and .png (t_end [s]
    shortens it, high_rate [Hz] is the near-continuous comparison run)."""
    pname, p = ctx.params()
    t0 = time.perf_counter()
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0 + np.array([INITIAL_Q_ERROR, 0, 0, 0, 0]), sd0 + np.array([INITIAL_SIGMA_ERROR, 0, 0]))
    plant = Plant(p)
    T = t_end or DESIGN.t_end
    variants = [("paper gains", ctx.rate, DESIGN.paper_q_poles, DESIGN.paper_s_poles),
                ("paper gains", high_rate, DESIGN.paper_q_poles, DESIGN.paper_s_poles),
                ("default gains", ctx.rate, DESIGN.track_q_poles, DESIGN.track_s_poles)]
    runs, traces = [], []
    with progress(ctx, "initial-error", len(variants)) as prog:
        for label, rate, qp, sp in variants:
            cfg = config(ctx, p, rate, qp, sp)
            tr = simulate(plant, cfg, ctx.precision, T, x0, DESIGN.h_max)
            eq, es = tracking_errors(tr, 1.0)
            err = np.abs(tr.x[:, 2] - tr.qd)
            above = np.nonzero(err > 1e-2)[0]
            e_lin = linear_error(cfg.kq, (INITIAL_Q_ERROR, 0, 0, 0), tr.t)
            s_lin = linear_error(cfg.ks, (INITIAL_SIGMA_ERROR, 0), tr.t)
            late = tr.t >= 1.0
            runs.append({"label": label, "rate_hz": rate, "q_poles": qp, "s_poles": sp, "max_q_error_rad": eq,
                         "linear_theory_max_q_error_rad": float(np.max(np.abs(e_lin[late]))),
                         "linear_theory_max_sigma_error": float(np.max(np.abs(s_lin[late]))),
                         "max_abs_dev_from_linear_theory_q_rad": float(np.max(np.abs(tr.x[:, 2] - tr.qd - e_lin))),
                         "max_abs_dev_from_linear_theory_sigma": float(np.max(np.abs(tr.sigma - tr.sigma_d - s_lin))),
                         "max_sigma_error": es, "recovery_time_1e-2_rad_s": float(tr.t[above[-1]]) if len(above) else 0.0,
                         "max_abs_tau": float(np.max(np.abs(tr.tau))), "faults": fault_names(int(tr.faults.max())),
                         "fault_rc": tr.fault_rc, "wall_s": tr.wall_s})
            traces.append(tr)
            prog.tick(f"{label} {rate:g} Hz")
    main = runs[0]
    metrics = {"max_q_error_rad": main["max_q_error_rad"], "max_sigma_error": main["max_sigma_error"],
               "after_s": 1.0, "initial_q_error_rad": INITIAL_Q_ERROR, "initial_sigma_error": INITIAL_SIGMA_ERROR,
               "runs": runs, "wall_s": time.perf_counter() - t0}
    panels = [Panel("Fig. 9: position q, initial error 10 deg", "q [rad]",
                    [Series(traces[0].t, traces[0].qd, "q_d", "k--")]
                    + [Series(tr.t, tr.x[:, 2], f"{r['label']}, {r['rate_hz']:g} Hz") for tr, r in zip(traces, runs)]),
              Panel("Fig. 10: stiffness sigma, initial error 50 N mm/rad", "sigma [N mm/rad]",
                    [Series(traces[0].t, traces[0].sigma_d, "sigma_d", "k--")]
                    + [Series(tr.t, tr.sigma, f"{r['label']}, {r['rate_hz']:g} Hz") for tr, r in zip(traces, runs)]),
              Panel("|q - q_d| (log); dotted: continuous-time linear error dynamics", "[rad]",
                    [Series(tr.t, np.abs(tr.x[:, 2] - tr.qd) + 1e-12, f"{r['label']}, {r['rate_hz']:g} Hz")
                     for tr, r in zip(traces, runs)]
                    + [Series(traces[0].t, np.abs(linear_error(config(ctx, p, None, qp, sp).kq,
                                                               (INITIAL_Q_ERROR, 0, 0, 0), traces[0].t)) + 1e-12,
                              f"linear theory {lab}", "k:") for lab, qp, sp in
                       (("paper", DESIGN.paper_q_poles, DESIGN.paper_s_poles),
                        ("default", DESIGN.track_q_poles, DESIGN.track_s_poles))],
                    logy=True, ylim=(1e-8, 2.0))]
    plots.figure(png(ctx, NAME), panels, law_title(ctx, f"initial-error ({ctx.precision})"))
    hi = runs[1]
    claims = [claim("Figs. 9-10", "after a short transient both q and sigma recover the reference "
                    "(poles -1,-1,-10,-10 / -10,-10)",
                    f"after 1 s: peak |q - q_d| = {main['max_q_error_rad']:.3g} rad at {main['rate_hz']:g} Hz, "
                    f"{hi['max_q_error_rad']:.3g} rad at {hi['rate_hz']:g} Hz (paper gains; the continuous-time "
                    f"linear error dynamics alone give {hi['linear_theory_max_q_error_rad']:.3g} rad: poles at -1 "
                    f"decay in seconds; deviation of the {hi['rate_hz']:g} Hz run from them "
                    f"{hi['max_abs_dev_from_linear_theory_q_rad']:.2g} rad); "
                    f"{runs[2]['max_q_error_rad']:.2e} rad with the default gains at {runs[2]['rate_hz']:g} Hz; "
                    f"sigma: {main['max_sigma_error']:.3g} / {hi['max_sigma_error']:.3g} / {runs[2]['max_sigma_error']:.3g} N mm/rad",
                    judge(Check(f"peak |q - q_d| after 1 s at {hi['rate_hz']:g} Hz [rad]", hi["max_q_error_rad"],
                                RECOVERED_Q_RAD),
                          note="at high rates q follows the (slow, poles at -1) continuous-time error dynamics; "
                               "at the default rate sampling dominates"))]
    res = base("initial-error", ctx, pname, p, DESIGN.gains_dict(DESIGN.paper_q_poles, DESIGN.paper_s_poles), ctx.rate,
               metrics=metrics, claims=claims, x0=x0, reference=asdict(DESIGN.ref),
               run=run_json(traces[0], plant, config(ctx, p, None, DESIGN.paper_q_poles, DESIGN.paper_s_poles), x0),
               wall_s=metrics["wall_s"])
    return write(ctx, "initial-error", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    out += [""] + table(["gains", "rate [Hz]", "peak q error after 1 s [rad]", "linear theory [rad]",
                         "peak sigma error after 1 s", "max dev. from theory [rad]", "max |tau| [N mm]"],
                        [(r["label"], r["rate_hz"], r["max_q_error_rad"], r["linear_theory_max_q_error_rad"],
                          r["max_sigma_error"], r["max_abs_dev_from_linear_theory_q_rad"], r["max_abs_tau"])
                         for r in m["runs"]])
    return out
