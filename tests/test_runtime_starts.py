"""The robust law's bumpless start with a collision during it: the retract path
starts from the measured link position, so the start's link offset must not be added to it again,
and the guard follows the acceleration of the path the law really tracks (start offset included).
Before the fix the path jumped by the offset left at detection (about 0.5 rad): deflections left
the band to the wrong side and some runs ended in SINGULAR faults (these cases before the fix: f64
4 of 400 runs on the wrong side, max |phi| 1.0695 rad; f32 2 of 150 fatal, 8 on the wrong side)."""
from __future__ import annotations

import dataclasses

import pytest

from vsa2gen import runtime
from vsa2gen.sim import starts

CFG = runtime.RuntimeConfig(law="robust", dt=1e-3)


@pytest.mark.parametrize("precision, n", [("f64", 400), ("f32", 150)])  # f32: the same outcomes, shorter
def test_400_random_starts_with_a_push_during_the_start(precision: str, n: int) -> None:
    rl = runtime.load_runtime(precision)
    cases = starts.random_cases(n, seed=23)
    res = [starts.run_case(rl, c, CFG, t_end=1.0) for c in cases]
    fatal = [(c, r) for c, r in zip(cases, res) if r["fault_rc"] != 0]
    during = sum(r["k_detect"] is not None and r["k_detect"] * CFG.dt < CFG.t_start for r in res)
    worst = max(r["max_abs_phi"] for r in res)
    wrong = sum(not r["min_phi1"] > 0 > r["max_phi2"] for r in res)
    print(f"\n{precision}: {during} of {n} detected during the start, {len(fatal)} fatal, {wrong} on the wrong side, "
          f"max |phi| {worst:.4f} rad")
    assert during >= 0.75 * n  # the pushes do land in the start
    assert fatal == []
    assert worst <= CFG.phi_guard
    assert wrong == 0  # phi1 > 0 > phi2 throughout


@pytest.mark.parametrize("offset, push", [(0.5, -300.0), (-0.5, 300.0)])
def test_half_a_radian_off_push_at_a_tenth_of_a_second_keeps_both_sides(offset: float, push: float) -> None:
    """The review's reproducer: 0.5 rad off the reference, a 300 N mm push at t = 0.1 s. Before the
    fix a deflection crossed to the other side (phi2 = +0.038 rad, out of the band)."""
    rl = runtime.load_runtime("f64")
    r = starts.run_case(rl, starts.StartCase(3000.0, offset, push, 0.1, 0.1), CFG, t_end=0.8)
    assert r["fault_rc"] == 0 and r["k_detect"] is not None and r["k_detect"] * CFG.dt < 0.11
    lo, hi = CFG.phi_lim
    assert r["min_phi1"] > lo / 2 and r["max_phi2"] < -lo / 2, r
    assert r["max_abs_phi"] < CFG.phi_guard


