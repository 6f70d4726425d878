"""The runtime (c_runtime/vsa2_runtime.c) in closed loop with the independent plant of
test_runtime_plant: free motion, collision detection and switching, stiffness drop, guard."""
from __future__ import annotations

import math

import numpy as np
import pytest
from test_runtime_plant import DT, Plant, closed_loop, rest_state, scenario_config

from vsa2gen import compiled, runtime

WALL = Plant(q_wall=math.pi / 4, k_wall=1e4)
T_END = 2.5
N = int(round(T_END / DT))


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


@pytest.fixture(scope="module")
def collision(rl):
    """Collision with reaction: the trace and the runtime after it."""
    cfg = scenario_config(runtime, sigma_react=1500.0)
    x0 = rest_state(WALL)
    rt = rl.runtime(cfg, x0)
    return cfg, rt, closed_loop(rt, WALL, x0, N, DT, keep_telemetry=True)


def test_free_motion_tracks_without_false_alarm(rl) -> None:
    plant = Plant()
    cfg = scenario_config(runtime)
    x0 = rest_state(plant)
    rt = rl.runtime(cfg, x0)
    tr = closed_loop(rt, plant, x0, N, DT)
    ref = cfg.ref
    qd = ref.q_init + ref.q_amp / (1 + np.exp(ref.a * (ref.t_mid - tr.t)))
    # tau_K = 0 and the controller's model is the plant's: the residual is only the observer's
    # discretisation and rounding error, far below r_coll.
    noise = np.abs(tr.r).max()
    assert noise < (1e-3 if rl.precision == "f64" else 5e-2) < cfg.r_coll
    assert not tr.detected.any() and (tr.mode == 0).all() and (tr.rc == 0).all()
    assert rt.telemetry()["faults"] == 0
    # Start error against (18) at t = 0 (the reference is not exactly at rest) decays: the
    # tracking error over the motion stays small.
    assert np.abs(tr.x[:, 2] - qd)[tr.t > 0.5].max() < 2e-3
    assert tr.x[-1, 2] == pytest.approx(qd[-1], abs=2e-3)


def test_collision_detected_and_switches_to_reaction(rl, collision) -> None:
    cfg, rt, tr = collision
    tel = rt.telemetry()
    contact = np.nonzero(tr.tau_K < 0)[0]
    i_contact = contact[0]
    i_switch = np.nonzero(tr.mode == 1)[0][0]
    assert tel["detected"] and tel["mode_name"] == "react" and tel["fault_rc"] == 0
    assert tel["t_detect"] == pytest.approx(tr.t[i_switch], abs=1e-6)
    # Free-motion mode up to detection, reaction from the detecting step on (latched).
    assert (tr.mode[:i_switch] == 0).all() and (tr.mode[i_switch:] == 1).all()
    assert i_switch >= i_contact and not tr.detected[:i_contact].any()
    # Acceptance of the collision scenario: detection within 10 ms of first contact.
    assert tr.t[i_switch] - tr.t[i_contact] < 10e-3
    # The reaction pushes the link back out of contact and it stays out, at rest.
    assert tr.tau_K[-int(0.5 / DT):].max() == 0.0 and tr.x[-1, 2] < WALL.q_wall
    assert abs(tr.x[-1, 5]) < 1e-3
    # Wiring: before the switch the law is (12)+(13) on the reference, from the switch on it is
    # (17) with this step's residual and the dropped stiffness reference (direct API calls).
    lib = compiled.load(rl.precision)
    for i in (i_switch - 1, i_switch, i_switch + 7):
        tel_i = tr.telemetry[i]
        if i < i_switch:
            want = lib.track(cfg.params, cfg.kq, cfg.ks, tr.x[i], tel_i["qd"], tel_i["sd"])
        else:
            want = lib.react(cfg.params, cfg.kr, cfg.kR, cfg.ks, tr.x[i], tel_i["r"], tel_i["sd"])
        assert tel_i["tau_law"] == pytest.approx(want, rel=1e-5 if rl.precision == "f32" else 1e-12)


def test_detection_delay_matches_first_order_filter_of_contact_torque(rl, collision) -> None:
    """dr/dt = kI (tau_K - r) (16): filter the plant's own contact torque (recorded at the control
    instants, held over each period: the observer's discretisation) and find when it crosses r_coll."""
    cfg, rt, tr = collision
    a = math.exp(-cfg.kI * DT)
    r_pred = np.zeros_like(tr.tau_K)
    for k in range(1, len(r_pred)):
        # Torque over [t_{k-1}, t_k): the mean of the ends, a trapezoid on the plant's tau_K.
        r_pred[k] = a * r_pred[k - 1] + (1 - a) * 0.5 * (tr.tau_K[k - 1] + tr.tau_K[k])
    i_pred = np.nonzero(np.abs(r_pred) > cfg.r_coll)[0][0]
    i_det = int(round(rt.telemetry()["t_detect"] / DT))
    assert abs(i_det - i_pred) <= 1
    # Before the reaction changes the torques, r follows the filtered contact torque closely.
    win = slice(np.nonzero(tr.tau_K < 0)[0][0], i_det + 1)
    assert np.abs(tr.r[win] - r_pred[win]).max() < 0.05 * np.abs(r_pred[win]).max() + 1e-3


