"""One draw rerun alone (`vsa2gen campaign --index I`): its full scenario JSON and plot.

The JSON has the layout of every scenario's (vsa2gen.sim.scenarios._common.base): params (the
controller's nominal model), gains, rate, precision, metrics (all of the perturbed scenario's, plus
the campaign's record of the draw: criteria, passed, reason, severity) and run (runtime config,
the drawn plant, x0, sensor, step), plus the draw itself (seed, index, parameters).
"""
from __future__ import annotations

import textwrap
from dataclasses import asdict
from pathlib import Path

from ..sim import plots
from ..sim.design import DESIGN
from ..sim.options import Options
from ..sim.plots import Panel, Series
from ..sim.scenarios._common import base, run_json, write as write_json
from ..sim.scenarios.collision import collision_panels
from ..sim.scenarios.perturbed import PERTURB_R_COLL, perturbed_metrics
from .evaluate import Spec, record, simulate_draw


def name(spec: Spec, index: int) -> str:
    """The file stem of a draw's JSON and PNG."""
    return f"campaign-{spec.law}-draw-{index}"


def write(spec: Spec, index: int, out: Path) -> tuple[dict, Path, Path]:
    """Run draw `index` of `spec` and write OUT/NAME.json and OUT/NAME.png; (JSON dict, both paths)."""
    d, tr, plant, cfg, x0 = simulate_draw(spec, index)
    m = perturbed_metrics(tr, plant, cfg)
    rec = record(index, d, m, spec.nominal)
    stem = name(spec, index)
    ctx = Options(out_dir=out, rate_hz=spec.rate_hz, precision=spec.precision, law=spec.law, progress=False)
    metrics = {**m, **{k: rec[k] for k in ("passed", "criteria", "reason", "severity")}}
    res = base(stem, ctx, spec.nominal_name, spec.nominal, DESIGN.gains_dict(), spec.rate_hz, metrics=metrics, claims=[],
               law=spec.law, draw={"seed": spec.seed, "index": index, "parameters": rec["parameters"]},
               obstacle=asdict(DESIGN.obstacle), r_coll=PERTURB_R_COLL, reference=asdict(DESIGN.ref),
               run=run_json(tr, plant, cfg, x0))
    res = write_json(ctx, stem, res)
    label = f"(law {spec.law}, draw {index})"
    panels = collision_panels(tr, DESIGN.obstacle, cfg, label, ("a", "b", "c", "d"))
    panels.append(Panel(f"e: deflections {label}", "phi [rad]",
                        [Series(tr.t, tr.x[:, 0] - tr.x[:, 2], "phi1"), Series(tr.t, tr.x[:, 1] - tr.x[:, 2], "phi2")],
                        hlines=[(cfg.phi_guard, "guard"), (-cfg.phi_guard, "")]))
    verdict = "passes" if rec["passed"] else "fails: " + rec["reason"]
    title = f"campaign draw {index} (seed {spec.seed}, law {spec.law}, {spec.rate_hz:g} Hz, {spec.precision}) {verdict}"
    png = plots.figure(out / f"{stem}.png", panels, "\n".join(textwrap.wrap(title, 150)), ncols=2)
    return res, out / f"{stem}.json", png
