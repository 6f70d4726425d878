"""The robust law (vsa2gen/robust.py, vsa2_robust in generated/vsa2.c) against independent checks.

- C against CasADi: the kernel's Function plus the template's band and PD re-implemented in numpy,
  at thousands of states; double within 1e-12 of the torque scale, float within a measured bound.
- The inverse static map: iterating vsa2_robust (phi0 <- phi) converges to the deflections whose
  hand-derived spring closed forms (sim.plant.spring_terms, not the derivation) give the target
  joint torque and stiffness; the derivatives of phi* along a reference match finite differences
  of that inverse.
- Decoupling: a step in sigma_d moves the link by at most 1e-3 rad (the design goal of the paper).
- Contact: pressing on an obstacle keeps the device stiffness at sigma_d, with the joint torque the
  law's closed form.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import robust_accuracy

from vsa2gen import compiled, gains, params
from vsa2gen.runtime import Reference, RuntimeConfig
from vsa2gen.sim.loop import matched_state, simulate
from vsa2gen.sim.plant import Integrator, Obstacle, Plant, spring_terms

P = params.PAPER
KM = gains.motor_gains(gains.ROBUST_MOTOR_POLES)
LIM = (0.05, 1.05)
ZERO3 = (0.0, 0.0, 0.0)
E_SINGULAR = -3
# The float accuracy of the kernel is measured over its whole domain by tests/robust_accuracy.py
# (tests/robust_accuracy.json: a dense sweep plus an adversarial search); the test bounds its own
# samples, for any seed, by that worst case times MARGIN.
MARGIN = 4.0
ACCURACY = json.loads(robust_accuracy.RESULT.read_text())


@pytest.mark.parametrize("seed", [20091011, 1, 2])
def test_c_matches_casadi(lib, kernels, seed: int, record_property) -> None:
    kern = kernels["robust"]
    rng = np.random.default_rng(seed)
    errs, n_lim, branch = [], 0, 0
    dt = np.float32 if lib.precision == "f32" else np.float64
    for _ in range(2000):
        s = robust_accuracy.sample(rng)
        e = robust_accuracy.error(lib, kern, s)
        if e != e:  # float and double on the two sides of the band's edge (rounding)
            branch += 1
            continue
        errs.append(e)
        ins = [np.asarray(v, float).astype(dt).astype(float) for v in s]
        p = P if lib.precision == "f64" else params.Params(*[float(np.float32(v)) for v in P.as_tuple()])
        _, phi_c, _, lim_c = lib.robust_aux(p, KM, LIM, *ins)
        _, phi_r, _ = robust_accuracy.reference_law(kern, p, KM, LIM, *ins)
        n_lim += lim_c
        # phi = ph + c dv: in float the contact torque c (hundreds of N mm) costs about 1e-5 rad
        np.testing.assert_allclose(phi_c, phi_r, rtol=1e-12 if lib.precision == "f64" else 0, atol=0 if lib.precision == "f64" else 3e-5)
    worst = float(np.max(errs))
    measured = ACCURACY[lib.precision]["worst"]
    record_property(f"{lib.precision}:robust.tau", worst)
    print(f"\n{lib.precision} seed {seed} robust tau: worst {worst:.3g} (measured over the domain {measured:.3g}); "
          f"band active in {n_lim} samples, branch differs in {branch}")
    assert 0 < n_lim < 2000  # both branches exercised
    assert branch <= 2  # measured: ACCURACY[...]["branch_differs"] in 1e5 states
    assert worst <= MARGIN * measured


def test_accuracy_measurement_is_the_documented_one() -> None:
    """docs/robust.md quotes tests/robust_accuracy.json (3 significant digits)."""
    doc = (Path(__file__).resolve().parents[1] / "docs" / "robust.md").read_text()
    for prec in ("f64", "f32"):
        r = ACCURACY[prec]
        assert f"{r['worst']:.3g}" in doc and f"{r['samples']:,}" in doc, prec


def test_spring_terms_at_phi0_are_expanded_within_the_stated_error(kernels) -> None:
    """docs/robust.md, step 2: the law evaluates each spring at the measured deflection and takes its
    terms at phi0 from their expansion there (robust.expand_spring) up to EXPAND_MAX = 0.01 rad
    away: against the plant's closed forms at phi0 (sim.plant.spring_terms, not the derivation) at
    most 2.5e-3 N mm in T and 6e-4 of sigma over the band and just past it (measured 2.54e-3 and
    5.86e-4, near the stiff end), 1.5e-4 and 7.2e-5 at half the step, and exact at phi0 = phi."""
    from vsa2gen import robust
    kern = kernels["robust_springs"]
    worst = {}
    for d in (robust.EXPAND_MAX, 0.5 * robust.EXPAND_MAX):
        et = es = 0.0
        for ph in np.linspace(0.04, 1.05, 203):
            for sd in (d, -d):
                x = np.array([0.2 + ph, 0.2 - ph, 0.2, 0.0, 0.0, 0.0])
                s0 = np.array(kern(P.as_tuple(), x, (ph + sd, -ph - sd))[0]).ravel()
                ref1 = spring_terms(ph + sd, P.r_over_l, P.k1)
                ref2 = spring_terms(-ph - sd, P.r_over_l, P.k2)
                et = max(et, abs(s0[0] - ref1[1]), abs(s0[4] - ref2[1]))
                es = max(es, abs(s0[1] / ref1[2] - 1), abs(s0[5] / ref2[2] - 1))
        worst[d] = (et, es)
    print(f"\nexpansion error (T [N mm], sigma [rel]): {worst}")
    assert worst[robust.EXPAND_MAX][0] <= 2.6e-3 and worst[robust.EXPAND_MAX][1] <= 6e-4
    assert worst[0.5 * robust.EXPAND_MAX][0] <= 1.6e-4 and worst[0.5 * robust.EXPAND_MAX][1] <= 7.5e-5
    x = np.array([1.0, -0.4, 0.3, 0.1, -0.2, 0.05])
    s0 = np.array(kern(P.as_tuple(), x, x[:2] - x[2])[0]).ravel()
    exact = [spring_terms(x[i] - x[2], P.r_over_l, (P.k1, P.k2)[i])[1:] for i in range(2)]
    np.testing.assert_allclose(s0, np.concatenate(exact), rtol=1e-12)


def _map(phi: np.ndarray, p: params.Params) -> np.ndarray:
    s1, s2 = spring_terms(phi[0], p.r_over_l, p.k1), spring_terms(phi[1], p.r_over_l, p.k2)
    return np.array([2 * (s1[1] + s2[1]), 2 * (s1[2] + s2[2])])


def _inverse(target: np.ndarray, p: params.Params, start=(0.9, -0.9)) -> np.ndarray:
    """Newton on the closed forms with a finite-difference Jacobian: independent of the derivation."""
    phi = np.array(start, float)
    for _ in range(50):
        f = _map(phi, p) - target
        if np.max(np.abs(f)) < 1e-11 * np.max(np.abs(target)):
            return phi
        h = 1e-7
        J = np.column_stack([(_map(phi + h * np.eye(2)[i], p) - _map(phi - h * np.eye(2)[i], p)) / (2 * h)
                             for i in range(2)])
        phi = phi - np.linalg.solve(J, f)
    raise AssertionError("no convergence")


def test_iterated_newton_converges_to_the_inverse_map(lib64) -> None:
    q, sigma = 0.6, 2500.0
    qd = np.array([q, 0.3, -0.7, 0.2, 0.1])
    x = np.array([q + 0.7, q - 0.8, q, 0.0, 0.0, 0.0])
    phi = x[:2] - q
    for _ in range(8):
        _, phi = lib64.robust(P, KM, LIM, x, qd, [sigma, 0, 0], ZERO3, phi)
    tau_link = P.M * qd[2] + P.Dq * qd[1] + P.mgd * math.sin(qd[0])
    np.testing.assert_allclose(_map(phi, P), [tau_link, sigma], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(phi, _inverse(np.array([tau_link, sigma]), P), rtol=1e-9)


def test_inverse_map_derivatives_match_finite_differences(kernels, lib64) -> None:
    """dphi*, ddphi* of the kernel (at phi0 = the exact inverse) against central differences of the
    independent inverse along the reference (18) (the paper's motion, sigma_d 3000 -> 2500)."""
    kern = kernels["robust"]
    rp = Reference(sigma_init=3000.0, sigma_drop=500.0)
    h = 1e-3
    tj = np.array([7.0, -3.0, 2.0])  # an offset ramp, to check that its derivatives enter too

    def state(t: float):
        qd, sd = lib64.reference(rp, t)
        off = tj[0] + tj[1] * t + 0.5 * tj[2] * t * t
        tau = P.M * qd[2] + P.Dq * qd[1] + P.mgd * math.sin(qd[0]) + off
        return qd, sd, _inverse(np.array([tau, sd[0]]), P)

    for t in (1.7, 2.5, 3.1):
        qd, sd, phi = state(t)
        _, _, phm = state(t - h)
        _, _, php = state(t + h)
        x = np.array([qd[0] + phi[0], qd[0] + phi[1], qd[0], 0, 0, 0])
        tj_t = np.array([tj[0] + tj[1] * t + 0.5 * tj[2] * t * t, tj[1] + tj[2] * t, tj[2]])
        out = kern(P.as_tuple(), x, qd, sd, tj_t, phi, (1.0, 1.0))
        np.testing.assert_allclose(np.array(out[0]).ravel(), phi, rtol=1e-10)  # Newton fixed point
        np.testing.assert_allclose(np.array(out[1]).ravel(), (php - phm) / (2 * h), rtol=2e-5, atol=1e-9)
        np.testing.assert_allclose(np.array(out[2]).ravel(), (php - 2 * phi + phm) / h**2, rtol=2e-4, atol=1e-7)


def _closed_loop(lib, plant: Plant, x0, qd_fn, sd_fn, dt: float, t_end: float):
    """vsa2_robust in a loop with the independent plant, torques held over each period."""
    integ = Integrator(plant, x0, max(1, round(dt / 2e-5)))
    phi = np.array([x0[0] - x0[2], x0[1] - x0[2]])
    n = round(t_end / dt)
    X = np.empty((n, 6))
    for k in range(n):
        X[k] = integ.x
        tau, phi = lib.robust(P, KM, LIM, integ.x, qd_fn(k * dt), sd_fn(k * dt), ZERO3, phi)
        integ.advance(np.clip(tau, -2000, 2000), dt, k * dt)
    return X


@pytest.mark.parametrize("q0", [0.0, 0.6])
def test_stiffness_step_does_not_move_the_link(lib64, q0: float) -> None:
    """sigma_d steps 2500 -> 3500 N mm/rad at rest (gravity loaded at q0 = 0.6): |q - q_d| <= 1e-3 rad."""
    qd = np.array([q0, 0, 0, 0, 0.0])
    x0 = matched_state(P, qd[:4], np.array([2500.0, 0.0]))
    X = _closed_loop(lib64, Plant(P), x0, lambda t: qd, lambda t: np.array([2500.0 if t < 0.2 else 3500.0, 0, 0]),
                     1e-3, 1.2)
    dev = float(np.max(np.abs(X[:, 2] - q0)))
    sigma_end = float(Plant(P).stiffness(X[-1]))
    print(f"\nq0 = {q0}: max |q - q_d| = {dev:.3g} rad, sigma at the end {sigma_end:.6g}")
    assert dev <= 1e-3
    assert abs(sigma_end - 3500.0) <= 1e-3 * 3500.0
    assert np.max(np.abs(X[:, 0] - X[-1, 0])) > 0.05  # the motors did move


@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_pressing_keeps_the_stiffness(dt: float) -> None:
    """In contact the law adds the torque c = 1.5 sigma_d (q_d - q) along the direction that keeps
    sigma: against the scenario obstacle (200 N mm/rad, never limited by the band) the link rests in
    contact with the device stiffness (the plant's, from its deflections) at sigma_d and the joint
    torque at the law's closed form tau* + tau_link + c; motors shifted by q_d - q (the first
    version of the law) stiffen the device (measured at 1 kHz: +6.4 %)."""
    x0 = matched_state(P, np.zeros(4), np.array([3000.0, 0.0]))
    cfg = RuntimeConfig(law="robust", dt=dt, ref=Reference(sigma_init=3000.0, sigma_drop=500.0),
                        reaction_enabled=False)
    ob = Obstacle(0.94, 200.0, 5.0)
    tr = simulate(Plant(P, obstacle=ob), cfg, "f64", 5.0, x0)
    assert tr.fault_rc == 0 and not (int(tr.faults.max()) & 32) and tr.tau_K[-1] != 0
    x = tr.x[-1]
    assert abs(x[5]) < 1e-3  # at rest
    sigma_d = float(tr.sigma_d[-1])
    tau_J = 2 * (tr.tau_J1[-1] + tr.tau_J2[-1])
    c = 1.5 * sigma_d * (tr.qd[-1] - x[2])
    print(f"\ndt {dt:g}: sigma {tr.sigma[-1]:.6g} (sigma_d {sigma_d:.6g}), tau_J {tau_J:.5g}, "
          f"gravity + c = {P.mgd * math.sin(tr.qd[-1]) + c:.5g}")
    assert abs(tr.sigma[-1] / sigma_d - 1) < 1e-3
    # tau* at rest is gravity at q_d (the integrator is frozen in contact and ~0 before it)
    assert tau_J == pytest.approx(P.mgd * math.sin(tr.qd[-1]) + c, rel=1e-2)


def test_law_selection_and_its_fields_are_validated() -> None:
    with pytest.raises(ValueError, match="law='fast'"):
        RuntimeConfig(law="fast")
    from vsa2gen import runtime
    rl = runtime.load_runtime("f64")
    x0 = matched_state(P, np.zeros(4), np.array([3000.0, 0.0]))
    with pytest.raises(ValueError, match="km"):
        rl.runtime(RuntimeConfig(law="robust", km=(-1.0, 10.0)), x0)
    with pytest.raises(ValueError, match="phi_lim"):
        rl.runtime(RuntimeConfig(law="robust", phi_lim=(0.05, 1.15)), x0)  # above phi_guard = 1.1
    # The paper's law ignores the robust fields (a C configuration that leaves them zero stays valid).
    rl.runtime(RuntimeConfig(law="paper", km=(-1.0, 10.0)), x0)


@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_stiffness_out_of_the_bands_reach(lib64, factor: float) -> None:
    """sigma_d below 4 sigma(phi_lo) or above 4 sigma(phi_hi) (the runtime's check refuses such a
    reference; vsa2_robust takes it): the commanded deflections end on the band's corner nearest to
    it, (phi_lo, -phi_lo) or (phi_hi, -phi_hi), the stiffness closest to sigma_d the band has, and
    the call reports the limit."""
    lo_hi = {0.5: LIM[0], 1.5: LIM[1]}[factor]
    edge = 4 * spring_terms(lo_hi, P.r_over_l, P.k1)[2]
    x = np.array([0.9, -0.9, 0.0, 0.0, 0.0, 0.0])
    qd = np.zeros(5)
    phi = x[:2].copy()
    for i in range(30):
        _, phi, _, limited = lib64.robust_aux(P, KM, LIM, x, qd, [factor * edge, 0, 0], ZERO3, phi)
        assert limited or i < 5  # the first Newton steps walk through the band
    np.testing.assert_allclose(phi, [lo_hi, -lo_hi], atol=1e-12)






@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_stiffness_targets_below_the_bands_floor_are_refused(precision: str) -> None:
    """With the band phi_i in [phi_lo, phi_hi] the lowest reachable stiffness is 4 sigma(phi_lo)
    (closed form: sim.plant.symmetric_stiffness), above the device's 4 sigma(0): sigma_react and the
    reference's sigma_d must lie above it (for the paper law the device's floor applies)."""
    from vsa2gen import runtime
    from vsa2gen.sim.plant import symmetric_stiffness
    rl = runtime.load_runtime(precision)
    lo = 0.6
    floor = float(symmetric_stiffness(lo, P.r_over_l, P.k1, P.k2))
    base = RuntimeConfig(law="robust", phi_lim=(lo, 1.05))
    assert 281.25 < 0.9 * floor and floor < 0.99 * base.ref.sigma_init - base.ref.sigma_drop
    rl.check(base.replace(sigma_react=1.01 * floor))
    with pytest.raises(ValueError, match="sigma_react"):
        rl.check(base.replace(sigma_react=0.99 * floor))
    with pytest.raises(ValueError, match="field ref"):
        rl.check(base.replace(sigma_react=1.01 * floor, ref=Reference(sigma_init=floor / 0.9, sigma_drop=0.2 * floor)))
    rl.check(base.replace(law="paper", sigma_react=0.99 * floor))


def _verdicts(lib, phis: np.ndarray) -> tuple[list[int], list[int]]:
    """Return codes of the paper's tracking law and the robust law at x = (q + phi1, q + phi2, q, ...)."""
    kq, ks = gains.FIRMWARE_TRACKING.gains()
    qd, sd, phi0 = (0.3, 0.1, 0.0, 0.0, 0.0), (3000.0, 0.0, 0.0), (0.9, -0.9)
    paper, robust = [], []
    for ph1, ph2 in phis:
        x = (0.3 + ph1, 0.3 + ph2, 0.3, 0.5, -0.5, 0.1)
        paper.append(lib.track(P, kq, ks, x, qd, sd, check=False)[0])
        robust.append(lib.robust_aux(P, KM, LIM, x, qd, sd, ZERO3, phi0, check=False)[0])
    return paper, robust


def test_robust_law_calls_the_same_states_singular_as_the_paper_law(lib) -> None:
    """The robust law tested only its Newton start phi0 (the last phi*, always
    antagonistic), so it returned OK at 1e-9 from the singular line theta1 = theta2. Now it applies
    the paper law's row-scaled |det A| test at the measured state: the same verdict on a grid of
    deflections over the whole domain and on points approaching the line from both sides."""
    g = np.linspace(-1.2, 1.2, 41)
    grid = [(a, b) for a in g for b in g]
    near = [(a, a - s * d) for a in (-0.6, 0.0, 0.3, 0.9) for d in (1e-9, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2) for s in (1, -1)]
    paper, robust = _verdicts(lib, np.array(grid + near))
    assert paper == robust
    singular = [pt for pt, rc in zip(grid + near, paper) if rc == E_SINGULAR]
    assert len(singular) >= 40 and all(abs(a - b) < 0.1 for a, b in singular)  # the line, nothing else
    # the review's case: phi2 > 0 at 1e-9 from the line
    assert _verdicts(lib, np.array([(0.5 + 1e-9, 0.5)]))[1] == [E_SINGULAR]


def test_singular_test_matrix_is_the_paper_laws_A_up_to_row_factors(kernels) -> None:
    """robust_springs hands the singular test A without its rows' constant factors: at random states
    its rows times 2/(B M) and 2/B are the outputs kernel's A (the paper law's), so the row-scaled
    |det| test sees the same matrix."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(-1.0, 1.0)
        ph1, ph2 = rng.uniform(0.05, 1.0), -rng.uniform(0.05, 1.0)
        x = np.array([q + ph1, q + ph2, q, *rng.uniform(-2.0, 2.0, 3)])
        a_rows = np.array(kernels["robust_springs"](P.as_tuple(), x, (ph1, ph2))[3]).ravel()
        A = np.array(kernels["outputs"](P.as_tuple(), x)[2]).ravel()  # row-major (vsa2_outputs)
        factors = np.repeat([2 / (P.B * P.M), 2 / P.B], 2)
        np.testing.assert_allclose(a_rows * factors, A, rtol=1e-13)
