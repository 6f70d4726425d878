"""`vsa2gen bench`: run the benchmark and write results/bench.json and results/bench.md."""
from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..paths import repo_root
from .problem import BenchConfig
from .variants import GENERATORS, all_variants

_NUMBERS = {3: "three", 4: "four", 5: "five", 6: "six", 7: "seven"}


def generated_ways() -> str:
    """'generated five ways (vsa2gen, ...)': the bench's generators, counted from the variants."""
    return f"generated {_NUMBERS.get(len(GENERATORS), len(GENERATORS))} ways ({', '.join(GENERATORS.values())})"


def _at_least(low: float, kind: type) -> Any:
    """An argparse type: a number of `kind` >= low (ints) or > low (floats), else a usage error."""
    def parse(text: str) -> Any:
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not (v >= low if kind is int else v > low):
            raise argparse.ArgumentTypeError(f"{text} is invalid: must be {'>=' if kind is int else '>'} {low:g}")
        return v
    return parse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `bench` subcommand to the CLI's subparsers."""
    p = sub.add_parser("bench", help="vsa2gen vs CasADi, SymForce and SymPy: time, instructions, size, calls",
                       description=f"Benchmark the control step (law + observer) {generated_ways()}: host time "
                                   "(medians over rounds), callgrind instructions, Cortex-M4F/M7 instructions under QEMU, code size, "
                                   "libm calls. Writes RESULTS/bench.json and RESULTS/bench.md; needs a source "
                                   "checkout (docs/bench.md).")
    d = BenchConfig()
    p.add_argument("--results", type=Path, default=None, help="output folder (default: the checkout's results/)")
    p.add_argument("--build-dir", type=Path, default=None, help="build folder (default: build/bench)")
    p.add_argument("--cases", type=_at_least(1, int), default=d.n_cases, metavar="N",
                   help=f"host cases, >= 1 (default {d.n_cases})")
    p.add_argument("--arm-cases", type=_at_least(1, int), default=d.n_cases_arm, metavar="N",
                   help=f"Cortex-M cases, >= 1 (default {d.n_cases_arm})")
    p.add_argument("--rounds", type=_at_least(1, int), default=d.rounds, metavar="N",
                   help=f"timing rounds, >= 1 (default {d.rounds})")
    p.add_argument("--target-us", type=_at_least(0.0, float), default=d.target_us, metavar="US",
                   help=f"minimum duration of one timing measurement [us], > 0 (default {d.target_us:g})")
    p.add_argument("--generate-repeats", type=_at_least(1, int), default=d.generate_repeats, metavar="N",
                   help=f"fresh-process runs of each generator, >= 1 (default {d.generate_repeats})")
    p.add_argument("--variants", nargs="*", default=None, metavar="ID",
                   help="variant ids to run, of " + " ".join(v.id for v in all_variants()) + " (default: all)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from .run import run as run_bench

    root = repo_root()
    if root is None:
        raise FileNotFoundError("vsa2gen bench needs a source checkout (bench/ holds the C harness)")
    config = replace(BenchConfig(), n_cases=args.cases, n_cases_arm=args.arm_cases, rounds=args.rounds,
                     target_us=args.target_us, generate_repeats=args.generate_repeats,
                     variants=tuple(args.variants) if args.variants else None)
    run_bench(config, args.build_dir or root / "build" / "bench", args.results or root / "results")
    return 0
