"""results/report.md: each figure next to the paper's claim and the number measured in this run.

Everything printed comes from the scenario JSON dicts of the same `vsa2gen simulate all`
run (passed in, not re-read from disk), so the report cannot mix runs.
"""
from __future__ import annotations

import datetime as _dt
import math
import platform
from pathlib import Path
from typing import Any, Sequence

from .. import params as params_mod
from .scenarios import DESIGN, SECOND_PRESET

ORDER = ("det", "matched", "initial-error", "collision", "perturbed", "rate-study", "robustness",
         "contact-stability", "arm2-collision")
TITLES = {
    "det": "Fig. 4: determinant of the decoupling matrix",
    "matched": "Figs. 5-8: free motion from a matched initial state",
    "initial-error": "Figs. 9-10: initial error 10 deg and 50 N mm/rad",
    "collision": "Figs. 11-14: collision, detection and reaction",
    "perturbed": "Figs. 15-17: perturbed model, collision without reaction",
    "rate-study": "Sampling: tracking error against the control rate",
    "robustness": "Robustness: encoders, differentiated velocities, model errors; detection threshold",
    "contact-stability": "Contact stability of the tracking law (linearized closed loop)",
    "arm2-collision": "Sect. VI: 2-link arm collision (N-dof)",
}


def _f(v: Any, fmt: str = ".4g") -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, fmt) if math.isfinite(v) else str(v)
    return str(v)


def _cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def _claims(res: dict) -> list[str]:
    rows = ["| figure | paper | measured (this run) | verdict |", "|---|---|---|---|"]
    for c in res.get("claims", []):
        rows.append(f"| {_cell(c['figure'])} | {_cell(c['paper'])} | {_cell(c['measured'])} | **{_cell(c['verdict'])}** |")
    return rows if len(rows) > 2 else []


def _acceptance(m: dict) -> list[str]:
    acc = m.get("acceptance")
    if not acc:
        return []
    return ["", "Acceptance checks: " + ", ".join(f"`{k}` **{'pass' if v else 'FAIL'}**" for k, v in acc.items())]


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_cell(_f(v)) for v in r) + " |" for r in rows]
    return out


