"""Instructions per runtime step (`vsa2_<arm>_step`) and per call of an arm's robust law and residual
on the Cortex-M4F (float) and the Cortex-M7 (double), counted under QEMU (docs/arm.md, "Scale").

    python -m vsa2gen.arm.m4f [ARM.urdf | ARM.toml]     (make arm-m4f; default arms/ur5.urdf)

Renders the arm (robust law only), cross-compiles it with a small driver (c_runtime's start-up and
semihosting, the boards of docs/firmware.md) that calls `_robust_aux` and `_observer_step` in turn
at a fixed state, then initialises the runtime there and steps it, runs it on QEMU's mps2-an386 (M4F)
/ mps2-an500 (M7) with the instruction-counting plugin (firmware/qemu_insn_plugin.c, `make
qemu-plugin`) marking the three functions' entries, and prints the instructions from one entry to the
next: each function with its callees (libm included) and the few instructions of the driver's call.
Numbers are exact for QEMU's single vCPU (instructions, not cycles).
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from .. import render as core
from ..compiled import STRICT_CFLAGS
from ..paths import generated_dir, repo_root
from . import description, render, urdf

TARGETS = {  # name: (arch flags, linker script, QEMU board)
    "m4f": ("-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -DVSA2_SINGLE_PRECISION",
            "c_runtime/mps2_an386.ld", "mps2-an386"),
    "m7": ("-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard", "c_runtime/mps2_an500.ld", "mps2-an500"),
}
CALLS = 4
FUNCTIONS = ("robust_aux", "observer_step", "step")  # marked entries, in the order the driver calls them

_DRIVER = """
#include "{prefix}.h"
#include "semihost.h"

