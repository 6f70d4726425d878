"""Generation time and operation counts against the number of joints N (docs/arm.md).

    python -m vsa2gen.arm.perf [NMAX]     (make arm-perf)

Planar chains of N links (arm2's two links repeated) and the 3-dof DH arm of arms/arm3.toml.
Times are wall-clock on the machine at hand: derivation (CasADi SX Functions), emission (C
text of every kernel) and the full render of the .h/.c pair.
"""
from __future__ import annotations

import sys
import time

from .. import render as core
from ..emit import CodegenConfig
from . import derive, description, render


def planar(n: int) -> description.Arm:
    base = description.load(render.arm_file("arm2"))
    return base.replace(name=f"planar{n}", links=tuple(base.links[j % 2] for j in range(n)))


def measure(arm: description.Arm) -> dict[str, float]:
    t0 = time.perf_counter()
    ks = derive.kernels(arm)
    t1 = time.perf_counter()
    em = core.emit_kernels([k for k in ks if k.emit], CodegenConfig("vsa2"))
    t2 = time.perf_counter()
    files = render.render(arm)
    t3 = time.perf_counter()
    ops = {k.name: k.emitted.n_ops for k in em}
    return {"derive_s": t1 - t0, "emit_s": t2 - t1, "render_s": t3 - t2, "lines": files[f"{arm.prefix}.c"].count("\n"),
            **{f"ops_{k}": v for k, v in ops.items()},
            "transcendental_outputs": next(k.emitted.transcendental_calls for k in em if k.name == "outputs")}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    nmax = int(args[0]) if args else 4
    rows = [(f"planar N={n}", measure(planar(n))) for n in range(1, nmax + 1)]
    rows.append(("dh N=3 (arm3)", measure(description.load(render.arm_file("arm3")))))
    cols = ("ops_outputs", "ops_track", "ops_rigid", "ops_momentum", "transcendental_outputs",
            "lines", "derive_s", "emit_s", "render_s")
    print("| arm | " + " | ".join(c.replace("ops_", "") + (" ops" if c.startswith("ops_") else "") for c in cols) + " |")
    print("|" + "---|" * (len(cols) + 1))
    for name, r in rows:
        print(f"| {name} | " + " | ".join(f"{r[c]:.2f}" if c.endswith("_s") else f"{int(r[c])}" for c in cols) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
