"""robustness: 14/20-bit encoders, differentiated (and filtered) velocities, model errors. Detect-only
runs (no reaction) give the tracking error, the false-alarm floor of the residual before contact and
the detection delay against the threshold, for the chosen preset and the second one."""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from ... import params as params_mod
from ...params import Params
from ...runtime import fault_names
from .. import plots
from ..design import DESIGN, SECOND_PRESET, reference
from ..loop import Sensor, Trace, matched_state, simulate
from ..markdown import table
from ..options import Options
from ..plant import Plant
from ..plots import Panel, Series
from ._common import base, claim, config, law_title, png, progress, write

NAME = "robustness"
TITLE = "Robustness: encoders, differentiated velocities, model errors; detection threshold"
ORDER = 70
OPTIONS = ("rate_hz", "precision", "preset", "law")
METRICS = ("cases", "by_preset")
# The report's paper-vs-robust table: (label, metric path; '/' descends, an integer indexes a list).
COMPARE = (("14-bit, exact velocities: |q - q_d| [rad]", "cases/1/max_q_error_before_contact_rad"),
           ("14-bit, differenced velocities: |q - q_d| [rad]", "cases/2/max_q_error_before_contact_rad"),
           ("14-bit, differenced: false-alarm floor [N mm]", "cases/2/false_alarm_floor"),
           ("model M, B +10 %: |q - q_d| [rad]", "cases/5/max_q_error_before_contact_rad"),
           ("springs +-2 %: |q - q_d| [rad]", "cases/6/max_q_error_before_contact_rad"))

THRESHOLDS = tuple(float(v) for v in np.geomspace(0.1, 1000.0, 25))


@dataclass(frozen=True)
class RobustCase:
    """One robustness case: its name, the sensor, factors on the controller's model parameters
    ((name, factor) pairs) and the plant's spring factors per side."""
    name: str
    sensor: Sensor = Sensor()
    model_changes: tuple[tuple[str, float], ...] = ()   # controller's model: param *= factor
    plant_k_scale: tuple[float, float] = (1.0, 1.0)


ROBUST_CASES = (
    RobustCase("exact"),
    RobustCase("14-bit encoders, exact velocities", Sensor(encoder_bits=14)),
    RobustCase("14-bit encoders, differenced velocities", Sensor(encoder_bits=14, velocity="difference")),
    RobustCase("14-bit encoders, differenced + 100 Hz low-pass", Sensor(14, "difference", 100.0)),
    RobustCase("20-bit encoders, differenced + 100 Hz low-pass", Sensor(20, "difference", 100.0)),
    RobustCase("model M, B +10 %", model_changes=(("M", 1.1), ("B", 1.1))),
    RobustCase("plant springs +2 % / -2 %", plant_k_scale=(1.02, 0.98)),
    RobustCase("model mgd +10 %", model_changes=(("mgd", 1.1),)),
)


def detection_vs_threshold(tr: Trace, thresholds: tuple[float, ...]) -> list[dict]:
    """For each threshold: would |r_filtered| > threshold before the first contact (false alarm),
    and the delay from contact to the first sample above it (the runtime's test, on a
    detect-only run: before detection a reacting run is identical)."""
    t_c = tr.onsets[0] if tr.onsets else math.inf
    rf = np.abs(tr.r_filtered)
    out = []
    for th in thresholds:
        above = np.nonzero(rf > th)[0]
        first = float(tr.t[above[0]]) if above.size else None
        fa = first is not None and first < t_c
        out.append({"threshold": th, "false_alarm": fa,
                    "delay_s": (first - t_c) if (first is not None and not fa and math.isfinite(t_c)) else None})
    return out


def _robust_case(p: Params, case: RobustCase, ctx: Options, t_end: float | None) -> tuple[dict, Trace]:
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    model = p.replace(**{k: getattr(p, k) * f for k, f in case.model_changes}) if case.model_changes else p
    cfg = config(ctx, model, reaction_enabled=False)
    x0 = matched_state(p, qd0, sd0, case.plant_k_scale)
    plant = Plant(p, k_scale=case.plant_k_scale, obstacle=DESIGN.obstacle)
    tr = simulate(plant, cfg, ctx.precision, t_end or DESIGN.t_end, x0, DESIGN.h_max, sensor=case.sensor)
    t_c = tr.onsets[0] if tr.onsets else math.inf
    free = tr.t < t_c
    det = detection_vs_threshold(tr, THRESHOLDS)
    safe = [d for d in det if not d["false_alarm"]]
    own = detection_vs_threshold(tr, (cfg.r_coll,))[0]
    fault_k = np.nonzero(tr.mode == 2)[0]
    row = {"case": case.name, "sensor": case.sensor.as_dict(), "model_changes": dict(case.model_changes),
           "plant_k_scale": list(case.plant_k_scale),
           "max_q_error_before_contact_rad": float(np.max(np.abs(tr.x[free, 2] - tr.qd[free]))) if np.any(free) else None,
           "max_sigma_error_before_contact": float(np.max(np.abs(tr.sigma[free] - tr.sigma_d[free])))
           if np.any(free) else None,
           "false_alarm_floor": float(np.max(np.abs(tr.r_filtered[free]))) if np.any(free) else None,
           "lowest_safe_threshold": safe[0]["threshold"] if safe else None,
           "delay_at_lowest_safe_threshold_s": safe[0]["delay_s"] if safe else None,
           "t_contact_s": tr.onsets[0] if tr.onsets else None,
           "t_fault_s": float(tr.t[fault_k[0]]) if fault_k.size else None,
           "fault_before_contact": bool(fault_k.size and tr.t[fault_k[0]] < t_c),
           # The runtime's own decision at its threshold must equal the offline test on its residual.
           "runtime_t_detect_s": tr.t_detect,
           "offline_t_detect_at_r_coll_s": (own["delay_s"] + t_c) if own["delay_s"] is not None else
           ("false alarm" if own["false_alarm"] else None),
           "thresholds": det, "faults": fault_names(int(tr.faults.max())), "fault_rc": tr.fault_rc,
           "stopped": tr.stopped, "wall_s": tr.wall_s}
    return row, tr


