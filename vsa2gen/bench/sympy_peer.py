"""Peer implementation: the 1-dof law derived with SymPy and printed by SymPy's C99 printer.

Independent of vsa2gen's CasADi derivation (it shares only the parameter order of the C
struct): from model (6) and geometry (1) it forms beta, T = k beta beta' (2), sigma = T' (3),
the Lie derivatives of q (to the 4th) and of the device stiffness sigma = 2(sigma(phi1) +
sigma(phi2)) (to the 2nd) along the model, b and A of (10), the law (13), the 2x2 solve
tau = A^-1 (v - b) (SymPy's LUsolve), the domain margins 1 - ((R/L) sin(phi_i/2))^2 and the
observer terms p_sum (14) and h = D_q dq + D(dtheta1 + dtheta2) + mgd sin q. Everything is
printed as one C function after one `sympy.cse` over all outputs: what a SymPy user does,
without SymPy's optional rewriting passes. float32 uses the printer's type alias, which
f-suffixes every literal and math function.

    python -m vsa2gen.bench.sympy_peer --precision f32 --out DIR   (writes sympy_f32.c/.h)
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter

from .toolchain import write_sources

# Input arrays of the generated function, in order, with their sizes (see bench/variant_impl.h).
INPUTS: tuple[tuple[str, int], ...] = (("p", 8), ("kq", 4), ("ks", 2), ("x", 6), ("qd", 5), ("sd", 3))
OUTPUTS: tuple[tuple[str, int], ...] = (("A", 4), ("tau", 2), ("margin", 2), ("ph", 2))
_TYPES = {"f64": ("double", float64), "f32": ("float", float32)}


@dataclass(frozen=True)
class Law:
    """SymPy expressions of the outputs, over Symbols named like C array elements (`x[2]`)."""

    inputs: dict[str, list[sp.Symbol]]
    outputs: dict[str, list[sp.Expr]]


def _vec(name: str, n: int) -> list[sp.Symbol]:
    return [sp.Symbol(f"{name}[{i}]", real=True) for i in range(n)]


def derive() -> Law:
    """Model (6) -> law (12)+(13), observer terms and margins, all by SymPy."""
    ins = {name: _vec(name, n) for name, n in INPUTS}
    rl, k1, k2, B, D, M, Dq, mgd = ins["p"]
    th1, th2, q, dth1, dth2, dq = ins["x"]
    kq, ks, qd, sd = ins["kq"], ins["ks"], ins["qd"], ins["sd"]
    tau = sp.symbols("tau1 tau2", real=True)

    phi = sp.Symbol("phi", real=True)
    beta = sp.asin(rl * sp.sin(phi / 2)) - phi / 2          # (1)
    k = sp.Symbol("k", real=True)                            # k1 or k2: the side's spring
    T = k * beta * sp.diff(beta, phi)                        # (2)
    sigma = sp.diff(T, phi)                                  # (3)
    phi1, phi2 = th1 - q, th2 - q
    T1, T2 = T.subs({phi: phi1, k: k1}), T.subs({phi: phi2, k: k2})
    state = (th1, th2, q, dth1, dth2, dq)
    f = (dth1, dth2, dq,                                     # (6), tau_K = 0
         (tau[0] - D * dth1 - 2 * T1) / B,
         (tau[1] - D * dth2 - 2 * T2) / B,
         (2 * (T1 + T2) - Dq * dq - mgd * sp.sin(q)) / M)

    def lie(e: sp.Expr) -> sp.Expr:
        return sum((sp.diff(e, s) * fs for s, fs in zip(state, f)), sp.Integer(0))

    ddq = f[5]
    d3q = lie(ddq)
    d4q = lie(d3q)
    stiffness = 2 * (sigma.subs({phi: phi1, k: k1}) + sigma.subs({phi: phi2, k: k2}))
    dstiffness = lie(stiffness)
    top = sp.Matrix([d4q, lie(dstiffness)])                 # (10): b + A tau
    A = top.jacobian(tau)
    b = top.subs({tau[0]: 0, tau[1]: 0})
    v = sp.Matrix([                                          # (13)
        qd[4] + kq[3] * (qd[3] - d3q) + kq[2] * (qd[2] - ddq) + kq[1] * (qd[1] - dq) + kq[0] * (qd[0] - q),
        sd[2] + ks[1] * (sd[1] - dstiffness) + ks[0] * (sd[0] - stiffness),
    ])
    tau_law = A.LUsolve(v - b)                               # (12)
    margin = [1 - (rl * sp.sin(ph / 2)) ** 2 for ph in (phi1, phi2)]
    ph_obs = [B * (dth1 + dth2) + M * dq, Dq * dq + D * (dth1 + dth2) + mgd * sp.sin(q)]
    outs = {"A": list(A), "tau": list(tau_law), "margin": margin, "ph": ph_obs}
    return Law(ins, outs)


def function_name(precision: str) -> str:
    return f"sympy_{precision}_kernel"


def _signature(real_type: str, precision: str) -> str:
    args = [f"const {real_type} {n}[{s}]" for n, s in INPUTS] + [f"{real_type} {n}[{s}]" for n, s in OUTPUTS]
    return f"void {function_name(precision)}({', '.join(args)})"


def emit(law: Law, precision: str) -> dict[str, str]:
    """C99 source and header of the law in `precision` ("f64" or "f32")."""
    if precision not in _TYPES:
        raise ValueError(f"precision={precision!r} is invalid: must be one of {', '.join(_TYPES)}")
    real_type, sp_type = _TYPES[precision]
    printer = C99CodePrinter({"type_aliases": {real: sp_type}})
    flat = [(name, i, e) for name, _ in OUTPUTS for i, e in enumerate(law.outputs[name])]
    replacements, reduced = sp.cse([e for _, _, e in flat], symbols=sp.numbered_symbols("c"))
    body = [f"    const {real_type} {s} = {printer.doprint(e)};" for s, e in replacements]
    body += [f"    {name}[{i}] = {printer.doprint(e)};" for (name, i, _), e in zip(flat, reduced)]
    sig = _signature(real_type, precision)
    stem = f"sympy_{precision}"
    banner = (f"/* Written by vsa2gen/bench/sympy_peer.py with SymPy {sp.__version__} (cse + C99CodePrinter, "
              f"{real_type}). */\n")
    header = (f"{banner}#ifndef {stem.upper()}_H\n#define {stem.upper()}_H\n"
              f"/* Outputs: A row-major 2x2 of (10), tau = A^-1 (v - b) of (12)+(13), domain margins, "
              f"ph = (p_sum, h). */\n{sig};\n#endif\n")
    source = f'{banner}#include <math.h>\n#include "{stem}.h"\n\n{sig}\n{{\n' + "\n".join(body) + "\n}\n"
    return {f"{stem}.c": source, f"{stem}.h": header}


def generate(precision: str, outdir: Path) -> list[Path]:
    """Derive, print and write sympy_<precision>.c/.h into outdir."""
    return write_sources(outdir, emit(derive(), precision))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="SymPy peer of vsa2gen's 1-dof law (bench)")
    ap.add_argument("--precision", choices=sorted(_TYPES), required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    for p in generate(args.precision, args.out):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
