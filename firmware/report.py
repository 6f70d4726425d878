"""Firmware report: `python firmware/report.py --build-dir build/firmware` (run by `make firmware`).

For each Cortex-M target (fwtools.TARGETS) it replays the recorded trajectories (the paper's law
and the robust law, fwtools.LAWS) under QEMU with the instruction-counting plugin and measures; on
the host it replays the same inputs natively (the reference), under callgrind (host instruction
counts), and with the perturbed libm of firmware/ulp_shim.c (the tolerance of the comparison).
Writes report.json (keys documented in docs/firmware.md; "targets" and "host" are contracts other
scripts read; the robust law's figures are under targets.<name>.robust and host.robust) and report.md.

Exit status 1 when an acceptance check fails (replay beyond tolerance, a forbidden undefined
symbol, a mode sequence that differs from the host's); footprint targets are reported, not enforced.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fwtools  # noqa: E402

from vsa2gen.bench import cycles  # noqa: E402
from vsa2gen.linknames import link_name  # noqa: E402

# Footprint targets of the firmware (docs/firmware.md).
TARGET_TEXT_BYTES = 16 * 1024
TARGET_RUNTIME_BYTES = 512
TARGET_STACK_BYTES = 1024
CYCLES_LABEL = "estimated cycles / vsa2_step, free motion, reaction (mean; cycle model of docs/bench.md)"
# vsa2_step in free motion on the M4F: mean and max instructions per step.
TARGET_INSN_FREE_M4F = 1200
TARGET_INSN_FREE_MAX_M4F = 1600
# The reference generator of commanded motion on the M4F: instructions per step, moving or at rest
# (every step that plans nothing; the watchdog's stop plans inside its step, reported apart).
TARGET_INSN_GENERATOR_M4F = 150

# The libm functions the library may call, per precision; plus the four routines GCC may emit
# calls to in any freestanding program (GCC manual, "C Language Standards": memcpy, memmove,
# memset, memcmp).
LIBM = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "expm1", "log", "log1p", "pow", "sqrt",
        "fabs", "fmax", "fmin", "floor", "ceil", "fmod", "hypot", "sinh", "cosh", "tanh")
FREESTANDING = ("memcpy", "memmove", "memset", "memcmp")
ALLOWED = {"f32": {f + "f" for f in LIBM} | set(FREESTANDING), "f64": set(LIBM) | set(FREESTANDING)}

# Tolerance of the replay comparison: TOL_FACTOR times the largest torque difference between the
# host reference and host replays whose libm results are shifted by 2 ulp (ulp_shim.c, shifts +2,
# -2 and random in [-2, 2]). The shim runs sample the effect of libm differences, they do not
# bound it: the factor covers differences the three samples did not hit.
ULP_SHIFTS = ("2", "-2", "random")
TOL_FACTOR = 4.0


def lib_objects(build: Path, target: str) -> list[Path]:
    return sorted((build / target / "lib").glob("*.o"))


def call_graph(elf: Path) -> dict[str, set[str]]:
    """Function -> functions it calls or tail-calls, from the disassembly of the ELF."""
    dis = fwtools._run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)]).stdout
    graph: dict[str, set[str]] = {}
    fn = None
    for line in dis.splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if m:
            fn = m.group(1)
            graph[fn] = set()
            continue
        m = re.search(r"\s(bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)>", line)
        if m and fn and m.group(2) != fn:
            graph[fn].add(m.group(2))
    return graph


def reachable(graph: dict[str, set[str]], root: str) -> set[str]:
    seen, todo = {root}, [root]
    while todo:
        for g in graph.get(todo.pop(), ()):
            if g not in seen:
                seen.add(g)
                todo.append(g)
    return seen


def static_stack(graph: dict[str, set[str]], su: dict[str, dict[str, Any]], root: str,
                 skip: tuple[str, ...] = ()) -> tuple[int, list[str]]:
    """Deepest chain of -fstack-usage frames below `root` in the call graph. Functions without a
    .su entry (newlib) count 0 bytes and are listed in the returned chain with a '?' suffix.
    Functions whose name contains one of `skip` are left out (what the replay does not run)."""
    memo: dict[str, tuple[int, list[str]]] = {}

    def depth(f: str, seen: frozenset[str]) -> tuple[int, list[str]]:
        if f in memo:
            return memo[f]
        own = su.get(f, {}).get("bytes", 0)
        best: tuple[int, list[str]] = (0, [])
        for g in sorted(graph.get(f, ())):
            if g not in seen and not any(k in g for k in skip):
                best = max(best, depth(g, seen | {g}), key=lambda t: t[0])
        res = (own + best[0], [f if f in su else f + "?"] + best[1])
        memo[f] = res
        return res

    return depth(root, frozenset({root}))


def replay_address_counts(t: fwtools.Target, elf: Path, inp: Path, work: Path, tag: str,
                          inside: list[tuple[int, int]]) -> dict[int, int]:
    """Executions of each instruction address within `inside` (address ranges) over the replay of
    `inp`: the plugin's snapshots at the call of vsa2_fw_replay in main and after it."""
    out, counts = work / f"{tag}_snap.out", work / f"{tag}_snap.counts"
    fwtools.run_qemu(t, elf, inp, out, marks=fwtools.call_site(elf, "main", "vsa2_fw_replay"), counts=counts,
                     snap=True)
    a, b = fwtools.read_snapshots(counts)[:2]
    return {pc: n - a.get(pc, 0) for pc, n in b.items()
            if n != a.get(pc, 0) and any(lo <= pc < hi for lo, hi in inside)}


