"""Runtime hardening: the 64-bit clock at long uptimes, re-init from the struct's own storage,
the error precedence of the config check and init, t_drop >= dt, applied-torque feedback
(vsa2_step_applied) and the safe output after a fatal fault. Both precisions; expectations from
the early run (clock), closed forms or the independent plant."""
from __future__ import annotations

import math

import numpy as np
import pytest
from test_runtime_plant import DT, Plant, closed_loop, rest_state, scenario_config

from vsa2gen import params, runtime
from vsa2gen.sim.design import DESIGN, reference
from vsa2gen.sim.loop import matched_state, simulate
from vsa2gen.sim.scenarios import perturbed
from vsa2gen.sim.plant import Integrator
from vsa2gen.sim.plant import Plant as SimPlant

OK, E_NONFINITE, E_RANGE, E_SINGULAR = 0, -1, -2, -3
PLANT = Plant()
SIGMA0 = 3000.0


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


# ---- clock

def _drop_after_detection(rl, uptime: int, n_after: int = 700) -> tuple[np.ndarray, int]:
    """sigma_ref of the n_after steps from a detection that happens 20 steps after the clock was
    set to `uptime` steps (by writing the test-only `steps` field after step 0), and the detection
    step's offset from `uptime`. The reference is constant (q_amp = sigma_drop = 0), so the early
    and the late run must agree sample by sample."""
    ref = runtime.Reference(q_amp=0.0, sigma_init=SIGMA0, sigma_drop=0.0)
    cfg = scenario_config(runtime, ref=ref, t_drop=0.05)
    x = rest_state(PLANT, SIGMA0)
    rt = rl.runtime(cfg, x)
    rt.step(x)
    rt.c.steps = uptime
    hit = list(x)
    hit[5] = 0.5  # a link-rate jump: momentum change M dq, r = 47 N mm > r_coll
    sig = []
    for k in range(20 + n_after):
        rt.step(x if k < 20 else hit)
        assert rt.rc == OK, (uptime, k, rt.rc)
        if k >= 20:
            sig.append(rt.telemetry()["sigma_ref"])
    tel = rt.telemetry()
    assert tel["detected"] and tel["steps"] == uptime + 20 + n_after
    return np.array(sig), tel["k_detect"] - uptime if "k_detect" in tel else None


@pytest.mark.parametrize("uptime", [2**24, 2**32, 2**40], ids=["2^24", "2^32", "2^40"])
def test_stiffness_drop_after_late_detection_equals_the_early_one(rl, uptime: int) -> None:
    early, k_early = _drop_after_detection(rl, 1)
    late, k_late = _drop_after_detection(rl, uptime)
    cfg = scenario_config(runtime)
    # The early run against the closed form of the quintic drop from sigma_init to sigma_react.
    u = np.minimum(np.arange(early.size) * DT / 0.05, 1.0)
    form = SIGMA0 + (cfg.sigma_react - SIGMA0) * u**3 * (10 - 15 * u + 6 * u * u)
    assert np.allclose(early, form, rtol=1e-6, atol=0)
    assert np.allclose(late, early, rtol=1e-6, atol=0), np.max(np.abs(late - early))
    assert early[-1] == pytest.approx(cfg.sigma_react, rel=1e-7)
    assert k_early == k_late == 20  # detected at the first step of the jump, as a step index


def _retract_after_detection(rl, uptime: int, n_after: int = 1200) -> tuple[np.ndarray, float, int]:
    """The robust law's retract path (telemetry qd[0]) over the n_after steps from a detection 20 steps
    after the clock was set to `uptime` (as _drop_after_detection), its direction and the detection
    step's offset from `uptime`."""
    ref = runtime.Reference(q_amp=0.0, sigma_init=SIGMA0, sigma_drop=0.0)
    cfg = scenario_config(runtime, ref=ref, law="robust")
    x = rest_state(PLANT, SIGMA0)
    rt = rl.runtime(cfg, x)
    rt.step(x)
    rt.c.steps = uptime
    hit = list(x)
    hit[5] = 0.5
    path = []
    for k in range(20 + n_after):
        rt.step(x if k < 20 else hit)
        assert rt.rc == OK, (uptime, k, rt.rc)
        if k >= 20:
            path.append(rt.telemetry()["qd"][0])
    tel = rt.telemetry()
    assert tel["detected"] and tel["mode_name"] == "react"
    return np.array(path), float(rt.c.retract_dir), tel["k_detect"] - uptime


