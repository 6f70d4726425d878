"""`vsa2gen generate`: derive, emit and write the C sources.

Without --arm/--urdf: the 1-dof vsa2.{h,c} and the default arm (arms/arm2.toml -> vsa2_arm2.{h,c}).
With --arm FILE (TOML) or --urdf FILE [--vsa TABLE]: only that arm's vsa2_<name>.{h,c} (docs/arm.md).
Output: --out DIR, else the checkout's generated/ in a source checkout, else ./generated (an
installed package is never written into).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import render
from ..arm import render as arm_render
from ..geometry import ACTIVE, GEOMETRIES, geometry
from ..paths import repo_root


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `generate` subcommand to the CLI's subparsers."""
    p = sub.add_parser(
        "generate", help="derive symbolically and write the C sources (generated/*.{h,c})",
        description="Derive the VSA-II controller symbolically (CasADi), emit float-clean C99 and write it. "
                    "Without --arm/--urdf: the 1-dof vsa2.{h,c} and the default 2-link arm vsa2_arm2.{h,c}. "
                    "With --arm or --urdf: only that arm's vsa2_<name>.{h,c} (docs/arm.md). Defaults a "
                    "description relies on are printed on stderr.")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output folder (default: generated/ of the source checkout; outside a checkout "
                        "./generated, never the installed package)")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 with a unified diff if the files in the output folder are out of date")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--arm", type=Path, default=None, metavar="FILE",
                     help="render only the arm described by this TOML file (1 to 6 links, kind planar or dh)")
    src.add_argument("--urdf", type=Path, default=None, metavar="FILE",
                     help="render only the arm of this URDF file: a serial chain of 1 to 6 revolute joints, "
                          "a VSA-II at each")
    p.add_argument("--geometry", choices=sorted(GEOMETRIES), default=ACTIVE.name,
                   help=f"transmission geometry of the 1-dof device (default: {ACTIVE.name}); "
                        "the arms use the VSA-II four-bar")
    p.add_argument("--params", type=Path, default=None, metavar="FILE.toml",
                   help="1-dof only: the default parameters baked into the C (VSA2_PARAMS_DEFAULT, which the "
                        "examples use, and vsa2_runtime_config_default) from a parameter file such as vsa2gen "
                        "identify writes (default: the paper preset)")
    p.add_argument("--vsa", type=Path, default=None, metavar="TABLE",
                   help="with --urdf: TOML table of the VSA-II parameters (name, gravity, [vsa], [joint.NAME]; "
                        "default: the paper's VSA-II at every joint)")
    p.add_argument("--laws", default=None, metavar="LAWS",
                   help="with --arm/--urdf: the control laws to generate, comma-separated: robust, paper "
                        "(default: robust from 3 joints, robust,paper below; docs/arm.md)")
    p.set_defaults(run=run)


def output_dir(out: Path | None) -> Path:
    """Where to write: `out`, else generated/ of the source checkout, else ./generated."""
    if out is not None:
        return out
    root = repo_root()
    return root / "generated" if root is not None else Path("generated")


def run(args: argparse.Namespace) -> int:
    """Render and write (or --check) the sources; returns the exit code."""
    if args.vsa is not None and args.urdf is None:
        raise ValueError("--vsa applies only with --urdf FILE")
    if args.params is not None and (args.arm is not None or args.urdf is not None):
        raise ValueError("--params applies only to the 1-dof device (without --arm/--urdf)")
    if args.geometry != ACTIVE.name and (args.arm is not None or args.urdf is not None):
        raise ValueError("--geometry applies only to the 1-dof device (without --arm/--urdf)")
    if args.laws is not None and args.arm is None and args.urdf is None:
        raise ValueError("--laws applies only with --arm FILE or --urdf FILE")
    laws = None if args.laws is None else tuple(w.strip() for w in args.laws.split(","))
    t0 = time.perf_counter()
    out = output_dir(args.out)
    notes: list[str] = []
    if args.arm is not None:
        files = arm_render.render_file(args.arm, repo_root(), notes, laws)
    elif args.urdf is not None:
        from ..arm import urdf  # yourdfpy loads only when a URDF is given

        arm = urdf.load(args.urdf, args.vsa, notes)
        files = arm_render.render(arm, source=str(args.urdf) + (f" with {args.vsa}" if args.vsa else ""), laws=laws)
    else:
        from ..params import load

        extra = {} if args.params is None else {"params": load(args.params), "params_source": str(args.params)}
        files = {**render.render(geometry(args.geometry), **extra),
                 **arm_render.render_file(arm_render.arm_file(arm_render.DEFAULT_ARM), repo_root(), notes)}
    for note in notes:
        print(f"vsa2gen generate: {note}", file=sys.stderr)
    if args.check:
        diffs = render.check(files, out)
        for d in diffs:
            sys.stdout.write(d)
        print(f"{out}: {'out of date' if diffs else 'up to date'}")
        return 1 if diffs else 0
    written = render.write(files, out)
    dt = time.perf_counter() - t0
    print(f"vsa2gen generate: {len(files)} files in {out} ({len(written)} changed) in {dt:.2f} s")
    return 0
