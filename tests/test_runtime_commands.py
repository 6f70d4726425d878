"""Commanded motion in the runtime (cfg.reference = "command", vsa2_runtime_command): the profile
reference unchanged, goals reached in closed loop on the independent plant (vsa2gen/sim/plant.c)
with both laws, no false detection on the nominal and on the Figs. 15-17 perturbed plant at the
default limits (the detection design rule, vsa2gen/command_limits.py), bad commands refused without
a trace, the watchdog, and a collision during commanded motion (detection, refusal while reacting,
re-init from the measured state). Expectations: the 3rd-order optimum in closed form
(test_plan.t3_optimal), the limits, the rule's bound, bit-identity."""
from __future__ import annotations

import math

import numpy as np
import pytest
from test_plan import t3_optimal

from vsa2gen import command_limits, runtime
from vsa2gen.params import PAPER
from vsa2gen.sim.loop import Command, matched_state, simulate
from vsa2gen.sim.plant import Obstacle, Plant
from vsa2gen.sim.scenarios import perturbed

OK, E_NONFINITE, E_RANGE, E_MODE = 0, -1, -2, -4
LIM = command_limits.DEFAULTS
SIGMA0 = 3000.0


def rest(plant: Plant, q: float = 0.0, sigma: float = SIGMA0) -> np.ndarray:
    return matched_state(plant.params, np.array([q, 0, 0, 0, 0.0]), np.array([sigma, 0, 0.0]), plant.k_scale)


def ref_arrival(tr, goal: float) -> int:
    """First step from which the reference sits exactly at rest on the goal."""
    at = np.all(tr.qd_all[:, 1:] == 0.0, axis=1) & (tr.qd_all[:, 0] == goal)
    return int(np.flatnonzero(~at)[-1] + 1)


def test_profile_reference_ignores_the_command_fields() -> None:
    """The default (profile (18)) is the runtime as before: the command fields are neither read nor
    checked (zeros accepted), the torques bit-identical."""
    rl = runtime.load_runtime("f64")
    plant = Plant(PAPER)
    x0 = rest(plant)
    a = simulate(plant, runtime.RuntimeConfig(dt=1e-3), "f64", 0.3, x0)
    b = simulate(plant, runtime.RuntimeConfig(dt=1e-3, v_max=0.0, a_max=-1.0, q_range=(1.0, 0.0)), "f64", 0.3, x0)
    assert np.array_equal(a.tau, b.tau)
    with pytest.raises(ValueError, match="runtime config field v_max=0.0 is invalid .*must be > 0"):
        rl.check(runtime.RuntimeConfig(reference="command", v_max=0.0))
    with pytest.raises(ValueError, match="runtime config field q_range=.* must be q_min < q_max"):
        rl.check(runtime.RuntimeConfig(reference="command", q_range=(1.0, 1.0)))


@pytest.mark.parametrize("law, dt", [("robust", 1e-3), ("robust", 1e-4), ("paper", 1e-3), ("paper", 1e-4)])
def test_goal_reached_near_time_optimal_without_detection(law: str, dt: float) -> None:
    """A rest-to-rest goal of 1 rad with a stiffness change on the nominal plant: the reference
    within its limits reaches the goal exactly within 1.25 T3; the link is within 1e-3 rad of it
    0.1 s later, the stiffness within 1 %; no detection at r_coll = 5 N mm."""
    plant = Plant(PAPER)
    cfg = runtime.RuntimeConfig(reference="command", law=law, dt=dt)
    k0, goal, sigma = int(round(0.05 / dt)), 1.0, 4500.0
    tr = simulate(plant, cfg, "f64", 1.6, rest(plant), commands=[Command(k0, goal, sigma)])
    assert tr.fault_rc == 0 and tr.t_detect is None and tr.refused == []
    lim = np.array([LIM.v_max, LIM.a_max, LIM.j_max, LIM.s_max])
    assert np.all(np.abs(tr.qd_all[:, 1:]).max(0) <= lim * (1 + 1e-9))
    k_arr = ref_arrival(tr, goal)
    assert (k_arr - k0) * dt <= 1.25 * t3_optimal(goal, LIM.v_max, LIM.a_max, LIM.j_max)
    after = tr.t >= tr.t[k_arr] + 0.1
    assert np.abs(tr.x[after, 2] - goal).max() <= 1e-3
    assert np.abs(tr.sigma[after] / sigma - 1).max() <= 0.01
    assert np.abs(tr.r_filtered).max() < 0.2 * cfg.r_coll