def replay_counts(t: fwtools.Target, elf: Path, inp: Path, work: Path, tag: str, funcs: dict[str, tuple[int, int]],
                  below: set[str]) -> tuple[dict[str, Any], np.ndarray, dict[str, dict[str, float]], dict[str, float]]:
    """Replay `inp` on target t under QEMU with the counting plugin: the replay output, the
    instructions of each vsa2_step, the flat per-function profile per mode, and the estimated
    cycles per step per mode (vsa2gen/bench/cycles.py on the per-address counts of the functions
    vsa2_step can reach)."""
    out, counts = work / f"{tag}.out", work / f"{tag}.counts"
    step = link_name("vsa2_step", t.precision)  # the symbol of vsa2_step in this precision
    marks = [a for w in ("vsa2_fw_step_free", "vsa2_fw_step_react") for a in fwtools.call_site(elf, w, step)]
    fwtools.run_qemu(t, elf, inp, out, marks=marks, ranges=list(funcs.values()), counts=counts)
    res = fwtools.read_output(out)
    recs, in_func, _ = fwtools.read_counts(counts)
    # The interval from the call instruction to the one after it holds the call itself and all of
    # vsa2_step; minus the call, what the function executes (callgrind's inclusive count).
    free = [n - 1 for k, n in fwtools.intervals(recs, 0, (1,))]
    react = [n - 1 for k, n in fwtools.intervals(recs, 2, (3,))]
    per_step = np.zeros(len(res["rc"]), dtype=np.int64)
    mb = res["mode_before"]
    if len(free) != int(np.sum(mb != fwtools.MODE_REACT)) or len(react) != int(np.sum(mb == fwtools.MODE_REACT)):
        raise RuntimeError(f"{tag}: {len(free)} + {len(react)} counted steps do not match the replay's modes")
    per_step[mb != fwtools.MODE_REACT] = free
    per_step[mb == fwtools.MODE_REACT] = react
    # Flat profiles: instructions per step in each function vsa2_step can reach (they also run in
    # vsa2_runtime_init, once per replay: negligible). Free motion from a replay of the steps
    # before the first reaction step; reaction from the difference to the full replay.
    n_free = int(np.argmax(mb == fwtools.MODE_REACT)) if np.any(mb == fwtools.MODE_REACT) else len(mb)
    head, head_out, head_counts = work / f"{tag}_free.in", work / f"{tag}_free.out", work / f"{tag}_free.counts"
    src = fwtools.read_input(inp)
    fwtools.write_input(head, src["cfg"], src["x0"], src["states"][:n_free], src["tau"][:n_free], t.precision)
    fwtools.run_qemu(t, elf, head, head_out, ranges=list(funcs.values()), counts=head_counts)
    _, in_func_free, _ = fwtools.read_counts(head_counts)
    n_react = len(mb) - n_free
    profile = {"free": {f: a / n_free for f, a in zip(funcs, in_func_free) if a and f in below},
               "reaction": {f: (b - a) / n_react for f, a, b in zip(funcs, in_func_free, in_func)
                            if b - a and f in below} if n_react else {}}
    profile = {m: dict(sorted(v.items(), key=lambda kv: -kv[1])) for m, v in profile.items()}
    inside = [funcs[f] for f in below if f in funcs]
    insns = cycles.disassemble(elf)
    c_head = replay_address_counts(t, elf, head, work, f"{tag}_free", inside)
    c_all = replay_address_counts(t, elf, inp, work, tag, inside)
    c_react = {pc: n - c_head.get(pc, 0) for pc, n in c_all.items() if n != c_head.get(pc, 0)}
    est = {"free": cycles.estimate(insns, c_head, t.name) / n_free,
           "reaction": cycles.estimate(insns, c_react, t.name) / n_react if n_react else float("nan")}
    return res, per_step, profile, est


