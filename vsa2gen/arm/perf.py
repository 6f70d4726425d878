"""Generation time, operation counts and Cortex-M4F code size against the number of joints N (docs/arm.md).

    python -m vsa2gen.arm.perf [NMAX]     (make arm-perf)   both laws: planar N = 1..NMAX and arm3
    python -m vsa2gen.arm.perf --scale    (make arm-scale)  robust law, N = 1..6: planar, DH, UR5

Planar chains of N links repeat arm2's two links; the DH chains are the first N joints of the
UR5 (arms/ur5.urdf, N = 6 is the UR5 itself). Times are wall-clock on the machine at hand:
derivation (CasADi SX Functions), emission (C text of every kernel), the full render of the .h/.c
pair, and the cross-compilation of the .c for the Cortex-M4F in float (arm-none-eabi-gcc -O2, the
README's strict warning flags, as an error); .text is the object's code (every .text section).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

from .. import linknames
from .. import render as core
from ..compiled import STRICT_CFLAGS
from ..emit import CodegenConfig
from ..paths import generated_dir
from . import derive, description, render, urdf

M4F_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-DVSA2_SINGLE_PRECISION",
             "-O2", "-ffunction-sections", "-fdata-sections")
CROSS_CC = "arm-none-eabi-gcc"


def planar(n: int) -> description.Arm:
    base = description.load(render.arm_file("arm2"))
    return base.replace(name=f"planar{n}", links=tuple(base.links[j % 2] for j in range(n)))


def ur5(n: int = 6) -> description.Arm:
    """The UR5 of arms/ur5.urdf, or its first n joints."""
    arm = urdf.load(render.arm_file("arm2").parent / "ur5.urdf")   # arms/ of the checkout or the package
    return arm if n == 6 else arm.replace(name=f"ur5_{n}", links=arm.links[:n])


def measure(arm: description.Arm, laws: Sequence[str]) -> dict[str, float]:
    t0 = time.perf_counter()
    ks = derive.kernels(arm, laws=laws)
    t1 = time.perf_counter()
    em = core.emit_kernels([k for k in ks if k.emit], CodegenConfig(linknames.LIBRARY))
    t2 = time.perf_counter()
    files = render.render(arm, laws=laws)
    t3 = time.perf_counter()
    return {"derive_s": t1 - t0, "emit_s": t2 - t1, "render_s": t3 - t2, "lines": files[f"{arm.prefix}.c"].count("\n"),
            "files": files, **{f"ops_{k.name}": k.emitted.n_ops for k in em},
            "transcendental": sum(k.emitted.transcendental_calls for k in em)}


def cross_compile(arm: description.Arm, files: dict[str, str]) -> tuple[float, int]:
    """(seconds, .text bytes) of the M4F float object of the rendered .c; RuntimeError with the
    compiler's message if it warns (the strict flags are errors)."""
    with tempfile.TemporaryDirectory() as tmp:
        core.write(files, Path(tmp))
        obj = Path(tmp) / "arm.o"
        cmd = [CROSS_CC, *STRICT_CFLAGS, *M4F_FLAGS, f"-I{tmp}", f"-I{generated_dir()}", "-c",
               str(Path(tmp) / f"{arm.prefix}.c"), "-o", str(obj)]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)}\n{res.stderr}")
        size = subprocess.run([CROSS_CC.replace("gcc", "size"), "-A", str(obj)], capture_output=True, text=True,
                              check=True).stdout
        text = sum(int(line.split()[1]) for line in size.splitlines() if line.startswith(".text"))
    return dt, text


def scale_rows() -> list[tuple[str, dict]]:
    rows = [(f"planar N={n}", planar(n)) for n in range(1, 7)]
    rows += [(f"DH N={n} (UR5 joints 1..{n})" if n < 6 else "UR5 URDF (N=6)", ur5(n)) for n in range(1, 7)]
    out = []
    for name, arm in rows:
        r = measure(arm, ("robust",))
        r["generate_s"] = r["render_s"]     # what `vsa2gen generate` does: derive, emit, render
        if shutil.which(CROSS_CC):
            r["compile_s"], r["text"] = cross_compile(arm, r["files"])
        out.append((name, r))
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "--scale":
        cols = ("ops_feedforward", "ops_joint", "ops_momentum", "ops_inverse_dynamics", "lines", "generate_s",
                "compile_s", "text")
        print("| arm (robust law) | " + " | ".join(c.replace("ops_", "") + (" ops" if c.startswith("ops_") else "")
                                                  for c in cols).replace("text", "M4F .text B") + " |")
        print("|" + "---|" * (len(cols) + 1))
        for name, r in scale_rows():
            print(f"| {name} | " + " | ".join(
                "-" if c not in r else f"{r[c]:.2f}" if c.endswith("_s") else f"{int(r[c])}" for c in cols) + " |")
        return 0
    nmax = int(args[0]) if args else 4
    rows = [(f"planar N={n}", measure(planar(n), derive.LAWS)) for n in range(1, nmax + 1)]
    rows.append(("dh N=3 (arm3)", measure(description.load(render.arm_file("arm3")), derive.LAWS)))
    cols = ("ops_outputs", "ops_track", "ops_feedforward", "ops_joint", "ops_rigid", "ops_momentum",
            "lines", "derive_s", "emit_s", "render_s")
    print("| arm (both laws) | " + " | ".join(c.replace("ops_", "") + (" ops" if c.startswith("ops_") else "")
                                             for c in cols) + " |")
    print("|" + "---|" * (len(cols) + 1))
    for name, r in rows:
        print(f"| {name} | " + " | ".join(f"{r[c]:.2f}" if c.endswith("_s") else f"{int(r[c])}" for c in cols) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