def test_robust_guard_follows_the_start_offsets_acceleration() -> None:
    """The guard's link acceleration under the robust law is the path's, start offset included:
    q_o(t) = off (1 - S(t / t_start)) with the C4 smoothstep, q_o'' = -off S''(u) / t_start^2,
    S''(u) = 2520 (u (1 - u))^3 (1 - 2u). A narrow barrier (guard_omega = 20: half-width
    B w^2 phi_guard = 3212 N mm) against an offset acceleration worth B q_o'' = -9000 N mm: the
    output is the law's torque clipped to the interval of the plant's model with that ddq."""
    import math

    from test_runtime_plant import DT, Plant, scenario_config

    plant, g, w, off, T = Plant(), 1.1, 20.0, 0.5, 0.05
    q = 0.2
    x = [q + 0.95, q - 0.95, q, 0.0, 0.0, 0.0]
    ref = runtime.Reference(q_init=q - off, q_amp=0.0, sigma_init=3000.0, sigma_drop=0.0)
    # The spring estimate off (t_spring = 0): on this static measurement it would move the guard's
    # spring torques away from the model's, which the expectation below uses.
    cfg = scenario_config(runtime, law="robust", ref=ref, t_start=T, tau_max=1e7, guard_omega=w,
                          reaction_enabled=False, t_spring=0.0)
    rt = runtime.load_runtime("f64").runtime(cfg, x)
    k = 50
    for _ in range(k + 1):
        tau = rt.step(x)
        assert rt.rc == 0
    u = k * DT / T
    ddq = -off * 2520 * (u * (1 - u)) ** 3 * (1 - 2 * u) / T**2
    p = plant
    law = rt.telemetry()["tau_law"]
    for i in range(2):
        phi = x[i] - x[2]
        mid = p.D * x[3 + i] + 2 * p.spring(phi)[1] + p.B * ddq - p.B * (w * w * phi + 2 * w * (x[3 + i] - x[5]))
        half = p.B * w * w * g
        assert abs(p.B * ddq) > 2 * half  # the offset's term matters
        # the robust law's interval: phi1 in [0, phi_guard], phi2 in [-phi_guard, 0]
        lo, hi = (mid, mid + half) if i == 0 else (mid - half, mid)
        assert tau[i] == pytest.approx(min(max(law[i], lo), hi), rel=1e-9, abs=1e-6), (i, law[i], mid)
    assert math.isfinite(ddq)


# Arms started soft (device stiffness 600..1300 N mm/rad against the reference's 3000) and pushed during
# the start: the robust start's stiffness offset (about -2000 N mm/rad) is still large at the detection.
SOFT_CASES = [starts.StartCase(s0, 0.0, push, t_push, 0.3) for s0 in (600.0, 800.0, 1000.0, 1300.0)
              for push in (-300.0, 300.0) for t_push in (0.05, 0.15)]


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_soft_starts_pushed_during_the_start_keep_the_stiffness_in_the_bands_reach(precision: str) -> None:
    """The drop to sigma_react starts from the stiffness commanded at the detection (reference plus the
    start offset left) and takes the offset over. Before the fix the offset kept fading on top of the
    drop: the target sigma_react - 2000 went below S(phi_lo) = 283 N mm/rad, the Newton step ended on
    the band's corner (J nearly singular) and the motors were driven across the link: 10 of these 16
    runs ended SINGULAR with phi1 < 0 < phi2 (the make soak episodes re-initialised with a motor at
    12-17 rad/s and detected at once ended so, above phi_guard)."""
    rl = runtime.load_runtime(precision)
    res = [starts.run_case(rl, c, CFG, t_end=1.0) for c in SOFT_CASES]
    assert all(r["k_detect"] is not None and r["k_detect"] * CFG.dt < CFG.t_start for r in res)
    assert [r["fault_rc"] for r in res] == [0] * len(res)
    assert max(r["max_abs_phi"] for r in res) < CFG.phi_guard
    assert all(r["min_phi1"] > 0 > r["max_phi2"] for r in res), res


