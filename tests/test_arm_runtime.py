"""The arm runtime (vsa2_<arm>_runtime_init / _step / _telemetry, vsa2gen.arm.runtime) on arm2, closed
around the independent plant vsa2gen/arm/plant.py (closed-form 2-link dynamics, RK4, 5 steps per
sample) at 1 kHz: free-motion tracking, detection of a contact torque, the residual against the
torque applied, the retract along the residual's direction, rest after the reaction; the codes,
the safe output, the configuration's checks, moves, the 64-bit clock. The kernels it runs are
checked against Pinocchio and finite differences in tests/test_arm_robust.py."""
from __future__ import annotations

import math

import numpy as np
import pytest

import independent_plant as ip
from vsa2gen import compiled, params
from vsa2gen.arm import description, plant, render, runtime
from vsa2gen.arm.runtime_fields import FIELDS
from vsa2gen.arm.scenario import symmetric_preload

N, DT, SUB = 2, 1e-3, 5
MOVE = (math.pi / 3, math.pi / 6)       # q1 0 -> 60 deg, q2 0 -> 30 deg over 1.5 s
TAU_K = np.array([-10.0, -5.0])           # contact torque [N mm], from T_CONTACT for 20 ms
T_CONTACT = 2.0


def _arm() -> description.Arm:
    return description.load(render.arm_file("arm2"))


def _x0(cfg) -> np.ndarray:
    """At rest hanging down, both joints preloaded symmetrically to the free-motion stiffness."""
    v = _arm().links[0].vsa
    pre = symmetric_preload(compiled.load("f64"), params.Params(r_over_l=v.r_over_l, k1=v.k1, k2=v.k2, B=v.B,
                                                                D=v.D, Dq=v.Dq), cfg.sigma_d[0])
    return np.concatenate([np.full(N, pre), np.full(N, -pre), np.zeros(4 * N)])


def _closed_loop(precision: str, steps: int = 3500, contact: tuple[float, float] = (T_CONTACT, 0.02), **changes):
    """The runtime on the plant; the contact torque TAU_K acts over [t0, t0 + length). Returns the
    runtime, the states before each step and the telemetry of each step."""
    rl = runtime.load_runtime("arm2", precision)
    cfg = rl.default_config(DT).replace(q_move=MOVE, move_duration=1.5, **changes)
    pl = plant.Planar2(_arm())
    x = _x0(cfg)
    rt = rl.runtime(cfg, x)
    xs, tels = [], []
    t0, length = contact
    for k in range(steps):
        xs.append(x)
        tau = rt.step(x).astype(float)
        tels.append(rt.telemetry())
        tK = TAU_K if t0 <= k * DT < t0 + length else np.zeros(N)
        for _ in range(SUB):
            x = ip.rk4(lambda s, tau=tau, tK=tK: pl.xdot(s, tau, tK), x, DT / SUB)
    return rt, np.array(xs), tels


@pytest.fixture(scope="module")
def run64():
    return _closed_loop("f64")


def test_free_motion_detection_reaction(run64) -> None:
    """Free motion tracks the move within 1e-3 rad (measured 1.3e-5); the contact torque is detected
    at the first sample after it starts (its residual is about tau_K (1 - exp(-kI dt)) there: 6.4 >
    r_coll = 5 at joint 1); the retract moves the link reference by `retract` along the unit vector of the
    filtered residual, which points along tau_K; the arm ends at rest on the retract's end, mode
    react, stiffness at sigma_react, no fatal fault."""
    rt, xs, tels = run64
    cfg = rt.cfg
    k_c = round(T_CONTACT / DT)
    err = max(float(np.abs(x[2 * N:3 * N] - t["qd"][:N]).max()) for x, t in zip(xs[:k_c], tels[:k_c]))
    assert err < 1e-3, err
    assert all(t["mode_name"] == "track" and not t["detected"] for t in tels[:k_c + 1])
    det = tels[-1]
    assert det["detected"] and det["k_detect"] == k_c + 1 and det["t_detect"] == pytest.approx((k_c + 1) * DT)
    assert det["detect_joints"] == [0]
    # The residual against its closed form for a torque step, r_k = tau_K (1 - alpha^k): within 6 % of
    # |tau_K| at the first sample (the trapezoid of h over the sample in which the contact brakes the
    # link, h carrying Dq dq with the printed Dq = 100; measured 5.4 % at joint 2), 0.5 % from the 5th.
    alpha = math.exp(-cfg.kI[0] * DT)
    for k in range(1, 20):
        dev = np.abs(tels[k_c + k]["r"] - TAU_K * (1 - alpha ** k)) / np.abs(TAU_K)
        assert dev.max() < (0.06 if k < 5 else 0.005), (k, dev)
    end = tels[-1]
    assert end["mode_name"] == "react" and end["fault_rc"] == 0
    assert not {"nonfinite", "range", "singular"} & set(end["fault_names"])
    q_det = xs[k_c + 1][2 * N:3 * N]
    moved = end["qd"][:N] - q_det
    assert np.linalg.norm(moved) == pytest.approx(cfg.retract, rel=1e-9)
    r_det = tels[k_c + 1]["r_filtered"]
    assert np.allclose(moved / np.linalg.norm(moved), r_det / np.linalg.norm(r_det), rtol=1e-9, atol=1e-12)
    # The residual's direction at the detecting sample against the contact torque's: 2.9 deg (the
    # first sample's trapezoid error above, larger at joint 2).
    angle = math.degrees(math.acos(np.dot(r_det, TAU_K) / np.linalg.norm(r_det) / np.linalg.norm(TAU_K)))
    assert angle < 4.0, angle
    assert np.allclose(end["sigma_ref"], cfg.sigma_react)
    assert np.abs(xs[-1][5 * N:]).max() < 1e-3 and np.abs(xs[-1][2 * N:3 * N] - end["qd"][:N]).max() < 1e-3


