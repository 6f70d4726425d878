"""Helpers of the firmware tooling: replay file formats, QEMU and callgrind runs, ELF inspection.

Used by firmware/record.py, firmware/report.py and tests/test_firmware_*.py. The file formats
are specified in firmware/replay.h; the targets (CPU flags, QEMU board, precision) in
mk/firmware.mk, mirrored in TARGETS below.
"""
from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from vsa2gen import runtime_spec
from vsa2gen.params import ALL_PARAMS, REFERENCE_FIELDS

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "firmware"
PLUGIN = ROOT / "build" / "qemu-plugin" / "libinsn.so"

IN_MAGIC, OUT_MAGIC = b"VSA2RIN4", b"VSA2ROUT"
IN_HEADER, OUT_HEADER = 24, 32
NO_COMMAND = 1  # cmd_rc of a step before which no command was given (VSA2_FW_NO_COMMAND)
GEN_EVALUATED, GEN_MOVING, GEN_MISMATCH, GEN_STOP = 1, 2, 4, 8  # bits of the output's gen (replay.h)
DTYPES = {"f32": np.dtype("<f4"), "f64": np.dtype("<f8")}
MODE_TRACK, MODE_REACT, MODE_FAULT = 0, 1, 2
# The laws the firmware replays (RuntimeConfig.law) and the suffix of their files in BUILD
# (record.py): trajectory{suffix}.npz, replay{suffix}_in_{precision}.bin.
LAWS = {"paper": "", "robust": "_robust"}
# The commanded run (the `commanded` scenario with the robust law, record.py): its files' suffix.
COMMANDED = "_commanded"


@dataclass(frozen=True)
class Target:
    """A cross-compiled firmware target: name, precision of vsa2_real, QEMU board and CPU."""

    name: str
    precision: str
    board: str
    cpu: str


TARGETS = {
    "m4f": Target("m4f", "f32", "mps2-an386", "Cortex-M4F (fpv4-sp-d16, single precision)"),
    "m7": Target("m7", "f64", "mps2-an500", "Cortex-M7 (fpv5-d16, double precision)"),
}


# The replay file's config elements (replay.h): C member paths in declaration order, from the spec.
CONFIG_ELEMENTS = [m for m, _, _ in runtime_spec.elements(runtime_spec.RUNTIME_CONFIG,
                                                         [p.name for p in ALL_PARAMS], REFERENCE_FIELDS)]
CFG_N = len(CONFIG_ELEMENTS)
LAW_INDEX = CONFIG_ELEMENTS.index("law")  # 0 = VSA2_LAW_PAPER, 1 = VSA2_LAW_ROBUST


def _member(obj: Any, path: str) -> Any:
    """obj.a.b or obj.a[i] for path "a.b" / "a[i]"."""
    for part in path.split("."):
        name, _, index = part.partition("[")
        obj = getattr(obj, name)
        if index:
            obj = obj[int(index[:-1])]
    return obj


def config_values(cfg_c: Any) -> list[float]:
    """The VSA2_FW_CFG_N reals of a cffi `vsa2_runtime_config *`, in the file order of replay.h."""
    return [float(_member(cfg_c, m)) for m in CONFIG_ELEMENTS]


def write_input(path: Path, cfg_values: Sequence[float], x0: np.ndarray, states: np.ndarray, tau: np.ndarray,
                precision: str, commands: np.ndarray | None = None) -> None:
    """Write a replay input (replay.h): config reals, x0, the measured states (n x 6), the
    torques the recording's controller returned for them (n x 2) and the host's commands (m x 4:
    step, q, dq, sigma, by non-decreasing step; none by default)."""
    dt = DTYPES[precision]
    cmds = np.zeros((0, 4)) if commands is None else np.asarray(commands, dtype=np.float64).reshape(-1, 4)
    if np.any(np.diff(cmds[:, 0]) < 0):
        raise ValueError("commands must be sorted by their step (column 0)")
    cfg = np.asarray(cfg_values, dtype=np.float64)
    states = np.asarray(states, dtype=np.float64).reshape(-1, 6)
    tau = np.asarray(tau, dtype=np.float64).reshape(-1, 2)
    if cfg.size != CFG_N:
        raise ValueError(f"cfg_values must have {CFG_N} values, got {cfg.size}")
    if tau.shape[0] != states.shape[0]:
        raise ValueError(f"tau must have one row per state ({states.shape[0]}), got {tau.shape[0]}")
    rec = np.hstack([states, tau])
    body = np.concatenate([cfg, np.asarray(x0, dtype=np.float64).reshape(6), rec.ravel(), cmds.ravel()]).astype(dt)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(IN_MAGIC + struct.pack("<IIII", dt.itemsize, states.shape[0], cmds.shape[0], 0) + body.tobytes())


