"""Fault paths, guard and saturation of vsa2_step: documented safe output (zero torques), latched
flags, which faults are fatal; expectations from the independent plant or closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest
from test_runtime_plant import DT, Plant, closed_loop, rest_state, scenario_config

from vsa2gen import runtime
from vsa2gen.sim.plant import phi_max

OK, E_NONFINITE, E_RANGE, E_SINGULAR = 0, -1, -2, -3
PLANT = Plant()
PHI_MAX = phi_max(PLANT.rho)


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


def _running(rl, **changes):
    """A runtime that has run 50 normal steps at rest (free motion), and its state."""
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime, **changes), x)
    for _ in range(50):
        assert np.isfinite(rt.step(x)).all() and rt.rc == OK
    return rt, x


@pytest.mark.parametrize("bad, rc, bit", [
    (lambda x: [math.nan, *x[1:]], E_NONFINITE, "nonfinite"),
    (lambda x: [*x[:5], math.inf], E_NONFINITE, "nonfinite"),
    (lambda x: [x[2] + PHI_MAX * 1.001, *x[1:]], E_RANGE, "range"),      # phi1 beyond phi_max
    (lambda x: [x[0], x[2] - PHI_MAX * 1.001, *x[2:]], E_RANGE, "range"),  # phi2 beyond -phi_max
    (lambda x: [x[0], x[0], *x[2:]], E_SINGULAR, "singular"),              # theta1 = theta2
    (lambda x: [x[1] - 0.1, *x[1:]], E_SINGULAR, "singular"),              # crossed: theta1 < theta2
    (lambda x: [x[2] + 0.3 + 1e-6, x[2] + 0.3, *x[2:]], E_SINGULAR, "singular"),  # law's det test
    (lambda x: [x[2] - 0.5 + 1e-5, x[2] - 0.5, *x[2:]], E_SINGULAR, "singular"),  # the same, phi1 < 0
])
@pytest.mark.parametrize("law", ["paper", "robust"])  # the same faults, the same codes
def test_fatal_fault_gives_zero_torque_latched_until_reinit(rl, bad, rc, bit, law) -> None:
    rt, x = _running(rl, law=law)
    tau = rt.step(bad(x))
    assert rt.rc == rc and tau.tolist() == [0.0, 0.0]
    tel = rt.telemetry()
    assert tel["mode_name"] == "fault" and tel["fault_names"] == [bit] and tel["fault_rc"] == rc
    # Fatal: a valid measurement afterwards changes nothing; the clock keeps running.
    steps = tel["steps"]
    for _ in range(3):
        assert rt.step(x).tolist() == [0.0, 0.0] and rt.rc == rc
    assert rt.telemetry()["steps"] == steps + 3 and rt.telemetry()["mode_name"] == "fault"
    # Re-init clears everything.
    rt.init(rt.cfg, x)
    tel = rt.telemetry()
    assert tel["faults"] == 0 and tel["mode_name"] == "track" and tel["steps"] == 0
    assert np.isfinite(rt.step(x)).all() and rt.rc == OK


def test_safe_output_is_passive(rl) -> None:
    """After a fault mid-motion the arm gets zero torque: its energy (plant's own) can only decrease
    (D, Dq >= 0) and the deflections stay inside the four-bar's domain."""
    cfg = scenario_config(runtime)
    x0 = rest_state(PLANT)
    rt = rl.runtime(cfg, x0)
    k_fault = int(1.4 / DT)  # near peak speed
    calls = {"n": 0}

    def measure(x):
        calls["n"] += 1
        return [math.nan] * 6 if calls["n"] == k_fault else x

    tr = closed_loop(rt, PLANT, x0, k_fault + int(1.0 / DT), DT, measure=measure)
    i = k_fault - 1
    assert tr.rc[i] == E_NONFINITE and (tr.rc[:i] == OK).all() and (tr.tau[i:] == 0).all()
    e = np.array([PLANT.energy(list(x)) for x in tr.x[i:]])
    assert np.all(np.diff(e) <= 1e-9 * e[0]) and e[-1] < 0.9 * e[0]
    assert np.abs(tr.x[:, :2] - tr.x[:, 2:3]).max() < PHI_MAX
    assert abs(tr.x[i, 5]) > 0.5  # the fault hit a moving arm


def test_torque_limit_saturates_without_fault(rl) -> None:
    """At rest with preload p the law holds the motors: tau_i ~ 2 T(phi_i) (plant), here beyond tau_max."""
    x = rest_state(PLANT)
    hold = 2 * PLANT.spring(x[0] - x[2])[1]
    rt = rl.runtime(scenario_config(runtime, tau_max=0.5 * hold), x)
    for _ in range(20):
        tau = rt.step(x)
        assert rt.rc == OK
        tel = rt.telemetry()
        assert tel["tau_law"] == pytest.approx([hold, -hold], rel=0.02)
        assert tau.tolist() == pytest.approx([0.5 * hold, -0.5 * hold], rel=1e-6)
    assert tel["mode_name"] == "track" and tel["fault_names"] == ["saturated"]


def _barrier_bounds(p: Plant, x, r: float, g: float, w: float) -> tuple[np.ndarray, np.ndarray]:
    """The guard's interval from the plant's model: phi'' = (tau - D dtheta - 2T)/B - ddq must satisfy
    -w^2 (g + phi) - 2 w phi' <= phi'' <= w^2 (g - phi) - 2 w phi'."""
    T = [p.spring(x[0] - x[2])[1], p.spring(x[1] - x[2])[1]]
    ddq = (2 * (T[0] + T[1]) - p.Dq * x[5] - p.mgd * math.sin(x[2]) + r) / p.M
    lo, hi = [], []
    for i in range(2):
        phi, dphi = x[i] - x[2], x[3 + i] - x[5]
        base = p.D * x[3 + i] + 2 * T[i] + p.B * ddq
        hi.append(base + p.B * (w * w * (g - phi) - 2 * w * dphi))
        lo.append(base + p.B * (-w * w * (g + phi) - 2 * w * dphi))
    return np.array(lo), np.array(hi)


# States whose deflections run towards +/-phi_guard (q, phi1, phi2, dphi1, dphi2, dq) and barrier bandwidths.
GUARD_CASES = [(0.2, 1.0, -0.9, 6.0, 0.0, 0.5, 200.0), (0.2, 0.9, -1.0, 0.0, -6.0, 0.5, 200.0),
               (0.2, 1.08, -0.9, 1.0, 0.0, 0.5, 50.0), (0.2, 0.9, -1.08, 0.0, -1.0, 0.5, 50.0),
               (0.0, 0.95, -0.95, 0.0, 0.0, 0.0, 200.0)]


def test_guard_clips_to_the_barrier_bound(rl) -> None:
    """Step 0 (r = 0) from states near the guard: the output is the law's torque clipped to the
    barrier interval computed from the plant's model; both bounds get exercised."""
    g = 1.1
    clipped = {"hi": 0, "lo": 0, "inside": 0}
    rel = 1e-9 if rl.precision == "f64" else 2e-4
    seen_sat_only = 0
    for q, p1, p2, d1, d2, dq, w in GUARD_CASES:
        x = [q + p1, q + p2, q, d1 + dq, d2 + dq, dq]
        rt = rl.runtime(scenario_config(runtime, tau_max=1e7, phi_guard=g, guard_omega=w), x)
        tau = rt.step(x)
        law = rt.telemetry()["tau_law"]
        lo, hi = _barrier_bounds(PLANT, x, 0.0, g, w)
        for i in range(2):
            if law[i] > hi[i]:
                clipped["hi"] += 1
                assert tau[i] == pytest.approx(hi[i], rel=rel, abs=1e-3)
            elif law[i] < lo[i]:
                clipped["lo"] += 1
                assert tau[i] == pytest.approx(lo[i], rel=rel, abs=1e-3)
            else:
                clipped["inside"] += 1
                assert tau[i] == law[i]
        changed = bool(np.any(tau != law))
        assert rt.rc == OK and rt.mode == "track" and (rt.telemetry()["fault_names"] == ["guard"]) == changed
        # With a low torque limit: GUARD only where the guard changed what saturation alone gives.
        lim = 50.0
        rt = rl.runtime(scenario_config(runtime, tau_max=lim, phi_guard=g, guard_omega=w), x)
        rt.step(x)
        sat = lambda v: np.clip(v, -lim, lim)  # noqa: E731
        names = rt.telemetry()["fault_names"]
        assert ("guard" in names) == bool(np.any(sat(tau) != sat(law))), (names, tau, law)
        assert ("saturated" in names) == bool(np.any(np.abs(tau) > lim))
        seen_sat_only += ("guard" not in names and changed)
    assert min(clipped.values()) >= 2, clipped
    assert seen_sat_only >= 1  # a case where the guard clipped, but saturation alone gives the same torque


def test_misuse_returns_range_with_zero_torque(rl) -> None:
    ffi, lib = rl.ffi, rl.lib
    x = ffi.new(f"{rl.real}[6]", rest_state(PLANT))
    tau = ffi.new(f"{rl.real}[2]", [7.0, 7.0])
    blank = ffi.new("vsa2_runtime *")  # zeroed, never initialised
    assert lib.vsa2_step(blank, x, tau) == E_RANGE and list(tau) == [0.0, 0.0]
    assert lib.vsa2_step(ffi.NULL, x, tau) == E_RANGE
    rt, _ = _running(rl)
    tau[0] = 7.0
    assert lib.vsa2_step(rt.c, ffi.NULL, tau) == E_RANGE and tau[0] == 0.0
    assert lib.vsa2_step(rt.c, x, ffi.NULL) == E_RANGE
    tel = ffi.new("vsa2_telemetry *")
    assert lib.vsa2_runtime_telemetry(blank, tel) == E_RANGE and tel.steps == 0
    assert lib.vsa2_runtime_telemetry(rt.c, ffi.NULL) == E_RANGE
    # Misuse is not a fault of the running runtime.
    assert rt.telemetry()["faults"] == 0 and rt.step(rest_state(PLANT)) is not None and rt.rc == OK
