"""`make firmware`: both Cortex-M ELFs replay the recorded closed loop under QEMU; report.json.

Both laws are replayed: the paper's (the runtime's default) and the robust law (docs/robust.md),
each on its own recording of the collision scenario. Independent expectations: the host replay of
each recording must reproduce the torques the closed loop computed (a separate build of the same C,
fed the same states: bit for bit in double precision); each target must agree with the host build of
its precision to within the tolerance from the 2-ulp perturbed libm (firmware/ulp_shim.c), with
identical modes and return codes; the measured stack must cover the static sum of the library's
frames; the allow-list of undefined symbols is the libm of the target's precision. Footprint targets
are reported, not asserted (see docs/firmware.md).
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "firmware"))
import fwtools  # noqa: E402
import buildlock  # noqa: E402
import toolcheck  # noqa: E402

pytestmark = toolcheck.skip_unless(*toolcheck.ARM, *toolcheck.QEMU, "valgrind", *toolcheck.PLUGIN)

BUILD = ROOT / "build" / "firmware"


@pytest.fixture(scope="module")
def report() -> dict:
    res = buildlock.make("-s", "firmware", capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads((BUILD / "report.json").read_text())


def test_report_contract_keys(report: dict) -> None:
    for name in ("m4f", "m7"):
        t = report["targets"][name]
        for key in ("text_bytes", "data_bytes", "bss_bytes", "elf_text_bytes", "max_stack_bytes",
                    "instructions_per_step_free", "instructions_per_step_reaction", "replay_max_abs_diff"):
            assert isinstance(t[key], (int, float)) and t[key] >= 0, (name, key)
        assert isinstance(t["undefined_symbols"], list)
        assert t["instructions_per_step_free"] > 0 and t["instructions_per_step_reaction"] > 0
    for key in ("instructions_per_step_free", "instructions_per_step_reaction"):
        assert report["host"][key] > 0
    assert (BUILD / "report.md").read_text().startswith("# Firmware report")


@pytest.mark.parametrize("law", list(fwtools.LAWS))
def test_host_replay_reproduces_the_closed_loop_bit_for_bit(report: dict, tmp_path: Path, law: str) -> None:
    sfx = fwtools.LAWS[law]
    traj = np.load(BUILD / f"trajectory{sfx}.npz")
    inp = BUILD / f"replay{sfx}_in_f64.bin"
    assert fwtools.read_input(inp)["cfg"][fwtools.LAW_INDEX] == {"paper": 0, "robust": 1}[law]
    out = tmp_path / "host.out"
    subprocess.run([BUILD / "host" / "replay_f64", inp, out], check=True, timeout=60)
    res = fwtools.read_output(out)
    assert res["init_rc"] == 0 and np.all(res["rc"] == 0)
    np.testing.assert_array_equal(res["tau"], traj["tau"])
    np.testing.assert_array_equal(res["mode_after"], traj["mode"])
    # The recording holds both phases the instruction counts are split by, in this order: free
    # motion up to the detection, reaction from there on.
    mode = traj["mode"]
    k = int(np.argmax(mode == fwtools.MODE_REACT))
    assert k > 1000 and mode.size - k > 1000
    assert np.all(mode[:k] == fwtools.MODE_TRACK) and np.all(mode[k:] == fwtools.MODE_REACT)
    info = report["trajectory" if law == "paper" else "trajectory_robust"]
    assert (info["free_steps"], info["reaction_steps"]) == (k, mode.size - k)


@pytest.mark.parametrize("name", ["m4f", "m7"])
def test_target_replay_matches_host_within_tolerance(report: dict, name: str) -> None:
    t = report["targets"][name]
    assert t["replay_rc_mismatches"] == 0 and t["replay_mode_mismatches"] == 0
    assert t["replay_ulp_envelope"] > 0  # the perturbed libm did change the torques
    assert t["replay_max_abs_diff"] <= t["replay_tolerance"]
    # The tolerance itself is a rounding-level figure, far below the torque scale.
    rel = 1e-2 if t["precision"] == "f32" else 1e-9
    assert t["replay_tolerance"] <= rel * t["replay_max_abs_torque"]


@pytest.mark.parametrize("name", ["m4f", "m7"])
def test_library_symbols_and_stack(report: dict, name: str) -> None:
    t = report["targets"][name]
    assert t["forbidden_symbols"] == []
    if name == "m4f":
        freestanding = ("memcpy", "memmove", "memset", "memcmp")
        assert [s for s in t["undefined_symbols"] if s not in freestanding and not s.endswith("f")] == []
        assert not [s for s in t["undefined_symbols"] if s.startswith("__aeabi_d")]
    # Measured (painted stack, libm included) >= static (library .su frames only), less the frame of
    # a leaf shrink-wrapped onto a path the replay never takes: vsa2_sincos_wide (32 B on the M4F)
    # sets up its frame only for the libm fallback beyond |x| = pi/2.
    assert t["static_stack_bytes"] - 32 <= t["max_stack_bytes"] <= t["static_stack_bytes"] + 512


def test_track_kernel_has_the_sincos_inline(report: dict) -> None:
    # VSA2_INLINE_MATH (flatten): on the M4F the track kernel has its own copy of the common path
    # of each VSA2_SINCOS of its C and calls out of line only the wide range, once per pair.
    assert report["targets"]["m4f"]["replay_ok"]
    elf = BUILD / "m4f" / "replay.elf"
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                         capture_output=True, text=True, check=True).stdout
    body = dis.split("<vsa2_k_track>:\n", 1)[1].split("\n\n", 1)[0]
    calls = re.findall(r"\sbl\s+[0-9a-f]+ <([^>]+)>", body)
    c = (ROOT / "generated" / "vsa2.c").read_text()
    track = c.split("static VSA2_INLINE_MATH void vsa2_k_track(", 1)[1].split("\n}\n", 1)[0]
    assert "vsa2_sincos" not in calls
    assert calls.count("vsa2_sincos_wide") == track.count("VSA2_SINCOS(") == 3


def test_instruction_counts_agree_between_counters(report: dict) -> None:
    # QEMU (Thumb-2) and callgrind (x86-64) count different ISAs of the same double-precision C:
    # the counts must agree in order of magnitude. The per-function profile (plugin ranges, separate
    # runs) must add up to the per-step counts from the markers, in each mode.
    m7, host = report["targets"]["m7"], report["host"]
    for mode in ("free", "reaction"):
        assert 0.5 < m7[f"instructions_per_step_{mode}"] / host[f"instructions_per_step_{mode}"] < 2.0
    for t in report["targets"].values():
        for mode in ("free", "reaction"):
            total = sum(t["profile_instructions_per_step"][mode].values())
            assert total == pytest.approx(t[f"instructions_per_step_{mode}"], rel=0.02)


@pytest.mark.parametrize("name", ["m4f", "m7"])
def test_robust_replay_matches_host_within_tolerance(report: dict, name: str) -> None:
    t = report["targets"][name]
    r = t["robust"]
    # Same modes (track, then react from the detection on) and return codes as the host, step by step.
    assert r["replay_steps"] == report["trajectory_robust"]["steps"]
    assert r["replay_rc_mismatches"] == 0 and r["replay_mode_mismatches"] == 0
    assert r["replay_max_abs_diff"] <= r["replay_tolerance"]
    assert r["replay_tolerance"] <= (1e-2 if t["precision"] == "f32" else 1e-9) * r["replay_max_abs_torque"]
    if t["precision"] == "f64":
        assert r["replay_ulp_envelope"] > 0  # the perturbed libm did change the torques
    else:
        # In float the law's sin/cos/asin/exp are the library's polynomials (newlib's sinf runs once,
        # for the start offset at step 0, below the torques' rounding), and r, which the shifted libm
        # does move, reaches the robust law's torques only through the detection: bit for bit.
        assert r["replay_ulp_envelope"] == 0 and r["replay_max_abs_diff"] == 0


@pytest.mark.parametrize("name", ["m4f", "m7"])
def test_robust_counts_and_stack(report: dict, name: str) -> None:
    t = report["targets"][name]
    r = t["robust"]
    for mode in ("free", "reaction"):
        mean, mx = r[f"instructions_per_step_{mode}"], r[f"instructions_per_step_{mode}_max"]
        assert np.isfinite(mean) and 0 < mean <= mx
        # The per-function profile (plugin ranges, separate runs) adds up to the markers' per-step counts.
        assert sum(r["profile_instructions_per_step"][mode].values()) == pytest.approx(mean, rel=0.02)
        # The robust kernel (286 operations, vsa2gen/robust.py) costs more than the tracking law.
        assert mean > t[f"instructions_per_step_{mode}"]
        # QEMU (Thumb-2) and callgrind (x86-64): same order of magnitude for the double build.
        if t["precision"] == "f64":
            assert 0.5 < mean / report["host"]["robust"][f"instructions_per_step_{mode}"] < 2.0
    # Measured (painted stack, libm included) against the static bound of the paths this replay can
    # take (both laws, without the commanded reference's generator; rt_robust is inline in vsa2_step,
    # so the paper law's reaction path can be the deeper one): less the
    # frames of the sin/cos leaves, which set up a frame only on their libm fallback beyond
    # |x| = pi/2, and 40 B for words of frames the step reserves but does not write (the probe sees
    # only writes; 36 B on the M4F since the robust kernel takes its sin/cos inline: its 300 B of
    # locals keep slots its common path leaves alone); at most 512 B of newlib frames (counted 0 in
    # the static bound) on top.
    wrapped = sum(t["stack_per_function"][f] for f in r["static_stack_chain"]
                  if f in ("vsa2_sincos", "vsa2_sincos_wide"))
    assert r["static_stack_bytes_all_laws"] == t["static_stack_bytes_all_laws"] >= r["static_stack_bytes"]
    static = r["static_stack_bytes"]  # without the commanded reference's generator, which this replay does not run
    assert static - wrapped - 40 <= r["max_stack_bytes"] <= static + 512


@pytest.mark.parametrize("name", ["m4f", "m7"])
def test_cycle_estimates_bound_the_instruction_counts(report: dict, name: str) -> None:
    """Estimated cycles per vsa2_step (the cycle model of vsa2gen/bench/cycles.py on the replay's
    per-address counts): every instruction takes at least one cycle and the step's loads (2), taken
    branches (3) and divisions (14, 30 in double on the M7) add at least 5 %; at most 3 per
    instruction (the dearest other instruction, a multiply-accumulate) plus 30 for each of up to
    20 divisions."""
    t = report["targets"][name]
    for law in (t, t["robust"]):
        for mode in ("free", "reaction"):
            insns, cyc = law[f"instructions_per_step_{mode}"], law[f"cycles_per_step_{mode}_est"]
            assert 1.05 * insns < cyc < 3.0 * insns + 30 * 20, (name, mode, insns, cyc)


def _n(text: str) -> int:
    return int(text.replace(",", ""))


def test_readme_and_docs_quote_this_report(report: dict) -> None:
    """The firmware numbers of README.md and docs/bench.md are this report's (rounded to integers),
    not retyped ones: a change that moves them must update the docs."""
    m4f = report["targets"]["m4f"]
    rob = m4f["robust"]
    readme = (ROOT / "README.md").read_text()
    m = re.search(r"report\): ([\d,]+) instructions per free-motion step on the M4F \(about ([\d,]+)\s+cycles.*?"
                  r"([\d,]+) at most.*?library `\.text` ([\d,]+) B.*?([\d,]+) B of stack per step, ([\d,]+) B of "
                  r"state.*?robust law's step takes ([\d,]+) instructions on the M4F \(about ([\d,]+) cycles; "
                  r"([\d,]+) at most", readme, re.S)
    assert m, "README's firmware paragraph changed shape"
    assert [_n(g) for g in m.groups()] == [
        round(m4f["instructions_per_step_free"]), round(m4f["cycles_per_step_free_est"]),
        m4f["instructions_per_step_free_max"], m4f["text_bytes"], m4f["max_stack_bytes"],
        m4f["runtime_struct_bytes"], round(rob["instructions_per_step_free"]), round(rob["cycles_per_step_free_est"]),
        rob["instructions_per_step_free_max"]]
    bench = (ROOT / "docs" / "bench.md").read_text()
    g = re.search(r"mean ([\d,]+) <= 1,200 and max ([\d,]+) <= 1,600", bench)
    assert g and [_n(x) for x in g.groups()] == [round(m4f["instructions_per_step_free"]),
                                                  m4f["instructions_per_step_free_max"]]
    assert f"{m4f['text_bytes']:,} B against the 16 KiB target" in bench


def test_firmware_doc_table_is_this_report(report: dict) -> None:
    """docs/firmware.md's footprint table (the paper's law) shows this report's numbers."""
    text = (ROOT / "docs" / "firmware.md").read_text()

    def row(label: str) -> list[str]:
        m = re.search(r"^\| " + re.escape(label) + r" \|([^|]+)\|([^|]+)\|([^|]*)\|", text, re.M)
        assert m, label
        return [c.strip() for c in m.groups()]

    def b(n: int) -> str:
        return f"{n:,}".replace(",", " ") + " B"

    t = report["targets"]
    h = report["host"]
    assert row("library `.text` (all objects)")[:2] == [b(t["m4f"]["text_bytes"]), b(t["m7"]["text_bytes"])]
    assert row("library code linked into the replay")[:2] == [b(t[k]["linked_library_code_bytes"]) for k in t]
    assert row("replay ELF `.text`")[:2] == [b(t[k]["elf_text_bytes"]) for k in t]
    assert row("`sizeof(vsa2_runtime)`")[:2] == [f"{t[k]['runtime_struct_bytes']} B" for k in t]
    assert row("deepest stack of one `vsa2_step`")[:2] == [
        f"{t[k]['max_stack_bytes']} B (static {t[k]['static_stack_bytes']})" for k in t]
    for label, key in (("instructions per step, free motion (mean / max)", "free"),
                       ("instructions per step, reaction (mean / max)", "reaction")):
        cells = row(label)
        assert cells[:2] == [f"{round(t[k][f'instructions_per_step_{key}'])} / {t[k][f'instructions_per_step_{key}_max']}"
                             for k in t], label
        assert cells[2] == (f"{round(h['f64'][f'instructions_per_step_{key}'])} (f64), "
                            f"{round(h['f32'][f'instructions_per_step_{key}'])} (f32)"), label
    assert row("estimated cycles per step, free motion / reaction (mean)")[:2] == [
        f"{round(t[k]['cycles_per_step_free_est'])} / {round(t[k]['cycles_per_step_reaction_est'])}" for k in t]


