"""The variants the bench builds, and the glue C file of each (see bench/variant_impl.h).

Contract rows (results/bench.json "variants"), each in f64 and f32:
  vsa2gen  the generated public API as a firmware loop calls it: vsa2_track_aux() then
           vsa2_observer_update() with the law's aux = (p_sum, h, ...) when the header has them
           (one model evaluation per step), else vsa2_observer_step() then vsa2_track()
  casadi   CasADi's CodeGenerator output of the "track" (and "momentum") Functions
  casadi_fclean  the same made float-clean as a CasADi user does (f-suffixed libm calls and
           literals; casadi_peer.float_clean); in f64 the plain output
  symforce the law derived by SymForce and printed by its C++ generator (symforce_peer)
  sympy    the law derived and printed by SymPy (sympy_peer), 2x2 solve included
Extra rows (bench.json "extra_variants"):
  vsa2gen_plain    vsa2_observer_step() then vsa2_track(): the API without the aux outputs
  vsa2gen_kernels  vsa2gen's kernels with the harness's solve and observer, exactly as the
                   peers get them: the kernel-for-kernel comparison, without the API's checks
The peers and vsa2gen_kernels share bench/peer_glue.h (row-scaled 2x2 solve, observer update).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from .casadi_peer import kernel_functions

PRECISIONS = ("f64", "f32")
# Harness arguments of bench_peer_kernel (bench/variant_impl.h), by kernel argument name.
_HARNESS_ARGS = {"p", "kq", "ks", "x", "qd", "sd", "A", "w", "margin", "ph"}


@dataclass(frozen=True)
class Variant:
    """One build of the step. kind: api, api_plain, kernels, casadi, casadi_fclean, symforce or sympy."""

    name: str
    precision: str
    kind: str
    primary: bool

    @property
    def id(self) -> str:
        suffix = {"api": "", "api_plain": "_plain", "kernels": "_kernels"}.get(self.kind, "")
        return f"{self.name}{suffix}_{self.precision}"

    @property
    def label(self) -> str:
        return {"api": "vsa2gen", "api_plain": "vsa2gen_plain", "kernels": "vsa2gen_kernels"}.get(self.kind, self.name)


def all_variants() -> list[Variant]:
    out = []
    for prec in PRECISIONS:
        out += [Variant("vsa2gen", prec, "api", True), Variant("casadi", prec, "casadi", True),
                Variant("casadi_fclean", prec, "casadi_fclean", True), Variant("symforce", prec, "symforce", True),
                Variant("sympy", prec, "sympy", True), Variant("vsa2gen", prec, "api_plain", False),
                Variant("vsa2gen", prec, "kernels", False)]
    return out


@dataclass(frozen=True)
class KernelInfo:
    """Argument names and sizes of the track and momentum Functions, and whether track's extra
    output starts with momentum's (p_sum, h) so that one evaluation serves law and observer."""

    track_in: tuple[tuple[str, int], ...]
    track_out: tuple[tuple[str, int], ...]
    momentum_in: tuple[tuple[str, int], ...]
    momentum_out: tuple[tuple[str, int], ...]
    fused_output: str | None  # name of track's output holding (p_sum, h, ...) first


def _args(f: ca.Function, out: bool) -> tuple[tuple[str, int], ...]:
    if out:
        return tuple((f.name_out(i), f.nnz_out(i)) for i in range(f.n_out()))
    return tuple((f.name_in(i), f.nnz_in(i)) for i in range(f.n_in()))


def kernel_info() -> KernelInfo:
    fs = kernel_functions()
    track, momentum = fs["track"], fs["momentum"]
    tin, tout = _args(track, False), _args(track, True)
    min_, mout = _args(momentum, False), _args(momentum, True)
    for name, _ in tin + min_:
        if name not in _HARNESS_ARGS:
            raise KeyError(f"kernel input {name!r} has no harness argument (bench/variant_impl.h)")
    # Evaluate both at a random point: an extra track output whose first two entries equal
    # momentum's ph is the fused (p_sum, h).
    rng = np.random.default_rng(1)
    ins = {n: rng.uniform(0.2, 0.6, s) for n, s in tin + min_}
    t_res = track(*[ins[n] for n, _ in tin])
    ph = np.array(momentum(*[ins[n] for n, _ in min_])).ravel()
    fused = None
    for (name, size), val in zip(tout, t_res if isinstance(t_res, (list, tuple)) else [t_res]):
        v = np.array(val).ravel()
        if name not in _HARNESS_ARGS and size >= 2 and np.allclose(v[:2], ph, rtol=1e-12, atol=0):
            fused = name
            break
    return KernelInfo(tin, tout, min_, mout, fused)


