"""QEMU instruction-counting plugin and the Cortex-M start-up code, on a hand-counted program.

The guest runs a Thumb-2 loop written in assembly whose instruction count is known by hand
(1 + 3 n up to its return instruction), twice; the plugin's markers and range profile must give
exactly those counts. The same program checks the start-up's exit paths: main's return value
becomes QEMU's exit status (semihosting), and a fault ends the run with 128 + exception number.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import buildlock
import toolcheck

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "firmware"))
import fwtools  # noqa: E402

pytestmark = toolcheck.skip_unless(*toolcheck.ARM, *toolcheck.QEMU, *toolcheck.PLUGIN)

LOOP_S = """
    .syntax unified
    .thumb
    .text
    .global vsa2_t_loop
    .type vsa2_t_loop, %function
    .thumb_func
vsa2_t_loop:
    movs r1, #0
1:  adds r1, r1, #1
    subs r0, r0, #1
    bne 1b
    .global vsa2_t_loop_ret
vsa2_t_loop_ret:
    bx lr
    .size vsa2_t_loop, .-vsa2_t_loop
"""

MAIN_C = """
void vsa2_t_loop(unsigned n);
int main(void);
int main(void)
{
#ifdef FAULT
    *(volatile unsigned *)0xF0000000u = 1u; /* unmapped: bus fault, escalated to HardFault */
#endif
    vsa2_t_loop(100);
    vsa2_t_loop(7);
    return 5;
}
"""

ARCH = {"mps2-an386": ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "c_runtime/mps2_an386.ld"),
        "mps2-an500": ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "c_runtime/mps2_an500.ld")}


@pytest.fixture(scope="module")
def plugin() -> Path:
    buildlock.make("-s", "qemu-plugin", check=True, capture_output=True, timeout=120)
    return fwtools.PLUGIN


def build(tmp: Path, board: str, fault: bool = False) -> Path:
    cpu, fpu, ld = ARCH[board]
    (tmp / "loop.S").write_text(LOOP_S)
    (tmp / "main.c").write_text(MAIN_C)
    elf = tmp / f"t_{board}{'_fault' if fault else ''}.elf"
    cmd = ["arm-none-eabi-gcc", cpu, "-mthumb", fpu, "-mfloat-abi=hard", "-O2", "-std=c99", "-Wall", "-Werror",
           *(["-DFAULT"] if fault else []), f"-I{ROOT / 'c_runtime'}", str(tmp / "main.c"), str(tmp / "loop.S"),
           str(ROOT / "c_runtime/startup_cm.c"), str(ROOT / "c_runtime/semihost.c"), "-nostartfiles",
           f"-L{ROOT / 'c_runtime'}", "-T", str(ROOT / ld), "-o", str(elf)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    return elf


def qemu(board: str, elf: Path, plugin_args: str | None = None) -> int:
    cmd = ["qemu-system-arm", "-M", board, "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native", "-kernel", str(elf)]
    if plugin_args is not None:
        cmd += ["-plugin", f"{fwtools.PLUGIN},{plugin_args}"]
    return subprocess.run(cmd, capture_output=True, timeout=60).returncode


@pytest.mark.parametrize("board", sorted(ARCH))
def test_plugin_counts_a_hand_counted_loop(tmp_path: Path, plugin: Path, board: str) -> None:
    elf = build(tmp_path, board)
    syms = fwtools.symbols(elf)
    start, end = fwtools.functions(elf)["vsa2_t_loop"]
    out = tmp_path / "counts.txt"
    rc = qemu(board, elf, f"mark={syms['vsa2_t_loop']:#x},mark={syms['vsa2_t_loop_ret']:#x},"
                          f"range={start:#x}:{end:#x},out={out}")
    assert rc == 5  # main's return value, through the start-up code and semihosting
    marks, ranges, total = fwtools.read_counts(out)
    # movs + n (adds, subs, bne) before the return: 1 + 3n, for n = 100 then 7.
    assert [n for _, n in fwtools.intervals(marks, 0, (1,))] == [301, 22]
    # The range holds every instruction of both calls, bx lr included: (1 + 3n + 1) summed.
    assert ranges == [302 + 23]
    assert total > ranges[0]


@pytest.mark.parametrize("board", sorted(ARCH))
def test_fault_ends_the_run_with_its_exception_number(tmp_path: Path, board: str) -> None:
    elf = build(tmp_path, board, fault=True)
    assert qemu(board, elf) == 128 + 3  # HardFault is exception 3
