"""Peer implementation: CasADi's own CodeGenerator applied to vsa2gen's kernels.

The same CasADi Functions vsa2gen emits (`derive.kernels()`: "track", and "momentum" for the
observer), generated with CasADi's defaults as a CasADi user would: a header, and for single
precision the documented option casadi_real=float (CasADi has no float math option, so its
float code calls the double libm functions). The harness glue (bench/peer_glue.h) adds the
same 2x2 solve and observer update for every peer.

The "casadi_fclean" flavour is that output made float-clean the way a user who knows CasADi
does it (float_clean()): every libm call to its f-suffixed name, every floating literal
f-suffixed. In double it is the plain output.

    python -m vsa2gen.bench.casadi_peer --precision f32 --out DIR   (writes casadi_f32.c/.h)
    python -m vsa2gen.bench.casadi_peer --precision f32 --float-clean --out DIR  (casadi_fclean_f32.c/.h)
"""
from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Sequence

import casadi as ca

from .. import derive
from ..emit import MATH_FUNCTIONS

_REAL = {"f64": "double", "f32": "float"}
KERNELS = ("track", "momentum")


def kernel_functions() -> dict[str, ca.Function]:
    """The bench's kernels by name, from vsa2gen's derivation."""
    ks = {k.name: k.function for k in derive.kernels()}
    missing = [n for n in KERNELS if n not in ks]
    if missing:
        raise KeyError(f"derive.kernels() has no kernel {', '.join(missing)}")
    return {n: ks[n] for n in KERNELS}


# A floating literal as CasADi prints it (`2.`, `1.5000000000000000e-01`), not part of a name
# or of another number.
_FLOAT_LITERAL = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
_LIBM_CALL = re.compile(r"\b(" + "|".join(MATH_FUNCTIONS) + r")\(")


def float_clean(code: str) -> str:
    """CasADi's float output made float-clean: sin( -> sinf(, 2. -> 2.f (code lines only)."""
    out = []
    for line in code.splitlines(keepends=True):
        if line.lstrip().startswith(("/*", "*", "#", "//")):
            out.append(line)
            continue
        out.append(_LIBM_CALL.sub(r"\1f(", _FLOAT_LITERAL.sub(r"\1f", line)))
    return "".join(out)


def stem(precision: str, clean: bool = False) -> str:
    return f"casadi_fclean_{precision}" if clean else f"casadi_{precision}"


def generate(precision: str, outdir: Path, clean: bool = False) -> list[Path]:
    """Write <stem>.c/.h with the track and momentum Functions into outdir; clean: the
    float-clean flavour (only changes f32)."""
    if precision not in _REAL:
        raise ValueError(f"precision={precision!r} is invalid: must be one of {', '.join(_REAL)}")
    outdir.mkdir(parents=True, exist_ok=True)
    opts = {"with_header": True}
    if precision == "f32":
        opts["casadi_real"] = "float"
    name = stem(precision, clean)
    cg = ca.CodeGenerator(f"{name}.c", opts)
    for f in kernel_functions().values():
        cg.add(f)
    cg.generate(str(outdir) + "/")
    src = outdir / f"{name}.c"
    if clean and precision == "f32":
        src.write_text(float_clean(src.read_text()))
    return [src, outdir / f"{name}.h"]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="CasADi CodeGenerator peer of vsa2gen's kernels (bench)")
    ap.add_argument("--precision", choices=sorted(_REAL), required=True)
    ap.add_argument("--float-clean", action="store_true", help="f-suffixed libm calls and literals (casadi_fclean)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    for p in generate(args.precision, args.out, args.float_clean):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