def test_commanded_run_replays_bit_for_bit_with_its_commands(report: dict, tmp_path: Path) -> None:
    """The commanded run (the `commanded` scenario, robust law): the host replay, given the host's
    commands at their steps, reproduces the closed loop's torques and modes bit for bit and refuses
    the same commands (VSA2_E_MODE while reacting); the replay's own copy of the plan, given the
    accepted commands, evaluates to the runtime's reference at every free-motion step."""
    traj = np.load(BUILD / f"trajectory{fwtools.COMMANDED}.npz")
    inp = BUILD / f"replay{fwtools.COMMANDED}_in_f64.bin"
    assert fwtools.read_input(inp)["commands"].shape == (len(traj["commands"]), 4)
    out = tmp_path / "host.out"
    subprocess.run([BUILD / "host" / "replay_f64", inp, out], check=True, timeout=60)
    res = fwtools.read_output(out)
    assert res["init_rc"] == 0 and np.all(res["rc"] == 0)
    np.testing.assert_array_equal(res["tau"], traj["tau"])
    np.testing.assert_array_equal(res["mode_after"], traj["mode"])
    refused = res["cmd_rc"] < 0
    np.testing.assert_array_equal(np.flatnonzero(refused), traj["refused"][:, 0])
    assert np.all(res["cmd_rc"][refused] == -4) and np.all(res["mode_before"][refused] == fwtools.MODE_REACT)
    given = np.unique(traj["commands"][:, 0].astype(int))
    assert np.count_nonzero(res["cmd_rc"] != fwtools.NO_COMMAND) == given.size
    gen = res["gen"]
    evaluated = (gen & fwtools.GEN_EVALUATED) != 0
    np.testing.assert_array_equal(evaluated, res["mode_before"] == fwtools.MODE_TRACK)
    assert not np.any(gen & fwtools.GEN_MISMATCH)
    # The watchdog's stop is planned in a step, and sets stale (64) from there on, no fault.
    k_stop = np.flatnonzero(gen & fwtools.GEN_STOP)
    assert k_stop.size >= 1 and np.any(res["faults"][k_stop] & 64)
    assert traj["scenario"] and json.loads(str(traj["scenario"]))["law"] == "robust"


