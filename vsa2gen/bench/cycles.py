"""Cycle estimates for Cortex-M4F and Cortex-M7 from the executed instruction stream.

QEMU counts instructions, not cycles. The firmware area's QEMU plugin (firmware/
qemu_insn_plugin.c, argument `snap=1`) writes, at every marker, how often each instruction
address has executed so far; the difference of two snapshots is the per-instruction execution
count of the code between them. `estimate()` weighs each executed instruction with the cycle
table below, disassembled from the ELF (objdump).

The tables (docs/bench.md, "Cycle model"):
- Cortex-M4 (Technical Reference Manual r0p1, table 3-1 "Cortex-M4 instruction set summary"
  and the FPU chapter's table "FPU instruction set"): data processing, MUL, MOV 1; MLA/MLS 2;
  SDIV/UDIV 2-12 (7 used); LDR/STR 2, or 1 when the instruction directly before was also a
  single load or store (pipelined address and data phases); LDRD/STRD 3; LDM/STM/PUSH/POP
  1 + N; a POP or LDM that loads PC 1 + N + P; B/BL/BX/BLX 1 + P; a conditional branch 1 if
  not taken, 1 + P if taken; IT 1 (not folded); P, the pipeline refill, is 1 to 3 cycles, 2
  here. FPU: VADD/VSUB/VMUL/VNMUL/VABS/VNEG/VMOV/VCMP/VCVT/VMRS 1; VMLA/VMLS/VNMLA/VNMLS/
  VFMA/VFMS/VFNMA/VFNMS 3; VDIV.F32 and VSQRT.F32 14; VLDR/VSTR 2 (1 when pipelined, as
  LDR); VLDM/VSTM/VPUSH/VPOP 1 + N (N registers of 32 bits).
- Cortex-M7: ARM publishes no per-instruction timing table for it. The model keeps the M4
  table (single issue: the M7 can dual-issue, so this overestimates) with the M7's double-
  precision FPU: .F64 add, subtract, multiply, moves, compares and conversions 1 (pipelined
  issue), fused and chained multiply-accumulate 3, VDIV.F64 and VSQRT.F64 30 (an assumption of
  the order reported by public measurements), VLDR.64/VSTR.64 2, and .F32 as on the M4.
Not modelled: flash wait states and the M7's caches (code and data are assumed to be in
zero-wait-state memory), dual issue, operand-dependent latencies and stalls between dependent
FPU instructions, interrupts.

Taken or not: a conditional branch's fall-through count is the count of the next instruction
when no other branch targets that instruction; otherwise half of its executions are taken.
"""
from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

