"""Peer implementation: the 1-dof law derived with SymForce and printed by its C++ code generator.

SymForce 0.12 (symforce.symbolic, SymEngine underneath) does the whole derivation, from model
(6) and geometry (1) as the SymPy peer does: beta, T = k beta beta' (2), sigma = T' (3), the Lie
derivatives of q (to the 4th) and of the device stiffness 2(sigma(phi1) + sigma(phi2)) (to the
2nd) along the model, b and A of (10), w = v - b of the law (13), the domain margins
1 - ((R/L) sin(phi_i/2))^2 and the observer terms p_sum (14) and h. Nothing of vsa2gen's CasADi
derivation is reused. `symforce.codegen.Codegen(..., config=CppConfig())` prints it (its own
CSE) as a C++ function template over Scalar; every input and output is a scalar, so the code
needs no Eigen, and the one post-processing step is to replace its unused `#include <Eigen/Core>`
by `#include <cmath>` (no Eigen on the target). The harness glue (bench/peer_glue.h) adds the
same 2x2 solve and observer update as for CasADi. A small C++ wrapper with C linkage
instantiates the template for float or double:

    void symforce_<prec>_kernel(p[8], kq[4], ks[2], x[6], qd[5], sd[3], A[4], w[2], margin[2], ph[2])

    python -m vsa2gen.bench.symforce_peer --precision f32 --out DIR   (symforce_f32.cpp/.h, symforce_law.h)
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Sequence

from .toolchain import write_sources

INPUTS: tuple[tuple[str, int], ...] = (("p", 8), ("kq", 4), ("ks", 2), ("x", 6), ("qd", 5), ("sd", 3))
OUTPUTS: tuple[tuple[str, int], ...] = (("A", 4), ("w", 2), ("margin", 2), ("ph", 2))
_TYPES = {"f64": "double", "f32": "float"}
FUNCTION = "SymforceLaw"  # the C++ name SymForce gives the function "symforce_law"


def derive():
    """(inputs, outputs): Values of scalar Symbols named p0, kq0, ... and of scalar outputs A0, ..."""
    import symforce

    symforce.set_epsilon_to_zero()  # no epsilon terms: the law as written
    import symforce.symbolic as sf
    from symforce.values import Values

    ins = {name: [sf.Symbol(f"{name}{i}") for i in range(n)] for name, n in INPUTS}
    rl, k1, k2, B, D, M, Dq, mgd = ins["p"]
    th1, th2, q, dth1, dth2, dq = ins["x"]
    kq, ks, qd, sd = ins["kq"], ins["ks"], ins["qd"], ins["sd"]
    tau = [sf.Symbol("tau1"), sf.Symbol("tau2")]

    phi = sf.Symbol("phi")
    beta = sf.asin(rl * sf.sin(phi / 2)) - phi / 2            # (1)
    k = sf.Symbol("k")                                        # k1 or k2: the side's spring
    T = k * beta * beta.diff(phi)                             # (2)
    sigma = T.diff(phi)                                       # (3)
    phi1, phi2 = th1 - q, th2 - q
    T1, T2 = T.subs({phi: phi1, k: k1}), T.subs({phi: phi2, k: k2})
    state = (th1, th2, q, dth1, dth2, dq)
    f = (dth1, dth2, dq,                                      # (6), tau_K = 0
         (tau[0] - D * dth1 - 2 * T1) / B,
         (tau[1] - D * dth2 - 2 * T2) / B,
         (2 * (T1 + T2) - Dq * dq - mgd * sf.sin(q)) / M)

    def lie(e):
        return sum((e.diff(s) * fs for s, fs in zip(state, f)), sf.S(0))

    ddq = f[5]
    d3q = lie(ddq)
    d4q = lie(d3q)
    stiffness = 2 * (sigma.subs({phi: phi1, k: k1}) + sigma.subs({phi: phi2, k: k2}))
    dstiffness = lie(stiffness)
    top = [d4q, lie(dstiffness)]                              # (10): b + A tau
    A = [top[i].diff(tau[j]) for i in range(2) for j in range(2)]
    zero = {tau[0]: 0, tau[1]: 0}
    b = [t.subs(zero) for t in top]
    v = [qd[4] + kq[3] * (qd[3] - d3q) + kq[2] * (qd[2] - ddq) + kq[1] * (qd[1] - dq) + kq[0] * (qd[0] - q),
         sd[2] + ks[1] * (sd[1] - dstiffness) + ks[0] * (sd[0] - stiffness)]   # (13)
    outs = {"A": A, "w": [v[0] - b[0], v[1] - b[1]],
            "margin": [1 - (rl * sf.sin(ph / 2)) ** 2 for ph in (phi1, phi2)],
            "ph": [B * (dth1 + dth2) + M * dq, Dq * dq + D * (dth1 + dth2) + mgd * sf.sin(q)]}
    inputs = Values(**{s.name: s for name, _ in INPUTS for s in ins[name]})
    outputs = Values(**{f"{name}{i}": e for name, _ in OUTPUTS for i, e in enumerate(outs[name])})
    return inputs, outputs


def law_header() -> str:
    """SymForce's C++ header of the law (Scalar template), with <cmath> for <Eigen/Core>."""
    from symforce import codegen

    inputs, outputs = derive()
    cg = codegen.Codegen(inputs=inputs, outputs=outputs, config=codegen.CppConfig(), name="symforce_law",
                         return_key=None)
    with tempfile.TemporaryDirectory() as tmp:
        data = cg.generate_function(output_dir=tmp, skip_directory_nesting=True)
        text = Path(data.generated_files[0]).read_text()
    if "#include <Eigen/Core>" not in text:
        raise RuntimeError("SymForce's header no longer includes <Eigen/Core>: check the post-processing")
    return text.replace("#include <Eigen/Core>", "#include <cmath>")


