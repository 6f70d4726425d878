"""Cost of the runtime's hardening on the control step: host instructions per vsa2_step (callgrind)
of this checkout against git revisions of the same sources, both precisions.

The hardening (64-bit clock with step-index events, alias-safe outputs written last, the
NONFINITE > RANGE > SINGULAR precedence, the safe output, vsa2_step_applied) changed
generated/vsa2.{h,c} and c_runtime/vsa2_runtime.{h,c}. Each revision's four files are taken
with `git show`, compiled with the strict flags at -O2 together with one driver (the same C
for every revision: it sets the configuration fields all revisions share, plus the safe-output
ones where the header has them), and the driver runs 2000 free-motion steps at a preloaded
rest state (the reference starts its motion), then a momentum jump that switches to reaction and 2000 reaction steps. callgrind
counts every instruction inside vsa2_step (libm included) per call, per mode.

REVISIONS: "before" is main just before the hardening landed, "hardening" the commit that landed
it: their difference is the cost of the changes (measured: +34 instructions per free-motion step
in double, +32 in float, about 2 %: the 15 output copies of the reference and the law, written last
for alias safety, and the 64-bit clock). "this checkout" also carries whatever changed since.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from ..compiled import STRICT_CFLAGS
from ..paths import repo_root

# main just before the hardening landed, and the commit that landed it (merge of the branch).
REVISIONS = {"before": "251317c0a55a351007f35e0692eb201ed660eb45", "hardening": "480a79fb15545f4089e04bf065a2421d95197a7a"}
FILES = ("generated/vsa2.h", "generated/vsa2.c", "c_runtime/vsa2_runtime.h", "c_runtime/vsa2_runtime.c")
# Generated from the runtime config spec since 0.3.0 (older revisions declare the struct in vsa2_runtime.h);
# the reference generator, a part of vsa2_runtime.c, since the commanded motion; the float math that
# vsa2.c includes since it is static C (templates/vsa2_fast_math.h); the runtime's parts by concern
# since the split.
OPTIONAL_FILES = ("generated/vsa2_runtime_config.h", "c_runtime/vsa2_plan.h", "c_runtime/vsa2_plan.c",
                  "generated/vsa2_fast_math.h",
                  *(f"c_runtime/rt_{p}.c" for p in ("config", "paths", "safety", "detect", "law_paper", "law_robust")))
STEPS = 2000

_DRIVER = r"""
#include <stdio.h>
#include <string.h>
#include "vsa2_runtime.h"

/* noinline wrappers: callgrind collects inside them only (one per mode). */
__attribute__((noinline)) int bench_rt_free(vsa2_runtime *rt, const vsa2_real *x, vsa2_real *tau);
__attribute__((noinline)) int bench_rt_react(vsa2_runtime *rt, const vsa2_real *x, vsa2_real *tau);
int bench_rt_free(vsa2_runtime *rt, const vsa2_real *x, vsa2_real *tau) { return vsa2_step(rt, x, tau); }
int bench_rt_react(vsa2_runtime *rt, const vsa2_real *x, vsa2_real *tau) { return vsa2_step(rt, x, tau); }