@pytest.mark.parametrize("uptime", [1, 2**24, 2**40], ids=["1", "2^24", "2^40"])
def test_robust_retract_follows_its_smoothstep_from_the_detection(rl, uptime: int) -> None:
    """The retract's time is counted from the detection's step index (as the stiffness drop's): the
    path is q_detect + retract S((k - k_detect) dt / t_retract) with the C4 smoothstep
    S(u) = u^5 (126 - 420 u + 540 u^2 - 315 u^3 + 70 u^4), at any uptime. Counted from the absolute
    time it became a later start of the smoothstep or, after a long uptime, a step."""
    path, sign, k_det = _retract_after_detection(rl, uptime)
    cfg = scenario_config(runtime, law="robust")
    u = np.minimum(np.arange(path.size) * DT / cfg.t_retract, 1.0)
    form = sign * cfg.retract * u**5 * (126 - 420 * u + 540 * u**2 - 315 * u**3 + 70 * u**4)
    assert k_det == 20 and abs(sign) == 1.0
    # float: the degree-9 polynomial in u costs about 100 eps of the retract (measured 6.0e-6 rad)
    atol = 2e-5 if rl.precision == "f32" else 1e-9
    assert np.allclose(path, form, rtol=0, atol=atol), np.max(np.abs(path - form))
    assert path[-1] == pytest.approx(sign * cfg.retract, rel=1e-6)


def test_clock_saturates_instead_of_wrapping(rl) -> None:
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime), x)
    rt.step(x)
    rt.c.steps = 2**64 - 2
    for _ in range(3):
        rt.step(x)
        assert rt.rc == OK
    assert rt.telemetry()["steps"] == 2**64 - 1


# ---- re-init from the struct's own storage

def test_runtime_init_from_its_own_config(rl) -> None:
    cfg = scenario_config(runtime)
    x = rest_state(PLANT)
    ref_rt = rl.runtime(cfg, x)
    rt = rl.runtime(cfg, x)
    for _ in range(30):
        rt.step(x)
    assert rl.lib.vsa2_runtime_init(rt.c, rl.ffi.addressof(rt.c, "cfg"), rt._x) == OK
    assert rt.c.ready and rt.c.cfg.tau_max == pytest.approx(cfg.tau_max) and rt.c.steps == 0
    for _ in range(30):
        a, b = rt.step(x), ref_rt.step(x)
        assert rt.rc == ref_rt.rc == OK and np.array_equal(a, b)


def test_observer_init_from_its_own_fields(rl) -> None:
    lib, ffi = rl.lib, rl.ffi
    x = rl.ffi.new(f"{rl.real}[6]", [0.75, -0.3, 0.2, 0.1, -0.2, 0.3])
    p = ffi.new("vsa2_params *")
    for s, v in zip(params.ALL_PARAMS, params.PAPER.as_tuple()):
        setattr(p, s.name, v)
    o, ref = ffi.new("vsa2_observer *"), ffi.new("vsa2_observer *")
    assert lib.vsa2_observer_init(ref, p, 100.0, 1e-3, x) == OK
    assert lib.vsa2_observer_init(o, p, 100.0, 1e-3, x) == OK
    assert lib.vsa2_observer_init(o, ffi.addressof(o, "p"), o.kI, o.dt, x) == OK
    assert bytes(ffi.buffer(o)) == bytes(ffi.buffer(ref))
    tau = ffi.new(f"{rl.real}[2]", [10.0, -5.0])
    r1, r2 = ffi.new(f"{rl.real} *"), ffi.new(f"{rl.real} *")
    x2 = ffi.new(f"{rl.real}[6]", [0.75, -0.3, 0.21, 0.1, -0.2, 0.4])
    assert lib.vsa2_observer_step(o, x2, tau, r1) == lib.vsa2_observer_step(ref, x2, tau, r2) == OK
    assert r1[0] == r2[0] != 0.0


# ---- error precedence of the config check and init

def test_config_nonfinite_field_wins_over_an_earlier_range_error(rl) -> None:
    c = rl.config(scenario_config(runtime))
    c.params.r_over_l = 0.5
    c.kI = math.nan
    fid = rl.ffi.new("int *")
    assert rl.lib.vsa2_runtime_config_check(c, fid) == E_NONFINITE and fid[0] == 8  # VSA2_CFG_KI
    c.kI = 1e3
    assert rl.lib.vsa2_runtime_config_check(c, fid) == E_RANGE and fid[0] == 1  # VSA2_CFG_PARAMS
    x0 = rl.ffi.new(f"{rl.real}[6]", [0.5, -0.5, 0.0, 0.0, 0.0, math.nan])
    rt = rl.ffi.new("vsa2_runtime *")
    assert rl.lib.vsa2_runtime_init(rt, c, x0) == E_NONFINITE  # x0 NaN beats the range error
    x0[5] = 0.0
    assert rl.lib.vsa2_runtime_init(rt, c, x0) == E_RANGE


