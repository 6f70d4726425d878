"""results/bench.json and results/bench.md from a benchmark run (run.Results).

bench.json contract: "machine" and "variants", a list of objects with name ("vsa2gen",
"casadi", "casadi_fclean", "symforce", "sympy"), precision ("f64"/"f32"), host_ns_median,
host_ns_min, host_ns_max, host_instructions, m4f_instructions (f32), m7_instructions (f64),
m4f_cycles_est (f32), m7_cycles_est (f64) (null where not measured; cycles.py), text_bytes,
transcendental_calls, generate_seconds, max_abs_diff_vs_vsa2gen. Further keys are additions.
"""
from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from . import runtime_cost
from . import toolchain as tc
from .variants import Variant

M4F_BUDGET_CYCLES = 16_800  # 10 kHz on a 168 MHz Cortex-M4F
M4F_STEP_GOAL = 900         # track + observer, M4F instructions
M4F_DIV_SQRT_CYCLES = 14    # VDIV.F32 and VSQRT.F32 on the Cortex-M4F (TRM); most other FPU instructions 1
GENERATE_GOAL_S = 10.0
TRANSCENDENTAL_GOAL = 10
PEERS = ("casadi", "casadi_fclean", "symforce", "sympy")


def _round(v: float | None, nd: int = 1) -> float | None:
    return None if v is None else round(float(v), nd)


def _arm_target(precision: str) -> str:
    return "m4f" if precision == "f32" else "m7"


def row(res: Any, v: Variant) -> dict[str, Any]:
    """One variant's record (contract keys first)."""
    ns = res.ns.get(v.id, [])
    ref = res.outputs.get(f"vsa2gen_{v.precision}")
    ref64 = res.outputs.get("vsa2gen_f64")
    out = res.outputs[v.id]
    arm_t = _arm_target(v.precision)
    arm = res.arm.get(arm_t)
    arm_bytes = res.code_bytes.get(arm_t, {}).get(v.id)
    host_bytes = res.code_bytes.get("host", {}).get(v.id)
    gen_key = "vsa2gen" if v.name == "vsa2gen" else f"{v.name}_{v.precision}"
    gen = res.generate.get(gen_key)

    def diff(a: np.ndarray | None, cols: slice) -> float | None:
        return None if a is None else float(np.max(np.abs(out[:, cols] - a[:, cols])))

    r_scale = float(np.max(np.abs(ref[:, 2]))) if ref is not None else None
    d_r = diff(ref, slice(2, 3))
    div, sqrt = res.div_sqrt.get(arm_t, {}).get(v.id, (None, None))
    m4f = arm.per_step.get(v.id) if arm and arm_t == "m4f" else None
    m4f_cycles = None if m4f is None or div is None else m4f + (M4F_DIV_SQRT_CYCLES - 1) * (div + sqrt)
    return {
        "name": v.label if not v.primary else v.name,
        "precision": v.precision,
        "host_ns_median": _round(statistics.median(ns)) if ns else None,
        "host_ns_min": _round(min(ns)) if ns else None,
        "host_ns_max": _round(max(ns)) if ns else None,
        "host_instructions": _round(res.host_instructions.get(v.id)),
        "m4f_instructions": _round(arm.per_step.get(v.id)) if arm and arm_t == "m4f" else None,
        "m7_instructions": _round(arm.per_step.get(v.id)) if arm and arm_t == "m7" else None,
        "m4f_cycles_est": _round(arm.cycles_per_step.get(v.id)) if arm and arm_t == "m4f" else None,
        "m7_cycles_est": _round(arm.cycles_per_step.get(v.id)) if arm and arm_t == "m7" else None,
        "text_bytes": arm_bytes if arm_bytes is not None else host_bytes,
        "transcendental_calls": _round(res.calls_source[v.id].transcendental, 2),
        "generate_seconds": _round(gen.median, 2) if gen else None,
        "max_abs_diff_vs_vsa2gen": diff(ref, slice(0, 2)),
        # additions
        "id": v.id,
        "text_bytes_host": host_bytes,
        "text_bytes_arm": arm_bytes,
        "text_bytes_arm_target": arm_t,
        "libm_calls_source": res.calls_source[v.id].per_function,
        "libm_calls_o2_host": res.calls_o2[v.id].per_function,
        "transcendental_calls_o2_host": _round(res.calls_o2[v.id].transcendental, 2),
        "host_ns_rounds": len(ns),
        "generate_seconds_runs": [round(s, 3) for s in gen.seconds] if gen else None,
        "max_abs_diff_vs_vsa2gen_f64": diff(ref64, slice(0, 2)),
        "max_rel_diff_r_vs_vsa2gen": (d_r / r_scale) if d_r is not None and r_scale else None,
        "arm_vdiv": div,
        "arm_vsqrt": sqrt,
        "m4f_cycles_lower_bound": _round(m4f_cycles),
    }


