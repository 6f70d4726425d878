"""`vsa2gen campaign --law paper|robust --draws N [--seed S] [--rate HZ] [--precision f64|f32]
[--scheduler ADDRESS] [--out DIR]`, and `--index I` to rerun one draw.

A campaign writes OUT/campaign-LAW.json and OUT/campaign-LAW.png (and refreshes the campaign
section of OUT/report.md when that report exists). `--index I` runs draw I of the seed in this
process and writes its full scenario JSON and plot, OUT/campaign-LAW-draw-I.{json,png}.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

from .. import compiled, runtime

if TYPE_CHECKING:  # the simulation stack loads only when the command runs
    from .evaluate import Spec


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `campaign` subcommand to the `vsa2gen` parser."""
    p = sub.add_parser("campaign", help="robustness campaign: the perturbed scenario over random plants, on Dask",
                       description="Run the perturbed scenario (obstacle, 5 s, reaction off) over N random plants "
                                   "around the paper preset, the controller keeping the nominal model, on a Dask "
                                   "LocalCluster (or an existing scheduler); writes OUT/campaign-LAW.json and .png. "
                                   "See docs/campaign.md.")
    p.add_argument("--law", required=True, choices=list(runtime.LAWS), help="control law of the runtime "
                   "(paper: (12)+(13); robust: the motor-position cascade of docs/robust.md)")
    p.add_argument("--draws", type=int, metavar="N", help="number of random plants (draws 0 .. N-1)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed, an integer >= 0 (default 0)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="control rate [Hz] (default 1000)")
    p.add_argument("--precision", default="f64", choices=list(compiled.PRECISIONS),
                   help="precision of the generated controller (the plant is always double)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://HOST:PORT "
                   "(default: a LocalCluster with one worker per core)")
    p.add_argument("--scenario", default="perturbed", choices=["perturbed", "commanded", "arm-collision"],
                   help="the draws' setup: perturbed (default), commanded (commanded motion at random limits inside "
                        "the detection rule, no obstacle: false alarms and faults counted separately) or "
                        "arm-collision (an arm, --arm/--urdf, over random obstacle placements; --engine)")
    p.add_argument("--plant", default="draws", choices=["draws", "nominal", "perturbed"],
                   help="the commanded scenario's plant: draws (default: random plants around the preset, the "
                        "perturbed scenario's detection), nominal (the controller's model, the default detection) or "
                        "perturbed (the Figs. 15-17 perturbation, the perturbed scenario's detection)")
    p.add_argument("--start", type=int, default=0, metavar="S", help="run draws S .. N-1 of --draws N only (a piece "
                   "of a campaign; default 0); the JSON and plot names end in -S-(N-1)")
    p.add_argument("--arm", type=Path, default=None, metavar="FILE.toml",
                   help="arm-collision: the arm description (default arms/arm2.toml)")
    p.add_argument("--urdf", type=Path, default=None, metavar="FILE.urdf", help="arm-collision: a URDF arm, in place of --arm")
    p.add_argument("--vsa", type=Path, default=None, metavar="FILE.toml", help="arm-collision: the --urdf arm's VSA table")
    p.add_argument("--engine", default="mujoco", choices=["mujoco", "builtin"],
                   help="arm-collision: the plant, mujoco (default) or builtin (planar 2-link only)")
    p.add_argument("--out", type=Path, default=Path("results"), metavar="DIR", help="output folder (default: results)")
    p.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                   help="the nominal device (the controller's model, which the draws scale) from a parameter file "
                        "such as vsa2gen identify writes (default: the paper preset)")
    p.add_argument("--index", type=int, metavar="I", help="rerun draw I of the seed alone (no Dask) and write its "
                   "full scenario JSON and plot")
    p.set_defaults(run=run)


class Bar:
    """One-line progress on a terminal: draws done and the running pass fraction (silent elsewhere)."""

    def __init__(self, label: str, stream: TextIO | None = None):
        # sys.stderr looked up now, not at import (a default argument would keep a closed capture).
        self.label, self.stream, self.t0 = label, stream or sys.stderr, time.perf_counter()
        self.on = self.stream.isatty()

    def __call__(self, done: int, total: int, passed: int) -> None:
        if not self.on:
            return
        w = 30
        fill = int(w * done / total)
        self.stream.write(f"\r  {self.label} [{'#' * fill}{'.' * (w - fill)}] {done}/{total} draws, "
                          f"pass fraction {passed / done if done else math.nan:.3f} ({time.perf_counter() - self.t0:.0f} s)")
        self.stream.flush()

    def close(self) -> None:
        """End the line (on a terminal)."""
        if self.on:
            self.stream.write("\n")


def run(args: argparse.Namespace) -> int:
    """`vsa2gen campaign`: a campaign, or one draw with --index; the exit code (130 on Ctrl-C).
    ValueError naming a bad argument."""
    from . import evaluate

    from ..params import load

    if args.scenario == "arm-collision":
        return _arm(args)
    if any(v is not None for v in (args.arm, args.urdf, args.vsa)) or args.engine != "mujoco":
        raise ValueError("--arm, --urdf, --vsa and --engine apply to --scenario arm-collision only")

    nominal = {} if args.params is None else {"nominal": load(args.params), "nominal_name": str(args.params)}
    spec = evaluate.Spec(law=args.law, rate_hz=args.rate if args.rate is not None else evaluate.DESIGN.rate_hz,
                         precision=args.precision, seed=args.seed, scenario=args.scenario, plant=args.plant,
                         **nominal)
    if args.index is not None:
        if args.draws is not None and not 0 <= args.index < args.draws:
            raise ValueError(f"index {args.index} is invalid: must be in [0, {args.draws - 1}] for --draws {args.draws}")
        return _one(spec, args.index, args.out)
    if args.draws is None:
        raise ValueError("--draws N is required (or --index I to rerun one draw)")
    if isinstance(args.start, bool) or not 0 <= args.start < args.draws:
        raise ValueError(f"start {args.start} is invalid: must be in [0, {args.draws - 1}] for --draws {args.draws}")
    return _campaign(spec, args.draws, args.scheduler, args.out, args.start)