def run(ctx: Options, t_end: float | None = None, cases: tuple[RobustCase, ...] = ROBUST_CASES) -> dict:
    """Sensors and model errors, detect-only (no reaction): tracking, false-alarm floor of the
    residual before contact, detection delay against the threshold; for the chosen preset and,
    unless one is given, for the second preset too."""
    pname, p = ctx.params()
    t0 = time.perf_counter()
    presets = [pname] + ([SECOND_PRESET] if ctx.preset is None and pname != SECOND_PRESET else [])
    results: dict[str, list[dict]] = {}
    traces: dict[str, list[Trace]] = {}
    with progress(ctx, "robustness", len(cases) * len(presets)) as prog:
        for name in presets:
            for case in cases:
                row, tr = _robust_case(params_mod.preset(name), case, ctx, t_end)
                results.setdefault(name, []).append(row)
                traces.setdefault(name, []).append(tr)
                prog.tick(f"{name}: {case.name}")
    metrics = {"cases": results[pname], "by_preset": results, "r_filter_hz": 0.0, "thresholds": list(THRESHOLDS),
               "wall_s": time.perf_counter() - t0}
    panels = []
    th = np.array(THRESHOLDS)
    for name in presets:
        rows, trs = results[name], traces[name]
        d_series = [Series(th, 1e3 * np.array([x["delay_s"] if x["delay_s"] is not None else np.nan
                                                for x in r["thresholds"]]), r["case"], "o-", 1.0) for r in rows]
        panels += [Panel(f"{name}: detection delay vs threshold (gaps: false alarm / no detection)", "delay [ms]",
                         d_series, xlabel="r_coll [N mm]", logx=True, logy=True),
                   Panel(f"{name}: |r| (detect-only runs)", "|r| [N mm]",
                         [Series(tr.t, np.abs(tr.r_filtered) + 1e-9, r["case"], "-", 0.8) for tr, r in zip(trs, rows)],
                         logy=True, vlines=[(trs[0].onsets[0], "contact")] if trs[0].onsets else []),
                   Panel(f"{name}: position error q - q_d", "[rad]",
                         [Series(tr.t, tr.x[:, 2] - tr.qd, r["case"], "-", 0.8) for tr, r in zip(trs, rows)],
                         ylim=(-0.2, 0.2))]
    plots.figure(png(ctx, NAME), panels, law_title(ctx, f"robustness ({ctx.rate:g} Hz, {ctx.precision}, detect-only)"),
                 ncols=3, shared_legend=True)

    def summary(rows: list[dict]) -> str:
        return "; ".join(f"{r['case']}: q err {r['max_q_error_before_contact_rad']:.2g} rad, floor "
                         f"{r['false_alarm_floor']:.3g} N mm" + (f", fault at {r['t_fault_s']:.3f} s"
                                                                 if r["fault_before_contact"] else "")
                         for r in rows if r["false_alarm_floor"] is not None)

    claims = []
    for name in presets:
        rows = {r["case"]: r for r in results[name]}
        q14 = rows["14-bit encoders, exact velocities"]["max_q_error_before_contact_rad"]
        dif = rows["14-bit encoders, differenced velocities"]["false_alarm_floor"]
        best = rows["20-bit encoders, differenced + 100 Hz low-pass"]["false_alarm_floor"]
        ok = q14 is not None and q14 < 1e-2
        claims.append(claim(
           "Sect. IV", "detection with encoders only (velocities possibly by numerical differentiation) and a small "
           "threshold r_coll; control robust to model errors",
           f"{name}: {summary(results[name])}",
           (f"NOT reproduced: 14-bit position quantization alone gives {q14:.2g} rad of tracking error" if not ok else
            f"partly: encoders fine ({q14:.2g} rad), but differenced velocities raise the false-alarm floor to "
            f"{dif:.3g} N mm (20-bit + 100 Hz low-pass: {best:.3g} N mm); thresholds must be set per sensor")))
    res = base("robustness", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
               obstacle=asdict(DESIGN.obstacle), reference=asdict(DESIGN.ref), r_coll=DESIGN.r_coll,
               wall_s=metrics["wall_s"])
    return write(ctx, "robustness", res)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    for pname, rows in m["by_preset"].items():
        out += ["", f"Preset `{pname}` (detect-only runs):", ""]
        out += table(["case", "q error before contact [rad]", "false-alarm floor max|r| [N mm]",
                      "lowest safe threshold [N mm]", "delay there [ms]", "fault at [s]"],
                     [(r["case"], r["max_q_error_before_contact_rad"], r["false_alarm_floor"],
                       r["lowest_safe_threshold"],
                       None if r["delay_at_lowest_safe_threshold_s"] is None else 1e3 * r["delay_at_lowest_safe_threshold_s"],
                       r["t_fault_s"]) for r in rows])
    return out