def _details(name: str, res: dict) -> list[str]:
    m = res.get("metrics", {})
    out: list[str] = []
    if name == "matched":
        integ = m["integrator"]
        out += ["", f"f64: peak |q - q_d| = {_f(m['f64']['max_q_error_rad'], '.3e')} rad, |sigma - sigma_d| = "
                f"{_f(m['f64']['max_sigma_error'], '.3g')} N mm/rad; f32: {_f(m['f32']['max_q_error_rad'], '.3e')} rad, "
                f"{_f(m['f32']['max_sigma_error'], '.3g')} N mm/rad (ratio {_f(m['f32_over_f64_q_error'], '.3g')}). "
                f"Energy balance of the plant over the run: |dE - W_net| / W = {_f(m['energy_balance_rel_error'], '.2e')}. "
                f"Free-motion residual (the false-alarm floor): max |r| = {_f(m['max_abs_residual'], '.3g')} N mm.",
                "", f"Plant integrator (RK4 of plant.c) against {integ['reference']}, replaying {integ['samples']} samples "
                f"of this run (t = 2.4-2.6 s, the fastest part; reference took {_f(integ['reference_wall_s'], '.2f')} s):", ""]
        out += _table(["RK4 step h [s]", "max position error [rad]", "max velocity error [rad/s]"],
                      [(r["h_s"], r["max_position_error_rad"], r["max_velocity_error_rad_s"]) for r in integ["rows"]])
        out += ["", "Observed order per halving (velocities): " + ", ".join(_f(o, ".2f") for o in integ["observed_order"])
                + " (4 until round-off at about 1e-13 rad/s). The runs use h = "
                f"{_f(res['run']['h_max_s'])} s ({res['run']['rk4_substeps']} substeps per sample)."]
    elif name == "initial-error":
        out += [""] + _table(["gains", "rate [Hz]", "peak q error after 1 s [rad]", "linear theory [rad]",
                              "peak sigma error after 1 s", "max dev. from theory [rad]", "max |tau| [N mm]"],
                             [(r["label"], r["rate_hz"], r["max_q_error_rad"], r["linear_theory_max_q_error_rad"],
                               r["max_sigma_error"], r["max_abs_dev_from_linear_theory_q_rad"], r["max_abs_tau"])
                              for r in m["runs"]])
    elif name == "collision":
        keys = ("t_contact_s", "t_detect_s", "detection_delay_s", "peak_contact_torque", "bounce_back_deg",
                "rest_distance_from_obstacle_deg", "sigma_final", "q_final_rad", "in_contact_at_end",
                "max_residual_error", "max_residual_error_vs_ideal_observer", "max_abs_residual_before_contact",
                "contact_duration_s", "max_abs_deflection_rad", "faults")
        sec = m.get("second_preset") or {}
        out += [""] + _table(["metric", res["params"]["preset"], sec.get("preset", "")],
                             [(k, m.get(k), sec.get(k)) for k in keys])
    elif name == "perturbed":
        keys = ("r_final", "tau_K_final", "r_final_rel_error", "in_contact_at_end", "max_abs_dq_last_0.5s_rad_s",
                "penetration_final_rad", "max_q_error_free_motion_rad", "max_sigma_error_free_motion",
                "max_sigma_error_after_contact_0.5s", "max_abs_r_filtered_before_contact", "t_contact_s",
                "t_detect_s", "t_fault_s", "faults", "stopped")
        pp = m.get("paper_preset") or {}
        st = m.get("stiff_obstacle") or {}
        out += [""] + _table(["metric", res["params"]["preset"], "paper (printed data)",
                              f"{res['params']['preset']}, obstacle K = {_f(st.get('stiffness'))}"],
                             [(k, m.get(k), pp.get(k), st.get(k)) for k in keys])
        out += ["", "Link-inertia scan (printed data with only M changed, same perturbation):", ""]
        out += _table(["M [kg m mm]", "reproduces", "nominal contact max Re [1/s]", "free-motion q error [rad]",
                       "false alarm", "in contact at 5 s", "max |dq| last 0.5 s", "r(5 s)", "tau_K(5 s)", "fault at [s]"],
                      [(s["M"], s["reproduces"], s["nominal_contact_max_real_1_s"], s["max_q_error_free_motion_rad"],
                        s["false_alarm_before_contact"], s["in_contact_at_end"], s["max_abs_dq_last_0.5s_rad_s"],
                        s["r_final"], s["tau_K_final"], s["t_fault_s"]) for s in m["M_scan"]])
    elif name == "rate-study":
        rates = sorted({r["rate_hz"] for r in m["rows"]})
        keys = sorted({(r["gains"], r["precision"]) for r in m["rows"]})
        look = {(r["gains"], r["precision"], r["rate_hz"]): r["max_q_error_rad"] for r in m["rows"]}
        out += ["", "Peak |q - q_d| [rad] over the 5 s matched motion:", ""]
        out += _table(["rate [Hz]"] + [f"{g} {p}" for g, p in keys],
                      [[r] + [look.get((g, p, r)) for g, p in keys] for r in rates])
        out += ["", "Lowest rate for < 1e-3 rad (bisection): " + ", ".join(
            f"{k}: {_f(v, '.0f') if v else 'not reached'} Hz" for k, v in m["min_rate_hz_1e-3_by_set"].items())
            + ". Log-log slope of error vs rate (extrapolated 1e-3 rate): " + ", ".join(
            f"{k}: {_f(v['slope'], '.2f')} ({_f(v['rate_for_1e-3_hz_extrapolated'], '.3g')} Hz)"
            for k, v in m.get("loglog_fit", {}).items())]
    elif name == "robustness":
        for pname, rows in m["by_preset"].items():
            out += ["", f"Preset `{pname}` (detect-only runs):", ""]
            out += _table(["case", "q error before contact [rad]", "false-alarm floor max|r| [N mm]",
                           "lowest safe threshold [N mm]", "delay there [ms]", "fault at [s]"],
                          [(r["case"], r["max_q_error_before_contact_rad"], r["false_alarm_floor"],
                            r["lowest_safe_threshold"],
                            None if r["delay_at_lowest_safe_threshold_s"] is None else 1e3 * r["delay_at_lowest_safe_threshold_s"],
                            r["t_fault_s"]) for r in rows])
    elif name == "contact-stability":
        sims = m["simulated_growth"]
        out += ["", "Largest real part of the closed-loop eigenvalues [1/s] (default gains; rows M [kg m mm], columns "
                "obstacle stiffness [N mm/rad]; '-' = no contact equilibrium inside |phi| < phi_max):", ""]
        ks = m["stiffness_grid"]
        out += _table(["M \\ K"] + [_f(k, ".3g") for k in ks],
                      [[_f(M, ".3g")] + [_f(v, ".3g") if v is not None else "-" for v in row]
                       for M, row in zip(m["M_grid"], m["max_real_eig"]["default"])])
        out += ["", "Analytic Jacobian vs finite differences through the generated C law:", ""]
        out += _table(["M", "K", "gains", "tau_K* [N mm]", "max Re analytic", "max Re FD", "max rel. eig. diff"],
                      [(c["M"], c["stiffness"], c["gains"], c.get("tau_K"), c.get("max_real"), c.get("max_real_fd"),
                        c.get("max_rel_eig_diff")) for c in m["fd_checks"]])
        out += ["", "Closed-loop simulation (runtime at "
                f"{_f(sims['printed_M'].get('rate_hz'))} Hz) nudged from the equilibrium: fitted envelope rate "
                f"{_f(sims['printed_M'].get('fitted_rate_1_s'), '.4g')} 1/s vs predicted "
                f"{_f(sims['printed_M'].get('predicted_max_real_1_s'), '.4g')} 1/s (printed M); "
                f"{SECOND_PRESET}: fitted {_f(sims['second_preset'].get('fitted_rate_1_s'), '.4g')} vs predicted "
                f"{_f(sims['second_preset'].get('predicted_max_real_1_s'), '.4g')} 1/s (deviation "
                f"{_f(sims['second_preset'].get('nudge_rad'), '.0e')} -> {_f(sims['second_preset'].get('final_deviation_rad'), '.2e')} rad).",
                "", "![](contact-stability-paper.png)"]
    elif name == "arm2-collision":
        out += [""] + _table(["metric", "value"], [(k, v) for k, v in m.items() if not isinstance(v, (dict, list))])
    return out