def test_the_drop_starts_from_the_commanded_stiffness() -> None:
    """At the detection step the reaction's stiffness reference (telemetry sigma_ref) is the stiffness
    the law commanded there: the free reference sigma_d(t_d) plus the start offset left,
    off (1 - S(t_d / t_start)), off = 2 (sigma_1(phi1) + sigma_2(phi2)) at step 0 (the spring's closed
    form) - sigma_d(0); t_drop later it is sigma_react. The free reference comes from a twin runtime
    stepping the same measurements without a reaction."""
    from test_runtime_plant import Plant

    from vsa2gen.params import PAPER
    from vsa2gen.sim.plant import Integrator
    from vsa2gen.sim.plant import Plant as CPlant
    from vsa2gen.sim.plant import preload_for_stiffness

    rl = runtime.load_runtime("f64")
    pre = preload_for_stiffness(800.0, PAPER.r_over_l, PAPER.k1, PAPER.k2)
    x0 = [pre, -pre, 0.0, 0.0, 0.0, 0.0]
    cfg = CFG.replace(ref=dataclasses.replace(CFG.ref, q_init=0.0))
    rt, twin = rl.runtime(cfg, x0), rl.runtime(cfg.replace(reaction_enabled=False), x0)
    integ = Integrator(CPlant(PAPER), x0, 10)
    sp = Plant()
    off = 2 * (sp.spring(pre)[2] + sp.spring(-pre, 2)[2])
    sd_free, seen = [], {}
    for k in range(400):
        if k == 50:
            integ.push(-300.0)
        tau = rt.step(integ.x)
        twin.step(integ.x)
        sd_free.append(twin.telemetry()["sigma_ref"])
        tel = rt.telemetry()
        seen[k] = tel["sigma_ref"]
        integ.advance(tau, cfg.dt)
    kd = rt.telemetry()["k_detect"]
    assert kd is not None and 50 <= kd < 100 and rt.rc == 0
    u = kd * cfg.dt / cfg.t_start
    s = u**5 * (126 - 420 * u + 540 * u**2 - 315 * u**3 + 70 * u**4)
    expect = sd_free[kd] + (off - sd_free[0]) * (1 - s)
    assert off - sd_free[0] < -1500  # the offset is large: the arm started soft
    assert seen[kd] == pytest.approx(expect, rel=1e-9)
    assert seen[kd + round(cfg.t_drop / cfg.dt)] == pytest.approx(cfg.sigma_react, rel=1e-12)


def test_robust_guard_keeps_each_deflection_on_its_side() -> None:
    """With the robust law the guard's barrier also holds phi1 >= 0 >= phi2 (the band's side of the
    singular line, where J is regular): the output is the law's torque clipped to [mid_1, mid_1 + c]
    and [mid_2 - c, mid_2] (mid_i and c = B w^2 phi_guard of the barrier, the plant's closed form;
    the robust guard's ddq is the path's, 0 here). A narrow barrier (w = 20 1/s) over states off the
    law's deflections (sigma_d = 400 N mm/rad: phi* about +-0.2 rad), so that the inner bound binds. Before the fix the interval was
    [mid_i - c, mid_i + c] for both laws (as the paper law's still is), and a push far past the band
    (800 N mm against the 525 the band holds at 3000 N mm/rad) drove phi2 to +0.78 rad; now +0.12."""
    from test_runtime_plant import Plant, scenario_config

    p, g, w, q = Plant(), 1.1, 20.0, 0.2
    ref = runtime.Reference(q_init=q, q_amp=0.0, sigma_init=400.0, sigma_drop=0.0)  # phi* about +-0.2 rad
    cfg = scenario_config(runtime, law="robust", ref=ref, tau_max=1e7, guard_omega=w, reaction_enabled=False,
                          t_spring=0.0, t_start=0.0)
    rl = runtime.load_runtime("f64")
    inner = [0, 0]
    for p1 in (0.3, 0.5):
        for p2 in (-0.5, -0.3):
            for d in (-2.0, 0.0):
                x = [q + p1, q + p2, q, d, -d, 0.0]
                rt = rl.runtime(cfg, x)
                tau = rt.step(x)
                assert rt.rc == 0
                law = rt.telemetry()["tau_law"]
                for i in range(2):
                    phi, dphi = x[i] - x[2], x[3 + i] - x[5]
                    mid = p.D * x[3 + i] + 2 * p.spring(phi, i + 1)[1] - p.B * (w * w * phi + 2 * w * dphi)
                    half = p.B * w * w * g
                    lo, hi = (mid, mid + half) if i == 0 else (mid - half, mid)
                    inner[i] += bool(law[i] < lo if i == 0 else law[i] > hi)
                    assert tau[i] == pytest.approx(min(max(law[i], lo), hi), rel=1e-9, abs=1e-6), (x, i, law[i], lo, hi)
    assert min(inner) >= 2, inner  # the inner bound binds on both sides