@pytest.mark.parametrize("name", ["m4f", "m7"])
def test_commanded_replay_on_the_targets_and_the_generator_cost(report: dict, name: str) -> None:
    """Each target's commanded replay agrees with the host's (tolerance, modes, return codes, command
    codes), its reference with the plan's copy; the generator's own instructions per step are
    counted inside vsa2_step and, on the M4F, meet the target of 150 moving and at rest (the
    watchdog's stop, a planning, apart)."""
    c = report["targets"][name]["commanded"]
    assert c["replay_ok"] and c["replay_command_rc_mismatches"] == 0 and c["generator_reference_mismatches"] == 0
    assert c["generator_counted_at"] == "pl_step called from vsa2_step"
    assert c["generator_steps_moving"] + c["generator_steps_rest"] + c["generator_stop_planning_steps"] == \
        report["trajectory_commanded"]["free_steps"] + 1  # the detection step is counted as free motion
    assert 0 < c["generator_instructions_per_step_rest"] < c["generator_instructions_per_step_moving"]
    assert c["generator_instructions_stop_planning_max"] > 10 * c["generator_instructions_per_step_moving_max"]
    if name == "m4f":
        ft = report["footprint_targets"]["m4f_generator_instructions_per_step_max"]
        assert ft["met"] and ft["measured"] <= ft["target"] == 150


