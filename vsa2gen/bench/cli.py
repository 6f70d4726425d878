"""`vsa2gen bench`: run the benchmark and write results/bench.json and results/bench.md."""
from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from ..paths import repo_root
from .problem import BenchConfig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="vsa2gen vs CasADi CodeGenerator vs SymPy: time, instructions, size, calls")
    d = BenchConfig()
    p.add_argument("--results", type=Path, default=None, help="output folder (default: the checkout's results/)")
    p.add_argument("--build-dir", type=Path, default=None, help="build folder (default: build/bench)")
    p.add_argument("--cases", type=int, default=d.n_cases, help=f"host cases (default {d.n_cases})")
    p.add_argument("--arm-cases", type=int, default=d.n_cases_arm, help=f"Cortex-M cases (default {d.n_cases_arm})")
    p.add_argument("--rounds", type=int, default=d.rounds, help=f"timing rounds (default {d.rounds})")
    p.add_argument("--target-us", type=float, default=d.target_us,
                   help=f"minimum duration of one timing measurement in us (default {d.target_us:g})")
    p.add_argument("--generate-repeats", type=int, default=d.generate_repeats,
                   help=f"fresh-process runs of each generator (default {d.generate_repeats})")
    p.add_argument("--variants", nargs="*", default=None, help="variant ids to run (default: all)")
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
