"""Command line: `vsa2gen SUBCOMMAND ...` (also `python -m vsa2gen`).

Each subcommand registers itself through a `register(subparsers)` function; adding a command is
one entry in _COMMAND_MODULES. `generate` lives here (cli/generate.py: it drives `render` and
`arm.render`); `simulate`, `bench` and `campaign` live in their areas (sim/cli.py, bench/cli.py,
campaign/cli.py).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from .. import __version__

_COMMAND_MODULES = (
    "vsa2gen.cli.generate",
    "vsa2gen.bench.cli",
    "vsa2gen.sim.cli",
    "vsa2gen.campaign.cli",
    "vsa2gen.ident.cli",
)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="vsa2gen", description=__doc__.splitlines()[0])
    # The same version as VSA2_VERSION in generated/vsa2.h and the package metadata.
    ap.add_argument("--version", action="version", version=f"vsa2gen {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    for name in _COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (ValueError, KeyError, FileNotFoundError) as e:  # user errors: one clear line, no traceback
        print(f"vsa2gen {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
