"""Compilers, flags and object builds of the bench, per target (host, Cortex-M4F, Cortex-M7).

Every variant becomes one relocatable object (`ld -r` of its glue and implementation) whose
only global symbols are bench_v_<id> and bench_<id>_step (`objcopy -G`), so all variants link
into one harness although they define the same names (vsa2_track, track, ...). Code size is
measured on a second relocatable linked with --gc-sections from bench_<id>_step alone: the
bytes of .text* and .rodata* sections reachable from the step (kernels, solve, observer,
checks and their constants; libm excluded, it stays an undefined symbol).
"""
from __future__ import annotations

import os
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from ..compiled import STRICT_CFLAGS


def write_sources(outdir: Path, files: dict[str, str]) -> list[Path]:
    """Write a peer's generated sources {name: text} into outdir; a file whose text is unchanged is
    left alone (its mtime too, so builds keyed on it stay cached). Returns the paths in order."""
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in files.items():
        path = outdir / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        paths.append(path)
    return paths

OPT = ("-O2", "-ffunction-sections", "-fdata-sections")
# Flags of our own C (harness, glue, vsa2gen's generated files): the project's strict set.
OURS = STRICT_CFLAGS + OPT
# Peers' generated files are compiled as their users would, without our warning policy;
# SymForce's C++ as embedded C++ is (no exceptions, no RTTI), same optimisation flags.
PEER = ("-std=c99", "-w") + OPT
PEER_CXX = ("-std=c++14", "-w", "-fno-exceptions", "-fno-rtti") + OPT
# The source-level libm call count: no builtin folding (no sincos fusion, no inline sqrt,
# pow(x, 2) stays a call), so each call the C source executes reaches the --wrap counter.
NO_BUILTIN = ("-fno-builtin",)
PRECISION_DEFINES = {"f64": (), "f32": ("-DBENCH_SINGLE", "-DVSA2_SINGLE_PRECISION")}


@dataclass(frozen=True)
class Target:
    """A compilation target. machine: -m flags; precisions: the variants it runs."""

    name: str
    cc: str
    binutils_prefix: str
    machine: tuple[str, ...]
    precisions: tuple[str, ...]
    description: str
    cxx: str = "c++"

    def tool(self, name: str) -> str:
        return f"{self.binutils_prefix}{name}"

    def available(self) -> bool:
        return all(shutil.which(t) for t in (self.cc, self.cxx,
                                             *(self.tool(n) for n in ("ld", "objcopy", "size", "objdump", "nm"))))


HOST = Target("host", os.environ.get("CC", "cc"), "", (), ("f64", "f32"), "host (x86-64), -O2",
              os.environ.get("CXX", "c++"))
M4F = Target("m4f", "arm-none-eabi-gcc", "arm-none-eabi-",
             ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"), ("f32",),
             "Cortex-M4F, -O2 -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard", "arm-none-eabi-g++")
M7 = Target("m7", "arm-none-eabi-gcc", "arm-none-eabi-",
            ("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"), ("f64",),
            "Cortex-M7, -O2 -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard", "arm-none-eabi-g++")
TARGETS = (HOST, M4F, M7)


def run(cmd: Sequence[str], cwd: Path | None = None) -> str:
    """Run a tool; raises RuntimeError with its output on failure."""
    res = subprocess.run(list(cmd), capture_output=True, text=True, cwd=cwd)
    if res.returncode != 0:
        raise RuntimeError(f"command failed ({res.returncode}): {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return res.stdout


def version(cmd: str) -> str | None:
    """First line of `cmd --version`, or None when the tool is missing."""
    if not shutil.which(cmd):
        return None
    res = subprocess.run([cmd, "--version"], capture_output=True, text=True)
    lines = (res.stdout or res.stderr).strip().splitlines()
    return lines[0] if lines else None


@dataclass(frozen=True)
class Source:
    """One C file and the flag set it is compiled with (OURS or PEER)."""

    path: Path
    flags: tuple[str, ...]


def compile_one(target: Target, src: Source, obj: Path, defines: Iterable[str], include_dirs: Iterable[Path]) -> Path:
    obj.parent.mkdir(parents=True, exist_ok=True)
    run([target.cxx if src.path.suffix == ".cpp" else target.cc, "-c", *target.machine, *src.flags, *defines, *(f"-I{d}" for d in include_dirs),
         str(src.path), "-o", str(obj)])
    return obj


def compile_all(target: Target, jobs: Sequence[tuple[Source, Path, tuple[str, ...], tuple[Path, ...]]]) -> list[Path]:
    """Compile (source, object, defines, include dirs) jobs, two at a time (the machine is shared)."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(compile_one, target, *job) for job in jobs]
        return [f.result() for f in futures]


def step_symbol(variant_id: str) -> str:
    return f"bench_{variant_id}_step"


def variant_object(target: Target, objects: Sequence[Path], variant_id: str, out: Path) -> Path:
    """One relocatable object of the variant with only its two entry symbols global."""
    whole = out.with_suffix(".whole.o")
    run([target.tool("ld"), "-r", *map(str, objects), "-o", str(whole)])
    run([target.tool("objcopy"), "-G", f"bench_v_{variant_id}", "-G", step_symbol(variant_id), str(whole), str(out)])
    return out


def step_code_bytes(target: Target, objects: Sequence[Path], variant_id: str, out: Path) -> int:
    """Bytes of the .text*/.rodata* sections reachable from the step function."""
    run([target.tool("ld"), "-r", "--gc-sections", "-u", step_symbol(variant_id), *map(str, objects), "-o", str(out)])
    total = 0
    for line in run([target.tool("size"), "-A", str(out)]).splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith((".text", ".rodata")) and parts[1].isdigit():
            total += int(parts[1])
    return total


def fp_div_sqrt(target: Target, step_obj: Path) -> tuple[int, int]:
    """(VDIV, VSQRT) instructions in the step's own code (the gc'd object of step_code_bytes).

    The step is straight-line code apart from error exits, so this static count is the count
    executed per step outside libm. On the Cortex-M4F each takes 14 cycles instead of 1.
    """
    text = run([target.tool("objdump"), "-d", str(step_obj)])
    mnemonics = [line.split("\t")[2].split()[0] for line in text.splitlines() if line.count("\t") >= 2]
    return (sum(m.startswith("vdiv") for m in mnemonics), sum(m.startswith("vsqrt") for m in mnemonics))


def write_registry(ids: Sequence[str], path: Path) -> Path:
    """bench_variants[]: the descriptors linked into one harness, in order."""
    decls = "".join(f"extern const bench_variant bench_v_{i};\n" for i in ids)
    refs = "".join(f"    &bench_v_{i},\n" for i in ids)
    path.write_text("/* Written by vsa2gen/bench/toolchain.py. Do not edit. */\n#include \"bench.h\"\n\n"
                    f"{decls}\nconst bench_variant *const bench_variants[] = {{\n{refs}    0,\n}};\n")
    return path