def test_float_runtime_matches_double(run64) -> None:
    """The float build on the same loop: the same detection step, the link paths within 1e-3 rad."""
    _, xs64, tels64 = run64
    _, xs32, tels32 = _closed_loop("f32")
    assert tels32[-1]["k_detect"] == tels64[-1]["k_detect"]
    assert tels32[-1]["fault_rc"] == 0
    assert np.abs(xs32[:, 2 * N:3 * N] - xs64[:, 2 * N:3 * N]).max() < 1e-3


def test_residual_equals_held_contact_torque() -> None:
    """Detection only (reaction_enabled = 0): under a held contact torque the residual converges to it
    joint by joint (first-order lag 1/kI), the move goes on and the arm keeps tracking."""
    _, _, tels = _closed_loop("f64", steps=2400, contact=(2.0, 1.0), reaction_enabled=0)
    t = tels[-1]
    assert t["detected"] and t["mode_name"] == "track"
    assert np.allclose(t["r"], TAU_K, rtol=2e-3), t["r"]
    assert np.allclose(t["r_filtered"], t["r"])
    free = tels[1500]["r"]
    assert np.abs(free).max() < 0.05, free


def test_filtered_detection_is_later() -> None:
    """A residual low-pass (r_filter_hz) delays the detection: at 50 Hz the filtered residual crosses
    r_coll later than the raw one, by about the filter's time constant."""
    _, _, raw = _closed_loop("f64", steps=2060)
    _, _, filt = _closed_loop("f64", steps=2060, r_filter_hz=(50.0, 50.0))
    assert filt[-1]["detected"] and filt[-1]["k_detect"] > raw[-1]["k_detect"] + 1


def _rt(precision: str = "f64", **changes):
    rl = runtime.load_runtime("arm2", precision)
    cfg = rl.default_config(DT).replace(**changes)
    return rl, rl.runtime(cfg, _x0(cfg))


def test_fault_codes_and_safe_output() -> None:
    """NaN: VSA2_E_NONFINITE and zero torque at once (rates unknown); a deflection beyond phi_max:
    VSA2_E_RANGE, damping injection -safe_damping dtheta on every motor; theta1 <= theta2 at a joint:
    VSA2_E_SINGULAR. Every later call returns the code that latched it."""
    _, rt = _rt()
    x = _x0(rt.cfg)
    rt.step(x)
    bad = x.copy()
    bad[3] = math.nan
    tau = rt.step(bad)
    assert rt.rc == -1 and rt.mode == "fault" and not tau.any()
    assert rt.telemetry()["fault_names"] == ["nonfinite"]
    rt.step(x)
    assert rt.rc == -1

    _, rt = _rt()
    rt.step(x)
    far = x.copy()
    far[0] = far[2 * N] + 1.5                          # phi_max of the paper's four-bar is 1.21 rad
    far[3 * N:] = [1.0, -2.0, 0.5, 1.5, 0.0, 0.0]
    tau = rt.step(far)
    assert rt.rc == -2 and rt.mode == "fault"
    assert np.allclose(tau, -np.repeat(rt.cfg.safe_damping, 2) * far[3 * N:5 * N])
    slow = far.copy()
    slow[3 * N:] = 0.0
    assert not rt.step(slow).any() and rt.rc == -2     # every rate below safe_rate: zero torque

    _, rt = _rt()
    rt.step(x)
    cross = x.copy()
    cross[N + 1] = cross[1] + 0.01                     # theta2 > theta1 at joint 2
    rt.step(cross)
    assert rt.rc == -3 and rt.telemetry()["fault_rc"] == -3


