"""rate-study: the peak tracking error of `matched` against the control rate (100 Hz-50 kHz), paper and
default gains, both precisions; the lowest rate for 1e-3 rad by bisection."""
from __future__ import annotations

import math
import time
from dataclasses import asdict

import numpy as np

from .. import plots
from ..design import DESIGN
from ..markdown import fmt, table
from ..metrics import tracking_errors
from ..options import Options
from ..plots import Panel, Series
from ._common import base, claim, law_title, png, progress, write
from .matched import matched_run

NAME = "rate-study"
TITLE = "Sampling: tracking error against the control rate"
ORDER = 60
OPTIONS = ("precision", "preset", "law")
METRICS = ("rows", "min_rate_hz_1e-3", "min_rate_hz_1e-3_by_set")
# The report's paper-vs-robust table: (label, metric path; '/' descends, an integer indexes a list).
COMPARE = (("lowest rate for 1e-3 rad [Hz]", "min_rate_hz_1e-3"),)

RATES = (100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 50000.0)


def run(ctx: Options, rates: tuple[float, ...] = RATES, t_end: float | None = None,
        bisect_steps: int = 5) -> dict:
    """Peak tracking error against the control rate [Hz] (both gain sets and precisions) and the
    lowest rate for 1e-3 rad by bisection; writes OUT/rate-study.json and .png."""
    pname, p = ctx.params()
    t0 = time.perf_counter()
    sets = {"paper": (DESIGN.paper_q_poles, DESIGN.paper_s_poles), "default": (DESIGN.track_q_poles, DESIGN.track_s_poles)}
    rows = []
    err: dict[tuple[str, str], dict[float, float]] = {}
    combos = [(g, prec, r) for g in sets for prec in ("f64", "f32") for r in rates]
    with progress(ctx, "rate-study", len(combos)) as prog:
        for g, prec, r in combos:
            tr, *_ = matched_run(ctx, p, r, prec, *sets[g], t_end=t_end)
            eq, es = tracking_errors(tr)
            rows.append({"rate_hz": r, "gains": g, "precision": prec, "max_q_error_rad": eq, "max_sigma_error": es,
                         "fault_rc": tr.fault_rc, "wall_s": tr.wall_s})
            err.setdefault((g, prec), {})[r] = eq if tr.fault_rc == 0 else math.inf
            prog.tick(f"{g} {prec} {r:g} Hz: {eq:.2e} rad")
    # Lowest rate with error < 1e-3: bisection (in log rate) between the grid points around it.
    lowest: dict[str, float | None] = {}
    refine = [k for k in err]
    with progress(ctx, "rate-study: bisection", len(refine) * bisect_steps) as prog:
        for key in refine:
            e = err[key]
            ok = [r for r in rates if e[r] < 1e-3]
            if not ok:
                lowest[f"{key[0]}/{key[1]}"] = None
                continue
            hi = min(ok)
            below = [r for r in rates if r < hi]
            if not below:
                lowest[f"{key[0]}/{key[1]}"] = hi
                continue
            lo = max(below)
            for _ in range(bisect_steps):
                mid = math.sqrt(lo * hi)
                tr, *_ = matched_run(ctx, p, mid, key[1], *sets[key[0]], t_end=t_end)
                eq, _ = tracking_errors(tr)
                if tr.fault_rc == 0 and eq < 1e-3:
                    hi = mid
                else:
                    lo = mid
                prog.tick(f"{key[0]} {key[1]} {mid:.0f} Hz: {eq:.2e}")
            lowest[f"{key[0]}/{key[1]}"] = hi
    # Error ~ C rate^slope (double precision): least squares in log-log over the grid.
    slopes = {}
    for key, e in err.items():
        if key[1] != "f64":  # float errors level off at round-off: no power law to fit
            continue
        pts = [(r, v) for r, v in e.items() if math.isfinite(v) and v > 0]
        if len(pts) >= 3:
            sl, ic = np.polyfit(np.log([a for a, _ in pts]), np.log([b for _, b in pts]), 1)
            slopes[f"{key[0]}/{key[1]}"] = {"slope": float(sl), "rate_for_1e-3_hz_extrapolated":
                                            float(math.exp((math.log(1e-3) - ic) / sl)) if sl < 0 else None}
    main_key = f"default/{ctx.precision}"
    metrics = {"rows": rows, "min_rate_hz_1e-3": lowest.get(main_key), "min_rate_hz_1e-3_by_set": lowest,
               "loglog_fit": slopes,
               "gain_sets": {k: {"q_poles": v[0], "s_poles": v[1]} for k, v in sets.items()},
               "bisection_steps": bisect_steps, "wall_s": time.perf_counter() - t0}
    series_q, series_s = [], []
    for g in sets:
        for prec, st in (("f64", "o-"), ("f32", "s--")):
            rr = [r["rate_hz"] for r in rows if r["gains"] == g and r["precision"] == prec]
            series_q.append(Series(np.array(rr), np.array([r["max_q_error_rad"] for r in rows if r["gains"] == g
                                                           and r["precision"] == prec]), f"{g} {prec}", st))
            series_s.append(Series(np.array(rr), np.array([r["max_sigma_error"] for r in rows if r["gains"] == g
                                                           and r["precision"] == prec]), f"{g} {prec}", st))
    plots.figure(png(ctx, NAME), [
        Panel("peak |q - q_d| over the matched motion vs control rate", "[rad]", series_q, xlabel="rate [Hz]",
              logx=True, logy=True, hlines=[(1e-3, "1e-3 rad")]),
        Panel("peak |sigma - sigma_d|", "[N mm/rad]", series_s, xlabel="rate [Hz]", logx=True, logy=True,
              hlines=[(1.0, "1 N mm/rad")])], law_title(ctx, f"rate-study ({pname})"))
    claims = [claim("(sampling)", "the law is continuous-time (exact linearization assumed)",
                    "lowest rate with peak |q - q_d| < 1e-3 rad: " + ", ".join(
                        f"{k}: {('%.0f Hz' % v) if v else '> %g Hz' % max(rates)}" for k, v in lowest.items()),
                    "n/a")]
    res = base("rate-study", ctx, pname, p, {k: DESIGN.gains_dict(*v) for k, v in sets.items()}, None,
               metrics=metrics, claims=claims, reference=asdict(DESIGN.ref), wall_s=metrics["wall_s"])
    return write(ctx, "rate-study", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    rates = sorted({r["rate_hz"] for r in m["rows"]})
    keys = sorted({(r["gains"], r["precision"]) for r in m["rows"]})
    look = {(r["gains"], r["precision"], r["rate_hz"]): r["max_q_error_rad"] for r in m["rows"]}
    out += ["", "Peak |q - q_d| [rad] over the 5 s matched motion:", ""]
    out += table(["rate [Hz]"] + [f"{g} {p}" for g, p in keys],
                 [[r] + [look.get((g, p, r)) for g, p in keys] for r in rates])
    out += ["", "Lowest rate for < 1e-3 rad (bisection): " + ", ".join(
        f"{k}: {fmt(v, '.0f') if v else 'not reached'} Hz" for k, v in m["min_rate_hz_1e-3_by_set"].items())
        + ". Log-log slope of error vs rate (extrapolated 1e-3 rate): " + ", ".join(
        f"{k}: {fmt(v['slope'], '.2f')} ({fmt(v['rate_for_1e-3_hz_extrapolated'], '.3g')} Hz)"
        for k, v in m.get("loglog_fit", {}).items())]
    return out
