"""Runs the built harnesses and parses what they print.

- outputs(): per-case tau1, tau2, r of each variant (`bench_host dump`);
- timing(): ns per step, one number per variant per round (`bench_host time`);
- callgrind(): host instructions per step: `valgrind --tool=callgrind --collect-atstart=no
  --toggle-collect=bench_<id>_step`, i.e. every instruction executed inside the step
  function and its callees (libm included), divided by the number of steps;
- libm_calls(): libm calls per step counted by bench/wrap_math.c;
- qemu_counts(): Cortex-M instructions per step from the firmware area's QEMU plugin.
"""
from __future__ import annotations

import collections
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from . import toolchain as tc

# What counts as a transcendental evaluation: vsa2gen.emit.TRANSCENDENTAL, by libm name; pow
# only with a non-integer exponent (wrap_math.c splits pow_int off). sincos is one call that
# evaluates two functions and counts 2.
_TRANSCENDENTAL = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "expm1", "log", "log1p", "sqrt",
                   "pow", "sinh", "cosh", "tanh", "hypot", "fmod", "cbrt"}
_WEIGHT = {"sincos": 2}


def outputs(exe: Path, variant_id: str) -> tuple[np.ndarray, np.ndarray]:
    """(rc[n], out[n, 3]) of `bench_host dump`: return codes and tau1, tau2, r per case."""
    res = subprocess.run([str(exe), "dump", variant_id], capture_output=True, text=True)
    rows = [line.split() for line in res.stdout.splitlines()]
    if not rows:
        raise RuntimeError(f"{exe} dump {variant_id} printed nothing: {res.stderr}")
    rc = np.array([int(r[1]) for r in rows])
    out = np.array([[float(v) for v in r[2:5]] for r in rows])
    return rc, out


def timing(exe: Path, rounds: int, target_us: float) -> dict[str, list[float]]:
    """ns per step by variant id, one value per round."""
    text = tc.run([str(exe), "time", str(rounds), repr(float(target_us))])
    per: dict[str, list[float]] = collections.defaultdict(list)
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[0] == "T":
            per[parts[1]].append(float(parts[3]))
    return dict(per)


def callgrind(exe: Path, variant_id: str, passes: int) -> float | None:
    """Host instructions per step (callgrind Ir inside bench_<id>_step), or None without valgrind."""
    if not shutil.which("valgrind"):
        return None
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        res = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--collect-atstart=no",
                              f"--toggle-collect={tc.step_symbol(variant_id)}", str(exe), "count", variant_id,
                              str(passes)], capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"callgrind of {variant_id} failed:\n{res.stderr[-2000:]}")
        steps = int(re.search(r"^C \S+ (\d+)$", res.stdout, re.M).group(1))  # type: ignore[union-attr]
        text = out.read_text()
        m = re.search(r"^(?:summary|totals):\s*(\d+)", text, re.M)
        if not m:
            raise RuntimeError(f"no instruction total in the callgrind output of {variant_id}")
        return int(m.group(1)) / steps


@dataclass(frozen=True)
class LibmCalls:
    """libm calls per step by function name; transcendental: weighted count (see _WEIGHT)."""

    per_function: dict[str, float]

    @property
    def transcendental(self) -> float:
        total = 0.0
        for fn, n in self.per_function.items():
            base = fn[:-1] if fn.endswith("f") and fn[:-1] in _TRANSCENDENTAL | {"sincos"} else fn
            if base in _TRANSCENDENTAL or base in _WEIGHT:
                total += n * _WEIGHT.get(base, 1)
        return total


def libm_calls(exe: Path, variant_id: str) -> LibmCalls:
    text = tc.run([str(exe), "count", variant_id, "1"])
    steps = int(re.search(r"^C \S+ (\d+)$", text, re.M).group(1))  # type: ignore[union-attr]
    per = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "L":
            per[parts[1]] = int(parts[2]) / steps
    return LibmCalls(per)


