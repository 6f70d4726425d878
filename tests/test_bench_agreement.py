"""The benchmark's harness builds and runs, and its variants compute the same control step.

The SymPy peer (vsa2gen/bench/sympy_peer.py) derives the law again from model (6) with SymPy,
independently of vsa2gen's CasADi derivation, so agreement of its C with vsa2gen's generated C
checks both derivations and both printers. In double the two agree to ~1e-12 of the torque
scale on the bench's cases (gcc 12, glibc 2.36): the bound 1e-10 leaves room for another libm
or compiler. Float variants are compared with the SymPy double reference: their errors
(~1e-3 of the torque scale here) come from the conditioning of the law with the paper's
Dq/M = 1000 1/s (see tests/test_core_casadi.py), so the bound is 1e-2 of the scale.
No timing is asserted: timings are a benchmark (`make bench`), not a test.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import toolcheck

from vsa2gen import linknames
from vsa2gen.bench import build as bd
from vsa2gen.bench import casadi_peer, measure, symforce_peer, sympy_peer
from vsa2gen.bench import toolchain as tc
from vsa2gen.bench.problem import BenchConfig, make_problem
from vsa2gen.bench.variants import Variant, api_has_fused, kernel_info
from vsa2gen.paths import generated_dir

IDS = ("vsa2gen_f64", "casadi_f64", "casadi_fclean_f64", "symforce_f64", "sympy_f64", "vsa2gen_kernels_f64",
       "vsa2gen_f32", "casadi_f32", "casadi_fclean_f32", "symforce_f32", "sympy_f32")
DOUBLE_TOL = 1e-10
FLOAT_TOL = 1e-2


def _variant(vid: str) -> Variant:
    name, prec = vid.rsplit("_", 1)
    kind = {"vsa2gen": "api", "vsa2gen_kernels": "kernels", "casadi": "casadi", "casadi_fclean": "casadi_fclean",
            "symforce": "symforce", "sympy": "sympy"}[name]
    return Variant("vsa2gen" if kind == "kernels" else name, prec, kind, kind != "kernels")


@pytest.fixture(scope="module")
def sources(tmp_path_factory: pytest.TempPathFactory) -> bd.Sources:
    src = tmp_path_factory.mktemp("bench") / "src"
    src.mkdir()
    law = sympy_peer.derive()
    for prec in ("f64", "f32"):
        for name, text in sympy_peer.emit(law, prec).items():
            (src / name).write_text(text)
        casadi_peer.generate(prec, src)
        casadi_peer.generate(prec, src, clean=True)
        symforce_peer.generate(prec, src)
    return bd.Sources(src, kernel_info(), api_has_fused(generated_dir() / "vsa2.h"))


@pytest.fixture(scope="module")
def problem():
    return make_problem(BenchConfig(n_cases=24))


@pytest.fixture(scope="module")
def host(sources: bd.Sources, problem) -> bd.HostBuild:
    return bd.build_host([_variant(i) for i in IDS], sources, problem, sources.src.parent)


@pytest.fixture(scope="module")
def outputs(host: bd.HostBuild) -> dict[str, np.ndarray]:
    outs = {}
    for vid in IDS:
        rc, out = measure.outputs(host.timing, vid)
        assert not rc.any(), f"{vid}: a step returned an error on an operating-region case"
        outs[vid] = out
    return outs


@pytest.mark.parametrize("vid", ["sympy_f64", "casadi_f64", "casadi_fclean_f64", "symforce_f64", "vsa2gen_kernels_f64"])
def test_double_variants_agree_with_vsa2gen(outputs: dict[str, np.ndarray], vid: str) -> None:
    ref, got = outputs["vsa2gen_f64"], outputs[vid]
    tau_scale = np.max(np.abs(ref[:, :2]))
    r_scale = np.max(np.abs(ref[:, 2]))
    assert tau_scale > 10.0  # the cases hold the antagonistic preload: torques of order 100 N mm
    assert np.max(np.abs(got[:, :2] - ref[:, :2])) <= DOUBLE_TOL * tau_scale
    assert np.max(np.abs(got[:, 2] - ref[:, 2])) <= DOUBLE_TOL * r_scale


@pytest.mark.parametrize("vid", ["vsa2gen_f32", "casadi_f32", "casadi_fclean_f32", "symforce_f32", "sympy_f32"])
def test_float_variants_near_the_sympy_double_reference(outputs: dict[str, np.ndarray], vid: str) -> None:
    ref, got = outputs["sympy_f64"], outputs[vid]
    assert np.max(np.abs(got[:, :2] - ref[:, :2])) <= FLOAT_TOL * np.max(np.abs(ref[:, :2]))


def test_transcendental_floor_of_the_law(host: bd.HostBuild, problem) -> None:
    # 2 x {sin, cos, asin, sqrt} of the half deflections plus sin q and cos q: 10 per step
    # (vsa2gen's fused API and CasADi's code of the same Function share sin q with the observer).
    for vid in ("vsa2gen_f64", "casadi_f64"):
        calls = measure.libm_calls(host.calls, vid)
        assert calls.transcendental == 10, (vid, calls.per_function)
    # The float build evaluates sin, cos and asin inline (VSA2_FAST_MATH); libm's sinf/cosf
    # only for |q| > pi/2, and sqrtf for the two domain factors plus asin's |x| > 1/2 branch.
    f32 = measure.libm_calls(host.calls, "vsa2gen_f32").per_function
    q = np.asarray(problem.cases, dtype=np.float32)[:, 2]
    beyond = float(np.mean(np.abs(q) > np.float32(np.pi / 2)))
    assert set(f32) <= {"sinf", "cosf", "sqrtf"}, f32  # no asinf, no double libm call
    assert f32.get("sinf", 0.0) == f32.get("cosf", 0.0) == pytest.approx(beyond)
    assert 2 <= f32["sqrtf"] <= 4
    sym = measure.libm_calls(host.calls, "sympy_f64")
    assert sym.transcendental >= 10  # nothing can go below the floor


def test_casadi_fclean_f32_is_float_clean(sources: bd.Sources) -> None:
    """CasADi's float output after float_clean(): on a Cortex-M4F (else the host) no double
    libm symbol and no soft-double helper; the unprocessed output has both. Which float calls
    remain depends on the compiler (gcc on x86-64 merges sinf and cosf of one angle into
    sincosf, arm-none-eabi-gcc with newlib does not), so sine and cosine count either way."""
    target = tc.M4F if tc.M4F.available() and toolcheck.missing(*toolcheck.ARM) is None else tc.HOST
    undefined = {}
    for name in ("casadi_fclean_f32", "casadi_f32"):
        obj = sources.src.parent / f"{name}_{target.name}.o"
        tc.compile_one(target, tc.Source(sources.src / f"{name}.c", tc.PEER), obj, (), ())
        undefined[name] = {l.split()[-1] for l in tc.run([target.tool("nm"), "-u", str(obj)]).splitlines() if l.strip()}
    double = {"sin", "cos", "asin", "sqrt", "sincos"}
    soft = {s for s in undefined["casadi_fclean_f32"] if s.startswith("__aeabi_d") or s in ("__aeabi_f2d", "__aeabi_d2f")}
    assert not undefined["casadi_fclean_f32"] & double and not soft, undefined["casadi_fclean_f32"]
    fclean = undefined["casadi_fclean_f32"]
    assert "asinf" in fclean and ({"sinf", "cosf"} <= fclean or "sincosf" in fclean), fclean
    assert undefined["casadi_f32"] & double


def test_libm_call_weights() -> None:
    calls = measure.LibmCalls({"sincos": 3, "asin": 2, "pow": 1, "pow_int": 4, "sqrtf": 2, "fmax": 5})
    assert calls.transcendental == 3 * 2 + 2 + 1 + 2


def test_timing_mode_runs(host: bd.HostBuild, problem) -> None:
    ns = measure.timing(host.timing, rounds=2, target_us=200.0)
    assert set(ns) == set(IDS)
    assert all(len(v) == 2 and all(math.isfinite(x) and x > 0 for x in v) for v in ns.values())


@toolcheck.skip_unless("valgrind")
def test_callgrind_mode_runs(host: bd.HostBuild) -> None:
    n = measure.callgrind(host.timing, "vsa2gen_f64", passes=1)
    # At least the kernel's ~500 arithmetic operations, at most a few libm-dominated thousands.
    assert n is not None and 500 < n < 20000


def test_step_code_is_measured_from_the_step_alone(host: bd.HostBuild, sources: bd.Sources) -> None:
    # The API row links all of generated/vsa2.c; the size counts only what the step reaches.
    step_obj = sources.src.parent / "host" / "opt" / "vsa2gen_f64.step.o"
    defined = {l.split()[-1] for l in tc.run(["nm", "--defined-only", str(step_obj)]).splitlines()}
    api = {"vsa2_track_aux", "vsa2_observer_update"} if sources.fused_api else {"vsa2_track", "vsa2_observer_step"}
    assert {linknames.link_name(n, "f64") for n in api} | {"bench_vsa2gen_f64_step"} <= defined
    assert not defined & {linknames.link_name(n, "f64") for n in ("vsa2_react", "vsa2_reference", "vsa2_spring",
                                                                  "vsa2_outputs")}
    assert 0 < host.code_bytes["vsa2gen_kernels_f64"] < host.code_bytes["vsa2gen_f64"]


@toolcheck.skip_unless(*toolcheck.ARM, "arm-none-eabi-g++", "arm-none-eabi-ld", "arm-none-eabi-objcopy",
                       "arm-none-eabi-size", "arm-none-eabi-objdump", *toolcheck.QEMU, *toolcheck.PLUGIN)
def test_m4f_image_runs_under_qemu(sources: bd.Sources, problem) -> None:
    from vsa2gen.bench.run import _plugin

    firmware, why = bd.find_firmware()
    if firmware is None:
        pytest.skip(why)
    plugin, why = _plugin()
    assert plugin is not None, why  # a host build: with cc and make there, a failure is a failure
    arm = bd.build_arm(tc.M4F, [_variant("vsa2gen_f32")], sources, problem.subset(2), sources.src.parent / "arm",
                       firmware)
    res = measure.qemu_counts(tc.M4F, arm.elf, arm.ids, arm.n_cases, plugin)
    assert not res.failed
    # A float step is hundreds of FPU instructions plus libm; far below the 16,800-cycle budget.
    assert 300 < res.per_step["vsa2gen_f32"] < 16800
    # Cycles: every instruction costs at least one, each VDIV/VSQRT.F32 14 (the older lower bound).
    div, sqrt = arm.div_sqrt["vsa2gen_f32"]
    assert res.cycles_per_step["vsa2gen_f32"] >= res.per_step["vsa2gen_f32"] + 13 * (div + sqrt)