def test_uninitialised_and_bad_init() -> None:
    """Before init: zero torques and VSA2_E_RANGE, telemetry refused; a bad config or x0 names the
    field and leaves the runtime uninitialised."""
    rl = runtime.load_runtime("arm2", "f64")
    rt = runtime.ArmRuntime(rl)
    assert not rt.step(np.zeros(6 * N)).any() and rt.rc == -2 and rt.mode == "uninit"
    with pytest.raises(RuntimeError, match="uninitialised"):
        rt.telemetry()
    cfg = rl.default_config(DT)
    x = _x0(cfg)
    cases = {"km": (-1.0, 3600.0, 120.0, 120.0), "sigma_d": (1e6, 1e6), "phi_guard": (2.0, 2.0),
             "guard_omega": 1e3, "safe_damping": (1e5, 1.0), "move_duration": 0.0, "sigma_react": (1.0, 1.0),
             "dt": -1.0}
    for name, value in cases.items():
        with pytest.raises(ValueError, match=f"arm runtime config field {name}="):
            rt.init(cfg.replace(**{name: value}), x)
        assert rt.mode == "uninit" and rt.cfg is None
    with pytest.raises(ValueError, match="must be 4 values"):
        rt.init(cfg.replace(km=(1.0, 2.0)), x)
    crossed = x.copy()
    crossed[0], crossed[N] = crossed[N], crossed[0]
    with pytest.raises(ValueError, match="field x0=.*VSA2_E_SINGULAR"):
        rt.init(cfg, crossed)
    with pytest.raises(ValueError, match="km=.*must be finite"):
        cfg.replace(km=(math.nan, 1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="dt=0.0 is invalid"):
        rl.default_config(0.0)


def test_moves_and_target() -> None:
    """The first move, then a second one by target(): refused while the first runs, accepted after;
    the reference reaches the goal at rest after the duration with the new stiffness."""
    # The state is held (no plant): a threshold no residual reaches keeps the runtime in free motion.
    _, rt = _rt(q_move=(0.1, -0.1), move_duration=0.2, r_coll=(1e9, 1e9))
    x = _x0(rt.cfg)
    rt.step(x)
    with pytest.raises(runtime.MoveRefused):
        rt.target((0.3, 0.2), 0.5)
    for _ in range(200):
        rt.step(x)
    with pytest.raises(ValueError, match="move .* is invalid"):
        rt.target((0.3, 0.2), 0.5, sigma=(1.0, 1.0))
    with pytest.raises(ValueError, match="duration"):
        rt.target((0.3, 0.2), 0.0)
    s = tuple(0.9 * v for v in rt.cfg.sigma_d)
    rt.target((0.3, 0.2), 0.5, sigma=s)
    for _ in range(251):
        rt.step(x)
    half = rt.telemetry()     # t = 0.25 s into the new move: the smoothstep's midpoint
    assert np.allclose(half["qd"][:N], (0.2, 0.05)) and np.allclose(half["qd"][N:2 * N], 630 / 256 * np.array([0.2, 0.3]) / 0.5)
    for _ in range(250):
        rt.step(x)
    t = rt.telemetry()
    assert np.allclose(t["qd"][:N], (0.3, 0.2)) and not t["qd"][N:].any()
    assert np.allclose(t["sigma_ref"], s)


def test_telemetry_keys_and_clock() -> None:
    """The keys of docs/arm_runtime_api.md; the 64-bit step clock is exact past 2^32 and 2^53 / dt."""
    _, rt = _rt()
    x = _x0(rt.cfg)
    rt.step(x)
    t = rt.telemetry()
    assert set(t) == {"t", "steps", "mode", "mode_name", "faults", "fault_names", "fault_rc", "detected",
                      "k_detect", "t_detect", "detect_joints", "r", "r_filtered", "qd", "sd", "sigma_ref", "tau",
                      "tau_law", "tau_J", "phi_star", "limited"}
    assert t["qd"].shape == (5 * N,) and t["tau"].shape == (2 * N,) and t["steps"] == 1
    rt.c.steps = 2 ** 40
    rt.step(x)
    t = rt.telemetry()
    assert t["steps"] == 2 ** 40 + 1 and t["t"] == pytest.approx(2 ** 40 * DT, rel=1e-12)


def test_step_applied_enters_the_residual() -> None:
    """step_applied replaces the torques the residual sees: reporting tau + d for a held state makes
    the next residual differ by -(1 - exp(-kI dt)) (d1 + d2) per joint; NaN is refused."""
    _, a = _rt()
    _, b = _rt()
    x = _x0(a.cfg)
    a.step(x)
    tb = b.step(x)
    d = np.array([1.0, 2.0, 3.0, -1.0])
    assert b.step_applied(tb + d) == 0
    a.step(x)
    b.step(x)
    diff = b.telemetry()["r"] - a.telemetry()["r"]
    assert np.allclose(diff, -(1 - math.exp(-a.cfg.kI[0] * DT)) * (d[:N] + d[N:]), rtol=1e-9)
    assert b.step_applied([math.nan] * 4) == -1


def test_config_table_matches_c() -> None:
    """Every field of the table is in the C struct, in order (the header is made from it)."""
    rl = runtime.load_runtime("arm2", "f64")
    c = rl.ffi.typeof(f"{rl.prefix}_runtime_config")
    assert [name for name, _ in c.fields] == [f.name for f in FIELDS]


def test_ur5_runtime_on_pinocchio_plant(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The UR5's runtime (6 joints, the URDF's kinematics and inertias) closed around a plant made of
    Pinocchio's forward dynamics (pin.aba, its own URDF parser) and the VSA-II motors and springs
    (plant.spring_T), RK4 with 2 steps per 1 ms sample, without gravity (the paper's springs cannot
    hold a UR5, docs/arm.md; its shoulder needs some 5,000 kg m mm times the acceleration): a 1 s move of every joint by 5 mrad tracks within 1e-3 rad (measured
    1.5e-5), a contact torque at joints 2 and 3 is detected at the first sample and the link path
    retracts along the residual (slowly: 5 mrad over 1 s; the default 0.2 rad over 0.3 s asks the
    shoulder for some 60,000 N mm, a hundred times what the band delivers, and the arm faults). About
    5 s: the suite's one closed loop of a 6-joint arm, shortened to 1.6 s of motion."""
    pin = pytest.importorskip("pinocchio")
    from test_arm_robust import _lib, _pin_model
    lib = _lib("ur5", tmp_path_factory)
    arm, n = lib.arm, lib.arm.n
    rl = runtime.ArmRuntimeLib(lib)
    model, scale = _pin_model("ur5", arm)
    model.gravity.linear = np.zeros(3)
    data = model.createData()
    p = list(lib.pack(lib.default_params()))
    p[-3:] = [0.0, 0.0, 0.0]
    cfg = rl.default_config(DT).replace(params=tuple(p), q_move=(0.005,) * n, move_duration=1.0,
                                        retract=0.005, t_retract=1.0)
    v = arm.links[0].vsa
    rl_, k1, k2 = (np.array([getattr(l.vsa, f) for l in arm.links]) for f in ("r_over_l", "k1", "k2"))
    B, D, Dq = (np.array([getattr(l.vsa, f) for l in arm.links]) for f in ("B", "D", "Dq"))
    pre = symmetric_preload(compiled.load("f64"), params.Params(r_over_l=v.r_over_l, k1=v.k1, k2=v.k2, B=v.B,
                                                                D=v.D, Dq=v.Dq), cfg.sigma_d[0])
    x = np.concatenate([np.full(n, pre), np.full(n, -pre), np.zeros(4 * n)])
    rt = rl.runtime(cfg, x)
    tau_K = np.zeros(n)

    def xdot(s: np.ndarray, tau: np.ndarray) -> np.ndarray:
        th1, th2, q, w1, w2, dq = (s[i * n:(i + 1) * n] for i in range(6))
        T1, T2 = plant.spring_T(th1 - q, rl_, k1), plant.spring_T(th2 - q, rl_, k2)
        ddq = pin.aba(model, data, q, dq, (2 * (T1 + T2) - Dq * dq + tau_K) / scale)
        return np.concatenate([w1, w2, dq, (tau[:n] - D * w1 - 2 * T1) / B, (tau[n:] - D * w2 - 2 * T2) / B, ddq])

    worst, k_c, det, q_det = 0.0, 1200, None, None
    for k in range(1600):
        tau = rt.step(x)
        tel = rt.telemetry()
        if k < k_c:
            worst = max(worst, float(np.abs(x[2 * n:3 * n] - tel["qd"][:n]).max()))
        if k == k_c + 1:
            det, q_det = tel, x[2 * n:3 * n].copy()
        tau_K = np.array([0.0, 20.0, -20.0, 0.0, 0.0, 0.0]) if k_c <= k < k_c + 20 else np.zeros(n)
        for _ in range(2):
            x = ip.rk4(lambda s, tau=tau: xdot(s, tau), x, DT / 2)
    t = rt.telemetry()
    assert worst < 1e-3, worst
    assert t["fault_rc"] == 0 and t["detected"] and t["k_detect"] == k_c + 1, t
    assert set(det["detect_joints"]) <= {1, 2} and t["mode_name"] == "react"
    moved = t["qd"][:n] - q_det      # 0.4 s into the 1 s retract
    assert 0.0 < np.linalg.norm(moved) < cfg.retract
    assert np.allclose(moved / np.linalg.norm(moved), det["r_filtered"] / np.linalg.norm(det["r_filtered"]), atol=1e-9)
    assert np.abs(x[2 * n:3 * n] - t["qd"][:n]).max() < 1e-3