def test_t_drop_is_zero_or_at_least_one_period(rl) -> None:
    cfg = scenario_config(runtime)
    for t_drop, ok in ((0.0, True), (cfg.dt, True), (cfg.dt * 0.999, False), (1e-30, False)):
        if ok:
            rl.check(cfg.replace(t_drop=t_drop))
        else:
            with pytest.raises(ValueError, match="t_drop"):
                rl.check(cfg.replace(t_drop=t_drop))


# ---- applied-torque feedback

def test_applied_torques_keep_the_residual_at_zero_under_clipping(rl) -> None:
    """A drive that delivers 80 % of the command (a current loop that clips): the observer sees
    the missing torque as an external one (a false detection) unless vsa2_step_applied reports
    the applied torques."""
    cfg = scenario_config(runtime, reaction_enabled=False)
    x0 = rest_state(PLANT)

    def run(report: bool) -> float:
        rt = rl.runtime(cfg, x0)
        x, worst = list(x0), 0.0
        for _ in range(int(1.2 / DT)):
            tau = rt.step(x)
            assert rt.rc == OK
            applied = 0.8 * tau
            if report:
                assert rt.step_applied(applied) == OK
            x = _advance(x, applied)
            worst = max(worst, abs(rt.telemetry()["r"]))
        return worst

    r_without, r_with = run(False), run(True)
    assert r_without > 2 * cfg.r_coll  # commanded != applied: a false collision (measured 24.7 N mm)
    assert r_with < 0.01 * cfg.r_coll, r_with  # the observer's noise floor


def _advance(x, tau, n_sub: int = 4):
    h = DT / n_sub
    for _ in range(n_sub):
        x = PLANT.rk4(x, (float(tau[0]), float(tau[1])), h)
    return x


def test_step_applied_rejects_bad_input(rl) -> None:
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime), x)
    rt.step(x)
    before = (rt.c.tau[0], rt.c.tau[1])
    assert rt.step_applied([math.nan, 0.0]) == E_NONFINITE and (rt.c.tau[0], rt.c.tau[1]) == before
    blank = rl.ffi.new("vsa2_runtime *")
    assert rl.lib.vsa2_step_applied(blank, rt._tau) == E_RANGE
    assert rl.lib.vsa2_step_applied(rt.c, rl.ffi.NULL) == E_RANGE


# ---- safe output

def _printed_perturbed(safe_damping: float, t_end: float = 0.4):
    """The perturbed scenario's run with the printed data (preset paper), 1 kHz, double."""
    p = params.PAPER
    model = p.replace(M=p.M * perturbed.PERTURB_INERTIA, B=p.B * perturbed.PERTURB_INERTIA)
    cfg = DESIGN.config(model, 1000.0, reaction_enabled=False, r_filter_hz=perturbed.PERTURB_R_FILTER_HZ,
                        r_coll=perturbed.PERTURB_R_COLL, safe_damping=safe_damping)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0, perturbed.PERTURB_K_SCALE)
    plant = SimPlant(p, k_scale=perturbed.PERTURB_K_SCALE, obstacle=DESIGN.obstacle)
    return simulate(plant, cfg, "f64", t_end, x0, DESIGN.h_max), cfg, plant


def test_safe_output_keeps_the_deflection_inside_the_domain_after_the_fault() -> None:
    """The perturbed run with the printed data faults (singular A) with a motor at about 36 rad/s.
    Zero torque lets that motor coast and a deflection reaches phi_max (the plant leaves its
    domain); damping injection stops the motors first."""
    tr0, _, _ = _printed_perturbed(0.0)
    assert tr0.stopped is not None and "phi_max" in tr0.stopped
    tr, cfg, plant = _printed_perturbed(runtime.RuntimeConfig().safe_damping)
    k = int(np.argmax(tr.mode == 2))
    assert k > 0 and tr.stopped is None and tr.fault_rc == E_SINGULAR
    assert np.max(np.abs(tr.x[k, 3:5])) > 30.0
    phi_after = np.max(np.abs(tr.x[k:, :2] - tr.x[k:, 2:3]))
    assert phi_after < params.PAPER.phi_max, phi_after
    m = perturbed.perturbed_metrics(tr, plant, cfg)  # what the scenario reports
    assert m["max_abs_deflection_after_fault_rad"] == pytest.approx(phi_after) and m["phi_max_rad"] > phi_after
    assert np.max(np.abs(tr.tau[k:])) <= cfg.tau_max
    assert np.all(tr.tau[-10:] == 0.0)  # then zero torque