@dataclass(frozen=True)
class QemuResult:
    per_step: dict[str, float]   # id -> instructions per step
    failed: list[str]            # ids whose init or steps failed on the target
    command: str
    cycles_per_step: dict[str, float] = field(default_factory=dict)  # id -> estimated cycles (cycles.py)


def _snapshots(records: list[str]) -> list[dict[int, int]]:
    """Per-address execution counts at each M record (the P records after it), summed over
    the translations of one address."""
    snaps: list[dict[int, int]] = []
    for r in records:
        if r.startswith("M "):
            snaps.append({})
        elif r.startswith("P ") and snaps:
            _, pc, n = r.split()
            snaps[-1][int(pc, 16)] = snaps[-1].get(int(pc, 16), 0) + int(n)
    return snaps


# QEMU boards (as the firmware area's mk/firmware.mk): their default CPUs are the M4F and M7.
_MACHINES = {"m4f": "mps2-an386", "m7": "mps2-an500"}


def symbol_address(target: tc.Target, elf: Path, name: str) -> int:
    for line in tc.run([target.tool("nm"), str(elf)]).splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    raise KeyError(f"{elf} has no symbol {name}")


def qemu_counts(target: tc.Target, elf: Path, ids: Sequence[str], n_cases: int, plugin: Path,
                timeout_s: float = 300.0) -> QemuResult:
    """Instructions and estimated cycles per step under qemu-system-arm with the plugin.

    Each variant's pass over the cases lies between a bench_mark_begin and a bench_mark_end
    record; the same loop around a null step is subtracted (loop and call overhead). Cycles:
    the per-address counts between the two records weighed by cycles.estimate().
    """
    from . import cycles

    machine = _MACHINES[target.name]
    begin, end = (symbol_address(target, elf, s) for s in ("bench_mark_begin", "bench_mark_end"))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "insn.txt"
        cmd = ["qemu-system-arm", "-M", machine, "-nographic", "-monitor", "none", "-serial", "none",
               "-semihosting-config", "enable=on,target=native", "-kernel", str(elf),
               "-plugin", f"{plugin},mark={begin:#x},mark={end:#x},snap=1,out={out}"]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
        records = out.read_text().split("\n") if out.exists() else []
    # QEMU sends the guest's semihosting console to stderr.
    console = [line.split() for line in (res.stdout + res.stderr).splitlines() if line.startswith("bench ")]
    marks = [(int(r.split()[1]), int(r.split()[2])) for r in records if r.startswith("M ")]
    segments = [(marks[i][1], marks[i + 1][1]) for i in range(0, len(marks) - 1, 2)
                if marks[i][0] == 0 and marks[i + 1][0] == 1]
    ran = [c[1] for c in console if int(c[2]) >= 0]
    if len(ran) != len(segments) or not ran or ran[-1] != "null":
        raise RuntimeError(f"{target.name}: QEMU run does not match the harness (exit {res.returncode}):\n"
                           f"{res.stdout[-2000:]}{res.stderr[-2000:]}")
    spans = dict(zip(ran, (b - a for a, b in segments)))
    null = spans.pop("null")
    failed = [c[1] for c in console if c[1] != "null" and int(c[2]) != 0]
    per_step = {i: (spans[i] - null) / n_cases for i in ids if i in spans and i not in failed}
    snaps = _snapshots(records)
    insns = cycles.disassemble(elf, target.tool("objdump"))
    seg_cycles = {}
    for name, k in zip(ran, range(0, len(snaps) - 1, 2)):
        a, b = snaps[k], snaps[k + 1]
        seg_cycles[name] = cycles.estimate(insns, {pc: n - a.get(pc, 0) for pc, n in b.items() if n != a.get(pc, 0)},
                                           target.name)
    null_c = seg_cycles.pop("null", 0.0)
    cyc = {i: (seg_cycles[i] - null_c) / n_cases for i in per_step if i in seg_cycles}
    return QemuResult(per_step, failed, " ".join(cmd[:-1] + ["<plugin>,mark=begin,mark=end,snap=1,out=FILE"]), cyc)