def test_perturbed_plant_commanded_motion_stays_below_the_threshold() -> None:
    """The Figs. 15-17 perturbation (model inertias +30 %, springs +-5 %) with the perturbed scenario's
    detection (50 Hz filter, r_coll = 50 N mm), robust law, goals both ways and stiffness changes at the
    default limits: no detection, and the residual within the rule's bound (30 N mm)."""
    p = PAPER
    plant = Plant(p, k_scale=perturbed.PERTURB_K_SCALE)
    model = p.replace(M=p.M * perturbed.PERTURB_INERTIA, B=p.B * perturbed.PERTURB_INERTIA)
    cfg = runtime.RuntimeConfig(params=model, reference="command", law="robust", dt=1e-3, reaction_enabled=False,
                                r_filter_hz=perturbed.PERTURB_R_FILTER_HZ, r_coll=perturbed.PERTURB_R_COLL)
    cmds = [Command(600, 1.2, 5000.0), Command(1500, -1.0, 2500.0), Command(1900, 0.4, 6000.0)]
    tr = simulate(plant, cfg, "f64", 3.5, rest(plant), commands=cmds)
    assert tr.fault_rc == 0 and tr.t_detect is None
    bound = command_limits.residual_bound(p, LIM.a_max, LIM.j_max)
    moving = tr.t >= 0.6  # after the bumpless start's fade of the model mismatch
    assert np.abs(tr.r_filtered[moving]).max() <= bound
    assert bound <= command_limits.MARGIN * cfg.r_coll * (1 + 1e-12)


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_every_bad_command_is_refused_and_changes_nothing(precision: str) -> None:
    rl = runtime.load_runtime(precision)
    plant = Plant(PAPER)
    cfg = runtime.RuntimeConfig(reference="command", law="robust", dt=1e-3)
    good = [Command(20, 0.5, 4000.0), Command(200, -0.3, 3000.0)]
    bad = [Command(50, math.nan, 4000.0), Command(60, 0.0, 4000.0, math.inf), Command(70, 0.0, -math.inf),
           Command(80, 1.6, 4000.0), Command(90, 0.0, 4000.0, 1.51), Command(100, 0.0, 200.0),
           Command(110, 0.0, 13000.0)]
    a = simulate(plant, cfg, precision, 0.5, rest(plant), commands=good)
    b = simulate(plant, cfg, precision, 0.5, rest(plant), commands=good + bad)
    assert [c for _, c in b.refused] == [E_NONFINITE] * 3 + [E_RANGE] * 4
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.qd_all, b.qd_all)
    # The Python errors name the field and its range; the profile reference refuses with VSA2_E_MODE.
    rt = rl.runtime(cfg, rest(plant))
    with pytest.raises(ValueError, match=r"command dq=1.51 is invalid \(VSA2_E_RANGE\): must be finite and \|dq\| <= v_max"):
        rt.command(0.0, 4000.0, dq=1.51)
    with pytest.raises(ValueError, match=r"command sigma=200.0 is invalid .* the stiffness the robust law can give"):
        rt.command(0.0, 200.0)
    with pytest.raises(runtime.CommandRefused, match="VSA2_E_MODE"):
        rl.runtime(runtime.RuntimeConfig(), rest(plant)).command(0.0, 3000.0)


def test_watchdog_brings_the_reference_to_rest_and_sets_stale() -> None:
    plant = Plant(PAPER)
    cfg = runtime.RuntimeConfig(reference="command", law="robust", dt=1e-3, t_watchdog=0.05)
    k_cmd = 20
    tr = simulate(plant, cfg, "f64", 1.2, rest(plant), commands=[Command(k_cmd, 1.0, SIGMA0)])
    stale = (tr.faults & 64) != 0
    k_dead = k_cmd + 50
    assert not stale[:k_dead].any() and stale[k_dead:-1].all()
    at_rest = np.all(tr.qd_all[:, 1:] == 0.0, axis=1)
    k_rest = int(np.flatnonzero(~at_rest)[-1] + 1)
    assert (k_rest - k_dead) * cfg.dt <= LIM.v_max / LIM.a_max + LIM.a_max / LIM.j_max + LIM.j_max / LIM.s_max
    assert 0.0 < tr.qd_all[-1, 0] < 1.0 and tr.fault_rc == 0 and tr.t_detect is None
    assert runtime.fault_names(int(tr.faults[-2])) == ["stale"]
    # The next command clears it.
    tr2 = simulate(plant, cfg, "f64", 0.2, rest(plant), commands=[Command(1, 0.1, SIGMA0), Command(100, 0.1, SIGMA0)])
    assert tr2.faults[99] & 64 and not tr2.faults[100] & 64


