"""Peer implementation: CasADi's own CodeGenerator applied to vsa2gen's kernels.

The same CasADi Functions vsa2gen emits (`derive.kernels()`: "track", and "momentum" for the
observer), generated with CasADi's defaults as a CasADi user would: a header, and for single
precision the documented option casadi_real=float (CasADi has no float math option, so its
float code calls the double libm functions). The harness glue (bench/peer_glue.h) adds the
same 2x2 solve and observer update for every peer.

    python -m vsa2gen.bench.casadi_peer --precision f32 --out DIR   (writes casadi_f32.c/.h)
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

import casadi as ca

from .. import derive

_REAL = {"f64": "double", "f32": "float"}
KERNELS = ("track", "momentum")


def kernel_functions() -> dict[str, ca.Function]:
    """The bench's kernels by name, from vsa2gen's derivation."""
    ks = {k.name: k.function for k in derive.kernels()}
    missing = [n for n in KERNELS if n not in ks]
    if missing:
        raise KeyError(f"derive.kernels() has no kernel {', '.join(missing)}")
    return {n: ks[n] for n in KERNELS}


def generate(precision: str, outdir: Path) -> list[Path]:
    """Write casadi_<precision>.c/.h with the track and momentum Functions into outdir."""
    if precision not in _REAL:
        raise ValueError(f"precision={precision!r} is invalid: must be one of {', '.join(_REAL)}")
    outdir.mkdir(parents=True, exist_ok=True)
    opts = {"with_header": True}
    if precision == "f32":
        opts["casadi_real"] = "float"
    cg = ca.CodeGenerator(f"casadi_{precision}.c", opts)
    for f in kernel_functions().values():
        cg.add(f)
    cg.generate(str(outdir) + "/")
    return [outdir / f"casadi_{precision}.c", outdir / f"casadi_{precision}.h"]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="CasADi CodeGenerator peer of vsa2gen's kernels (bench)")
    ap.add_argument("--precision", choices=sorted(_REAL), required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    for p in generate(args.precision, args.out):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
