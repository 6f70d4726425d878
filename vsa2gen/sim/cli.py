"""`vsa2gen simulate SCENARIO [--rate HZ] [--precision f64|f32] [--out DIR] [--preset NAME] [--quiet]`.

Writes DIR/SCENARIO.json and DIR/SCENARIO.png (SCENARIO-robust.* with --law robust); SCENARIO `all` runs every scenario and writes
DIR/report.md (what `make figures` does). The scenarios come from the registry
(vsa2gen.sim.scenarios), the flags from the fields of vsa2gen.sim.options.Options.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import fields, replace

from . import options, scenarios


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `simulate` subcommand (flags from Options, scenarios from the registry)."""
    p = sub.add_parser("simulate", help="closed-loop simulation of the paper's figures (generated C in the loop)",
                       description="Run one scenario of the closed-loop simulation (plant model (6) in "
                                   "continuous time, generated C + firmware runtime sampled in the loop); writes "
                                   "OUT/SCENARIO.json and OUT/SCENARIO.png. 'all' runs every scenario and writes "
                                   "OUT/report.md.")
    p.add_argument("scenario", choices=[*scenarios.names(), "all"], help="scenario name, or all (also writes report.md)")
    options.add_arguments(p)
    p.set_defaults(run=run)
    plain = p.format_help
    p.format_help = lambda: plain() + scenario_table()  # type: ignore[method-assign]  # built only for --help


def scenario_table() -> str:
    """The --help epilog: every scenario with its title and the options it takes (importing the
    registry loads the simulation stack, so only --help pays for it)."""
    flags = {f.name: f.metadata["flag"] for f in fields(options.Options)}
    lines = ["", "scenarios (options beyond --out and --quiet; any other option is an error):"]
    for sc in scenarios.registry().values():
        lines.append(f"  {sc.name:<18} {sc.title}")
        lines.append(f"  {'':<18} {' '.join(flags[o] for o in sc.options) or '(none)'}")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Run the scenario(s) of parsed arguments; ValueError for an option the scenario does not take."""
    from . import report  # the simulation stack (scipy, matplotlib) loads only when used
    from .scenarios._common import stem

    opts = options.from_arguments(args)
    reg = scenarios.registry() if args.scenario == "all" else {args.scenario: scenarios.get(args.scenario)}
    if args.scenario != "all":
        bad = opts.inapplicable(reg[args.scenario].options)
        if bad:
            ok = " ".join(next(f.metadata["flag"] for f in fields(options.Options) if f.name == o)
                          for o in reg[args.scenario].options)
            raise ValueError(f"option {bad[0]} does not apply to scenario {args.scenario!r} (it takes {ok})")
    results, wall, errors = {}, {}, {}
    t_all = time.perf_counter()
    for name, sc in reg.items():
        t0 = time.perf_counter()
        try:
            results[name] = sc.run(opts)
        except FileNotFoundError as e:  # an optional area (arm2-collision) is missing
            if args.scenario != "all":
                raise
            errors[name] = str(e)
            print(f"vsa2gen simulate {name}: skipped: {e}", file=sys.stderr)
            continue
        wall[name] = time.perf_counter() - t0
        f = opts.out_dir / (stem(opts, name) if "law" in sc.options and getattr(sc.module, "LAW_IN_NAME", True)
                            else name)
        print(f"vsa2gen simulate {name}: {f}.json, {f}.png ({wall[name]:.1f} s)")
    robust: dict[str, dict] = {}
    if args.scenario == "all" and opts.law == "paper":
        # The robust law on the same scenarios, for the report's side-by-side section.
        ropts = replace(opts, law="robust", out_dir=opts.out_dir / "robust")
        for name, sc in reg.items():
            if "law" in sc.options:
                t0 = time.perf_counter()
                robust[name] = sc.run(ropts)
                named = stem(ropts, name) if getattr(sc.module, "LAW_IN_NAME", True) else name
                print(f"vsa2gen simulate {name} --law robust: {ropts.out_dir / named}.json "
                      f"({time.perf_counter() - t0:.1f} s)")
    if args.scenario == "all":
        path = report.write(opts.out_dir, results, wall, time.perf_counter() - t_all, errors, robust)
        print(f"vsa2gen simulate: {path} ({time.perf_counter() - t_all:.1f} s in all)")
    return 0