P_REFILL = 2  # pipeline refill after a taken branch, 1-3 cycles on the Cortex-M4 (TRM); 2 here
_CONDS = ("eq", "ne", "cs", "cc", "hs", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le")


@dataclass(frozen=True)
class Insn:
    pc: int
    size: int
    mnemonic: str  # lower case, without the .w/.n width suffix
    operands: str


def disassemble(elf: Path, objdump: str = "arm-none-eabi-objdump") -> dict[int, Insn]:
    """Every instruction of the ELF's code by address."""
    text = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)], capture_output=True, text=True,
                          check=True).stdout
    out: dict[int, Insn] = {}
    line_re = re.compile(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$")
    for line in text.splitlines():
        m = line_re.match(line)
        if not m or m.group(2).startswith((".word", ".short", ".byte")) or "<" in m.group(2):
            continue
        mn = m.group(2).lower()
        mn = re.sub(r"\.(w|n)$", "", mn)
        out[int(m.group(1), 16)] = Insn(int(m.group(1), 16), 0, mn, m.group(3).split(";")[0].split("@")[0].strip())
    pcs = sorted(out)
    for a, b in zip(pcs, pcs[1:]):
        out[a] = Insn(a, min(b - a, 4), out[a].mnemonic, out[a].operands)
    if pcs:
        last = out[pcs[-1]]
        out[pcs[-1]] = Insn(last.pc, 2, last.mnemonic, last.operands)
    return out


def _n_regs(operands: str) -> int:
    """Registers in a {list}: r4-r7 counts 4; for VPUSH/VLDM, d registers count 2 (32-bit words)."""
    m = re.search(r"\{([^}]*)\}", operands)
    if not m:
        return 1
    n = 0
    for part in m.group(1).split(","):
        part = part.strip()
        r = re.match(r"([rsd])(\d+)(?:-[rsd](\d+))?$", part)
        if r:
            k = int(r.group(3)) - int(r.group(2)) + 1 if r.group(3) else 1
            n += 2 * k if r.group(1) == "d" else k
        elif part:
            n += 1  # lr, pc, sp, ip
    return n


def _base(mn: str) -> tuple[str, bool]:
    """(mnemonic without condition code, conditional?) for branches (beq -> b, True)."""
    for c in _CONDS:
        if mn.startswith("b") and mn == "b" + c:
            return "b", True
    return mn, False


def _is_single_mem(ins: Insn) -> bool:
    mn = ins.mnemonic
    return bool(re.match(r"^(ldr|str)(b|h|sb|sh)?$|^v(ldr|str)$", mn)) and "pc" not in ins.operands.split(",")[0]


def cost(ins: Insn, core: str, prev: Insn | None, taken: float) -> float:
    """Cycles of one execution of ins (taken: the fraction of executions that branch)."""
    mn, ops = ins.mnemonic, ins.operands
    f64 = ".f64" in mn or re.search(r"\bd\d+\b", ops) is not None and mn.startswith("v")
    b, cond = _base(mn)
    if b == "b" or mn in ("bl", "bx", "blx") or mn.startswith(("cbz", "cbnz")):
        if cond or mn.startswith(("cbz", "cbnz")):
            return 1 + P_REFILL * taken
        return 1 + P_REFILL
    if mn in ("push", "stmdb", "stm", "stmia", "ldm", "ldmia", "pop", "vpush", "vpop", "vldmia", "vstmia",
              "vldmdb", "vstmdb", "vldm", "vstm"):
        n = _n_regs(ops)
        return 1 + n + (P_REFILL if mn in ("pop", "ldm", "ldmia") and "pc" in ops else 0)
    if mn in ("ldrd", "strd"):
        return 3
    if _is_single_mem(ins):
        if mn.startswith("v") and core == "m7" and f64:
            return 2
        return 1 if prev is not None and _is_single_mem(prev) else 2
    if mn.startswith("ldr") and "pc" in ops.split(",")[0]:
        return 2 + P_REFILL
    if mn in ("mla", "mls"):
        return 2
    if mn in ("sdiv", "udiv"):
        return 7
    if mn.startswith(("vdiv", "vsqrt")):
        if f64:
            return 30 if core == "m7" else 14
        return 14
    if mn.startswith(("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms")):
        return 3
    if mn.startswith("mov") and "pc" in ops.split(",")[0]:
        return 1 + P_REFILL
    return 1


def taken_fractions(insns: Mapping[int, Insn], counts: Mapping[int, float]) -> dict[int, float]:
    """Fraction of executions in which each conditional branch branched (see the module doc)."""
    targets: dict[int, int] = {}
    for ins in insns.values():
        m = re.match(r"^([0-9a-f]+)\b", ins.operands.split(",")[-1].strip())
        if _base(ins.mnemonic)[0] == "b" or ins.mnemonic.startswith(("cbz", "cbnz", "bl")):
            if m:
                t = int(m.group(1), 16)
                targets[t] = targets.get(t, 0) + 1
    out = {}
    for pc, n in counts.items():
        ins = insns.get(pc)
        if ins is None or n <= 0:
            continue
        b, cond = _base(ins.mnemonic)
        if not (cond or ins.mnemonic.startswith(("cbz", "cbnz"))):
            continue
        nxt = pc + ins.size
        if nxt in insns and nxt not in targets:
            out[pc] = max(0.0, min(1.0, 1.0 - counts.get(nxt, 0.0) / n))
        else:
            out[pc] = 0.5
    return out


def estimate(insns: Mapping[int, Insn], counts: Mapping[int, float], core: str) -> float:
    """Estimated cycles of the executed stream: sum over addresses of count x cost."""
    if core not in ("m4f", "m7"):
        raise ValueError(f"core={core!r} is invalid: must be 'm4f' or 'm7'")
    taken = taken_fractions(insns, counts)
    total = 0.0
    for pc in sorted(counts):
        n = counts[pc]
        ins = insns.get(pc)
        if ins is None or n == 0:
            continue
        prev = insns.get(pc - 2) or insns.get(pc - 4)
        if prev is not None and prev.pc + prev.size != pc:
            prev = None
        # The predecessor pairs with ins only when it executed just before it, i.e. as often.
        if prev is not None and counts.get(prev.pc, 0) < n:
            prev = None
        total += n * cost(ins, core, prev, taken.get(pc, 0.0))
    return total