def test_runtime_doc_quotes_the_generator_cost(report: dict) -> None:
    """docs/runtime.md ("The generator") quotes this report's generator counts."""
    text = (ROOT / "docs" / "runtime.md").read_text()
    m = re.search(r"M4F \*\*(\d+) mean, (\d+) at most while moving\*\*,\s+(\d+) mean, (\d+) at most at rest.*?"
                  r"M7 (\d+) / (\d+) and\s+(\d+) / (\d+)\..*?\s(\d+) instructions once per expiry.*?"
                  r"reference at (\d+)\s+instructions per free-motion step", text, re.S)
    assert m, "the generator's cost paragraph of docs/runtime.md changed shape"
    t = report["targets"]
    want = []
    for k in ("m4f", "m7"):
        c = t[k]["commanded"]
        want += [round(c["generator_instructions_per_step_moving"]), c["generator_instructions_per_step_moving_max"],
                 round(c["generator_instructions_per_step_rest"]), c["generator_instructions_per_step_rest_max"]]
    want += [t["m4f"]["commanded"]["generator_instructions_stop_planning_max"],
             round(t["m4f"]["commanded"]["instructions_per_step_free"])]
    assert [int(g) for g in m.groups()] == want


def test_fused_build_replays_bit_for_bit_and_trades_cycles_for_instructions(report: dict, tmp_path: Path) -> None:
    """VSA2_USE_FMA=1 (vsa2.h): the M4F library built with fused multiply-adds replays the robust
    law's recording bit for bit against a host build with the same switch (C99 fma is exact on
    both), and the fusing does change the torques, within 0.1 N mm of the unfused ones. Fused, the
    step takes fewer instructions and more cycles (a VFMA takes 3 cycles on the M4F, a VMUL and a
    VADD 2): docs/robust.md quotes these numbers."""
    import report as fwreport  # firmware/report.py
    from vsa2gen.linknames import link_name
    t = fwtools.TARGETS["m4f"]
    strict = (BUILD / "strict.flags").read_text().split()
    arch = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-DVSA2_SINGLE_PRECISION"]
    inc = [f"-I{ROOT / d}" for d in ("generated", "c_runtime", "firmware")]
    fused = ["-DVSA2_USE_FMA=1"]
    lib_src = [ROOT / "generated" / "vsa2.c", ROOT / "c_runtime" / "vsa2_runtime.c"]
    objs = []
    for src in lib_src:
        objs.append(tmp_path / (src.stem + ".o"))
        subprocess.run(["arm-none-eabi-gcc", *arch, *strict, "-O2", "-g", "-ffunction-sections", "-fdata-sections",
                        *fused, *inc, "-c", str(src), "-o", str(objs[-1])], check=True, timeout=300)
    elf = tmp_path / "replay.elf"
    subprocess.run(["arm-none-eabi-gcc", *arch, "-nostartfiles", "-T", str(ROOT / "c_runtime" / "mps2_an386.ld"),
                    f"-L{ROOT / 'c_runtime'}", "-Wl,--gc-sections", *map(str, objs),
                    *map(str, sorted((BUILD / "m4f" / "app").glob("*.o"))), "-lm", "-o", str(elf)], check=True, timeout=300)
    host = tmp_path / "replay_f32_fma"
    subprocess.run(["cc", *strict, "-O2", "-fno-ipa-icf", "-DVSA2_SINGLE_PRECISION", *fused, *inc, *map(str, lib_src),
                    str(ROOT / "firmware" / "replay.c"), str(ROOT / "firmware" / "main_host.c"), "-lm", "-o", str(host)],
                   check=True, timeout=300)
    inp = BUILD / f"replay{fwtools.LAWS['robust']}_in_f32.bin"
    funcs = fwtools.functions(elf)
    below = fwreport.reachable(fwreport.call_graph(elf), link_name("vsa2_step", "f32"))
    res, per_step, _, est = fwreport.replay_counts(t, elf, inp, tmp_path, "fma", funcs, below)
    subprocess.run([str(host), str(inp), str(tmp_path / "host.out")], check=True, timeout=60)
    ref = fwtools.read_output(tmp_path / "host.out")
    subprocess.run([str(BUILD / "host" / "replay_f32"), str(inp), str(tmp_path / "plain.out")], check=True, timeout=60)
    plain = fwtools.read_output(tmp_path / "plain.out")
    np.testing.assert_array_equal(res["tau"], ref["tau"])
    np.testing.assert_array_equal(res["rc"], ref["rc"])
    np.testing.assert_array_equal(res["mode_after"], ref["mode_after"])
    diff = float(np.abs(ref["tau"] - plain["tau"]).max())
    assert 0 < diff < 0.1, diff
    c = fwreport.step_counts(res, per_step)
    rob = report["targets"]["m4f"]["robust"]
    assert c["instructions_per_step_free"] < rob["instructions_per_step_free"]
    assert est["free"] > rob["cycles_per_step_free_est"]
    doc = (ROOT / "docs" / "robust.md").read_text()
    want = (f"`VSA2_USE_FMA=1`: {round(c['instructions_per_step_free']):,} instructions per free-motion step "
            f"({c['instructions_per_step_free_max']:,} at most), about {round(est['free']):,} cycles")
    assert want in doc, want