def commanded_counts(t: fwtools.Target, elf: Path, inp: Path, work: Path,
                     tag: str) -> tuple[dict[str, Any], np.ndarray, np.ndarray, str]:
    """Replay the commanded run `inp` on target t under QEMU with markers on the two call sites of
    vsa2_step and on vsa2_step's calls of the generator's per-step evaluation (pl_step of
    c_runtime/vsa2_plan.c, out of line in vsa2_step): the replay output, the instructions of each
    vsa2_step, those of the generator in each step (0 in reaction), and where they were counted.
    Where a compiler inlines pl_step into vsa2_step, the generator is counted at the replay's own
    evaluation of its copy of the plan instead (vsa2_fw_plan_eval: the same code plus the checks
    of vsa2_plan_eval). No flat profile here: the commands' planning runs functions vsa2_step can
    reach too (the watchdog's stop), outside the steps."""
    out, counts = work / f"{tag}.out", work / f"{tag}.counts"
    step = link_name("vsa2_step", t.precision)
    marks = [a for w in ("vsa2_fw_step_free", "vsa2_fw_step_react") for a in fwtools.call_site(elf, w, step)]
    sites = fwtools.call_sites(elf, step, "pl_step")
    where = "pl_step called from vsa2_step"
    if not sites or len(sites) > 2:  # at most 8 markers
        sites = fwtools.call_sites(elf, "vsa2_fw_plan_eval", link_name("vsa2_plan_eval", t.precision))
        where = "vsa2_plan_eval on the replay's copy of the plan"
    marks += [a for s in sites for a in s]
    fwtools.run_qemu(t, elf, inp, out, marks=marks, counts=counts)
    res = fwtools.read_output(out)
    recs, _, _ = fwtools.read_counts(counts)
    free = [n - 1 for k, n in fwtools.intervals(recs, 0, (1,))]
    react = [n - 1 for k, n in fwtools.intervals(recs, 2, (3,))]
    mb = res["mode_before"]
    if (len(free), len(react)) != (int(np.sum(mb != fwtools.MODE_REACT)), int(np.sum(mb == fwtools.MODE_REACT))):
        raise RuntimeError(f"{tag}: {len(free)} + {len(react)} counted steps do not match the replay's modes")
    per_step = np.zeros(len(mb), dtype=np.int64)
    per_step[mb != fwtools.MODE_REACT] = free
    per_step[mb == fwtools.MODE_REACT] = react
    # The generator's instructions, attributed to the step being evaluated (the replay's copy is
    # evaluated before its step; a step may call pl_step more than once: step 0).
    per_gen = np.zeros(len(mb), dtype=np.int64)
    if where == "pl_step called from vsa2_step":
        k, begin = -1, 0
        for m, n in recs:
            if m in (0, 2):
                k += 1
            elif m % 2 == 0:
                begin = n
            elif m >= 4:
                per_gen[k] += n - begin - 1
    else:
        per_gen[(res["gen"] & fwtools.GEN_EVALUATED) != 0] = [n - 1 for _, n in fwtools.intervals(recs, 4, (5,))]
    return res, per_step, per_gen, where


def generator_counts(res: dict[str, Any], per_gen: np.ndarray) -> dict[str, Any]:
    """The generator's instructions per evaluation, mean and max, while moving (a derivative of q_d or
    sigma_d not zero) and at rest, over the steps that plan nothing; the steps that plan the watchdog's
    stop apart (their count and largest cost)."""
    g = res["gen"]
    ev = (g & fwtools.GEN_EVALUATED) != 0
    stop = ev & ((g & fwtools.GEN_STOP) != 0)
    moving = ev & ~stop & ((g & fwtools.GEN_MOVING) != 0)
    rest = ev & ~stop & ((g & fwtools.GEN_MOVING) == 0)
    m, r = stats(per_gen[moving]), stats(per_gen[rest])
    return {"generator_instructions_per_step_moving": m["mean"], "generator_instructions_per_step_moving_max": m["max"],
            "generator_steps_moving": m["steps"], "generator_instructions_per_step_rest": r["mean"],
            "generator_instructions_per_step_rest_max": r["max"], "generator_steps_rest": r["steps"],
            "generator_stop_planning_steps": int(np.sum(stop)),
            "generator_instructions_stop_planning_max": int(per_gen[stop].max()) if stop.any() else 0,
            "generator_reference_mismatches": int(np.sum((g & fwtools.GEN_MISMATCH) != 0))}


