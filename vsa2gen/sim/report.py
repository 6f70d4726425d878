"""results/report.md: each figure next to the paper's claim and the number measured in this run.

Everything printed comes from the scenario JSON dicts of the same `vsa2gen simulate all`
run (passed in, not re-read from disk), so the report cannot mix runs; the one exception is the
campaign section, read from the campaign-LAW.json files of the folder when present (`make campaign`
refreshes it there too).
"""
from __future__ import annotations

import datetime as _dt
import platform
from pathlib import Path

from .. import params as params_mod
from ..campaign import report as campaign_report
from . import scenarios
from .design import DESIGN, SECOND_PRESET
from .markdown import cell as _cell, fmt as _f, table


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


def _metric(res: dict, path: str):
    v = res.get("metrics", {})
    for part in path.split("/"):
        if isinstance(v, list):
            v = v[int(part)] if part.isdigit() and int(part) < len(v) else None
        elif isinstance(v, dict):
            v = v.get(part)
        if v is None:
            return None
    return v


def _laws(reg: dict, results: dict[str, dict], robust: dict[str, dict]) -> list[str]:
    """The paper's law and the robust law (docs/robust.md) side by side on the same scenarios."""
    lines = ["", "## The paper's law and the robust law side by side", "",
             "Every scenario that takes `--law` ran twice in this run: with the paper's law (12)+(13)/(17) "
             "(the sections above) and with the robust law, a motor-position cascade through the inverted static "
             "map (`vsa2gen/robust.py`, docs/robust.md), with the runtime's defaults for its gains. The robust "
             "runs' files are in [robust/](robust/). The contact sweep below compares both laws in one scenario.", ""]
    for name, rres in robust.items():
        rows = [(label, _metric(results.get(name, {}), path), _metric(rres, path)) for label, path in reg[name].compare]
        named = f"{name}-robust" if getattr(reg[name].module, "LAW_IN_NAME", True) else name
        lines += [f"### {name}", "", f"![robust law](robust/{named}.png)", ""]
        lines += table(["metric", "paper's law", "robust law"], rows)
        lines += [""] + [f"- robust law, {c['figure']}: {_cell(c['measured'])} (**{_cell(c['verdict'])}**)"
                         for c in rres.get("claims", [])] + [""]
    return lines


def write(out_dir: Path, results: dict[str, dict], wall: dict[str, float], total_s: float,
          errors: dict[str, str], robust: dict[str, dict] | None = None) -> Path:
    """Write out_dir/report.md from this run's result dicts (robust: the law-taking scenarios
    rerun with the robust law, by name)."""
    reg = scenarios.registry()
    order = list(reg)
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
    for name in order:
        if name in results:
            for c in results[name].get("claims", []) or [{"figure": "", "verdict": "see section"}]:
                lines.append(f"| {name} | {_cell(c['figure'])} | {_cell(c['verdict'])} | {_f(wall.get(name), '.1f')} |")
        elif name in errors:
            lines.append(f"| {name} | | not run: {_cell(errors[name])} | |")
    not_rep = [(n, c) for n in order if n in results for c in results[n].get("claims", [])
               if "NOT" in c["verdict"] or c["verdict"].startswith("partly") or n == "contact-stability"]
    lines += ["", "## What the printed data do not reproduce", ""]
    lines += [f"- **{n}, {c['figure']}**: {c['paper']} -- measured: {c['measured']} ({c['verdict']})." for n, c in not_rep]
    lines += ["", f"Second preset `{SECOND_PRESET}` (vsa2gen/params.py): the printed data with the link inertia "
              f"M = {p2.M:g} kg m mm instead of {params_mod.PAPER.M:g}, nothing else changed (see `perturbed`, "
              "its M scan, and `contact-stability`)."]
    for name in order:
        if name not in results:
            continue
        res = results[name]
        lines += ["", f"## {name}: {reg[name].title}", ""]
        lines += [f"Preset `{res.get('params', {}).get('preset', res.get('params', {}).get('arm', '?'))}`, "
                  f"rate {_f(res.get('rate_hz'))} Hz, precision {res.get('precision')}, runtime "
                  f"{_f(wall.get(name), '.1f')} s. Data: [{name}.json]({name}.json).", "", f"![]({name}.png)", ""]
        lines += _claims(res)
        lines += _acceptance(res.get("metrics", {}))
        lines += reg[name].details(res)
    if robust:
        lines += _laws(reg, results, robust)
    for name, err in errors.items():
        lines += ["", f"## {name}: not run", "", f"`{err}`"]
    campaigns = campaign_report.section(out_dir)  # from the campaign JSONs there (`make campaign`), if any
    lines += [""] + campaigns if campaigns else []
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