def read_input(path: Path) -> dict[str, Any]:
    raw = Path(path).read_bytes()
    if raw[:8] != IN_MAGIC:
        raise ValueError(f"{path}: not a replay input")
    size, n, nc = struct.unpack_from("<III", raw, 8)
    dt = DTYPES["f32" if size == 4 else "f64"]
    body = np.frombuffer(raw, dtype=dt, offset=IN_HEADER)
    rec = body[CFG_N + 6:CFG_N + 6 + 8 * n].reshape(n, 8)
    return {"precision": "f32" if size == 4 else "f64", "cfg": body[:CFG_N], "x0": body[CFG_N:CFG_N + 6],
            "states": rec[:, :6], "tau": rec[:, 6:], "commands": body[CFG_N + 6 + 8 * n:].reshape(nc, 4)}


def read_output(path: Path) -> dict[str, Any]:
    """Parse a replay output (replay.h) into arrays: tau (n x 2), r, r_filtered, tau_J, rc,
    mode_before, mode_after, faults, cmd_rc, gen; header fields init_rc, runtime_bytes, max_stack_bytes."""
    raw = Path(path).read_bytes()
    if raw[:8] != OUT_MAGIC:
        raise ValueError(f"{path}: not a replay output")
    size, n, init_rc, rt_bytes, stack, _ = struct.unpack_from("<IIiIII", raw, 8)
    real = "<f4" if size == 4 else "<f8"
    rec = np.dtype([("v", real, (5,)), ("i", "<i4", (6,))])
    if len(raw) != OUT_HEADER + n * rec.itemsize:
        raise ValueError(f"{path}: {len(raw)} bytes, expected {OUT_HEADER + n * rec.itemsize} for {n} steps")
    a = np.frombuffer(raw, dtype=rec, offset=OUT_HEADER, count=n)
    return {"precision": "f32" if size == 4 else "f64", "init_rc": init_rc, "runtime_bytes": rt_bytes,
            "max_stack_bytes": stack, "tau": a["v"][:, :2].copy(), "r": a["v"][:, 2].copy(),
            "r_filtered": a["v"][:, 3].copy(), "tau_J": a["v"][:, 4].copy(), "rc": a["i"][:, 0].copy(),
            "mode_before": a["i"][:, 1].copy(), "mode_after": a["i"][:, 2].copy(),
            "faults": a["i"][:, 3].astype(np.uint32), "cmd_rc": a["i"][:, 4].copy(),
            "gen": a["i"][:, 5].astype(np.uint32)}


def _run(cmd: Sequence[Any], timeout: float = 300, env_extra: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, **env_extra} if env_extra else None
    res = subprocess.run(list(map(str, cmd)), capture_output=True, text=True, timeout=timeout, env=env)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({res.returncode}):\n{res.stdout}{res.stderr}")
    return res


def run_qemu(target: Target, elf: Path, inp: Path, out: Path, marks: Sequence[int] = (),
             ranges: Sequence[tuple[int, int]] = (), counts: Path | None = None, timeout: float = 300,
             snap: bool = False) -> None:
    """Run the replay ELF under qemu-system-arm with semihosting; with `counts`, load the
    instruction-counting plugin with the given marker addresses and profile ranges, and with
    `snap` its per-address snapshots at every marker (see qemu_insn_plugin.c)."""
    cmd = ["qemu-system-arm", "-M", target.board, "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", f"enable=on,target=native,arg=replay,arg={inp},arg={out}", "-kernel", str(elf)]
    if counts is not None:
        args = "".join(f",mark={m:#x}" for m in marks) + "".join(f",range={a:#x}:{b:#x}" for a, b in ranges)
        cmd += ["-plugin", f"{PLUGIN}{args}{',snap=1' if snap else ''},out={counts}"]
    _run(cmd, timeout=timeout)


def read_snapshots(path: Path) -> list[dict[int, int]]:
    """The plugin's snap=1 records: one {instruction address: executions so far} per marker record."""
    snaps: list[dict[int, int]] = []
    for line in Path(path).read_text().splitlines():
        f = line.split()
        if f and f[0] == "M":
            snaps.append({})
        elif f and f[0] == "P" and snaps:
            pc = int(f[1], 16)
            snaps[-1][pc] = snaps[-1].get(pc, 0) + int(f[2])
    return snaps


def read_counts(path: Path) -> tuple[list[tuple[int, int]], list[int], int]:
    """Plugin output: (list of (marker index, count)), per-range counts, total count."""
    marks, ranges, total = [], {}, -1
    for line in Path(path).read_text().splitlines():
        f = line.split()
        if f and f[0] == "M":
            marks.append((int(f[1]), int(f[2])))
        elif f and f[0] == "R":
            ranges[int(f[1])] = int(f[2])
        elif f and f[0] == "T":
            total = int(f[1])
    return marks, [ranges[k] for k in sorted(ranges)], total


def functions(elf: Path, nm: str = "arm-none-eabi-nm") -> dict[str, tuple[int, int]]:
    """Code symbols of an ELF with a size: name -> (start, end), Thumb bit cleared."""
    res = _run([nm, "-S", "--defined-only", str(elf)])
    out = {}
    for line in res.stdout.splitlines():
        f = line.split()
        if len(f) == 4 and f[2] in "Tt" and int(f[1], 16) > 0:
            start = int(f[0], 16) & ~1
            out[f[3]] = (start, start + int(f[1], 16))
    return out