def _design() -> list[str]:
    d = DESIGN
    ob = d.obstacle
    rows = [("control rate (default)", f"{d.rate_hz:g} Hz"),
            ("tracking poles (default)", f"q {d.track_q_poles}, sigma {d.track_s_poles} 1/s"),
            ("paper's tracking poles (Figs. 9-10, rate-study)", f"q {d.paper_q_poles}, sigma {d.paper_s_poles} 1/s"),
            ("reaction", f"poles {d.react_poles} 1/s, k_R = {d.kR:g}, k_I = {d.kI:g} 1/s"),
            ("reference (18), errata resolved",
             f"q_d = {d.ref.q_init:g} + {d.ref.q_amp:.6g}/(1 + exp({d.ref.a:g} ({d.ref.t_mid:g} - t))), "
             f"sigma_d = {d.ref.sigma_init:g} - {d.ref.sigma_drop:g} * 4 s (1 - s) N mm/rad"),
            ("stiffness after detection", f"{d.sigma_react:g} N mm/rad, C2 ramp over {d.t_drop:g} s"),
            ("detection threshold r_coll", f"{d.r_coll:g} N mm (perturbed: 50 N mm on r low-passed at 50 Hz)"),
            ("obstacle", f"q_obs = {ob.q_obs:g} rad, K = {ob.stiffness:g} N mm/rad, D = {ob.damping:g} N mm s/rad"),
            ("guards", f"|tau_i| <= {d.tau_max:g} N mm, |phi_i| <= {d.phi_guard:g} rad (barrier {d.guard_omega:g} 1/s)"),
            ("plant", f"model (6), RK4 with h <= {d.h_max:g} s, contact onsets located exactly")]
    return ["| choice | value |", "|---|---|"] + [f"| {a} | {_cell(b)} |" for a, b in rows]


def write(out_dir: Path, results: dict[str, dict], wall: dict[str, float], total_s: float,
          errors: dict[str, str]) -> Path:
    """Write out_dir/report.md from this run's result dicts."""
    now = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    p2 = params_mod.preset(SECOND_PRESET)
    lines = ["# vsa2gen: simulation report", "",
             f"Written by `vsa2gen simulate all` on {now} ({platform.machine()}, Python {platform.python_version()}); "
             f"all scenarios in {total_s:.1f} s. Every number below comes from this run's JSON files in this folder.",
             "", "The plant is model (6) integrated in continuous time (hand-written RK4, `vsa2gen/sim/plant.c`); "
             "the controller is the generated C with the firmware runtime `vsa2_step`, called once per sample "
             "with the sampled state, torques held (ZOH). Units: N mm, kg m mm, s, rad.", "",
             "## Choices the paper leaves open", ""] + _design()
    lines += ["", "## Summary", "", "| scenario | figure | verdict | runtime [s] |", "|---|---|---|---|"]
    for name in ORDER:
        if name in results:
            for c in results[name].get("claims", []) or [{"figure": "", "verdict": "see section"}]:
                lines.append(f"| {name} | {_cell(c['figure'])} | {_cell(c['verdict'])} | {_f(wall.get(name), '.1f')} |")
        elif name in errors:
            lines.append(f"| {name} | | not run: {_cell(errors[name])} | |")
    not_rep = [(n, c) for n in ORDER if n in results for c in results[n].get("claims", [])
               if "NOT" in c["verdict"] or c["verdict"].startswith("partly") or n == "contact-stability"]
    lines += ["", "## What the printed data do not reproduce", ""]
    lines += [f"- **{n}, {c['figure']}**: {c['paper']} -- measured: {c['measured']} ({c['verdict']})." for n, c in not_rep]
    lines += ["", f"Second preset `{SECOND_PRESET}` (vsa2gen/params.py): the printed data with the link inertia "
              f"M = {p2.M:g} kg m mm instead of {params_mod.PAPER.M:g}, nothing else changed (see `perturbed`, "
              "its M scan, and `contact-stability`)."]
    for name in ORDER:
        if name not in results:
            continue
        res = results[name]
        lines += ["", f"## {name}: {TITLES[name]}", ""]
        lines += [f"Preset `{res.get('params', {}).get('preset', res.get('params', {}).get('arm', '?'))}`, "
                  f"rate {_f(res.get('rate_hz'))} Hz, precision {res.get('precision')}, runtime "
                  f"{_f(wall.get(name), '.1f')} s. Data: [{name}.json]({name}.json).", "", f"![]({name}.png)", ""]
        lines += _claims(res)
        lines += _acceptance(res.get("metrics", {}))
        lines += _details(name, res)
    for name, err in errors.items():
        lines += ["", f"## {name}: not run", "", f"`{err}`"]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