def run_target(build: Path, name: str, work: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Both replays (fwtools.LAWS) on target `name`: the paper law's output and the target's report
    entry, with the robust law's output and per-step counts under the private keys _robust_res,
    _robust_per_step (main compares them with the host)."""
    t = fwtools.TARGETS[name]
    elf = build / name / "replay.elf"
    step = link_name("vsa2_step", t.precision)
    funcs = fwtools.functions(elf)
    graph = call_graph(elf)
    below = reachable(graph, step)
    res, per_step, profile, est = replay_counts(t, elf, build / f"replay_in_{t.precision}.bin", work, name, funcs,
                                                below)
    rob_res, rob_per_step, rob_profile, rob_est = replay_counts(
        t, elf, build / f"replay{fwtools.LAWS['robust']}_in_{t.precision}.bin", work, f"{name}_robust", funcs, below)
    cmd_res, cmd_per_step, cmd_gen, cmd_where = commanded_counts(
        t, elf, build / f"replay{fwtools.COMMANDED}_in_{t.precision}.bin", work, f"{name}_commanded")
    objs = lib_objects(build, name)
    lib_defined = {s for o in objs for s in fwtools.symbols(o)}
    linked_text = sum(b - a for f, (a, b) in funcs.items() if f in lib_defined)
    sz = fwtools.sizes(objs)
    elf_sz = fwtools.sizes([elf])
    su = fwtools.stack_usage(sorted((build / name / "lib").glob("*.su")))
    # The paper replay runs law = 0 with the profile reference: the static bound it is compared with
    # leaves the robust law's frames out, and the commanded reference's stop planning (pl_stop: the
    # watchdog's, planned inside the step). The bound over everything is static_stack_bytes_all_laws.
    static_bytes, chain = static_stack(graph, su, step, skip=("robust", "pl_stop"))
    static_all, chain_all = static_stack(graph, su, step)
    # The robust replay's own bound: without the commanded reference's generator (pl_step), which
    # runs only in the commanded replay (its watchdog's stop plans inside the step).
    static_rob, chain_rob = static_stack(graph, su, step, skip=("pl_step",))
    undef = fwtools.undefined_symbols(objs)
    return res, {
        "cpu": t.cpu, "board": t.board, "precision": t.precision,
        "text_bytes": sz["total"]["text"], "data_bytes": sz["total"]["data"], "bss_bytes": sz["total"]["bss"],
        "objects": {k: v for k, v in sz.items() if k != "total"},
        "linked_library_code_bytes": linked_text,
        "profile_instructions_per_step": {m: {f: round(v, 1) for f, v in p.items()} for m, p in profile.items()},
        "cycles_per_step_free_est": est["free"], "cycles_per_step_reaction_est": est["reaction"],
        "elf_text_bytes": elf_sz["replay.elf"]["text"], "elf_data_bytes": elf_sz["replay.elf"]["data"],
        "elf_bss_bytes": elf_sz["replay.elf"]["bss"],
        "max_stack_bytes": int(res["max_stack_bytes"]),
        "static_stack_bytes": static_bytes, "static_stack_chain": chain, "static_stack_bytes_all_laws": static_all,
        "stack_per_function": {f: v["bytes"] for f, v in sorted(su.items())},
        "undefined_symbols": undef,
        "forbidden_symbols": [s for s in undef if s not in ALLOWED[t.precision]],
        "runtime_struct_bytes": int(res["runtime_bytes"]),
        "robust": {"max_stack_bytes": int(rob_res["max_stack_bytes"]), "static_stack_bytes_all_laws": static_all,
                   "static_stack_bytes": static_rob, "static_stack_chain": chain_rob,
                   "cycles_per_step_free_est": rob_est["free"], "cycles_per_step_reaction_est": rob_est["reaction"],
                   "static_stack_chain_all_laws": chain_all,
                   "profile_instructions_per_step": {m: {f: round(v, 1) for f, v in p.items()}
                                                     for m, p in rob_profile.items()}},
        "commanded": {"max_stack_bytes": int(cmd_res["max_stack_bytes"]), "static_stack_bytes_all_laws": static_all,
                      "generator_counted_at": cmd_where, **generator_counts(cmd_res, cmd_gen)},
        "_per_step": per_step, "_robust_res": rob_res, "_robust_per_step": rob_per_step,
        "_commanded_res": cmd_res, "_commanded_per_step": cmd_per_step,
    }


def stats(v: np.ndarray) -> dict[str, float]:
    return {"mean": float(np.mean(v)), "min": int(np.min(v)), "max": int(np.max(v)), "steps": int(v.size)} \
        if v.size else {"mean": float("nan"), "min": 0, "max": 0, "steps": 0}


def step_counts(res: dict[str, Any], per_step: np.ndarray) -> dict[str, float]:
    """Mean and max instructions per vsa2_step in free motion and in reaction (by mode_before)."""
    mb = res["mode_before"]
    f, r = stats(per_step[mb == fwtools.MODE_TRACK]), stats(per_step[mb == fwtools.MODE_REACT])
    return {"instructions_per_step_free": f["mean"], "instructions_per_step_free_max": f["max"],
            "instructions_per_step_reaction": r["mean"], "instructions_per_step_reaction_max": r["max"]}


def host_counts(cnt: dict[str, Any]) -> dict[str, float]:
    return {"instructions_per_step_free": cnt["free"]["mean"],
            "instructions_per_step_reaction": cnt["reaction"]["mean"]}


def trajectory_info(traj: Any) -> dict[str, Any]:
    mode = traj["mode"]
    return {"steps": int(mode.size), "dt": float(traj["t"][1] - traj["t"][0]),
            "free_steps": int(np.sum(mode == 0)), "reaction_steps": int(np.sum(mode == 1)),
            "scenario": json.loads(str(traj["scenario"]))}


def host_runs(build: Path, precision: str, work: Path,
              sfx: str = "") -> tuple[dict[str, Any], dict[str, Any], list[np.ndarray]]:
    """The host replays of replay{sfx}_in_{precision}.bin (fwtools.LAWS): reference output,
    callgrind counts per mode, outputs with the 2-ulp shifted libm."""
    exe = build / "host" / f"replay_{precision}"
    inp = build / f"replay{sfx}_in_{precision}.bin"
    out = work / f"host{sfx}_{precision}.out"
    cg = work / f"callgrind{sfx}_{precision}.out"
    fwtools.run_callgrind(exe, inp, out, cg)
    ref = fwtools.read_output(out)
    cnt = {}
    for mode, wrapper in (("free", "vsa2_fw_step_free"), ("reaction", "vsa2_fw_step_react")):
        calls, ir = fwtools.callgrind_inclusive(cg, wrapper, link_name("vsa2_step", precision))
        cnt[mode] = {"calls": calls, "mean": ir / calls if calls else float("nan")}
    shifted = []
    for shift in ULP_SHIFTS:
        o = work / f"ulp{sfx}_{precision}_{shift}.out"
        fwtools._run([build / "host" / f"replay_{precision}_ulp", inp, o], env_extra={"VSA2_ULP_SHIFT": shift})
        shifted.append(fwtools.read_output(o))
    return ref, cnt, shifted


def compare(name: str, tgt: dict[str, Any], ref: dict[str, Any], shifted: list[dict[str, Any]]) -> dict[str, Any]:
    d = np.abs(tgt["tau"] - ref["tau"]).max(axis=1)
    env = max(float(np.abs(s["tau"] - ref["tau"]).max()) for s in shifted)
    free = ref["mode_before"] == fwtools.MODE_TRACK
    return {
        "replay_max_abs_diff": float(d.max()),
        "replay_max_abs_diff_free": float(d[free].max()) if free.any() else 0.0,
        "replay_max_abs_diff_reaction": float(d[~free].max()) if (~free).any() else 0.0,
        "replay_max_abs_torque": float(np.abs(ref["tau"]).max()),
        "replay_ulp_envelope": env,
        "replay_tolerance": TOL_FACTOR * env,
        "replay_steps": int(d.size),
        "replay_mode_mismatches": int(np.sum(tgt["mode_after"] != ref["mode_after"])),
        "replay_rc_mismatches": int(np.sum(tgt["rc"] != ref["rc"])),
        "replay_command_rc_mismatches": int(np.sum(tgt["cmd_rc"] != ref["cmd_rc"])),
        "replay_ok": bool(d.max() <= TOL_FACTOR * env and np.all(tgt["mode_after"] == ref["mode_after"])
                          and np.all(tgt["rc"] == ref["rc"]) and np.all(tgt["cmd_rc"] == ref["cmd_rc"])
                          and tgt["init_rc"] == 0),
    }


def _row(label: str, vals: list[str]) -> str:
    """A table row without its last cell (the caller appends the target column)."""
    return f"| {label} | " + " | ".join(vals) + " |"


def _step_rows(S: dict[str, dict[str, Any]], names: list[str], free_target: str = "") -> list[str]:
    """The per-step rows of a replay's table (S: the replay's entry per target): instructions in
    free motion and reaction, estimated cycles, agreement with the host."""
    return [
        _row("instructions / vsa2_step, free motion (mean, max)",
             [f"{S[n]['instructions_per_step_free']:.0f}, {S[n]['instructions_per_step_free_max']}" for n in names])
        + f"{free_target} |",
        _row("instructions / vsa2_step, reaction (mean, max)",
             [f"{S[n]['instructions_per_step_reaction']:.0f}, {S[n]['instructions_per_step_reaction_max']}"
              for n in names]) + " |",
        _row(CYCLES_LABEL, [f"{S[n]['cycles_per_step_free_est']:.0f}, {S[n]['cycles_per_step_reaction_est']:.0f}"
                            for n in names]) + " |",
        _row("replay max abs torque diff vs host (tolerance)",
             [f"{S[n]['replay_max_abs_diff']:.3g} ({S[n]['replay_tolerance']:.3g})" for n in names]) + " |",
    ]


def _host_line(H: dict[str, Any]) -> str:
    return (f"Host (x86-64, gcc, callgrind): free motion {H['instructions_per_step_free']:.0f}, reaction "
            f"{H['instructions_per_step_reaction']:.0f} instructions per vsa2_step (f64); f32: "
            f"{H['f32']['instructions_per_step_free']:.0f} / {H['f32']['instructions_per_step_reaction']:.0f}.")


def _profile_lines(S: dict[str, dict[str, Any]], names: list[str], what: str, how: str) -> list[str]:
    lines = []
    for n in names:
        for mode, prof in S[n]["profile_instructions_per_step"].items():
            top = ", ".join(f"{f} {v:.0f}" for f, v in list(prof.items())[:12])
            lines += [f"Profile {n}, {what}{mode} (instructions per step by function, {how}): {top}.", ""]
    return lines


def markdown(rep: dict[str, Any]) -> str:
    T, H = rep["targets"], rep["host"]
    names = list(T)
    lines = ["# Firmware report", "",
             f"Trajectory: {rep['trajectory']['steps']} steps at dt = {rep['trajectory']['dt']} s "
             f"({rep['trajectory']['free_steps']} free motion, {rep['trajectory']['reaction_steps']} reaction), "
             "recorded in closed loop (firmware/record.py).", "",
             "| | " + " | ".join(f"{n} ({T[n]['cpu']})" for n in names) + " | target |",
             "|---|" + "---|" * len(names) + "---|",
             _row("library .text / .data / .bss [B]", [f"{T[n]['text_bytes']} / {T[n]['data_bytes']} / "
                                                       f"{T[n]['bss_bytes']}" for n in names]) + f" .text <= {TARGET_TEXT_BYTES} (M4F) |",
             _row("library code linked into the replay (--gc-sections) [B]",
                 [str(T[n]["linked_library_code_bytes"]) for n in names]) + " |",
             _row("replay ELF .text / .data / .bss [B]", [f"{T[n]['elf_text_bytes']} / {T[n]['elf_data_bytes']} / "
                                                         f"{T[n]['elf_bss_bytes']}" for n in names]) + " |",
             _row("sizeof(vsa2_runtime) [B]", [str(T[n]["runtime_struct_bytes"]) for n in names]) + f" <= {TARGET_RUNTIME_BYTES} |",
             _row("stack of one vsa2_step, measured [B]", [str(T[n]["max_stack_bytes"]) for n in names]) + f" <= {TARGET_STACK_BYTES} |",
             _row("stack, static (library frames) [B]", [str(T[n]["static_stack_bytes"]) for n in names]) + " |",
             *_step_rows(T, names, f" <= {TARGET_INSN_FREE_M4F}, <= {TARGET_INSN_FREE_MAX_M4F} (M4F)"),
             _row("undefined symbols (library)", [" ".join(T[n]["undefined_symbols"]) for n in names]) + " libm only |",
             "", _host_line(H), ""]
    lines += _profile_lines(T, names, "", "exclusive, QEMU plugin")
    lines += robust_markdown(rep)
    lines += commanded_markdown(rep)
    lines.append("Stack per function (-fstack-usage, bytes):")
    lines.append("")
    lines.append("| function | " + " | ".join(names) + " |")
    lines.append("|---|" + "---|" * len(names))
    funcs = sorted(set().union(*(T[n]["stack_per_function"] for n in names)))
    for f in funcs:
        lines.append(f"| {f} | " + " | ".join(str(T[n]["stack_per_function"].get(f, "")) for n in names) + " |")
    lines.append("")
    return "\n".join(lines)


def robust_markdown(rep: dict[str, Any]) -> list[str]:
    """The report's section on the replay with the robust law."""
    T, H, tr = rep["targets"], rep["host"]["robust"], rep["trajectory_robust"]
    names = list(T)
    R = {n: T[n]["robust"] for n in names}
    lines = ["## Robust law (cfg.law = VSA2_LAW_ROBUST)", "",
             f"Trajectory: the same scenario with the robust law in the loop, {tr['steps']} steps "
             f"({tr['free_steps']} free motion, {tr['reaction_steps']} reaction: retract and stiffness drop).", "",
             "| | " + " | ".join(names) + " | target |",
             "|---|" + "---|" * len(names) + "---|",
             _row("stack of one vsa2_step, measured (static, both laws) [B]",
                 [f"{R[n]['max_stack_bytes']} ({R[n]['static_stack_bytes_all_laws']})" for n in names])
             + f" <= {TARGET_STACK_BYTES} |",
             *_step_rows(R, names), "", _host_line(H), ""]
    lines += _profile_lines(R, names, "robust law, ", "exclusive")
    return lines