def wrapper(precision: str) -> dict[str, str]:
    """The C-linkage wrapper (.cpp) and its C header for `precision`."""
    real = _TYPES[precision]
    stem = f"symforce_{precision}"
    args_in = [f"const {real} {n}[{s}]" for n, s in INPUTS]
    args_out = [f"{real} {n}[{s}]" for n, s in OUTPUTS]
    sig = f"void {stem}_kernel({', '.join(args_in + args_out)})"
    call_in = [f"{n}[{i}]" for n, s in INPUTS for i in range(s)]
    call_out = [f"&{n}[{i}]" for n, s in OUTPUTS for i in range(s)]
    banner = "/* Written by vsa2gen/bench/symforce_peer.py: C linkage for SymForce's law. */\n"
    header = (f"{banner}#ifndef {stem.upper()}_H\n#define {stem.upper()}_H\n#ifdef __cplusplus\nextern \"C\" {{\n#endif\n"
              f"{sig};\n#ifdef __cplusplus\n}}\n#endif\n#endif\n")
    body = ",\n        ".join(call_in + call_out)
    source = (f'{banner}#include "symforce_law.h"\n#include "{stem}.h"\n\n{sig}\n{{\n'
              f"    sym::{FUNCTION}<{real}>(\n        {body});\n}}\n")
    return {f"{stem}.cpp": source, f"{stem}.h": header}


def generate(precision: str, outdir: Path) -> list[Path]:
    """Write symforce_law.h (both precisions share it) and the wrapper of `precision`."""
    if precision not in _TYPES:
        raise ValueError(f"precision={precision!r} is invalid: must be one of {', '.join(_TYPES)}")
    return write_sources(outdir, {"symforce_law.h": law_header(), **wrapper(precision)})


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="SymForce peer of vsa2gen's 1-dof law (bench)")
    ap.add_argument("--precision", choices=sorted(_TYPES), required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    for p in generate(args.precision, args.out):
        print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
