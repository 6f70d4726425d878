"""The robust law's bumpless start with a collision during it: the retract path
starts from the measured link position, so the start's link offset must not be added to it again,
and the guard follows the acceleration of the path the law really tracks (start offset included).
Before the fix the path jumped by the offset left at detection (about 0.5 rad): deflections left
the band to the wrong side and some runs ended in SINGULAR faults (these cases before the fix: f64
4 of 400 runs on the wrong side, max |phi| 1.0695 rad; f32 2 of 150 fatal, 8 on the wrong side)."""
from __future__ import annotations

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
        assert tau[i] == pytest.approx(min(max(law[i], mid - half), mid + half), rel=1e-9, abs=1e-6), (i, law[i], mid)
    assert math.isfinite(ddq)
