"""`vsa2gen generate`: derive, emit and write the C sources into generated/.

Without --arm: the 1-dof vsa2.{h,c} and the default arm (arms/arm2.toml -> vsa2_arm2.{h,c}).
With --arm FILE: only that arm's vsa2_<name>.{h,c} (see docs/arm.md).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import codegen
from .arm import codegen as arm_codegen
from .paths import generated_dir, repo_root


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("generate", help="derive symbolically and write generated/*.c,h")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: the checkout's generated/)")
    p.add_argument("--check", action="store_true", help="do not write; exit 1 with a diff if out of date")
    p.add_argument("--arm", type=Path, default=None, metavar="FILE",
                   help="render only the arm described by this TOML file (docs/arm.md)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    out = args.out or generated_dir()
    if args.arm is not None:
        files = arm_codegen.render_file(args.arm, repo_root())
    else:
        files = {**codegen.render(), **arm_codegen.render_file(arm_codegen.arm_file(arm_codegen.DEFAULT_ARM), repo_root())}
    if args.check:
        diffs = codegen.check(files, out)
        for d in diffs:
            sys.stdout.write(d)
        print(f"{out}: {'out of date' if diffs else 'up to date'}")
        return 1 if diffs else 0
    written = codegen.write(files, out)
    dt = time.perf_counter() - t0
    print(f"vsa2gen generate: {len(files)} files in {out} ({len(written)} changed) in {dt:.2f} s")
    return 0