def test_stiffness_drops_smoothly_and_settles(rl, collision) -> None:
    cfg, rt, tr = collision
    tel = rt.telemetry()
    i_det = int(round(tel["t_detect"] / DT))
    sd = np.array([t["sd"] for t in tr.telemetry])
    sigma = np.array([WALL.stiffness(list(x)) for x in tr.x])
    # Reference: the quintic smoothstep from the free-motion reference at detection to sigma_react.
    s0 = sd[i_det, 0]
    tol = 1e-9 if rl.precision == "f64" else 1e-5
    assert sd[i_det - 1, 0] == pytest.approx(s0, rel=1e-6)  # continuous with the free-motion reference
    u = np.clip((tr.t[i_det:] - tr.t[i_det]) / cfg.t_drop, 0, 1)
    want = s0 + (cfg.sigma_react - s0) * u**3 * (10 - 15 * u + 6 * u**2)
    assert np.abs(sd[i_det:, 0] - want).max() < tol * s0
    assert np.all(np.diff(sd[i_det:, 0]) <= tol * s0)  # monotone drop, never below sigma_react
    assert sd[i_det:, 0].min() >= cfg.sigma_react * (1 - 1e-6)
    # Its derivative channel is consistent with the values (central differences).
    ds = np.gradient(sd[i_det:, 0], DT)
    assert np.abs(ds[5:-5] - sd[i_det + 5:-5, 1]).max() < 0.02 * np.abs(sd[i_det:, 1]).max() + 1.0
    # The device stiffness (plant's own springs) settles within 2% of sigma_react and never
    # falls below the lowest feasible stiffness 4 sigma(0).
    bad = np.nonzero(np.abs(sigma - cfg.sigma_react) > 0.02 * cfg.sigma_react)[0]
    assert tr.t[bad[-1]] - tr.t[i_det] < 0.3
    assert sigma[i_det:].min() > 4 * WALL.spring(0.0)[2]
    assert sigma[-1] == pytest.approx(cfg.sigma_react, rel=1e-3)


def test_guard_keeps_deflection_where_the_unguarded_law_leaves_the_model(rl) -> None:
    """docs/findings.md: the reaction can drive a deflection past phi_max. With the torque limit out of
    the way, applying the law's own torques (telemetry tau_law) leaves the four-bar's domain;
    the runtime's guarded torques keep |phi_i| <= phi_guard."""
    cfg = scenario_config(runtime, tau_max=1e7, phi_guard=1.1)
    x0 = rest_state(WALL)
    rt = rl.runtime(cfg, x0)
    x = list(x0)
    with pytest.raises(FloatingPointError):
        for _ in range(N):
            rt.step(x)
            u = rt.telemetry()["tau_law"]
            for _ in range(2):
                x = WALL.rk4(x, (float(u[0]), float(u[1])), DT / 2)
    rt = rl.runtime(cfg, x0)
    tr = closed_loop(rt, WALL, x0, N, DT)
    phi = np.abs(tr.x[:, :2] - tr.x[:, 2:3])
    assert phi.max() <= cfg.phi_guard
    assert "guard" in rt.telemetry()["fault_names"] and (tr.rc == 0).all()


def test_detect_only_with_filtered_residual(rl) -> None:
    """reaction_enabled = 0 (perturbed scenario): detection latches, the law keeps tracking (18)."""
    cfg = scenario_config(runtime, reaction_enabled=False, r_filter_hz=50.0)
    x0 = rest_state(WALL)
    rt = rl.runtime(cfg, x0)
    n = int(round(1.7 / DT))
    tr = closed_loop(rt, WALL, x0, n, DT, keep_telemetry=True)
    tel = rt.telemetry()
    assert tel["detected"] and tel["mode_name"] == "track" and (tr.mode == 0).all()
    # The filtered residual is the raw one through exp(-2 pi 50 dt) (independent recursion).
    a = math.exp(-2 * math.pi * 50.0 * DT)
    rf = np.array([t["r_filtered"] for t in tr.telemetry])
    want = np.zeros_like(rf)
    for k in range(1, len(rf)):
        want[k] = a * want[k - 1] + (1 - a) * tr.r[k]
    assert np.abs(rf - want).max() < 1e-6 * np.abs(want).max() + 1e-9
    i_det = int(round(tel["t_detect"] / DT))
    assert abs(rf[i_det]) > cfg.r_coll >= abs(rf[i_det - 1])
