"""Quick profile of one law on the firmware targets: `make firmware-profile` (LAW=robust by default).

Replays the recorded trajectory of one law (fwtools.LAWS) under QEMU on each target with the
counting plugin and prints the instructions per free-motion vsa2_step (mean, max), the stack, the
flat per-function profile, and the largest torque difference to the host build's replay of the same
input (0 = bit for bit). It reuses the inputs `make firmware` recorded: the loop for measuring a
change of the law's code, a few seconds per target against a minute for the whole report, whose
figures (report.json) it reproduces on the same inputs. Not a replacement for the report.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fwtools  # noqa: E402
import report  # noqa: E402

from vsa2gen.linknames import link_name  # noqa: E402


def profile_target(build: Path, name: str, law: str, work: Path, top: int) -> list[str]:
    """The profile lines of target `name` for `law`'s recorded replay."""
    t = fwtools.TARGETS[name]
    elf = build / name / "replay.elf"
    funcs = fwtools.functions(elf)
    below = report.reachable(report.call_graph(elf), link_name("vsa2_step", t.precision))
    inp = build / f"replay{fwtools.LAWS[law]}_in_{t.precision}.bin"
    res, per_step, prof, _ = report.replay_counts(t, elf, inp, work, f"{name}_{law}", funcs, below)
    c = report.step_counts(res, per_step)
    host_out = work / f"host_{name}.out"
    fwtools._run([build / "host" / f"replay_{t.precision}", inp, host_out])
    diff = float(np.abs(res["tau"] - fwtools.read_output(host_out)["tau"]).max())
    lines = [f"{name} {law}: free {c['instructions_per_step_free']:.1f} (max {c['instructions_per_step_free_max']}), "
             f"reaction {c['instructions_per_step_reaction']:.1f} (max {c['instructions_per_step_reaction_max']}), "
             f"stack {int(res['max_stack_bytes'])} B, max |tau - host| {diff:.3g}"]
    free = np.flatnonzero(res["mode_before"] == fwtools.MODE_TRACK)
    worst = free[np.argsort(-per_step[free], kind="stable")[:5]]
    vals, cnts = np.unique(per_step[free], return_counts=True)
    lines.append(f"  {free.size} free steps; most frequent counts: " + ", ".join(
        f"{v} x{n}" for v, n in sorted(zip(vals, cnts), key=lambda vc: -vc[1])[:4]))
    lines.append("  largest free steps: " + ", ".join(f"step {k}: {per_step[k]}" for k in worst))
    lines += [f"  {v:8.1f}  {f}" for f, v in list(prof["free"].items())[:top]]
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", type=Path, default=fwtools.BUILD)
    ap.add_argument("--law", choices=sorted(fwtools.LAWS), default="robust")
    ap.add_argument("--targets", nargs="+", choices=sorted(fwtools.TARGETS), default=sorted(fwtools.TARGETS))
    ap.add_argument("--top", type=int, default=14, help="functions of the free-motion profile to print")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="vsa2prof.") as tmp:
        for name in args.targets:
            print("\n".join(profile_target(args.build_dir, name, args.law, Path(tmp), args.top)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