def test_safe_output_is_zero_when_the_rates_are_unknown(rl) -> None:
    cfg = scenario_config(runtime)
    x = rest_state(PLANT)
    moving = list(x)
    moving[3], moving[4] = 20.0, -20.0
    # A range fault with known rates: damping, bounded by tau_max, for a bounded number of steps.
    rt = rl.runtime(cfg, x)
    rt.step(x)
    bad = list(moving)
    bad[0] = bad[2] + 1.3  # |phi1| >= phi_max
    tau = rt.step(bad)
    assert rt.rc == E_RANGE and tau.tolist() == [-cfg.tau_max, cfg.tau_max]
    n_max = int(2 * cfg.params.B * 20.0 / (cfg.tau_max * cfg.dt) + 1.0)
    n = 1 + sum(np.any(rt.step(moving) != 0.0) for _ in range(n_max + 20))  # a stuck rate sensor
    # The rates integrated from the step after the fault (20 rad/s, trapezoid) against motors that do
    # not move: the damping lasts while j 20 dt <= (phi_max - phi_guard) / 4 (j = 0, 1, ... steps
    # after that one), then zero torque for good.
    tol = (params.PAPER.phi_max - cfg.phi_guard) / 4
    assert n == 2 + math.floor(tol / (20.0 * cfg.dt)) < n_max
    # Truthful rates (the positions follow them) keep the damping up to the bound, twice the stopping
    # time, through an encoder glitch too (motor 1 read one turn off for 5 samples: two jumps).
    rt = rl.runtime(cfg, x)
    rt.step(x)
    rt.step(bad)
    m = list(moving)
    n = 1
    for j in range(n_max + 20):
        m[0], m[1] = m[0] + m[3] * cfg.dt, m[1] + m[4] * cfg.dt
        n += bool(np.any(rt.step([m[0] + (2 * math.pi if 100 <= j < 105 else 0.0), *m[1:]]) != 0.0))
    assert n == n_max
    # A NaN measurement: zero torque at once, and for good.
    rt = rl.runtime(cfg, x)
    rt.step(x)
    assert rt.step([math.nan, *moving[1:]]).tolist() == [0.0, 0.0] and rt.rc == E_NONFINITE
    assert rt.step(moving).tolist() == [0.0, 0.0]
    # The fault step with finite rates that are already slow: zero.
    rt = rl.runtime(cfg, x)
    rt.step(x)
    assert rt.step([x[1], *x[1:]]).tolist() == [0.0, 0.0] and rt.rc == E_SINGULAR


def test_safe_output_damps_until_both_motors_are_slow(rl) -> None:
    """One motor at 20 rad/s, the other at rest, truthful readings: the damping runs on the fast one
    for its whole bound (2 B 20 / (tau_max dt) + 1 steps), the slow one gets zero torque; it stops
    once both rates are below safe_rate, not when one of them is."""
    cfg = scenario_config(runtime)
    x = rest_state(PLANT)
    rt = rl.runtime(cfg, x)
    rt.step(x)
    m = [*x[:3], 20.0, 0.0, 0.0]
    bad = list(m)
    bad[0] = bad[2] + 1.3
    tau = rt.step(bad)
    assert rt.rc == E_RANGE and tau.tolist() == [-cfg.tau_max, 0.0]
    n_max = int(2 * cfg.params.B * 20.0 / (cfg.tau_max * cfg.dt) + 1.0)
    n = 1
    for _ in range(n_max + 20):
        m[0] += m[3] * cfg.dt
        tau = rt.step(m)
        assert tau[1] == 0.0
        n += bool(tau[0] != 0.0)
    assert n == n_max
    m[3] = 0.4 * cfg.safe_rate  # both slow now: zero torque for good
    assert rt.step(m).tolist() == [0.0, 0.0]


