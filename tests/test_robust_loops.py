"""The robust law's two loops in the runtime (docs/robust.md): the link integrator (ki_link) and the
online spring estimate (t_spring, spring_range), against the independent plant.

- The estimate converges to the plant's own spring factors (Plant.k_scale), is bounded by
  spring_range, frozen in the reaction, reset by vsa2_runtime_spring_reset without a torque jump,
  and a contact does not move it (the motor side sees only its own spring).
- The integrator does not wind up while the link presses on an obstacle, and when the obstacle goes
  away the link returns to q_d without overshoot.
"""
from __future__ import annotations

import numpy as np
import pytest

from vsa2gen import params, runtime
from vsa2gen.runtime import Reference, RuntimeConfig
from vsa2gen.sim.design import reference
from vsa2gen.sim.loop import matched_state
from vsa2gen.sim.plant import Integrator, Obstacle, Plant

P = params.PAPER


def _loop(plant: Plant, cfg: RuntimeConfig, t_end: float, x0=None, rt=None, events=()):
    """Runtime and plant stepped together; returns (runtime, per-step records). events: (t, fn(rt, integ))
    called once when t is reached (fn may return a new Integrator)."""
    rl = runtime.load_runtime("f64")
    if x0 is None:
        qd0, sd0 = reference(cfg.ref, 0.0)
        x0 = matched_state(P, qd0, sd0, plant.k_scale)
    rt = rt or rl.runtime(cfg, x0)
    integ = Integrator(plant, x0, max(1, round(cfg.dt / 2e-5)))
    rec = []
    pending = sorted(events, key=lambda e: e[0])
    for k in range(round(t_end / cfg.dt)):
        t = k * cfg.dt
        while pending and t >= pending[0][0]:
            new = pending.pop(0)[1](rt, integ)
            integ = new or integ
        tau = rt.step(integ.x)
        tel = rt.telemetry()
        rec.append((t, *integ.x, tel["tau_link"], *tel["kf"], *tau, tel["mode"], tel["qd"][0], tel["faults"]))
        integ.advance(tau, cfg.dt, t)
    return rt, np.array(rec)


CFG = RuntimeConfig(law="robust", dt=1e-3, reaction_enabled=False)
T, Q, TAU_LINK, KF1, KF2, TAU1, TAU2, MODE, QD, FAULTS = 0, 3, 7, 8, 9, 10, 11, 12, 13, 14


@pytest.mark.parametrize("k_scale", [(1.10, 0.90), (0.92, 0.92)])
def test_spring_estimate_finds_the_plants_springs(k_scale) -> None:
    _, r = _loop(Plant(P, k_scale=k_scale), CFG, 1.0)
    print(f"\nk_scale {k_scale}: kf(1 s) = {r[-1, KF1]:.5f}, {r[-1, KF2]:.5f}")
    np.testing.assert_allclose(r[-1, [KF1, KF2]], k_scale, rtol=2e-3)


def test_spring_estimate_is_bounded_and_resettable() -> None:
    """A plant 40 % stiffer on side 1 than the model: the estimate stops at 1 + spring_range. The reset
    (at 0.6 s, at rest) restarts it at the model's springs without moving the link (the integrator takes
    the model's joint-torque change), and it comes back to the bound."""
    cfg = CFG.replace(spring_range=0.2)
    seen = {}

    def reset(rt, integ):
        seen["kf_before"] = rt.telemetry()["kf"].copy()
        seen["rc"] = rt.spring_reset()
        seen["kf_after"] = rt.telemetry()["kf"].copy()

    rt, r = _loop(Plant(P, k_scale=(1.4, 1.0)), cfg, 1.2, events=[(0.6, reset)])
    assert seen["kf_before"][0] == pytest.approx(1.2, abs=1e-12) and seen["rc"] == 0
    assert list(seen["kf_after"]) == [1.0, 1.0]
    after = r[:, T] >= 0.6
    dev = float(np.max(np.abs(r[after, Q] - r[after, QD])))
    print(f"\nafter the reset: max |q - q_d| {dev:.3g} rad, kf(1.2 s) = {r[-1, KF1]:.4f}")
    assert dev < 1e-3
    assert r[-1, KF1] == pytest.approx(1.2, abs=1e-12)
    lib = runtime.load_runtime("f64")
    assert lib.lib.vsa2_runtime_spring_reset(lib.ffi.NULL) == -2  # VSA2_E_RANGE for a null runtime