def api_has_fused(header: Path) -> bool:
    """True when generated/vsa2.h declares vsa2_track_aux and vsa2_observer_update."""
    text = header.read_text()
    return "vsa2_track_aux(" in text and "vsa2_observer_update(" in text


def aux_len(info: KernelInfo) -> int:
    sizes = dict(info.track_out)
    if not info.fused_output:
        raise ValueError("the track kernel has no (p_sum, h) output; the fused API cannot be benchmarked")
    return sizes[info.fused_output]


def _call_block(fn: str, ins: tuple[tuple[str, int], ...], outs: tuple[tuple[str, int], ...], style: str,
                tag: str) -> list[str]:
    """C statements calling kernel `fn`; outputs the harness does not take go to locals."""
    lines = []
    names = []
    for name, size in outs:
        if name in _HARNESS_ARGS:
            names.append(name)
        else:
            lines.append(f"    bench_real {tag}_{name}[{size}];")
            names.append(f"{tag}_{name}")
    in_names = [n for n, _ in ins]
    if style == "direct" and "p" in in_names:
        # vsa2gen's kernels read the parameters from the vsa2_params struct.
        lines.append(f"    const vsa2_params {tag}_p = {{p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]}};")
        in_names = [f"&{tag}_p" if n == "p" else n for n in in_names]
    if style == "casadi":
        lines += [
            f"    const casadi_real *{tag}_arg[{fn}_SZ_ARG + 1] = {{{', '.join(in_names)}}};",
            f"    casadi_real *{tag}_res[{fn}_SZ_RES + 1] = {{{', '.join(names)}}};",
            f"    casadi_int {tag}_iw[{fn}_SZ_IW + 1];",
            f"    casadi_real {tag}_w[{fn}_SZ_W + 1];",
            f"    {fn}({tag}_arg, {tag}_res, {tag}_iw, {tag}_w, 0);",
        ]
    else:
        lines.append(f"    {fn}({', '.join(in_names + names)});")
    return lines


def render_glue(v: Variant, info: KernelInfo, fused_api: bool) -> str:
    """The glue C file of variant v."""
    head = [f"/* Written by vsa2gen/bench/variants.py: benchmark variant {v.id}. Do not edit. */",
            f"#define BENCH_ID {v.id}", f'#define BENCH_NAME "{v.name}"', f'#define BENCH_PRECISION "{v.precision}"']
    if v.kind in ("api", "api_plain"):
        if v.kind == "api" and fused_api:
            head += ["#define BENCH_API_FUSED", f"#define BENCH_AUX_LEN {aux_len(info)}"]
        else:
            head.append("#define BENCH_API_PLAIN")
        return "\n".join(head + ['#include "variant_impl.h"', ""])
    head.append("#define BENCH_PEER")
    if v.kind == "sympy":
        head.append("#define BENCH_PEER_SOLVES")
    head.append('#include "variant_impl.h"')
    include = {"casadi": f'#include "casadi_{v.precision}.h"', "sympy": f'#include "sympy_{v.precision}.h"',
               "casadi_fclean": f'#include "casadi_fclean_{v.precision}.h"',
               "symforce": f'#include "symforce_{v.precision}.h"', "kernels": '#include "vsa2.c"'}[v.kind]
    body = ["", include, "",
            "static void bench_peer_kernel(const bench_real p[8], const bench_real kq[4], const bench_real ks[2],",
            "                              const bench_real x[6], const bench_real qd[5], const bench_real sd[3],",
            "                              bench_real A[4], bench_real w[2], bench_real margin[2], bench_real ph[2])",
            "{"]
    if v.kind in ("sympy", "symforce"):
        body.append(f"    {v.kind}_{v.precision}_kernel(p, kq, ks, x, qd, sd, A, w, margin, ph);")
    else:
        style = "casadi" if v.kind in ("casadi", "casadi_fclean") else "direct"
        track = "track" if style == "casadi" else "vsa2_k_track"
        momentum = "momentum" if style == "casadi" else "vsa2_k_momentum"
        body += _call_block(track, info.track_in, info.track_out, style, "t")
        if info.fused_output:
            body += [f"    ph[0] = t_{info.fused_output}[0];", f"    ph[1] = t_{info.fused_output}[1];"]
        else:
            body += _call_block(momentum, info.momentum_in, info.momentum_out, style, "m")
    body += ["}", ""]
    return "\n".join(head + body)