@pytest.mark.parametrize("rate", [20.0, 100.0, 1e4])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_stuck_rate_sensor_after_a_fault_keeps_the_deflections_inside_the_guard(rl, rate: float, sign: float) -> None:
    """The review's case: after a fault the motor rate sensors read +-rate for good while the arm
    stands still (positions truthful). The damping torque -safe_damping rate, saturated, used to last
    2 B rate / (tau_max dt) + 1 steps and drove the motor it believed to stop: at 20 rad/s a
    deflection reached 1.215 rad (phi_max 1.2165), at 100 rad/s the plant left the model's domain.
    Now the rates, integrated since the fault, must agree with the motor positions. sign = -1 is the
    reading that winds both springs (motor 1 pushed up, motor 2 down)."""
    dt = 1e-3
    cfg = scenario_config(runtime, dt=dt)
    p = params.PAPER
    x0 = np.array(rest_state(PLANT))
    integ = Integrator(SimPlant(p), x0, 10)
    rt = rl.runtime(cfg, x0)
    xs = integ.x
    worst = 0.0
    for k in range(int(round(10.2 / dt))):
        xm = xs.copy()
        if k == 200:
            xm[0] += 2.0  # the fault: a position spike, |phi1| >= phi_max
        if k >= 200:
            xm[3], xm[4] = sign * rate, -sign * rate  # stuck from the fault on
        tau = rt.step(xm)
        integ.advance(tau, dt)  # raises PlantError if a deflection reaches phi_max
        worst = max(worst, abs(xs[0] - xs[2]), abs(xs[1] - xs[2]))
    assert rt.mode == "fault" and rt.rc == E_RANGE
    print(f"\n{rl.precision} stuck at {sign * rate:g} rad/s: max |phi| {worst:.4f} rad")
    assert worst < cfg.phi_guard


def test_safe_damping_range(rl) -> None:
    cfg = scenario_config(runtime)
    rl.check(cfg.replace(safe_damping=0.0))
    rl.check(cfg.replace(safe_damping=0.999 * cfg.params.B / cfg.dt))
    for bad in (-1.0, 1.001 * cfg.params.B / cfg.dt):
        with pytest.raises(ValueError, match="safe_damping"):
            rl.check(cfg.replace(safe_damping=bad))
    with pytest.raises(ValueError, match="safe_rate"):
        rl.check(cfg.replace(safe_rate=0.0))


# ---- Python wrapper

def test_wrapper_rejects_wrong_shapes_kinds_and_types(rl) -> None:
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime), x)
    with pytest.raises(ValueError, match=r"^x = 0.5 is invalid: must be an array of shape \(6,\)"):
        rt.step(0.5)  # was broadcast to all six states (and latched a SINGULAR fault)
    with pytest.raises(ValueError, match=r"^x = .* shape \(6,\).*got shape \(2, 3\)"):
        rt.step(np.array(x).reshape(2, 3))
    with pytest.raises(TypeError, match=r"^x = .* complex"):
        rt.step(np.array(x) + 0j)
    assert rt.rc == OK and rt.mode == "track"  # nothing reached the C code
    with pytest.raises(ValueError, match=r"^tau_applied = .* shape \(2,\)"):
        rt.step_applied([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"^x0 = .* shape \(6,\)"):
        rl.runtime(scenario_config(runtime), x[:5])
    with pytest.raises(TypeError, match=r"^cfg = "):
        rt.init({"dt": 1e-4}, x)
    with pytest.raises(TypeError, match=r"^runtime config field tau_max = '5' is invalid: must be a real number"):
        runtime.RuntimeConfig(tau_max="5")
    with pytest.raises(TypeError, match=r"^runtime config field kR = True is invalid"):
        runtime.RuntimeConfig(kR=True)
    with pytest.raises(ValueError, match=r"^runtime config field kq = .* shape \(4,\)"):
        runtime.RuntimeConfig(kq=[[3.6e5, 6e4], [3.7e3, 100.0]])
    with pytest.raises(TypeError, match=r"^runtime config field params = "):
        runtime.RuntimeConfig(params=params.PAPER.as_dict())
    with pytest.raises(TypeError, match=r"^reference field a = '4' is invalid"):
        runtime.Reference(a="4")
    with pytest.raises(TypeError, match="unexpected keyword"):
        runtime.RuntimeConfig().replace(tau_mx=5.0)  # unknown keys are rejected
    cfg = runtime.RuntimeConfig(tau_max=np.float32(1500), kq=np.array([3.6e5, 6e4, 3.7e3, 100.0]))
    assert type(cfg.tau_max) is float and cfg.kq == (3.6e5, 6e4, 3.7e3, 100.0)
