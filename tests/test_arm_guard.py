"""The arm runtime's deflection guard (guard_joint of vsa2gen/guard.py, static inline in
generated/vsa2_arm2.c) through the runtime's step on arm2, both precisions, against an independent
expectation: per joint and motor, the interval on tau_i where the barrier h'' + 2 w h' + w^2 h on
h = phi_guard -/+ phi_i is >= 0, h'' from the independent plant's motor equation (tests/independent_plant.py,
with the joint's VSA parameters) and the link acceleration the reference's; the torque the step writes is
the law's (telemetry tau_law) clipped to that interval, then to tau_max. Where the guard clipped, the
barrier at the written torque is zero; a step inside is positive, outside negative. The derivation in the
arm's quantities (comp_i = D dtheta_i + 2 T(phi_i) for T(phi_i)) is checked against the 1-dof one."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from independent_plant import Plant
from test_arm_runtime import DT, N, _arm, _x0

from vsa2gen import guard
from vsa2gen.arm import runtime

PRECISIONS = ("f64", "f32")


def _plants() -> list[Plant]:
    """Per joint, the independent plant with the joint's VSA parameters (the link's are not used)."""
    out = []
    for link in _arm().links:
        v = link.vsa
        out.append(Plant.from_values([v.r_over_l, v.k1, v.k2, v.B, v.D, 1.0, v.Dq, 0.0]))
    return out


def _barrier(plant: Plant, xj: np.ndarray, ddq: float, tau_i: float, i: int, s: int, w: float, pg: float) -> float:
    """h'' + 2 w h' + w^2 h on h = pg - s phi_i, ddtheta_i from the plant's motor equation (the joint's state
    xj = (theta_1, theta_2, q, dtheta_1, dtheta_2, dq)), ddphi_i = ddtheta_i - ddq."""
    tau = np.zeros(2)
    tau[i] = tau_i
    ddphi = plant.f(xj, tau)[3 + i] - ddq
    return -s * ddphi - 2 * w * s * (xj[3 + i] - xj[5]) + w * w * (pg - s * (xj[i] - xj[2]))


def _bound(plant: Plant, xj: np.ndarray, ddq: float, i: int, s: int, w: float, pg: float) -> float:
    """The torque where the (affine) barrier is zero: the secant through 0 and 1, then one secant step about
    that estimate over +-1e3 (the barrier's slope -s / B is small against its value at 0: the first
    step's difference loses digits, the second's does not)."""
    b0, b1 = (_barrier(plant, xj, ddq, t, i, s, w, pg) for t in (0.0, 1.0))
    r = -b0 / (b1 - b0)
    lo, mid, hi = (_barrier(plant, xj, ddq, r + d, i, s, w, pg) for d in (-1e3, 0.0, 1e3))
    return r - mid * 2e3 / (hi - lo)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_arm_step_clips_the_law_to_the_barrier_interval(precision: str) -> None:
    rng = np.random.default_rng(11)
    eps = float(np.finfo(np.float32 if precision == "f32" else np.float64).eps)
    rl = runtime.load_runtime("arm2", precision)
    plants = _plants()
    clipped = set()
    worst = 0.0
    for _ in range(150):
        w = float(rng.uniform(3.0, 30.0))
        base = rl.default_config(DT)
        # phi_guard anywhere in (phi_hi, phi_max): the default is their middle.
        pg = [1.05 + (g - 1.05) * 2 * u for g, u in zip(base.phi_guard, rng.uniform(0.2, 0.9, N))]
        cfg = base.replace(guard_omega=w, phi_guard=tuple(pg))
        x0 = _x0(cfg)
        x = x0.copy()
        x[:2 * N] += rng.normal(0, 0.05, 2 * N)          # deflections off the preload
        x[3 * N:] = rng.normal(0, 2.0, 3 * N)             # motor and link rates
        rt = rl.runtime(cfg, x0)
        rt.step(x0)                                        # step 0: the start
        tau = rt.step(x).astype(float)
        tel = rt.telemetry()
        assert tel["fault_rc"] == 0 and tel["mode_name"] != "fault", tel["fault_names"]
        law = tel["tau_law"]
        for j, plant in enumerate(plants):
            xj = np.array([x[j], x[N + j], x[2 * N + j], x[3 * N + j], x[4 * N + j], x[5 * N + j]])
            ddq, pg, m = tel["qd"][2 * N + j], cfg.phi_guard[j], cfg.tau_max[j]
            for i in range(2):
                s_ = i * N + j
                lo, hi = (_bound(plant, xj, ddq, i, s, w, pg) for s in (-1, 1))
                assert hi > lo
                expect = min(max(law[s_], lo), hi)
                # The sizes of the bound's terms (D dtheta, 2 T, B ddq, B w^2 phi, 2 w B dphi, B w^2 phi_guard).
                ph, dph = xj[i] - xj[2], xj[3 + i] - xj[5]
                scale = (abs(plant.D * xj[3 + i]) + 2 * abs(plant.torque(ph, i + 1))
                         + plant.B * (abs(ddq) + w * w * (abs(ph) + pg) + 2 * w * abs(dph)))
                err = abs(min(max(expect, -m), m) - tau[s_]) / scale
                worst = max(worst, err)
                if abs(expect) < m and expect != law[s_]:
                    side = 1 if law[s_] > hi else -1
                    clipped.add((j, i, side))
                    # At the written torque the barrier is zero; inside positive, outside negative.
                    size = scale * w
                    assert abs(_barrier(plant, xj, ddq, tau[s_], i, side, w, pg)) < 1e3 * eps * size
                    step = 0.05 * (hi - lo)
                    assert _barrier(plant, xj, ddq, tau[s_] - side * step, i, side, w, pg) > 0
                    assert _barrier(plant, xj, ddq, tau[s_] + side * step, i, side, w, pg) < 0
    # Every joint's both motors were clipped on both sides somewhere.
    assert clipped == {(j, i, s) for j in range(N) for i in range(2) for s in (-1, 1)}, clipped
    # A few roundings of the terms (measured: under 1 eps in both precisions).
    assert worst < 8 * eps, worst


def test_the_joint_derivation_is_the_one_dof_barrier_in_the_arms_quantities() -> None:
    """guard_joint's bounds equal the 1-dof bounds (guard.barrier) with T(phi_i) = (comp_i - D dtheta_i) / 2,
    at random points; its coefficients are 1, -w^2, -2 w (times B) and comp's is 1."""
    jg = guard.joint_guard()
    k = ca.Function("k", [jg.barrier.w], list(jg.k))
    np.testing.assert_allclose([float(v) for v in k(7.0)], [1.0, -49.0, -14.0], rtol=1e-15)
    b = jg.barrier
    m = b.model
    f1 = ca.Function("one", [m.p, m.x, b.T, b.ddq, b.w, b.phi_guard], [ca.vertcat(*b.lo, *b.hi)])
    fj = guard.joint_kernel().function
    rng = np.random.default_rng(3)
    names = [s.name for s in m.specs]
    for _ in range(20):
        p = rng.uniform(0.5, 2.0, m.p.numel())
        x, T = rng.normal(size=6), rng.normal(size=2)
        ddq, wv, pg = rng.normal(), rng.uniform(1, 300), rng.uniform(0.3, 1.2)
        B, D = p[names.index("B")], p[names.index("D")]
        comp = D * x[3:5] + 2 * T
        lo, hi = (np.array(v).ravel() for v in fj(B, wv, pg, x, comp, ddq))
        ref = np.array(f1(p, x, T, ddq, wv, pg)).ravel()
        np.testing.assert_allclose(np.concatenate([lo, hi]), ref, rtol=1e-12, atol=1e-9 * np.abs(ref).max())


def test_the_joint_derivation_refuses_a_bound_outside_its_form() -> None:
    """A bound with a term in q^2, or one whose slope in phi depends on the spring constant k1, is refused."""
    b = guard.barrier()
    m = b.model
    k1 = m.p[[s.name for s in m.specs].index("k1")]
    for extra, match in ((m.x[2] ** 2, "outside its columns|depends on more"), (k1 * m.x[0], "depends on more")):
        bent = guard.Barrier(m, b.T, b.ddq, b.w, b.phi_guard, b.lo, (b.hi[0] + extra, b.hi[1]))
        with pytest.raises(ValueError, match=match):
            guard.joint_guard(b=bent)