def stem(spec: Spec) -> str:
    """The name of a campaign's files: campaign-LAW, campaign-commanded-LAW (random plants) or
    campaign-commanded-PLANT-LAW (a fixed plant)."""
    if spec.scenario != "commanded":
        return f"campaign-{spec.law}"
    return f"campaign-commanded-{spec.law}" if spec.plant == "draws" else f"campaign-commanded-{spec.plant}-{spec.law}"


def _arm(args: argparse.Namespace) -> int:
    """The arm-collision campaign (campaign.arm_collision), or its draw --index."""
    from . import arm_collision as ac
    from . import execute

    if args.params is not None or args.precision != "f64":
        raise ValueError("--params and --precision do not apply to --scenario arm-collision (the arm file is the "
                         "model; the controller runs in double)")
    spec = ac.ArmSpec(law=args.law, engine=args.engine, arm_file=None if args.arm is None else str(args.arm),
                      urdf_file=None if args.urdf is None else str(args.urdf),
                      vsa_file=None if args.vsa is None else str(args.vsa),
                      rate_hz=args.rate if args.rate is not None else 1000.0, seed=args.seed)
    name = f"campaign-arm-collision-{spec.arm().name}-{spec.law}"
    args.out.mkdir(parents=True, exist_ok=True)
    if args.index is not None:
        rec = ac.evaluate(spec, args.index)
        path = args.out / f"{name}-draw-{args.index}.json"
        path.write_text(json.dumps({"seed": spec.seed, **rec}, indent=1) + "\n")
        print(f"vsa2gen campaign: arm-collision, draw {args.index} {'passes' if rec['passed'] else 'fails: ' + rec['reason']}: "
              f"{path}")
        return 0
    if args.draws is None:
        raise ValueError("--draws N is required (or --index I to rerun one draw)")
    bar = Bar(f"campaign arm-collision {spec.law}")
    try:
        outcome = execute.run(spec, args.draws, args.scheduler, progress=bar)  # type: ignore[arg-type]
    except (execute.Cancelled, KeyboardInterrupt) as e:
        bar.close()
        print(f"vsa2gen campaign: {e if isinstance(e, execute.Cancelled) else 'cancelled'}; nothing written",
              file=sys.stderr)
        return 130
    bar.close()
    res = ac.summarise(spec, outcome)
    path = args.out / f"{name}.json"
    path.write_text(json.dumps(res, indent=1) + "\n")
    png = ac.figure(args.out / f"{name}.png", res)
    print(f"vsa2gen campaign: arm-collision, {res['arm']}, law {spec.law}, engine {spec.engine}, {res['draws']} "
          f"placements, pass fraction {res['pass_fraction']:.4f} ({len(res['failures'])} failures), "
          f"{res['wall_s']:.1f} s on {res['workers']} workers: {path}, {png}")
    return 0


def _campaign(spec: Spec, draws: int, scheduler: str | None, out: Path, start: int = 0) -> int:
    from . import execute, plot, report, summary

    bar = Bar(f"campaign {spec.law}")
    try:
        outcome = execute.run(spec, draws, scheduler, progress=bar, start=start)
    except (execute.Cancelled, KeyboardInterrupt) as e:
        bar.close()
        print(f"vsa2gen campaign: {e if isinstance(e, execute.Cancelled) else 'cancelled'}; nothing written",
              file=sys.stderr)
        return 130
    bar.close()
    commanded = spec.scenario == "commanded"
    if commanded:
        from . import commanded as cmd
        res = cmd.summarise(spec, outcome)
    else:
        res = summary.summarise(spec, outcome)
    out.mkdir(parents=True, exist_ok=True)
    name = stem(spec) + (f"-{start}-{draws - 1}" if start else "")
    path = out / f"{name}.json"
    path.write_text(json.dumps(res, indent=1) + "\n")
    png = plot.figure(out / f"{name}.png", res)
    rep = None if commanded or start else report.update(out)
    extra = f", {res['false_alarms']} false alarms, {res['faults']} faults" if commanded else ""
    print(f"vsa2gen campaign: {spec.scenario}, law {spec.law}, {res['draws']} draws, pass fraction "
          f"{res['pass_fraction']:.4f} ({len(res['failures'])} failures{extra}), {res['wall_s']:.1f} s on "
          f"{res['workers']} workers: {path}, {png}" + (f", {rep}" if rep else ""))
    return 0


def _one(spec: Spec, index: int, out: Path) -> int:
    from . import draw_report

    if spec.scenario == "commanded":
        from . import commanded
        rec = commanded.evaluate(spec, index)
        out.mkdir(parents=True, exist_ok=True)
        path = out / f"{stem(spec)}-draw-{index}.json"
        path.write_text(json.dumps({"seed": spec.seed, **rec}, indent=1, default=float) + "\n")
        verdict = "passes" if rec["passed"] else f"fails: {rec['reason']}"
        print(f"vsa2gen campaign: commanded, plant {spec.plant}, law {spec.law}, seed {spec.seed}, draw {index} {verdict}: {path}")
        return 0
    res, json_path, png = draw_report.write(spec, index, out)
    verdict = "passes" if res["metrics"]["passed"] else f"fails: {res['metrics']['reason']}"
    print(f"vsa2gen campaign: law {spec.law}, seed {spec.seed}, draw {index} {verdict}: {json_path}, {png}")
    return 0
