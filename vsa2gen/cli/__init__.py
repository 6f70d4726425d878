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
    # Not required for argparse: main() names the commands itself ("required: command" names none).
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return ap


def _subparsers(ap: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; usage errors exit 2 with the usage of the command they belong to, user errors
    (bad values, unreadable input files) return 2 with one line naming the file or option."""
    ap = parser()
    args, extra = ap.parse_known_args(argv)
    commands = _subparsers(ap)
    if args.command is None:
        what = f"unrecognized arguments: {' '.join(extra)}; " if extra else ""
        ap.error(f"{what}a command is required: {', '.join(commands)}")
    if extra:  # unknown options of a subcommand: its usage, not the top-level one
        commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return int(args.run(args) or 0)
    except OSError as e:  # an input or output file: its name and the system's reason
        where = f"{e.filename}: " if e.filename else ""
        print(f"vsa2gen {args.command}: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except (ValueError, KeyError) as e:  # user errors: one clear line, no traceback
        print(f"vsa2gen {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