def _ratios(rows: list[dict[str, Any]]) -> None:
    keys = ("host_ns_median", "host_instructions", "m4f_instructions", "m7_instructions", "m4f_cycles_est",
            "m7_cycles_est", "text_bytes", "transcendental_calls", "generate_seconds")
    ref = {r["precision"]: r for r in rows if r["id"] == f"vsa2gen_{r['precision']}"}
    for r in rows:
        base = ref.get(r["precision"])
        r["ratio_vs_vsa2gen"] = {k: (round(r[k] / base[k], 3) if base and r[k] is not None and base.get(k) else None)
                                 for k in keys}


def _fmt(v: Any, nd: int = 0) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:,.{nd}f}"
    return f"{v:,}" if isinstance(v, int) else str(v)


def _calls_text(calls: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:g}" for k, v in sorted(calls.items())) or "none"


def _table(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["| variant | prec | host ns median [min, max] | host instr | M4F instr | M4F cycles (est.) | "
             "M7 instr | M7 cycles (est.) | .text+.rodata B (ARM; host) | libm calls (at -O2, host) | generate s | "
             "max abs dtau vs vsa2gen [N mm] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['precision']} | {_fmt(r['host_ns_median'], 1)} [{_fmt(r['host_ns_min'], 1)}, "
            f"{_fmt(r['host_ns_max'], 1)}] | {_fmt(r['host_instructions'])} | {_fmt(r['m4f_instructions'])} | "
            f"{_fmt(r['m4f_cycles_est'])} | {_fmt(r['m7_instructions'])} | {_fmt(r['m7_cycles_est'])} | "
            f"{_fmt(r['text_bytes_arm'])} ({r['text_bytes_arm_target'].upper()}); "
            f"{_fmt(r['text_bytes_host'])} | {r['transcendental_calls']:g} ({r['transcendental_calls_o2_host']:g}) | "
            f"{_fmt(r['generate_seconds'], 2)} | {_fmt_diff(r['max_abs_diff_vs_vsa2gen'])} |")
    return lines


def _fmt_diff(v: float | None) -> str:
    return "n/a" if v is None else ("0" if v == 0 else f"{v:.2e}")


def _ratio_table(rows: list[dict[str, Any]]) -> list[str]:
    keys = ("host_ns_median", "host_instructions", "m4f_instructions", "m4f_cycles_est", "m7_instructions",
            "m7_cycles_est", "text_bytes", "transcendental_calls")
    lines = ["| variant | prec | " + " | ".join(keys) + " |", "|---|---|" + "---|" * len(keys)]
    for r in rows:
        lines.append(f"| {r['name']} | {r['precision']} | " +
                     " | ".join(_fmt(r["ratio_vs_vsa2gen"][k], 2) for k in keys) + " |")
    return lines


_TARGET_METRICS = (("host f64", "host_instructions", "f64"), ("host f32", "host_instructions", "f32"),
                   ("M4F f32", "m4f_instructions", "f32"), ("M7 f64", "m7_instructions", "f64"))
# Per target: instructions, and time (host, measured) or estimated cycles (Cortex-M).
_SPEED_METRICS = (("host f64", ("host_instructions", "host_ns_median"), "f64"),
                  ("host f32", ("host_instructions", "host_ns_median"), "f32"),
                  ("M4F f32", ("m4f_instructions", "m4f_cycles_est"), "f32"),
                  ("M7 f64", ("m7_instructions", "m7_cycles_est"), "f64"))


def _by_id(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {r["id"]: r for r in rows}


def _against_peers(by: dict[str, dict[str, Any]], key: str, prec: str
                   ) -> tuple[Any, Any, tuple[str, Any] | None]:
    """(vsa2gen API value, vsa2gen kernels value, (best peer, its value) or None) of `key` in `prec`."""
    api = by.get(f"vsa2gen_{prec}", {}).get(key)
    kern = by.get(f"vsa2gen_kernels_{prec}", {}).get(key)
    known = {n: v for n in PEERS if (v := by.get(f"{n}_{prec}", {}).get(key)) is not None}
    return api, kern, (min(known.items(), key=lambda kv: kv[1]) if known else None)


def goals(rows: list[dict[str, Any]], extra: list[dict[str, Any]], generate_e2e: list[float] | None
          ) -> list[dict[str, Any]]:
    """Each goal of the issue with its measured value and verdict (None: not measured)."""
    by = _by_id(rows + extra)
    out = []
    for label, keys, prec in _SPEED_METRICS:
        for key in keys:
            api, kern, best = _against_peers(by, key, prec)
            what = {"host_ns_median": "host time (median ns)"}.get(key, key.replace("_", " ").replace(" est", " (est.)"))
            out.append({
                "goal": f"{what} per step at or below every peer, {label}",
                "vsa2gen": api, "vsa2gen_kernels": kern, "best_peer": best[0] if best else None,
                "best_peer_value": best[1] if best else None,
                "met": None if api is None or best is None else api <= best[1],
                "met_kernel_for_kernel": None if kern is None or best is None else kern <= best[1],
            })
    r32 = by.get("vsa2gen_f32")
    if r32 and r32.get("m4f_instructions") is not None:
        out.append({"goal": f"track + observer <= {M4F_STEP_GOAL} M4F instructions",
                    "vsa2gen": r32["m4f_instructions"], "met": r32["m4f_instructions"] <= M4F_STEP_GOAL})
    for prec in ("f64", "f32"):
        r = by.get(f"vsa2gen_{prec}")
        if r:
            out.append({"goal": f"<= {TRANSCENDENTAL_GOAL} transcendental calls per step, vsa2gen {prec}",
                        "vsa2gen": r["transcendental_calls"], "met": r["transcendental_calls"] <= TRANSCENDENTAL_GOAL})
    r = by.get("vsa2gen_f32")
    if r:
        m4f = r["m4f_instructions"]
        cyc = r["m4f_cycles_lower_bound"]
        est = r.get("m4f_cycles_est")
        out.append({"goal": f"M4F f32 step well inside {M4F_BUDGET_CYCLES} cycles (10 kHz at 168 MHz)",
                    "vsa2gen": m4f, "budget_share_instructions": None if m4f is None else m4f / M4F_BUDGET_CYCLES,
                    "cycles_lower_bound": cyc, "cycles_est": est,
                    "met": None if m4f is None else (est or cyc or m4f) < 0.5 * M4F_BUDGET_CYCLES})
    if generate_e2e:
        med = statistics.median(generate_e2e)
        out.append({"goal": f"make generate end to end < {GENERATE_GOAL_S:g} s (1-dof device)",
                    "vsa2gen": med, "runs": generate_e2e, "met": med < GENERATE_GOAL_S})
    return out


def _verdict(met: bool | None) -> str:
    return "not measured" if met is None else ("met" if met else "NOT met")


def _losses(rows: list[dict[str, Any]], extra: list[dict[str, Any]]) -> list[str]:
    """Every comparison vsa2gen's API row loses against the best peer, with the measured reason."""
    by = _by_id(rows + extra)
    lines = []
    metrics = (("host ns per step", "host_ns_median", ("f64", "f32")),
               ("host instructions", "host_instructions", ("f64", "f32")),
               ("M4F instructions", "m4f_instructions", ("f32",)), ("M7 instructions", "m7_instructions", ("f64",)),
               ("M4F cycles (est.)", "m4f_cycles_est", ("f32",)), ("M7 cycles (est.)", "m7_cycles_est", ("f64",)),
               ("code bytes", "text_bytes", ("f64", "f32")),
               ("transcendental calls", "transcendental_calls", ("f64", "f32")),
               ("generator seconds", "generate_seconds", ("f64", "f32")))
    for label, key, precs in metrics:
        for prec in precs:
            api, kern, top = _against_peers(by, key, prec)
            if api is None or top is None:
                continue
            name, best = top
            if api <= best:
                continue
            kernel_note = ""
            if kern is not None and key not in ("generate_seconds", "transcendental_calls"):
                kernel_note = (f" Kernel for kernel (vsa2gen_kernels, the peers' glue): {_fmt(kern, 1)}, "
                               f"{'at or below' if kern <= best else 'above'} {name}.")
            div_note = ""
            d_api, d_peer = by[f"vsa2gen_{prec}"].get("arm_vdiv"), by[f"{name}_{prec}"].get("arm_vdiv")
            if key.endswith("instructions") and d_api is not None and d_peer is not None and d_peer > d_api:
                div_note = (f" Divisions in the step's own code (ARM): vsa2gen {d_api}, {name} {d_peer}; an "
                            "instruction count weighs a division like an addition, cycles do not (VDIV.F32 takes 14 "
                            "cycles on the M4F against 1 for VADD; divisions are multi-cycle on the M7 and the host "
                            "too), so in cycles the gap shrinks or reverses.")
            lines.append(f"- {label}, {prec}: vsa2gen {_fmt(api, 1)} vs {name} {_fmt(best, 1)} "
                         f"({100 * (api / best - 1):+.0f} %).{kernel_note} {_REASONS.get(key, '')}{div_note}")
    return lines


_REASONS = {
    "host_ns_median": "The API row pays for its input validation (see host instructions); host times on this "
                      "shared 2-core machine also vary by a few percent between rounds.",
    "host_instructions": "Reason: the peers' glue makes the same success-path checks as vsa2gen's API "
                         "(parameters, deflection bound, margins, solve, finite results), so what is left is "
                         "the API's packaging: null-pointer tests of 8 + 4 arguments, the observer's "
                         "initialisation guard, the finiteness of the law's 5 aux outputs (the peers check "
                         "their 2 momentum terms) and two calls through the public entry points.",
    "m4f_instructions": "Reason as for the host: the API's packaging (null-pointer tests, guards, calls).",
    "m7_instructions": "Reason as for the host: the API's packaging (null-pointer tests, guards, calls).",
    "text_bytes": "Reason: the API's validation and error paths, and the aux outputs (tau_J1, tau_J2, ddq) the "
                  "firmware's deflection guard uses; SymPy's code is smaller because it calls pow() for the "
                  "half-integer powers of 1 - u^2 instead of computing them inline, fewer bytes but more "
                  "instructions executed.",
    "transcendental_calls": "",
    "generate_seconds": "vsa2gen's figure is `vsa2gen generate` for the whole device (all kernels, both "
                        "headers, formatting) while the peers generate two kernels; all are fresh processes "
                        "including interpreter start-up and imports.",
}


def _breakdown_note(rows: list[dict[str, Any]], extra: list[dict[str, Any]]) -> list[str]:
    by = _by_id(rows + extra)
    lines = []
    for label, key, prec in _TARGET_METRICS:
        api, kern = by.get(f"vsa2gen_{prec}", {}).get(key), by.get(f"vsa2gen_kernels_{prec}", {}).get(key)
        if api is not None and kern is not None:
            lines.append(f"| {label} | {_fmt(api)} | {_fmt(kern)} | {_fmt(api - kern)} ({100 * (api / kern - 1):.0f} %) |")
    if not lines:
        return []
    return ["| target | vsa2gen API step | vsa2gen kernels + peer glue | cost of the API's checks |",
            "|---|---|---|---|", *lines]


def _peer_notes(rows: list[dict[str, Any]]) -> list[str]:
    """What the peers' libm calls say about their code, from the measured counts."""
    lines = []
    for r in rows:
        src, o2 = r["libm_calls_source"], r["libm_calls_o2_host"]
        if r["precision"] == "f32":
            doubles = sorted(f for f in src if not f.endswith("f") and not f.endswith("f_int"))
            if doubles:
                ratio = r["ratio_vs_vsa2gen"].get("m4f_instructions")
                lines.append(f"- {r['name']} f32 calls the double-precision libm functions ({', '.join(doubles)}) "
                             "on float arguments: CasADi's casadi_real=float changes the type but keeps sin, asin, "
                             "... On the Cortex-M4F, whose FPU is single precision only, those run in software "
                             f"double arithmetic (M4F instructions {_fmt(ratio, 1)}x vsa2gen's).")
        half = sum(v for k, v in src.items() if k in ("pow", "powf"))
        whole = sum(v for k, v in src.items() if k in ("pow_int", "powf_int"))
        if half or whole:
            whole_o2 = sum(v for k, v in o2.items() if k in ("pow_int", "powf_int"))
            printer = "SymForce's C++ printer" if r["name"] == "symforce" else "SymPy's printer"
            lines.append(f"- {r['name']} {r['precision']}: {printer} writes the derivatives of asin as "
                         f"powers of 1 - u^2: {half:g} pow calls with half-integer exponents (e.g. "
                         f"pow(u, -3.0/2.0)) and {whole:g} with integer ones per step; GCC -O2 expands pow(x, 2) "
                         f"but {whole_o2:g} integer-exponent calls remain in the binary. vsa2gen (CasADi's graph) "
                         "computes one sqrt per side and multiplies.")
    return lines


def _div_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [f"| {r['name']} | {r['precision']} | {r['text_bytes_arm_target'].upper()} | {r['arm_vdiv']} | "
             f"{r['arm_vsqrt']} | {_fmt(r['m4f_cycles_lower_bound'])} |"
             for r in rows if r.get("arm_vdiv") is not None]
    if not lines:
        return []
    return ["Divisions and square roots in the step's own code (ARM; static count = executed, the step is "
            "straight-line; libm excluded), and for the M4F rows a cycle lower bound: instructions + 13 per "
            "VDIV/VSQRT:", "", "| variant | prec | target | VDIV | VSQRT | M4F cycles >= |", "|---|---|---|---|---|---|",
            *lines]


def _float_error_line(rows: list[dict[str, Any]], tau_scale: float | None) -> list[str]:
    parts = [f"{r['name']} {r['max_abs_diff_vs_vsa2gen_f64']:.2f}" for r in rows
             if r["precision"] == "f32" and r["max_abs_diff_vs_vsa2gen_f64"] is not None]
    if not parts:
        return []
    scale = f" (|tau| up to {tau_scale:,.0f} N mm on these cases)" if tau_scale else ""
    return [f"The dtau column compares each row with vsa2gen of its own precision. Against vsa2gen f64, the f32 "
            f"rows differ by {', '.join(parts)} N mm{scale}: their float error, dominated by the conditioning "
            "of the law with the paper's Dq/M = 1000 1/s (see tests/test_core_casadi.py)."]


def markdown(doc: dict[str, Any]) -> str:
    m = doc["machine"]
    rows, extra = doc["variants"], doc["extra_variants"]
    cfg = doc["config"]
    L = ["# vsa2gen benchmark: generated C vs CasADi's CodeGenerator, SymForce and SymPy's C99 printer", "",
         "Written by `make bench` (`vsa2gen bench`, vsa2gen/bench/). Method and caveats: docs/bench.md.", "",
         f"Machine: {m['cpu']}, {m['cores']} cores (shared; load average at start "
         f"{', '.join(f'{x:.2f}' for x in m['load_average_at_start'] or [])}), {m['os']}. "
         f"Host compiler: {m['cc']}; ARM: {m['arm_none_eabi_gcc']}; {m['qemu']}; {m['valgrind']}; "
         f"Python {m['python']}, CasADi {m['casadi']}, SymForce {m.get('symforce')}, SymPy {m['sympy']}.", "",
         f"Step: `vsa2_track_aux` + `vsa2_observer_update` for vsa2gen (the API's firmware loop, one model "
         f"evaluation per step; fused API present: {doc['fused_api']}), the kernel(s) + the harness's 2x2 solve "
         f"and observer update for the peers. {cfg['n_cases']} operating-region cases on the host "
         f"({cfg['n_cases_arm']} on Cortex-M), paper parameters, poles {cfg['poles_q']} / {cfg['poles_s']}, "
         f"kI = {cfg['kI']:g} 1/s, dt = {cfg['dt']:g} s. Host time: median and [min, max] over "
         f"{cfg['rounds']} rounds of >= {cfg['target_us'] / 1000:g} ms each after warm-up.", "",
         "## Results", "", *_table(rows), "",
         *_float_error_line(rows, doc.get("tau_scale")), "",
         "Ratios to vsa2gen of the same precision:", "", *_ratio_table(rows), "",
         *(runtime_cost.markdown(doc["runtime_step"]) if doc.get("runtime_step") else []),
         "Extra rows: `vsa2gen_plain` = `vsa2_observer_step` + `vsa2_track` (the API without the aux outputs: the "
         "observer evaluates its own sin q); `vsa2gen_kernels` = vsa2gen's generated kernels with exactly the "
         "peers' glue (no API checks): the kernel-for-kernel comparison.", "", *_table(extra), "",
         "libm calls per step, source level (-fno-builtin build) and in the timed -O2 host build:", "",
         "| variant | prec | source level | -O2 host binary |", "|---|---|---|---|"]
    for r in rows + extra:
        L.append(f"| {r['name']} | {r['precision']} | {_calls_text(r['libm_calls_source'])} | "
                 f"{_calls_text(r['libm_calls_o2_host'])} |")
    notes = _peer_notes(rows)
    if notes:
        L += ["", "What the calls show:", "", *notes]
    L += ["", "## Goals", "", "| goal | measured | verdict |", "|---|---|---|"]
    for g in doc["goals"]:
        if "best_peer" in g:
            meas = (f"vsa2gen {_fmt(g['vsa2gen'])} (kernels {_fmt(g['vsa2gen_kernels'])}) vs best peer "
                    f"{g['best_peer']} {_fmt(g['best_peer_value'])}")
            verdict = f"{_verdict(g['met'])} (kernel for kernel: {_verdict(g['met_kernel_for_kernel'])})"
        elif "budget_share_instructions" in g:
            share = g["budget_share_instructions"]
            cyc = g.get("cycles_lower_bound")
            est = g.get("cycles_est")
            meas = (f"{_fmt(g['vsa2gen'])} instructions per step = "
                    f"{'n/a' if share is None else f'{100 * share:.1f} %'} of {M4F_BUDGET_CYCLES} cycles"
                    + ("" if cyc is None else f"; with 14-cycle VDIV/VSQRT at least {_fmt(cyc)} cycles "
                       f"({100 * cyc / M4F_BUDGET_CYCLES:.1f} %)")
                    + ("" if est is None else f"; cycle model {_fmt(est)} ({100 * est / M4F_BUDGET_CYCLES:.1f} %)"))
            verdict = _verdict(g["met"])
        elif "runs" in g:
            meas = f"{g['vsa2gen']:.2f} s median of {len(g['runs'])} ({', '.join(f'{s:.2f}' for s in g['runs'])})"
            verdict = _verdict(g["met"])
        else:
            meas, verdict = f"{g['vsa2gen']:g}", _verdict(g["met"])
        L.append(f"| {g['goal']} | {meas} | {verdict} |")
    L += ["", "On the cycles: QEMU counts instructions; the cycle columns weigh the executed instruction "
          "stream with the Cortex-M4 TRM timings (VDIV/VSQRT.F32 14, loads 2 or 1 pipelined, multi-register "
          "transfers 1 + N, taken branches 1 + 2) and, on the M7, its double-precision FPU (docs/bench.md, "
          "\"Cycle model\"). Flash wait states, caches and the M7's dual issue are not modelled.", "",
          *_div_table(rows + extra), "",
          "Where the API's instructions go (API row minus the kernel-only row):", "",
          *_breakdown_note(rows, extra), "", "## Where vsa2gen loses", ""]
    losses = _losses(rows, extra)
    L += losses if losses else ["Nowhere: vsa2gen is at or below the best peer on every measured metric."]
    L += ["", "## Missing", ""]
    L += [f"- {s}" for s in doc["missing"]] or ["Nothing: every field was measured."]
    L += ["", f"Run time of the benchmark: {doc['bench_seconds']:.0f} s.", ""]
    return "\n".join(L)


def document(res: Any, bench_seconds: float) -> dict[str, Any]:
    prim = [row(res, v) for v in res.variants if v.primary]
    extra = [row(res, v) for v in res.variants if not v.primary]
    _ratios(prim)
    _ratios(extra)
    cfg = res.config
    e2e = res.generate.get("vsa2gen")
    return {
        "machine": res.machine,
        "variants": prim,
        "extra_variants": extra,
        "goals": goals(prim, extra, e2e.seconds if e2e else None),
        "fused_api": res.fused_api,
        "tau_scale": (float(np.max(np.abs(res.outputs["vsa2gen_f64"][:, :2])))
                      if "vsa2gen_f64" in res.outputs else None),
        "config": {"n_cases": cfg.n_cases, "n_cases_arm": cfg.n_cases_arm, "rounds": cfg.rounds,
                   "target_us": cfg.target_us, "poles_q": list(cfg.poles_q), "poles_s": list(cfg.poles_s),
                   "kq": list(cfg.kq), "ks": list(cfg.ks), "kI": cfg.kI, "dt": cfg.dt,
                   "reference": list(cfg.reference), "params": res.config.params.as_dict(), "seed": cfg.seed},
        "targets": {t.name: t.description for t in tc.TARGETS},
        "arm_commands": {k: (v.command if v else None) for k, v in res.arm.items()},
        "missing": res.missing,
        "runtime_step": getattr(res, "runtime_step", None),
        "vsa2gen_version": __version__,
        "bench_seconds": round(bench_seconds, 1),
    }


def write(res: Any, outdir: Path, bench_seconds: float) -> dict[str, Any]:
    doc = document(res, bench_seconds)
    (outdir / "bench.json").write_text(json.dumps(doc, indent=2) + "\n")
    (outdir / "bench.md").write_text(markdown(doc))
    return doc
