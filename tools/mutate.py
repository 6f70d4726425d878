#!/usr/bin/env python3
"""Mutation testing of the firmware runtime and the laws' hand-written glue (`make mutate`).

Each mutant below is one small, plausible bug: an exact piece of text in one file replaced by
another (it must occur exactly once). The driver copies the checkout once (without .git, .venv,
build/ and results/) to a scratch folder, and for each mutant restores the original files,
applies the mutant, and runs the mutant's chosen subset of the test suite there with pytest -x
(the copy's own vsa2gen, c_runtime/ and generated/ are imported and compiled: the cffi build cache
keys on the sources' contents, so every mutant gets its own build). A failing test kills the mutant;
a mutant that passes its tests survives. Mutants of the glue edit generated/vsa2.c, where the
template (templates/vsa2.c.jinja) emits that code verbatim; mutants of a simple range rule or of the guard edit
generated/vsa2_runtime_config.h, where vsa2gen/runtime_spec.py emits the rule's C expression and
vsa2gen/guard.py the guard's kernels.

The survivors are printed and written to results/mutate.json; the exit status is 1 if a survivor
is not in KEPT (the survivors kept on purpose, each with its reason, also listed in
docs/mutation.md) or a mutant is stillborn (its tests only errored: it does not compile). Python
only, no vsa2gen import: it runs the copy's tests with this interpreter.

    python tools/mutate.py [--only ID ...] [--list] [--out results/mutate.json]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RT = "c_runtime/vsa2_runtime.c"  # and its parts:
RT_CONFIG, RT_PATHS, RT_SAFETY = "c_runtime/rt_config.c", "c_runtime/rt_paths.c", "c_runtime/rt_safety.c"
RT_DETECT, RT_ROBUST = "c_runtime/rt_detect.c", "c_runtime/rt_law_robust.c"
GEN = "generated/vsa2.c"
CFG_H = "generated/vsa2_runtime_config.h"
ARM2 = "generated/vsa2_arm2.c"
T = "tests/"


@dataclass(frozen=True)
class Mutant:
    """id; file (relative to the checkout); old -> new (exact text, once); what it breaks; the test
    files (or nodes) that should kill it, the most likely killer first."""

    id: str
    file: str
    old: str
    new: str
    what: str
    tests: tuple[str, ...]


MUTANTS: tuple[Mutant, ...] = (
    # -- timing: elapsed times from step indices
    Mutant("retract-absolute-time", RT_ROBUST, "rt_steps_real(k - rt->k_detect) * c->dt,", "rt_steps_real(k) * c->dt,",
           "the robust retract's elapsed time from the absolute time (the retract becomes a step)",
           (T + "test_runtime_hardening.py::test_robust_retract_follows_its_smoothstep_from_the_detection",)),
    Mutant("drop-absolute-time", RT_PATHS, "rt_steps_real(k - rt->k_detect) * rt->cfg.dt / T", "rt_steps_real(k) * rt->cfg.dt / T",
           "the stiffness drop's elapsed time from the absolute time",
           (T + "test_runtime_hardening.py::test_stiffness_drop_after_late_detection_equals_the_early_one",)),
    Mutant("drop-shape", RT_PATHS, "sigma_react - rt->sigma_start, u, T, sd);",
           "sigma_react - rt->sigma_start, VSA2_R(0.9) * u, T, sd);",
           "the quintic drop's progress scaled (it jumps at its end; the kernel: tests/test_runtime_kernels.py)", (T + "test_runtime_hardening.py", T + "test_runtime_closed_loop.py")),
    # -- detection and reaction
    Mutant("lowpass-input", RT_DETECT, "(VSA2_R(1.0) - rt->lp_alpha) * r);", "r);",
           "the residual low-pass without its (1 - a) gain", (T + "test_runtime_closed_loop.py",)),
    Mutant("retract-direction", RT_DETECT, "rt->retract_dir = rt->r_filtered > VSA2_R(0.0) ? VSA2_R(1.0) : VSA2_R(-1.0);",
           "rt->retract_dir = rt->r_filtered > VSA2_R(0.0) ? VSA2_R(-1.0) : VSA2_R(1.0);",
           "the robust retract towards the contact", (T + "test_sim_robust.py::test_collision_detects_retracts_and_softens",)),
    Mutant("retract-keeps-start-offset", RT_DETECT, "        rt->start_off[0] = VSA2_R(0.0);\n", "",
           "a detection during the bumpless start keeps the start's link offset on the retract path",
           (T + "test_runtime_starts.py",)),
    Mutant("drop-start", RT_DETECT, "rt->sigma_start = rt->sd[0];", "rt->sigma_start = rt->cfg.sigma_react;",
           "the stiffness drop starts at its end (a step)", (T + "test_runtime_hardening.py", T + "test_runtime_closed_loop.py")),
    Mutant("drop-keeps-start-offset", RT_DETECT, "        rt->start_off[2] = VSA2_R(0.0);\n", "",
           "a detection during the bumpless start leaves the start's stiffness offset fading on top of the drop",
           (T + "test_runtime_starts.py::test_the_drop_starts_from_the_commanded_stiffness",
            T + "test_runtime_starts.py::test_soft_starts_pushed_during_the_start_keep_the_stiffness_in_the_bands_reach")),
    Mutant("drop-from-free-reference", RT_DETECT, "rt->sigma_start += so[0];", "(void)so;",
           "the drop starts from the free reference, without the start offset it takes over (a jump)",
           (T + "test_runtime_starts.py::test_the_drop_starts_from_the_commanded_stiffness",)),
    # -- guard and saturation
    Mutant("guard-robust-ddq", RT_ROBUST, "        aux[4] = qd[2];\n", "        aux[4] = rt->qd[2];\n",
           "the robust guard's link acceleration without the start offset's",
           (T + "test_runtime_starts.py::test_robust_guard_follows_the_start_offsets_acceleration",)),
    Mutant("guard-half-width", RT_SAFETY, "lo = mid - (i == 0 ? g->inner : g->half);", "lo = mid - VSA2_R(2.0) * (i == 0 ? g->inner : g->half);",
           "the guard's lower bound twice as far", (T + "test_runtime_faults.py",)),
    Mutant("guard-robust-inner", RT_ROBUST, "rt->guard.inner = VSA2_R(0.0);", "rt->guard.inner = rt->guard.half;",
           "the robust guard without its bound at the singular line (phi1 >= 0 >= phi2)",
           (T + "test_runtime_starts.py::test_robust_guard_keeps_each_deflection_on_its_side",)),
    Mutant("guard-inner-side", RT_SAFETY, "hi = mid + (i == 1 ? g->inner : g->half)", "hi = mid + (i == 0 ? g->inner : g->half)",
           "the robust guard's bound at the singular line on the wrong motor's upper bound",
           (T + "test_runtime_starts.py::test_robust_guard_keeps_each_deflection_on_its_side",)),
    Mutant("guard-mid-dq", CFG_H, "const vsa2_real t4 = VSA2_FMA(g->c_dq, x[5], t2);",
           "const vsa2_real t4 = VSA2_FMA(g->c_dq, x[2], t2);",
           "the generated guard centre's damping term on the link position instead of its rate (vsa2gen/guard.py)",
           (T + "test_runtime_guard.py", T + "test_runtime_faults.py::test_guard_clips_to_the_barrier_bound")),
    Mutant("arm-guard-damping", ARM2, "const vsa2_real t4 = w[0] + w[0];", "const vsa2_real t4 = w[0];",
           "the arm's generated guard with half its damping term 2 w dphi_i (vsa2gen/guard.py, guard_joint)",
           (T + "test_arm_guard.py",)),
    Mutant("arm-guard-half", ARM2, "const vsa2_real t11 = t10 * phi_guard[0];",
           "const vsa2_real t11 = t10 * phi_guard[0] * VSA2_R(0.9);",
           "the arm's generated guard with its half-width 10 % short", (T + "test_arm_guard.py",)),
    Mutant("guard-half-derived", CFG_H, "const vsa2_real t6 = t5 * phi_guard[0];",
           "const vsa2_real t6 = t5 * phi_guard[0] * VSA2_R(0.9);",
           "the generated guard's half-width 10 % short (vsa2gen/guard.py)",
           (T + "test_runtime_guard.py", T + "test_runtime_faults.py::test_guard_clips_to_the_barrier_bound")),
    Mutant("guard-flag", RT, "if (tau[i] != rt->tau_law[i] && sat != rt_saturate(rt->tau_law[i], rt->cfg.tau_max)) {",
           "if (tau[i] != rt->tau_law[i]) {", "GUARD also when saturation alone gives the same torque",
           (T + "test_runtime_faults.py::test_guard_clips_to_the_barrier_bound",)),
    Mutant("saturation", RT_SAFETY, "    if (v > limit) {\n        return limit;", "    if (v > VSA2_R(2.0) * limit) {\n        return limit;",
           "positive torques saturated at twice tau_max", (T + "test_runtime_faults.py",)),
    Mutant("saturation-common-path", RT, "if (!(RT_FABS(sat) <= rt->cfg.tau_max)) {", "if (!(sat <= rt->cfg.tau_max)) {",
           "the step's saturation sees only positive torques beyond tau_max", (T + "test_runtime_faults.py",)),
    # -- faults
    Mutant("no-crossing-test", RT, "if (rc == VSA2_OK && !(x_meas[0] > x_meas[1])) {", "if (0) {",
           "no theta1 > theta2 test", (T + "test_runtime_faults.py",)),
    Mutant("precedence", RT, "        } else if (rc == VSA2_E_NONFINITE) {\n            rc = VSA2_E_RANGE;",
           "        } else if (0) {\n            rc = VSA2_E_RANGE;",
           "an overflow of finite inputs reported as NONFINITE", (T + "test_runtime_overflow_range.py",)),
    # -- safe output
    Mutant("safe-no-rate-check", RT_SAFETY, "if (!(RT_FABS(rt->safe_gap[i]) <= tol)) {", "if (0) {",
           "the damping trusts the rate sensor", (T + "test_runtime_hardening.py",)),
    Mutant("safe-no-jumps", RT_SAFETY, "&& rt->safe_jumps > 0) {", "&& 0) {",
           "an encoder glitch ends the damping", (T + "test_runtime_hardening.py",)),
    Mutant("safe-tol", RT, "rt->safe_tol = VSA2_R(0.25) * (d.phi_max - c.phi_guard);",
           "rt->safe_tol = VSA2_R(4.0) * (d.phi_max - c.phi_guard);", "the rate check 16 times looser",
           (T + "test_runtime_hardening.py",)),
    Mutant("safe-steps", RT_SAFETY, "n = VSA2_R(2.0) * c->params.B", "n = VSA2_R(1.0) * c->params.B",
           "the damping bound halved", (T + "test_runtime_hardening.py",)),
    Mutant("safe-rate-one-motor", RT_SAFETY, "(RT_FABS(x[3]) < c->safe_rate && RT_FABS(x[4]) < c->safe_rate)",
           "(RT_FABS(x[3]) < c->safe_rate || RT_FABS(x[4]) < c->safe_rate)",
           "the damping stops when one motor is slow",
           (T + "test_runtime_hardening.py::test_safe_output_damps_until_both_motors_are_slow",)),
    # -- configuration check
    Mutant("robust-stiffness-floor", RT_CONFIG, "        if (lo > d->sigma_min) {\n            d->sigma_min = lo;\n        }\n",
           "", "the robust stiffness floor 4 sigma(phi_lo) dropped from the config check",
           (T + "test_robust_law.py::test_stiffness_targets_below_the_bands_floor_are_refused",)),
    Mutant("hurwitz3", RT_CONFIG, "c[2] > VSA2_R(0.0) && c[2] * c[1] > c[0];", "c[2] > VSA2_R(0.0);",
           "the reaction gains' Routh condition", (T + "test_runtime_config.py",)),
    Mutant("t-drop-one-period", CFG_H, "c->t_drop == VSA2_R(0.0) || c->t_drop >= c->dt", "c->t_drop >= VSA2_R(0.0)",
           "a drop shorter than one period", (T + "test_runtime_hardening.py", T + "test_runtime_config.py")),
    Mutant("guard-omega-dt", RT_CONFIG, "w * c->dt <= RT_GUARD_OMEGA_DT_MAX", "w * c->dt <= VSA2_R(1.0)",
           "guard_omega dt up to 1", (T + "test_runtime_config.py",)),
    Mutant("guard-overflow", RT_CONFIG, "return RT_RANGE(g.half <= RT_BIG);", "return VSA2_OK;",
           "a guard whose constants overflow (B w^2 infinite) accepted", (T + "test_runtime_init_state.py",)),
    Mutant("reference-overflow", RT_CONFIG, "const int big = !(", "const int big = 0 && !(",
           "a reference of 1e300 rad accepted", (T + "test_runtime_init_state.py",)),
    Mutant("reference-a-squared", RT_CONFIG, " &&\n                      a2 <= RT_BIG && RT_FABS(c->ref.sigma_drop) * a2 <= RT_BIG);", ");",
           "a reference whose a^2 overflows accepted (the runtime's reference has no result check)",
           (T + "test_runtime_init_state.py",)),
    Mutant("spring-estimate-bound", RT_ROBUST, "if (!(RT_FABS(kf - VSA2_R(1.0)) <= range)) {", "if (!(kf - VSA2_R(1.0) <= range)) {",
           "the spring estimate bounded above only", (T + "test_robust_loops.py",)),
    Mutant("retract-overflow", RT_CONFIG, "c->retract >= VSA2_R(0.0) && c->retract <= RT_BIG", "c->retract >= VSA2_R(0.0)",
           "a retract of 1e300 rad accepted", (T + "test_runtime_init_state.py",)),
    Mutant("safe-damping-dt", RT_CONFIG, "c->safe_damping >= VSA2_R(0.0) && c->safe_damping * c->dt <= c->params.B",
           "c->safe_damping >= VSA2_R(0.0)", "safe_damping dt <= B dropped", (T + "test_runtime_hardening.py",)),
    Mutant("phi-lim-guard", RT_CONFIG, "c->phi_lim[1] > c->phi_lim[0] && c->phi_lim[1] < c->phi_guard",
           "c->phi_lim[1] > c->phi_lim[0]", "phi_hi < phi_guard dropped", (T + "test_robust_law.py", T + "test_runtime_config.py")),
    Mutant("sigma-react-cap", RT_CONFIG, "c->sigma_react > d->sigma_min && c->sigma_react < d->sigma_hi",
           "c->sigma_react > d->sigma_min", "sigma_react's upper bound dropped", (T + "test_runtime_config.py",)),
    # -- the laws' glue (template, emitted verbatim)
    Mutant("robust-singular-at-x", GEN, "} else if (!vsa2_regular2(A)) {", "} else if (!vsa2_regular2(A) && 0) {",
           "the robust law without the paper law's singular test at the measured state",
           (T + "test_robust_law.py", T + "test_runtime_faults.py")),
    Mutant("robust-band-clamp", GEN, ": vsa2_clamp(c, blo, bhi);", ": c;", "the deflection band not applied",
           (T + "test_robust_law.py",)),
    Mutant("robust-limited-velocity", GEN, "const vsa2_real v = lim_on ? x[5] : qd[1]", "const vsa2_real v = qd[1]",
           "the limited motors keep the path's velocity", (T + "test_robust_law.py",)),
    Mutant("solve-tolerance", GEN, "    if (!(VSA2_FABS(det) >= VSA2_SINGULAR_TOL)) {\n        return VSA2_E_SINGULAR;\n    }\n    idet",
           "    if (!(VSA2_FABS(det) > VSA2_R(0.0))) {\n        return VSA2_E_SINGULAR;\n    }\n    idet",
           "the paper law's singular tolerance dropped", (T + "test_runtime_faults.py", T + "test_core_laws.py")),
    Mutant("observer-gain", GEN, "o->gain = -VSA2_EXPM1(-kI * dt) / dt;", "o->gain = kI;",
           "the observer's exact discretisation replaced by Euler", (T + "test_core_observer.py",)),
    Mutant("switch-reuse", GEN, "const vsa2_real y[4] = {x[2], x[5], aux[4], aux[5]}",
           "const vsa2_real y[4] = {x[2], x[5], aux[4], VSA2_R(0.0)}",
           "the switching step's delta without the tracking law's d3q", (T + "test_runtime_closed_loop.py",)),
)

# Survivors kept on purpose: id -> why (docs/mutation.md). Empty: every mutant must be killed.
KEPT: dict[str, str] = {}

COPY_IGNORE = shutil.ignore_patterns(".git", ".venv", "build", "results", "__pycache__", ".pytest_cache", "*.so", "*.o")


def _apply(work: Path, m: Mutant) -> None:
    path = work / m.file
    text = path.read_text()
    n = text.count(m.old)
    if n != 1:
        raise SystemExit(f"mutant {m.id}: its text occurs {n} times in {m.file} (must be once): update tools/mutate.py")
    path.write_text(text.replace(m.old, m.new))


def _run(work: Path, m: Mutant, timeout: float) -> tuple[str, float, str]:
    """(status, seconds, last line of pytest's output); status killed / survived / timeout, or
    stillborn when the tests only errored (the mutant does not compile: fix the mutant, not a test)."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *m.tests], cwd=work,
                           env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, ""
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    last = lines[-1] if lines else p.stderr.strip()[-200:]
    if p.returncode not in (0, 1):  # 2..5: interrupted, internal error, usage, no tests: not a verdict
        raise SystemExit(f"mutant {m.id}: pytest exit {p.returncode}: {last}\n{p.stdout[-2000:]}{p.stderr[-2000:]}")
    if p.returncode == 1 and "failed" not in last:  # errors only: the mutant did not build or import
        return "stillborn", time.perf_counter() - t0, last
    return ("survived" if p.returncode == 0 else "killed"), time.perf_counter() - t0, last


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="run these mutant ids only")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "mutate.json")
    ap.add_argument("--timeout", type=float, default=300.0, help="per mutant [s] (a timeout counts as killed)")
    args = ap.parse_args(argv)
    mutants = [m for m in MUTANTS if not args.only or m.id in args.only]
    if args.list:
        for m in mutants:
            print(f"{m.id:28s} {m.file:26s} {m.what}")
        return 0
    rows, t_all = [], time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="vsa2-mutate-") as tmp:
        work = Path(tmp) / "src"
        shutil.copytree(ROOT, work, ignore=COPY_IGNORE)
        if (ROOT / "build" / "cffi").is_dir():  # the unmutated builds (plant, other precisions) are reused
            shutil.copytree(ROOT / "build" / "cffi", work / "build" / "cffi", ignore=shutil.ignore_patterns("*.lock"))
        check = subprocess.run([sys.executable, "-c", "import vsa2gen; print(vsa2gen.__file__)"], cwd=work,
                               capture_output=True, text=True, check=True).stdout.strip()
        if not check.startswith(str(work)):
            raise SystemExit(f"the copy's tests would import vsa2gen from {check}, not from {work}")
        originals = {f: (work / f).read_text() for f in {m.file for m in mutants}}
        for m in mutants:
            for f, text in originals.items():
                (work / f).write_text(text)
            _apply(work, m)
            status, secs, last = _run(work, m, args.timeout)
            rows.append({"id": m.id, "file": m.file, "what": m.what, "status": status, "seconds": round(secs, 1),
                         "tests": list(m.tests), "pytest": last})
            print(f"{status:9s} {secs:6.1f} s  {m.id:28s} {last}", flush=True)
    survivors = [r["id"] for r in rows if r["status"] == "survived"]
    unexplained = [s for s in survivors if s not in KEPT] + [r["id"] for r in rows if r["status"] == "stillborn"]
    result = {"mutants": len(rows), "killed": sum(r["status"] in ("killed", "timeout") for r in rows), "survivors": survivors,
              "kept": {s: KEPT[s] for s in survivors if s in KEPT}, "unexplained": unexplained,
              "wall_s": round(time.perf_counter() - t_all, 1), "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"{result['killed']} of {len(rows)} mutants killed in {result['wall_s']:.0f} s; survivors: "
          f"{', '.join(survivors) or 'none'}; unexplained: {', '.join(unexplained) or 'none'}; wrote {args.out}")
    return 1 if unexplained else 0


if __name__ == "__main__":
    raise SystemExit(main())
