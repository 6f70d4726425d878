"""A failed Runtime.init leaves one documented state, whatever ran before: the C runtime zeroed and
not ready (vsa2_step: VSA2_E_RANGE, zero torques), cfg None, mode 'uninit', rc the failure's code,
telemetry() raising. Arrays that would hand C other values than the caller sees are refused
(masked arrays, bools); a float runtime given a finite value beyond float's range reports
VSA2_E_RANGE, not the VSA2_E_NONFINITE of the inf a cast makes. The config check refuses finite
values that would overflow per step (the guard's B w^2 phi_guard, the reference, the retract).

Before: a bad config raised before C and the old runtime kept stepping; a bad x0 zeroed the C
runtime while mode read 'track' and cfg was stale; telemetry of a zeroed runtime returned zeros;
masked arrays were stepped with their hidden values, bools accepted; 1e39 in float was NONFINITE;
dt = 1e-300 with guard_omega = 0.5/dt passed (the guard's bounds NaN: it did nothing) as did
q_amp = 1e300 and retract = 1e300 (faults at step 0)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from test_runtime_plant import Plant, rest_state, scenario_config

from vsa2gen import compiled, runtime

OK, E_NONFINITE, E_RANGE, E_SINGULAR = 0, -1, -2, -3
X = rest_state(Plant())


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


def _uninit(rt, rc: int) -> None:
    assert not rt.ready and rt.cfg is None and rt.mode == "uninit" and rt.rc == rc
    tau = rt.step(X)
    assert rt.rc == E_RANGE and tau.tolist() == [0.0, 0.0]  # vsa2_step refuses it
    with pytest.raises(RuntimeError, match="uninitialised"):
        rt.telemetry()


def _running(rl):
    rt = rl.runtime(scenario_config(runtime), X)
    for _ in range(5):
        rt.step(X)
    assert rt.ready and rt.mode == "track" and rt.rc == OK and np.any(rt.step(X) != 0.0)
    return rt


@pytest.mark.parametrize("bad, match, rc", [
    (lambda cfg: (cfg.replace(dt=-1.0), X), "field dt", E_RANGE),
    (lambda cfg: (cfg, [math.nan, *X[1:]]), "field x0", E_NONFINITE),
    (lambda cfg: (cfg, [X[1], *X[1:]]), "field x0", E_SINGULAR),
    (lambda cfg: (cfg, X[:5]), "x0", E_RANGE),
    (lambda cfg: ("not a config", X), "cfg", E_RANGE),
])
def test_failed_init_leaves_the_runtime_uninitialised(rl, bad, match, rc) -> None:
    rt = _running(rl)
    cfg, x0 = bad(scenario_config(runtime))
    with pytest.raises((TypeError, ValueError), match=match):
        rt.init(cfg, x0)
    _uninit(rt, rc)
    rt.init(scenario_config(runtime), X)  # and a good init brings it back
    assert rt.ready and rt.mode == "track" and rt.rc == OK and rt.telemetry()["steps"] == 0


def test_a_runtime_never_initialised_has_no_telemetry(rl) -> None:
    _uninit(runtime.Runtime(rl), E_RANGE)


def test_masked_and_bool_arrays_are_refused(rl) -> None:
    rt = _running(rl)
    masked = np.ma.array(np.array(X), mask=[False, False, True, False, False, False])
    for bad in (masked, np.array([True, False, True, False, False, False])):
        with pytest.raises(TypeError, match="x"):
            rt.step(bad)
        with pytest.raises(TypeError, match="tau_applied"):
            rt.step_applied(bad[:2])
    assert rt.ready and rt.rc == OK  # a refused step changes nothing
    with pytest.raises(TypeError, match="masked"):
        rt.init(scenario_config(runtime), masked)
    _uninit(rt, E_RANGE)


def test_float_runtime_reports_range_for_finite_values_beyond_float() -> None:
    rl = runtime.load_runtime("f32")
    for i in (0, 3, 5):  # a position (deflection out of the domain) and two rates (overflow)
        rt = rl.runtime(scenario_config(runtime), X)
        rt.step(X)
        x = list(X)
        x[i] = 1e39
        tau = rt.step(x)
        assert rt.rc == E_RANGE and rt.mode == "fault" and np.all(np.abs(tau) <= 2000.0), i
        assert rt.telemetry()["fault_names"] == ["range"]
        # the safe output's damping believes such a rate for two steps at most: the fault's, and the
        # next one, which anchors the check of the rates against the positions
        rt.step(x)
        assert rt.step(x).tolist() == [0.0, 0.0] and rt.rc == E_RANGE
    rt = rl.runtime(scenario_config(runtime), X)
    rt.step(X)
    assert rt.step([math.inf, *X[1:]]).tolist() == [0.0, 0.0] and rt.rc == E_NONFINITE  # inf stays inf
    with pytest.raises(ValueError, match=r"field x0.*\(VSA2_E_RANGE\)"):
        rl.runtime(scenario_config(runtime), [*X[:3], 1e39, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"field tau_max=1e\+39 is invalid \(VSA2_E_RANGE\)"):
        rl.runtime(scenario_config(runtime, tau_max=1e39), X)
    assert runtime.load_runtime("f64").runtime(scenario_config(runtime, tau_max=1e39), X).ready  # fine in double


@pytest.mark.parametrize("precision, dt", [("f64", 1e-300), ("f32", 1e-30)])
def test_a_guard_whose_constants_overflow_is_refused(precision: str, dt: float) -> None:
    rl = runtime.load_runtime(precision)
    cfg = scenario_config(runtime, dt=dt, t_drop=0.0)
    rl.check(cfg)  # the tiny period itself is valid
    with pytest.raises(ValueError, match="field guard_omega"):
        rl.check(cfg.replace(guard_omega=0.5 / dt))  # B w^2 is inf: the guard's bounds were NaN
    big = {"f64": 1.3e154, "f32": 1.8e19}[precision]
    w_max = math.sqrt(big / (cfg.params.B * cfg.phi_guard))  # the bound, as a closed form
    rl.check(cfg.replace(guard_omega=0.99 * w_max))
    with pytest.raises(ValueError, match="field guard_omega"):
        rl.check(cfg.replace(guard_omega=1.01 * w_max))


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_references_and_retracts_that_overflow_are_refused(precision: str) -> None:
    rl = runtime.load_runtime(precision)
    cfg = scenario_config(runtime)
    big = {"f64": 1.3e154, "f32": 1.8e19}[precision]
    for ref in (dataclasses.replace(cfg.ref, q_amp=1e300), dataclasses.replace(cfg.ref, q_init=-1e300),
                dataclasses.replace(cfg.ref, q_amp=1.01 * big),
                dataclasses.replace(cfg.ref, q_amp=1.0, a=1.01 * big**0.25)):
        with pytest.raises(ValueError, match="field ref"):
            rl.check(cfg.replace(ref=ref))
    rl.check(cfg.replace(ref=dataclasses.replace(cfg.ref, q_amp=0.99 * big / cfg.ref.a**4)))
    # The kernel forms a^2 and sigma_drop a^2 whatever q_amp: bounded too (a still motion, q_amp = 0,
    # with a huge a gave 0 * inf = NaN in the reference's derivatives).
    for ref in (dataclasses.replace(cfg.ref, q_amp=0.0, sigma_drop=0.0, a=1.01 * big**0.5),
                dataclasses.replace(cfg.ref, q_amp=0.0, a=1.01 * (big / cfg.ref.sigma_drop)**0.5)):
        with pytest.raises(ValueError, match="field ref"):
            rl.check(cfg.replace(ref=ref))
    robust = cfg.replace(law="robust")
    for bad in (1e300, 1.01 * big):
        with pytest.raises(ValueError, match="field retract"):
            rl.check(robust.replace(retract=bad))
    rl.check(robust.replace(retract=0.99 * big))
    rl.check(cfg.replace(retract=1e300))  # the paper law does not read it


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_a_reference_the_rule_accepts_is_finite_at_every_time(precision: str) -> None:
    """The runtime evaluates the reference without a result check (vsa2_rt_reference): at the
    extremes its rule accepts, vsa2_reference (which checks, VSA2_E_RANGE on a non-finite value)
    is finite near t_mid, across the transition and far from it on both sides."""
    rl = runtime.load_runtime(precision)
    lib = compiled.load(precision)
    cfg = scenario_config(runtime)
    big = {"f64": 1.3e154, "f32": 1.8e19}[precision]
    r = cfg.ref
    edges = [dataclasses.replace(r, q_amp=0.99 * big / r.a**4),
             dataclasses.replace(r, q_amp=-0.99 * big / r.a**4, q_init=0.0),
             dataclasses.replace(r, q_amp=0.0, a=0.99 * (big / r.sigma_drop)**0.5),
             dataclasses.replace(r, q_amp=0.5 / big, sigma_drop=0.0, a=0.99 * big**0.5),
             dataclasses.replace(r, a=0.0), dataclasses.replace(r, t_mid=-1e30), dataclasses.replace(r, t_mid=1e30)]
    for ref in edges:
        rl.check(cfg.replace(ref=ref))
        rp = {f: getattr(ref, f) for f in ("q_init", "q_amp", "a", "t_mid", "sigma_init", "sigma_drop")}
        ts = [0.0, 1e-4, 1.0, 1e6, 1e30, -1e30, 3e38, -3e38]
        if ref.a > 0:
            ts += [ref.t_mid + k / ref.a for k in range(-60, 61, 3)]
        for t in ts:
            rc, _ = lib.reference(rp, t, check=False)
            assert rc == 0, (precision, rp, t, rc)