int main(void)
{
    static vsa2_runtime rt;
    vsa2_runtime_config c;
    vsa2_real x[6], tau[2];
    int k, bad = 0;
    memset(&c, 0, sizeof c);
#ifdef BENCH_K1K2
    c.params.r_over_l = (vsa2_real)1.75; c.params.k1 = 500; c.params.k2 = 500; c.params.B = (vsa2_real)7.3; c.params.D = 0;
#else
    c.params.r_over_l = (vsa2_real)1.75; c.params.k = 500; c.params.B = (vsa2_real)7.3; c.params.D = 0;
#endif
    c.params.M = (vsa2_real)0.1; c.params.Dq = 100; c.params.mgd = (vsa2_real)14.715;
    c.ref.q_init = 0; c.ref.q_amp = (vsa2_real)1.5707963; c.ref.a = 4; c.ref.t_mid = (vsa2_real)2.5;
    c.ref.sigma_init = 3000; c.ref.sigma_drop = 1000;
    c.dt = (vsa2_real)1e-4;
    c.kq[0] = 360000; c.kq[1] = 60000; c.kq[2] = 3700; c.kq[3] = 100; c.ks[0] = 900; c.ks[1] = 60;
    c.kr[0] = 220110; c.kr[1] = 14101; c.kr[2] = 220; c.kR = 200000; c.kI = 1000;
    c.r_coll = 5; c.sigma_react = 2000; c.t_drop = (vsa2_real)0.05; c.tau_max = 2000;
    c.phi_guard = (vsa2_real)1.1; c.guard_omega = 200; c.reaction_enabled = 1;
#ifdef BENCH_SAFE_OUTPUT
    c.safe_damping = 200; c.safe_rate = (vsa2_real)0.5;
#endif
    x[0] = (vsa2_real)0.95; x[1] = (vsa2_real)-0.95; x[2] = 0; x[3] = x[4] = x[5] = 0;
    if (vsa2_runtime_init(&rt, &c, x) != VSA2_OK) { puts("init failed"); return 1; }
    for (k = 0; k < STEPS; ++k) { /* at rest: free motion, the residual stays below r_coll */
        bad |= bench_rt_free(&rt, x, tau) != VSA2_OK;
    }
    if (rt.mode != VSA2_MODE_TRACK) { puts("detected at rest"); return 1; }
    x[5] += 5; /* momentum jump: detection, switch to reaction */
    for (k = 0; k < STEPS; ++k) {
        bad |= bench_rt_react(&rt, x, tau) != VSA2_OK;
    }
    printf("mode %d bad %d\n", rt.mode, bad);
    return bad || rt.mode != VSA2_MODE_REACT;
}
"""


def _sources(rev: str | None, into: Path) -> Path:
    """The four files at `rev` (None: the working tree) in into/."""
    root = repo_root()
    into.mkdir(parents=True, exist_ok=True)
    for f in FILES + OPTIONAL_FILES:
        if rev is None:
            if not (root / f).exists() and f in OPTIONAL_FILES:
                continue
            text = (root / f).read_text()
        else:
            res = subprocess.run(["git", "show", f"{rev}:{f}"], cwd=root, capture_output=True, text=True,
                                 check=f not in OPTIONAL_FILES)
            if res.returncode != 0:
                continue
            text = res.stdout
        (into / Path(f).name).write_text(text)
    return into


def _build(src: Path, precision: str) -> Path:
    driver = src / "driver.c"
    driver.write_text(_DRIVER.replace("STEPS", str(STEPS)))
    flags = [*STRICT_CFLAGS, "-O2", "-Wno-missing-prototypes"]
    if precision == "f32":
        flags.append("-DVSA2_SINGLE_PRECISION")
    if any("safe_rate" in h.read_text() for h in src.glob("vsa2_runtime*.h")):
        flags.append("-DBENCH_SAFE_OUTPUT")
    if "vsa2_real k1;" in (src / "vsa2.h").read_text():  # per-side springs (0.3.0)
        flags.append("-DBENCH_K1K2")
    exe = src / f"driver_{precision}"
    cmd = ["cc", *flags, f"-I{src}", str(src / "vsa2.c"), str(src / "vsa2_runtime.c"), str(driver), "-lm", "-o", str(exe)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"building the runtime driver failed:\n{' '.join(cmd)}\n{res.stderr[-3000:]}")
    return exe


def _per_call(exe: Path, symbol: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        res = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--collect-atstart=no",
                              f"--toggle-collect={symbol}", str(exe)], capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"callgrind of {exe} failed:\n{res.stdout}\n{res.stderr[-2000:]}")
        m = re.search(r"^(?:summary|totals):\s*(\d+)", out.read_text(), re.M)
        if not m:
            raise RuntimeError("no instruction total in the callgrind output")
        return int(m.group(1)) / STEPS


def measure(revisions: dict[str, str] | None = None) -> dict[str, dict[str, dict[str, float]]] | None:
    """{label: {precision: {"free": Ir per step, "reaction": Ir per step}}} for each revision and
    "this checkout"; None without valgrind or git."""
    if not (shutil.which("valgrind") and shutil.which("git")):
        return None
    revs: dict[str, str | None] = {**(revisions or REVISIONS), "this checkout": None}
    out: dict[str, dict[str, dict[str, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, rev in revs.items():
            src = _sources(rev, Path(tmp) / label.replace(" ", "_"))
            out[label] = {}
            for prec in ("f64", "f32"):
                exe = _build(src, prec)
                out[label][prec] = {"free": _per_call(exe, "bench_rt_free"), "reaction": _per_call(exe, "bench_rt_react")}
    return out


def markdown(res: dict[str, dict[str, dict[str, float]]]) -> list[str]:
    """The table of results/bench.md."""
    lines = ["## Runtime step (vsa2_step), host instructions per call (callgrind)", "",
             "The same driver against the runtime and generated code of each revision "
             f"(vsa2gen/bench/runtime_cost.py): `before` is main at {REVISIONS['before'][:10]}, just before the "
             f"hardening (64-bit clock, alias-safe outputs, precedence, safe output), `hardening` "
             f"{REVISIONS['hardening'][:10]}, the commit that landed it: their difference is its cost.", "",
             "| revision | f64 free | f64 reaction | f32 free | f32 reaction |", "|---|---|---|---|---|"]
    for label, r in res.items():
        lines.append(f"| {label} | {r['f64']['free']:.0f} | {r['f64']['reaction']:.0f} | {r['f32']['free']:.0f} | "
                     f"{r['f32']['reaction']:.0f} |")
    return lines + [""]


if __name__ == "__main__":
    import json

    r = measure()
    print(json.dumps(r, indent=2))
    if r:
        print("\n".join(markdown(r)))
