"""`vsa2gen simulate SCENARIO [--rate HZ] [--precision f64|f32] [--out DIR] [--preset NAME]`.

Writes DIR/SCENARIO.json and DIR/SCENARIO.png; SCENARIO `all` runs every scenario and writes
DIR/report.md (what `make figures` does).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import compiled, params as params_mod
from . import SCENARIO_NAMES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="closed-loop simulation of the paper's figures (generated C in the loop)",
                       description="Run one scenario of the closed-loop simulation (plant model (6) in "
                                   "continuous time, generated C + firmware runtime sampled in the loop); writes "
                                   "OUT/SCENARIO.json and OUT/SCENARIO.png. 'all' runs every scenario and writes "
                                   "OUT/report.md.")
    p.add_argument("scenario", choices=[*SCENARIO_NAMES, "all"], help="scenario name, or all (also writes report.md)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="control rate [Hz] (default: the scenario's, 1000 Hz for the 1-dof arm)")
    p.add_argument("--precision", choices=list(compiled.PRECISIONS), default="f64",
                   help="precision of the generated controller (the plant is always double)")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    p.add_argument("--preset", choices=sorted(params_mod.PRESETS), default=None,
                   help="parameter preset (default: the scenario's; perturbed defaults to the second preset)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from . import report  # the simulation stack (scipy, matplotlib) loads only when used
    from .scenarios import SCENARIOS, Context

    ctx = Context(out_dir=args.out, rate_hz=args.rate, precision=args.precision, preset=args.preset,
                  progress=not args.quiet)
    names = list(SCENARIOS) if args.scenario == "all" else [args.scenario]
    results, wall, errors = {}, {}, {}
    t_all = time.perf_counter()
    for name in names:
        t0 = time.perf_counter()
        try:
            results[name] = SCENARIOS[name](ctx)
        except FileNotFoundError as e:  # an optional area (arm2-collision) is missing
            if args.scenario != "all":
                raise
            errors[name] = str(e)
            print(f"vsa2gen simulate {name}: skipped: {e}", file=sys.stderr)
            continue
        wall[name] = time.perf_counter() - t0
        print(f"vsa2gen simulate {name}: {args.out / (name + '.json')}, {args.out / (name + '.png')} "
              f"({wall[name]:.1f} s)")
    if args.scenario == "all":
        path = report.write(args.out, results, wall, time.perf_counter() - t_all, errors)
        print(f"vsa2gen simulate: {path} ({time.perf_counter() - t_all:.1f} s in all)")
    return 0