/* Calls the robust law and the residual {calls} times at a fixed state (docs/arm.md). */
int main(void)
{{
    {prefix}_params p;
    {prefix}_observer o;
    /* static: the runtime and its configuration are too large for the start-up stack of some
     * boards' examples, and a firmware keeps them in RAM anyway. */
    static {prefix}_runtime rt;
    static {prefix}_runtime_config cfg;
    vsa2_real km[{n2}], lim[{n2}], x[{n6}], qd[{n5}], sd[{n3}], tj[{n3}], phi0[{n2}], tau[{n2}], phi[{n2}];
    vsa2_real ff[{n3}], kI[{n}], r[{n}];
    unsigned int limited = 0u;
    int j, k, rc = {prefix}_default_params(&p);
    for (j = 0; j < {n}; ++j) {{
        const vsa2_real q = VSA2_R(0.3) + VSA2_R(0.1) * (vsa2_real)j;
        km[j] = VSA2_R(3600.0);
        km[{n} + j] = VSA2_R(120.0);
        lim[j] = VSA2_R(0.05);
        lim[{n} + j] = VSA2_R(1.05);
        x[j] = q + VSA2_R(0.5);
        x[{n} + j] = q - VSA2_R(0.5);
        x[{n2} + j] = q;
        x[{n3} + j] = x[{n4} + j] = x[{n5} + j] = VSA2_R(0.002);
        qd[j] = q;
        /* Slow: the paper's VSA-II delivers about 100 N mm at this stiffness, a UR5 link needs
         * thousands to accelerate (the count does not depend on the values, only on the path). */
        qd[{n} + j] = VSA2_R(0.002);
        qd[{n2} + j] = qd[{n3} + j] = qd[{n4} + j] = VSA2_R(0.001);
        sd[j] = VSA2_R(508.67); /* the device stiffness at phi = +-0.5 of the paper's springs */
        sd[{n} + j] = sd[{n2} + j] = VSA2_R(0.0);
        tj[j] = tj[{n} + j] = tj[{n2} + j] = VSA2_R(0.0);
        phi0[j] = VSA2_R(0.5);
        phi0[{n} + j] = VSA2_R(-0.5);
        kI[j] = VSA2_R(1000.0);
    }}
    /* Without gravity, so that the feedforward stays within what the springs deliver and the law
     * takes its free (unlimited) path: the paper's VSA-II cannot hold a UR5 (docs/arm.md). The
     * operations are the same with gravity; it is a run-time parameter. */
    for (j = 0; j < (int)(sizeof p.gravity / sizeof p.gravity[0]); ++j) {{
        p.gravity[j] = VSA2_R(0.0);
    }}
    rc |= {prefix}_observer_init(&o, &p, kI, VSA2_R(1e-3), x);
    for (k = 0; k < {calls}; ++k) {{
        rc |= {prefix}_robust_aux(&p, km, lim, x, qd, sd, tj, phi0, tau, phi, ff, &limited);
        rc |= {prefix}_observer_step(&o, x, tau, r);
    }}
    /* The runtime at the same state, holding the pose (no move), the same gains and band; a
     * threshold no residual reaches keeps every step on the free-motion path (the detecting step
     * costs the same: the residual runs first, the law once, on the retract path). */
    rc |= {prefix}_runtime_config_default(&cfg, VSA2_R(1e-3));
    cfg.params = p;
    for (j = 0; j < {n}; ++j) {{
        cfg.r_coll[j] = VSA2_R(1e30);
        cfg.sigma_d[j] = sd[j];
    }}
    rc |= {prefix}_runtime_init(&rt, &cfg, x);
    for (k = 0; k < {calls}; ++k) {{
        rc |= {prefix}_step(&rt, x, tau);
    }}
    vsa2_sh_exit(rc == 0 && limited == 0u && rt.limited == 0u && rt.faults == 0u ? 0 : 1);
}}
"""


def _load(path: Path) -> description.Arm:
    return urdf.load(path) if path.suffix == ".urdf" else description.load(path)


def count(arm: description.Arm, target: str = "m4f") -> dict[str, int]:
    """{function: instructions per call} of `arm`'s robust law and residual step on `target`."""
    root = repo_root()
    if root is None:
        raise RuntimeError("vsa2gen.arm.m4f needs a source checkout (c_runtime/, firmware/)")
    arch, ld, board = TARGETS[target]
    plugin = root / "build" / "qemu-plugin" / "libinsn.so"
    if not plugin.is_file():
        subprocess.run(["make", "-s", "qemu-plugin"], cwd=root, check=True)
    n = arm.n
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        core.write(render.render(arm, laws=("robust",)), t)
        (t / "main.c").write_text(_DRIVER.format(prefix=arm.prefix, n=n, n2=2 * n, n3=3 * n, n4=4 * n, n5=5 * n,
                                                 n6=6 * n, calls=CALLS))
        elf = t / "arm.elf"
        srcs = [t / f"{arm.prefix}.c", t / "main.c", root / "c_runtime" / "startup_cm.c",
                root / "c_runtime" / "semihost.c"]
        subprocess.run(["arm-none-eabi-gcc", *STRICT_CFLAGS, *arch.split(), "-O2", "-ffunction-sections",
                        "-fdata-sections", f"-I{t}", f"-I{generated_dir()}", f"-I{root / 'c_runtime'}",
                        "-nostartfiles", "-T", str(root / ld), f"-L{root / 'c_runtime'}", "-Wl,--gc-sections",
                        *map(str, srcs), "-lm", "-o", str(elf)], check=True, capture_output=True, text=True)
        syms = {}
        for line in subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True,
                                   text=True).stdout.splitlines():
            parts = line.split()
            if len(parts) == 3:
                syms[parts[2]] = int(parts[0], 16)
        prec = "f32" if target == "m4f" else "f64"
        names = [f"vsa2_{prec}_{arm.name}_{f}" for f in FUNCTIONS]
        out = t / "counts.txt"
        marks = "".join(f",mark={syms[s] & ~1:#x}" for s in names)
        subprocess.run(["qemu-system-arm", "-M", board, "-nographic", "-monitor", "none", "-serial", "none",
                        "-semihosting-config", "enable=on,target=native", "-kernel", str(elf),
                        "-plugin", f"{plugin}{marks},out={out}"], check=True, capture_output=True, text=True,
                       timeout=120)
        recs = [tuple(int(v) for v in line.split()[1:]) for line in out.read_text().splitlines()
                if line.startswith("M ")]
    seq = [c for _, c in recs]
    kinds = [k for k, _ in recs]
    if kinds != [0, 1] * CALLS + [2] * CALLS:
        raise RuntimeError(f"unexpected marker sequence {kinds}")
    # The last pair of kernel calls: robust_aux from its entry to observer_step's, observer_step from
    # its entry to the next robust_aux entry (every call takes the same path; QEMU has no caches); the
    # runtime's last step but one, from its entry to the next step's (the driver's loop included: a
    # few instructions).
    k = 2 * CALLS
    return {"robust_aux": seq[k - 1] - seq[k - 2], "observer_step": seq[k - 2] - seq[k - 3],
            "step": seq[-1] - seq[-2]}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else render.arm_file("arm2").parent / "ur5.urdf"
    arm = _load(path)
    for target in TARGETS:
        c = count(arm, target)
        print(f"{arm.name} (N = {arm.n}) {target}: _step {c['step']} instructions per step; _robust_aux "
              f"{c['robust_aux']} per call, _observer_step {c['observer_step']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