def commanded_markdown(rep: dict[str, Any]) -> list[str]:
    """The report's section on the commanded run (cfg.reference = VSA2_REF_COMMAND, robust law)."""
    T, H, tr = rep["targets"], rep["host"]["commanded"], rep["trajectory_commanded"]
    names = list(T)
    C = {n: T[n]["commanded"] for n in names}
    sc = tr["scenario"]
    return ["## Commanded motion (cfg.reference = VSA2_REF_COMMAND, robust law)", "",
            f"Trajectory: the commanded scenario, {tr['steps']} steps ({tr['free_steps']} free motion, "
            f"{tr['reaction_steps']} reaction), {sc['commands']} commands from the host ({sc['refused']} refused "
            "while reacting).", "",
            "| | " + " | ".join(names) + " | target |",
            "|---|" + "---|" * len(names) + "---|",
            _row("reference generator, instructions / step moving (mean, max)",
                 [f"{C[n]['generator_instructions_per_step_moving']:.1f}, "
                  f"{C[n]['generator_instructions_per_step_moving_max']}" for n in names])
            + f" <= {TARGET_INSN_GENERATOR_M4F} (M4F) |",
            _row("reference generator, instructions / step at rest (mean, max)",
                 [f"{C[n]['generator_instructions_per_step_rest']:.1f}, {C[n]['generator_instructions_per_step_rest_max']}"
                  for n in names]) + f" <= {TARGET_INSN_GENERATOR_M4F} (M4F) |",
            _row("the watchdog's stop, planned in its step (steps, instructions)",
                 [f"{C[n]['generator_stop_planning_steps']}, {C[n]['generator_instructions_stop_planning_max']}"
                  for n in names]) + " |",
            _row("stack of one vsa2_step, measured (static, both laws) [B]",
                 [f"{C[n]['max_stack_bytes']} ({C[n]['static_stack_bytes_all_laws']})" for n in names])
            + f" <= {TARGET_STACK_BYTES} |",
            _row("instructions / vsa2_step, free motion (mean, max)",
                 [f"{C[n]['instructions_per_step_free']:.0f}, {C[n]['instructions_per_step_free_max']}" for n in names])
            + " |",
            _row("instructions / vsa2_step, reaction (mean, max)",
                 [f"{C[n]['instructions_per_step_reaction']:.0f}, {C[n]['instructions_per_step_reaction_max']}"
                  for n in names]) + " |",
            _row("replay max abs torque diff vs host (tolerance)",
                 [f"{C[n]['replay_max_abs_diff']:.3g} ({C[n]['replay_tolerance']:.3g})" for n in names]) + " |", "",
            f"Host (x86-64, gcc, callgrind): free motion {H['instructions_per_step_free']:.0f}, reaction "
            f"{H['instructions_per_step_reaction']:.0f} instructions per vsa2_step (f64).", ""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", type=Path, default=fwtools.BUILD)
    args = ap.parse_args(argv)
    build = args.build_dir
    trajs = {law: np.load(build / f"trajectory{sfx}.npz") for law, sfx in fwtools.LAWS.items()}
    rep: dict[str, Any] = {"targets": {}, "host": {}}
    failures = []
    with tempfile.TemporaryDirectory(prefix="vsa2fw.") as tmp:
        work = Path(tmp)
        host = {p: host_runs(build, p, work) for p in ("f32", "f64")}
        host_rob = {p: host_runs(build, p, work, fwtools.LAWS["robust"]) for p in ("f32", "f64")}
        host_cmd = {p: host_runs(build, p, work, fwtools.COMMANDED) for p in ("f32", "f64")}
        for name, t in fwtools.TARGETS.items():
            res, info = run_target(build, name, work)
            rob_res, rob_per_step = info.pop("_robust_res"), info.pop("_robust_per_step")
            cmd_res, cmd_per_step = info.pop("_commanded_res"), info.pop("_commanded_per_step")
            ref, _, shifted = host[t.precision]
            info.update(step_counts(res, info.pop("_per_step")))
            info.update(compare(name, res, ref, shifted))
            ref, _, shifted = host_rob[t.precision]
            info["robust"].update(step_counts(rob_res, rob_per_step))
            info["robust"].update(compare(name, rob_res, ref, shifted))
            ref, _, shifted = host_cmd[t.precision]
            info["commanded"].update(step_counts(cmd_res, cmd_per_step))
            info["commanded"].update(compare(name, cmd_res, ref, shifted))
            rep["targets"][name] = info
            if not info["commanded"]["replay_ok"] or info["commanded"]["generator_reference_mismatches"]:
                failures.append(f"{name}: commanded replay differs from the host beyond tolerance, in modes/return "
                                "codes, or the generator alone from the runtime's reference")
            if not info["replay_ok"]:
                failures.append(f"{name}: replay differs from the host beyond tolerance or in modes/return codes")
            if not info["robust"]["replay_ok"]:
                failures.append(f"{name}: robust-law replay differs from the host beyond tolerance "
                                "or in modes/return codes")
            if info["forbidden_symbols"]:
                failures.append(f"{name}: library references {info['forbidden_symbols']}")
    for p in ("f32", "f64"):
        rep["host"][p] = host_counts(host[p][1])
    # The contract keys hold the double-precision host build (the M7's precision; f32 alongside).
    rep["host"].update(rep["host"]["f64"])
    rep["host"]["robust"] = {**host_counts(host_rob["f64"][1]), "f32": host_counts(host_rob["f32"][1])}
    rep["host"]["commanded"] = {**host_counts(host_cmd["f64"][1]), "f32": host_counts(host_cmd["f32"][1])}
    rep["host"]["compiler"] = "host cc " + fwtools._run(["cc", "-dumpfullversion"]).stdout.strip()
    rep["trajectory"] = trajectory_info(trajs["paper"])
    rep["trajectory_robust"] = trajectory_info(trajs["robust"])
    rep["trajectory_commanded"] = trajectory_info(np.load(build / f"trajectory{fwtools.COMMANDED}.npz"))
    m4 = rep["targets"]["m4f"]
    rep["footprint_targets"] = {
        "m4f_text_bytes": {"measured": m4["text_bytes"], "target": TARGET_TEXT_BYTES},
        "runtime_struct_bytes": {"measured": {n: v["runtime_struct_bytes"] for n, v in rep["targets"].items()},
                                 "target": TARGET_RUNTIME_BYTES},
        "stack_bytes": {"measured": {n: v["max_stack_bytes"] for n, v in rep["targets"].items()},
                        "target": TARGET_STACK_BYTES},
        "robust_stack_bytes": {"measured": {n: v["robust"]["max_stack_bytes"] for n, v in rep["targets"].items()},
                               "target": TARGET_STACK_BYTES},
        "m4f_instructions_per_step_free": {"measured": m4["instructions_per_step_free"], "target": TARGET_INSN_FREE_M4F},
        "m4f_instructions_per_step_free_max": {"measured": m4["instructions_per_step_free_max"],
                                               "target": TARGET_INSN_FREE_MAX_M4F},
        "m4f_generator_instructions_per_step_max": {
            "measured": max(m4["commanded"]["generator_instructions_per_step_moving_max"],
                            m4["commanded"]["generator_instructions_per_step_rest_max"]),
            "target": TARGET_INSN_GENERATOR_M4F},
    }
    for v in rep["footprint_targets"].values():
        m = v["measured"]
        v["met"] = {n: x <= v["target"] for n, x in m.items()} if isinstance(m, dict) else m <= v["target"]
    rep["acceptance_failures"] = failures
    (build / "report.json").write_text(json.dumps(rep, indent=2) + "\n")
    (build / "report.md").write_text(markdown(rep))
    for msg in failures:
        print(f"firmware report: FAIL {msg}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