def test_collision_during_commanded_motion_reacts_refuses_and_resumes_after_reinit() -> None:
    """Robust law, obstacle on the way to the goal: detected within 10 ms of contact, the reaction as
    with the profile; commands refused while reacting (VSA2_E_MODE); re-init from the measured state
    holds it (no torque jump) and takes commands again."""
    dt = 1e-3
    plant = Plant(PAPER, obstacle=Obstacle(q_obs=0.5, stiffness=1e4))
    cfg = runtime.RuntimeConfig(reference="command", law="robust", dt=dt)
    cmds = [Command(10, 1.0, SIGMA0), Command(900, 0.0, SIGMA0)]
    tr = simulate(plant, cfg, "f64", 1.0, rest(plant), commands=cmds)
    assert tr.onsets and tr.t_detect is not None
    assert tr.t_detect - tr.onsets[0] <= 0.010
    assert tr.refused == [(900, E_MODE)] and tr.mode[-2] == 1
    # Re-init from the measured state at rest after the reaction: the torque continues.
    rl = runtime.load_runtime("f64")
    rt = rl.runtime(cfg, tr.x_meas[-1])
    tau = rt.step(tr.x_meas[-1])
    assert np.abs(tau - tr.tau[-2]).max() <= 0.02 * cfg.tau_max
    rt.command(0.2, SIGMA0)
    assert rt.rc == 0 and rt.mode == "track"


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_commands_refused_in_fault_and_resumed_after_reinit(precision: str) -> None:
    """Mode FAULT (a NaN measurement latches it): a valid command is VSA2_E_MODE and leaves the runtime
    byte-identical; re-init from the measured state takes commands again and moves to them."""
    rl = runtime.load_runtime(precision)
    plant = Plant(PAPER)
    x0 = rest(plant)
    rt = rl.runtime(runtime.RuntimeConfig(reference="command", law="robust", dt=1e-3), x0)
    rt.command(0.5, 4000.0)
    rt.step(x0)
    bad = x0.copy()
    bad[5] = math.nan
    rt.step(bad)
    assert rt.mode == "fault" and rt.rc == E_NONFINITE
    before = bytes(rl.ffi.buffer(rt.c))
    with pytest.raises(runtime.CommandRefused, match="VSA2_E_MODE.*mode 'fault'"):
        rt.command(0.2, 4000.0)
    assert bytes(rl.ffi.buffer(rt.c)) == before
    rt2 = rl.runtime(rt.cfg, x0)
    rt2.command(0.2, SIGMA0)
    x = x0
    for _ in range(20):  # the arm on the reference (held at x0 it would read as a collision)
        rt2.step(x)
        x = matched_state(plant.params, np.array(list(rt2.c.qd)), np.array(list(rt2.c.sd)))
    assert rt2.mode == "track" and rt2.rc == 0 and 0.0 < rt2.c.qd[0] < 0.2 and rt2.c.qd[3] > 0.0


# The paper law at 1 kHz with the runtime's default gains lags the path by up to 1.4e-3 rad where its
# acceleration peaks (measured; 3.2e-4 from 0.8 s into the stream on; the commanded scenario's design
# gains: 2.2e-4): sampled-data tracking, whose error shrinks with the period (docs/findings.md).
@pytest.mark.parametrize("law, dt, bound", [("robust", 1e-3, 1e-3), ("robust", 1e-4, 1e-3), ("paper", 1e-3, 1.5e-3),
                                            ("paper", 1e-4, 1e-3)])
def test_streamed_setpoints_with_jitter_and_drops_at_both_rates(law: str, dt: float, bound: float) -> None:
    """The commanded scenario's host (100 Hz, +-2 ms jitter, 5 % drops) streaming a 0.25 Hz path of
    0.4 rad at the runtime defaults: the reference within its limits, the link within 1e-3 rad of it
    (after 0.3 s of the stream; the paper law at 1 kHz: `bound`), no detection, no fault."""
    from vsa2gen.sim.scenarios import commanded as scn
    plant = Plant(PAPER)
    cfg = runtime.RuntimeConfig(reference="command", law=law, dt=dt, t_watchdog=scn.T_WATCHDOG)
    t_end = scn.STREAM[1]
    cmds = [c for c in scn.host_commands(dt, t_end=t_end) if c.k * dt >= scn.STREAM[0]]
    tr = simulate(plant, cfg, "f64", t_end, rest(plant, -0.5), commands=cmds)
    assert tr.fault_rc == 0 and tr.t_detect is None and tr.refused == []
    lim = np.array([LIM.v_max, LIM.a_max, LIM.j_max, LIM.s_max])
    assert np.all(np.abs(tr.qd_all[:, 1:]).max(0) <= lim * (1 + 1e-9))
    on = tr.t[:-1] >= scn.STREAM[0] + 0.3  # the last row is the final state, with no step run on it
    assert np.abs(tr.x[:-1][on, 2] - tr.qd[:-1][on]).max() <= bound
