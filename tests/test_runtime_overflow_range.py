"""vsa2_step on overflows: a finite input is never VSA2_E_NONFINITE, an overflow of finite inputs
is VSA2_E_RANGE, VSA2_E_NONFINITE wins (vsa2_runtime.h), and the telemetry stays finite (as
fuzz/fuzz_api.c asserts). Found by the fuzzer under the robust law (fuzz/seeds/runtime-robust-*):
a validated but huge q_init or retract over a short t_start / t_retract made the smoothstep
derivatives (offset / T^k) inf, reported as a non-finite input (and the retract path showed NaN in
the telemetry); at step 0 the bumpless start's spring saw a deflection out of range before the law
saw a NaN rate, reported as VSA2_E_RANGE. The paper law's stiffness drop over a tiny t_drop had the
first of these faults too (found by review)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_runtime_plant import DT, Plant, rest_state, scenario_config

from vsa2gen import runtime

OK, E_NONFINITE, E_RANGE = 0, -1, -2
FAULT_RANGE = 2
PLANT = Plant()
# Below the check's bound RT_BIG (1.3e154 / 1.8e19: larger values are refused at init), but over a
# period this short the smoothstep's derivatives offset / T^k are not finite.
HUGE = {"f64": 1e150, "f32": 1e19}
TINY_DT = {"f64": 1e-80, "f32": 1e-30}


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_robust_start_overflow_is_range_not_nonfinite(precision: str) -> None:
    rl = runtime.load_runtime(precision)
    base = scenario_config(runtime)
    # Detect-only: a detection in reaction drops the start's link offset (the retract starts from
    # the measured q), and with it the overflowing path this test is about.
    dt = TINY_DT[precision]
    cfg = base.replace(law="robust", dt=dt, t_start=1.5 * dt, reaction_enabled=False,
                       ref=dataclasses.replace(base.ref, q_init=HUGE[precision]))
    x = rest_state(PLANT)
    rt = rl.runtime(cfg, x)
    assert np.isfinite(np.asarray(x, dtype=rl.dtype)).all()
    rt.step(x)  # step 0: the start offset cancels the reference exactly (u = 0)
    assert rt.rc == OK
    tau = rt.step(x)  # step 1: u = 2/3, the offset's derivatives overflow
    tel = rt.telemetry()
    assert rt.rc == E_RANGE and tel["fault_rc"] == E_RANGE and tel["faults"] & FAULT_RANGE
    assert rt.mode == "fault"
    # Rates known (finite measurement, at rest): the safe output is the damping injection, here 0.
    assert np.array_equal(tau, np.zeros(2))


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_robust_step0_nonfinite_wins_over_range(precision: str) -> None:
    # Step 0 of the robust law evaluates the springs at the measured deflections before the law
    # sees the rates: a deflection out of the domain together with a NaN rate is still NONFINITE.
    rl = runtime.load_runtime(precision)
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime, law="robust"), x)
    rt.step([x[0] + 10.0, x[1], x[2], float("nan"), 0.0, 0.0])
    tel = rt.telemetry()
    assert rt.rc == E_NONFINITE and tel["fault_rc"] == E_NONFINITE and rt.mode == "fault"


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_robust_retract_overflow_keeps_telemetry_finite(precision: str) -> None:
    # A huge retract: its smoothstep's derivatives (retract * 630 * ... / t_retract^k) overflow on
    # the detection step (f32) or the next one (f64). The step is VSA2_E_RANGE and the telemetry's
    # references stay finite.
    rl = runtime.load_runtime(precision)
    huge, dt = HUGE[precision], TINY_DT[precision]
    x = rest_state(PLANT)
    cfg = scenario_config(runtime, law="robust", r_coll=0.0, retract=huge, dt=dt, t_retract=1.5 * dt)
    rt = rl.runtime(cfg, x)
    rt.step(x)
    assert rt.rc == OK
    rt.step([*x[:5], 1.0])  # a link rate jump: a residual above r_coll = 0, the reaction starts
    if rt.rc == OK:  # f64: finite at u = 0 (the derivatives carry u (1 - u)), not at u = 2/3
        rt.step(x)
    tel = rt.telemetry()
    assert tel["detected"] and rt.rc == E_RANGE and tel["fault_rc"] == E_RANGE
    assert np.isfinite(tel["sd"]).all()
    # The retract path's start, at rest: the link position at detection.
    assert tel["qd"][0] == np.asarray(x, dtype=rl.dtype)[2] and np.array_equal(tel["qd"][1:], np.zeros(4))


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_paper_drop_overflow_is_range_with_finite_telemetry(precision: str) -> None:
    # The same class under the paper's law (found by review of the above): the stiffness drop's
    # second derivative delta * 60 u w (w - u) / t_drop^2 overflows for a tiny (valid) dt and
    # t_drop = 3 dt on the step after the detection; kI dt = 0.1 keeps the observer usable.
    rl = runtime.load_runtime(precision)
    dt = {"f64": 1e-300, "f32": 1e-30}[precision]
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime, dt=dt, kI=0.1 / dt, r_coll=0.0, t_drop=3 * dt), x)
    rt.step(x)
    rt.step([*x[:5], 1.0])  # detection, u = 0: the drop starts at the reference's stiffness
    assert rt.rc == OK and rt.mode == "react"
    sd_detect = rt.telemetry()["sd"]
    rt.step(x)  # u = 1/3
    tel = rt.telemetry()
    assert rt.rc == E_RANGE and tel["fault_rc"] == E_RANGE
    assert np.array_equal(tel["sd"], sd_detect)  # the drop's start, at rest (as at detection, u = 0)
