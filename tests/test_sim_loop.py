"""The supervisor (c_runtime vsa2_step) in the closed loop with the simulated plant: detection,
switch to the reaction law, stiffness drop, deflection guard, saturation, fault latch, sensors.

The runs are short: the reference's midpoint is moved to t = 0.35 s, so the link reaches the
obstacle at about 0.45 s instead of 2.6 s."""
import math
from dataclasses import replace

import numpy as np
import pytest

from vsa2gen import params
from vsa2gen.runtime import Reference
from vsa2gen.sim import design as S
from vsa2gen.sim.loop import Sensor, matched_state, simulate
from vsa2gen.sim.metrics import ideal_residual
from vsa2gen.sim.plant import Obstacle, Plant

REF = Reference(t_mid=0.35, sigma_init=3000.0, sigma_drop=500.0)
DESIGN = replace(S.DESIGN, ref=REF)


def _t_cross(q: float) -> float:
    """Time at which q_d of (18) passes q (solving the logistic by hand)."""
    return REF.t_mid - math.log(REF.q_amp / (q - REF.q_init) - 1) / REF.a


def _run(p, plant, t_end=1.0, precision="f64", **cfg_changes):
    cfg = DESIGN.config(p, 1000.0, **cfg_changes)
    qd0, sd0 = S.reference(REF, 0.0)
    x0 = matched_state(plant.params, qd0, sd0, plant.k_scale)
    return simulate(plant, cfg, precision, t_end, x0), cfg


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_detection_switch_and_stiffness_drop(precision) -> None:
    ob = Obstacle(0.94, 200.0, 5.0)
    tr, cfg = _run(params.PAPER, Plant(params.PAPER, obstacle=ob), precision=precision)
    t_c = tr.onsets[0]
    assert t_c == pytest.approx(_t_cross(ob.q_obs), abs=2e-3)  # tracking is tight up to the contact
    # Detection: the first sample whose residual exceeds r_coll, after contact, within 10 ms.
    k_d = int(np.argmax(np.abs(tr.r_filtered) > cfg.r_coll))
    assert tr.t_detect == pytest.approx(tr.t[k_d])
    assert t_c < tr.t_detect <= t_c + 0.010
    assert np.all(tr.mode[:k_d] == 0) and np.all(tr.mode[k_d:] == 1)
    # The reaction law: q_d frozen, sigma_d a monotone ramp to sigma_react over t_drop, then constant.
    assert np.all(tr.qd[k_d:] == tr.qd[k_d])
    ramp = (tr.t >= tr.t_detect) & (tr.t <= tr.t_detect + cfg.t_drop)
    assert np.all(np.diff(tr.sigma_d[ramp]) <= 1e-9)
    assert np.allclose(tr.sigma_d[tr.t > tr.t_detect + cfg.t_drop + 1e-9], cfg.sigma_react, rtol=1e-6)
    # The residual is the first-order filter (16) of the true contact torque.
    peak = np.max(np.abs(tr.tau_K))
    assert np.max(np.abs(tr.r - ideal_residual(tr, cfg.kI))) < 0.1 * peak
    # Guards and the outcome: torques within tau_max, the arm pushed away and at rest.
    assert np.max(np.abs(tr.tau)) <= cfg.tau_max * (1 + 1e-6)
    assert np.max(np.abs(tr.x[:, :2] - tr.x[:, 2:3])) < cfg.phi_guard + 0.01
    assert tr.tau_K[-1] == 0 and tr.x[-1, 2] < ob.q_obs and abs(tr.x[-1, 5]) < 1e-3
    assert abs(tr.sigma[-1] - cfg.sigma_react) < 0.02 * cfg.sigma_react


def test_no_reaction_no_switch_and_guard_holds_deflections() -> None:
    # The law presses on a stiff obstacle harder than the springs can within phi_guard.
    p = params.preset("paper-m1")
    tr, cfg = _run(p, Plant(p, obstacle=Obstacle(0.94, 1e4, 5.0)), reaction_enabled=False)
    assert tr.stopped is None and tr.fault_rc == 0
    assert np.all(tr.mode == 0) and tr.t_detect is not None
    assert tr.faults.max() & 16  # VSA2_FAULT_GUARD
    assert np.any(np.abs(tr.tau - tr.tau_law) > 1.0)  # the guard changed the law's torques
    defl = np.max(np.abs(tr.x[:, :2] - tr.x[:, 2:3]))
    assert cfg.phi_guard - 0.05 < defl < cfg.phi_guard + 0.02 < p.phi_max


def test_fatal_fault_latches_the_safe_output() -> None:
    # The printed data with the perturbed model diverge in free motion (singular decoupling matrix).
    model = params.PAPER.replace(M=0.13, B=7.3 * 1.3)
    plant = Plant(params.PAPER, k_scale=(1.05, 0.95))
    tr, cfg = _run(model, plant, t_end=0.3, reaction_enabled=False)
    k_f = int(np.argmax(tr.mode == 2))
    assert k_f > 0 and tr.fault_rc == -3 and tr.faults.max() & 4  # VSA2_E_SINGULAR, fault bit SINGULAR
    assert np.all(tr.mode[k_f:] == 2)
    # Damping injection on the measured motor rates until both are below safe_rate, then zero.
    rates = tr.x_meas[k_f:len(tr.t) - 1, 3:5]
    slow = np.all(np.abs(rates) < cfg.safe_rate, axis=1)
    k_z = int(np.argmax(slow)) if slow.any() else len(rates)
    assert k_z > 10  # the fault hit moving motors
    expected = np.clip(-cfg.safe_damping * rates[:k_z], -cfg.tau_max, cfg.tau_max)
    assert np.allclose(tr.tau[k_f:k_f + k_z], expected, rtol=1e-12, atol=0)
    assert np.all(tr.tau[k_f + k_z:len(tr.t) - 1] == 0.0) and slow.any()
    # Without damping: zero torque from the fault on.
    tr0, _ = _run(model, plant, t_end=0.3, reaction_enabled=False, safe_damping=0.0)
    k0 = int(np.argmax(tr0.mode == 2))
    assert k0 == k_f and np.all(tr0.tau[k0:len(tr0.t) - 1] == 0.0)


def test_sensor_quantizes_and_differences() -> None:
    bits, f_hz = 10, 40.0
    p = params.preset("paper-m1")
    for sensor in (Sensor(bits, "difference"), Sensor(bits, "difference", f_hz)):
        cfg = DESIGN.config(p, 1000.0)
        qd0, sd0 = S.reference(REF, 0.0)
        x0 = matched_state(p, qd0, sd0)
        tr = simulate(Plant(p), cfg, "f64", 0.2, x0, sensor=sensor)
        res = 2 * math.pi / 2**bits
        pos = tr.x_meas[:, :3]
        assert np.allclose(pos / res, np.round(pos / res), atol=1e-9)
        assert np.max(np.abs(pos - tr.x[:, :3])) <= res / 2 + 1e-12
        raw = np.diff(pos, axis=0) / cfg.dt
        a = math.exp(-2 * math.pi * sensor.velocity_filter_hz * cfg.dt) if sensor.velocity_filter_hz else 0.0
        v = np.empty_like(raw)
        prev = tr.x[0, 3:]
        for k in range(len(raw)):
            prev = a * prev + (1 - a) * raw[k]
            v[k] = prev
        assert np.allclose(tr.x_meas[1:, 3:], v, rtol=1e-12, atol=1e-9)