def test_spring_estimate_is_bounded_below() -> None:
    """A plant 40 % softer on side 2: the estimate stops at 1 - spring_range, side 1 stays at the model's."""
    _, r = _loop(Plant(P, k_scale=(1.0, 0.6)), CFG.replace(spring_range=0.2), 0.6)
    assert r[-1, KF2] == pytest.approx(0.8, abs=1e-12)
    assert r[-1, KF1] == pytest.approx(1.0, abs=2e-3)


def test_contact_is_not_a_spring_error() -> None:
    """Pressing on a 1e4 N mm/rad obstacle with the nominal springs: the estimate stays at 1."""
    _, r = _loop(Plant(P, obstacle=Obstacle(0.94, 1e4, 0.0)), CFG, 5.0)
    assert r[-1, Q] == pytest.approx(0.94, abs=0.06)  # pressing
    assert np.max(np.abs(r[:, [KF1, KF2]] - 1)) < 2e-3


def test_estimate_and_integrator_frozen_in_the_reaction() -> None:
    cfg = CFG.replace(reaction_enabled=True)
    _, r = _loop(Plant(P, k_scale=(1.05, 0.95), obstacle=Obstacle(0.94, 200.0, 5.0)), cfg, 3.2)
    react = r[:, MODE] == 1
    assert react.any()
    first = np.argmax(react)
    for col in (TAU_LINK, KF1, KF2):
        assert np.all(r[first:, col] == r[first, col]), col


def test_integrator_does_not_wind_up_while_pressing() -> None:
    """The link rests on an obstacle (K = 2000 N mm/rad, soft enough that the band never limits: the
    residual's gate alone holds the integrator) with the reference 0.3 rad beyond it for 2 s; then the
    obstacle goes away. The integrator's offset does not move while pressing, and the release with
    the integrator on overshoots q_d by no more than with it off (ki_link = 0): what overshoot there
    is belongs to the contact torque's loop (docs/robust.md, known limits), none to wind-up."""
    released = Plant(P)

    def release(rt, integ):
        return Integrator(released, integ.x, integ.n_sub)

    over = {}
    for ki in (10.0, 0.0):
        cfg = CFG.replace(ref=Reference(q_init=0.0, q_amp=0.5, a=8.0, t_mid=0.8), ki_link=ki)
        _, r = _loop(Plant(P, obstacle=Obstacle(0.2, 2000.0, 5.0)), cfg, 5.0, events=[(3.0, release)])
        pressing = (r[:, T] > 1.5) & (r[:, T] < 3.0)
        after = r[:, T] > 3.0
        assert np.all(r[pressing, Q] < 0.45) and not (int(r[-1, FAULTS]) & 32)  # held short of q_d, never limited
        drift = np.max(np.abs(r[pressing, TAU_LINK] - r[pressing, TAU_LINK][0]))
        over[ki] = float(np.max(r[after, Q] - r[after, QD]))
        print(f"\nki_link {ki:g}: tau_link drifts {drift:.3g} N mm while pressing; after release max q - q_d "
              f"= {over[ki]:.4g} rad, q(5 s) - q_d = {r[-1, Q] - r[-1, QD]:.3g}")
        assert drift < 0.5  # N mm: no integration while the residual sees the contact
        assert abs(r[-1, Q] - r[-1, QD]) < 1e-4
    assert over[10.0] <= over[0.0] + 1e-3