def intervals(marks: Sequence[tuple[int, int]], start: int, ends: Sequence[int]) -> list[tuple[int, int]]:
    """(end marker index, instructions) for each `start` record followed by one of `ends`."""
    out, begin = [], None
    for k, n in marks:
        if k == start:
            begin = n
        elif k in ends and begin is not None:
            out.append((k, n - begin))
            begin = None
    return out


def tool(name: str) -> str | None:
    return shutil.which(name)


def symbols(elf: Path, nm: str = "arm-none-eabi-nm") -> dict[str, int]:
    """Defined symbols of an ELF or object: name -> value."""
    res = _run([nm, "--defined-only", str(elf)])
    out = {}
    for line in res.stdout.splitlines():
        f = line.split()
        if len(f) == 3:
            out[f[2]] = int(f[0], 16)
    return out


def undefined_symbols(objs: Sequence[Path], nm: str = "arm-none-eabi-nm") -> list[str]:
    """Symbols the objects reference but none of them defines (what the library needs from outside)."""
    defined, undef = set(), set()
    for o in objs:
        res = _run([nm, str(o)])
        for line in res.stdout.splitlines():
            f = line.split()
            if len(f) == 2 and f[0] == "U":
                undef.add(f[1])
            elif len(f) == 3 and f[1] in "TtDdBbRrWwVv":
                defined.add(f[2])
    return sorted(undef - defined)


def call_sites(elf: Path, function: str, callee: str, objdump: str = "arm-none-eabi-objdump") -> list[tuple[int, int]]:
    """Every call instruction from `function` to `callee` (address, and that of the instruction after it)."""
    res = _run([objdump, "-d", f"--disassemble={function}", str(elf)])
    insns = []
    for line in res.stdout.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+((?:[0-9a-f]{4} ?){1,2})\s+(\S+)\s*(.*)", line)
        if m:
            insns.append((int(m.group(1), 16), m.group(3), m.group(4)))
    return [(addr, insns[i + 1][0]) for i, (addr, mnem, ops) in enumerate(insns)
            if mnem.startswith("bl") and f"<{callee}>" in ops and i + 1 < len(insns)]


def call_site(elf: Path, function: str, callee: str, objdump: str = "arm-none-eabi-objdump") -> tuple[int, int]:
    """Address of the (first) call instruction from `function` to `callee`, and of the instruction after it."""
    sites = call_sites(elf, function, callee, objdump)
    if not sites:
        raise RuntimeError(f"no call of {callee} found in {function} of {elf}")
    return sites[0]


def sizes(paths: Sequence[Path], size: str = "arm-none-eabi-size") -> dict[str, dict[str, int]]:
    """Berkeley sizes (text includes .rodata) per file, plus their "total"."""
    res = _run([size, "-B", *map(str, paths)])
    out, tot = {}, {"text": 0, "data": 0, "bss": 0}
    for line in res.stdout.splitlines()[1:]:
        f = line.split()
        entry = {"text": int(f[0]), "data": int(f[1]), "bss": int(f[2])}
        out[Path(f[-1]).name] = entry
        for k in tot:
            tot[k] += entry[k]
    out["total"] = tot
    return out


def stack_usage(su_files: Sequence[Path]) -> dict[str, dict[str, Any]]:
    """Parse gcc -fstack-usage files: function -> {bytes, kind (static/dynamic/bounded), file}."""
    out = {}
    for su in su_files:
        for line in Path(su).read_text().splitlines():
            loc, n, kind = line.rsplit("\t", 2)
            out[loc.rsplit(":", 3)[-1]] = {"bytes": int(n), "kind": kind, "file": Path(su).stem}
    return out


def callgrind_inclusive(out_file: Path, caller: str, callee: str) -> tuple[int, int]:
    """(calls, inclusive Ir) of `callee` called from `caller` in an uncompressed callgrind output
    (--compress-strings=no --compress-pos=no)."""
    calls = cost = 0
    fn = None
    lines = Path(out_file).read_text().splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("fn="):
            fn = line[3:].strip()
        elif line.startswith("cfn=") and fn == caller and line[4:].strip() == callee:
            # cfn= is followed by calls=<count> <target> and one cost line "<position> <Ir>".
            j = i + 1
            while not lines[j].startswith("calls="):
                j += 1
            calls += int(lines[j].split("=")[1].split()[0])
            cost += int(lines[j + 1].split()[1])
            i = j + 1
        i += 1
    return calls, cost


def run_callgrind(exe: Path, inp: Path, out: Path, cg_out: Path, timeout: float = 600) -> None:
    _run(["valgrind", "--tool=callgrind", "--compress-strings=no", "--compress-pos=no",
          f"--callgrind-out-file={cg_out}", str(exe), str(inp), str(out)], timeout=timeout)
