"""The cycle model (vsa2gen/bench/cycles.py) on a micro-kernel whose cycle count the Cortex-M4
Technical Reference Manual gives (tests/asm/cycles_m4.s: divisions, square root, a
multiply-accumulate, pipelined loads, multi-register transfers, a counted loop), run under QEMU
with the firmware area's plugin in snapshot mode; and the weights of single instructions.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

import buildlock
import toolcheck
from vsa2gen.bench import cycles
from vsa2gen.bench import measure
from vsa2gen.paths import repo_root

HERE = Path(__file__).parent
LINKER = "SECTIONS { . = 0; .vectors : { *(.vectors) } .text : { *(.text*) } . = 0x20000000; .data : { *(.data) } }\n"


def test_single_instruction_weights() -> None:
    ins = lambda mn, ops="": cycles.Insn(0, 4, mn, ops)  # noqa: E731
    assert cycles.cost(ins("vdiv.f32", "s0, s1, s2"), "m4f", None, 0) == 14
    assert cycles.cost(ins("vdiv.f64", "d0, d1, d2"), "m7", None, 0) == 30
    assert cycles.cost(ins("vadd.f64", "d0, d1, d2"), "m7", None, 0) == 1
    assert cycles.cost(ins("push", "{r4, r5, r6, r7, lr}"), "m4f", None, 0) == 6
    assert cycles.cost(ins("pop", "{r4, pc}"), "m4f", None, 0) == 1 + 2 + cycles.P_REFILL
    assert cycles.cost(ins("vpush", "{d8-d9}"), "m4f", None, 0) == 5
    assert cycles.cost(ins("ldr", "r0, [r1]"), "m4f", None, 0) == 2
    assert cycles.cost(ins("ldr", "r0, [r1]"), "m4f", ins("str", "r2, [r3]"), 0) == 1
    assert cycles.cost(ins("beq", "1c"), "m4f", None, 0.25) == 1 + cycles.P_REFILL * 0.25
    assert cycles.cost(ins("bl", "100"), "m4f", None, 0) == 1 + cycles.P_REFILL


@toolcheck.skip_unless("arm-none-eabi-as", "arm-none-eabi-ld", "arm-none-eabi-nm", "arm-none-eabi-objdump",
                       *toolcheck.QEMU, *toolcheck.PLUGIN)
def test_micro_kernel_under_qemu(tmp_path: Path) -> None:
    root = repo_root()
    # The plugin is a host build with nothing else to need: a failed build is a failure.
    res = buildlock.make("-s", "qemu-plugin", capture_output=True, text=True)
    plugin = root / "build" / "qemu-plugin" / "libinsn.so"
    assert res.returncode == 0 and plugin.is_file(), f"make qemu-plugin failed: {res.stderr[-300:]}"
    obj, elf, ld = tmp_path / "k.o", tmp_path / "k.elf", tmp_path / "k.ld"
    ld.write_text(LINKER)
    subprocess.run(["arm-none-eabi-as", str(HERE / "asm" / "cycles_m4.s"), "-o", str(obj)], check=True)
    subprocess.run(["arm-none-eabi-ld", "-T", str(ld), str(obj), "-o", str(elf)], check=True)
    syms = {l.split()[2]: int(l.split()[0], 16) for l in
            subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True, check=True).stdout.splitlines()
            if len(l.split()) == 3}
    out = tmp_path / "out.txt"
    subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                    "-semihosting-config", "enable=on,target=native", "-kernel", str(elf), "-plugin",
                    f"{plugin},mark={syms['k_begin']:#x},mark={syms['k_end']:#x},snap=1,out={out}"],
                   check=True, timeout=60, capture_output=True)
    snaps = measure._snapshots(out.read_text().splitlines())
    assert len(snaps) == 2
    counts = {pc: n - snaps[0].get(pc, 0) for pc, n in snaps[1].items() if n != snaps[0].get(pc, 0)}
    assert sum(counts.values()) == 24  # between the marks: 13 + 2 x 5 in the loop + 1
    insns = cycles.disassemble(elf)
    assert cycles.estimate(insns, counts, "m4f") == pytest.approx(90)  # the manual's sum (see the .s file)
