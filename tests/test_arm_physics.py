"""Physics of the generated arm code against expectations that do not use the derivation:
closed-form 2-link dynamics (vsa2gen.arm.plant), numpy forward kinematics, finite
differences, energy balance, the 1-dof library for N = 1."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vsa2gen import render as core
from vsa2gen import compiled, params
from vsa2gen.arm import derive, description, library, plant, render


@pytest.fixture(scope="module")
def arm2() -> description.Arm:
    return description.load(render.arm_file("arm2"))


@pytest.fixture(scope="module")
def arm3() -> description.Arm:
    return description.load(render.arm_file("arm3"))


@pytest.fixture(scope="module")
def lib2(arm2: description.Arm) -> library.ArmLibrary:
    return library.load(arm2, "f64")


def variant(arm: description.Arm) -> description.Arm:
    """arm2 with an off-axis centre of mass on both links and motor friction, so that no term
    of the general planar formulas is zero."""
    links = tuple(description.Link(a=l.a, m=l.m, com=(l.com[0], 0.01 * (j + 1)), inertia=l.inertia,
                                   vsa=description.Vsa(l.vsa.r_over_l, l.vsa.k1, l.vsa.k2, l.vsa.B, 0.3, l.vsa.Dq))
                  for j, l in enumerate(arm.links))
    return arm.replace(links=links, gravity=(9.81, 1.5))


# ---- numpy forward kinematics of a DH arm, independent of dynamics.py ----

def _rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _rot_x(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def dh_bodies(arm: description.Arm, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(R, p_com) of every link body, standard DH, body frame = T_{j-1} Rz(q_j + off_j) Tz(d_j)."""
    R, o, out = np.eye(3), np.zeros(3), []
    for j, l in enumerate(arm.links):
        R = R @ _rot_z(q[j] + l.theta_offset)
        o = o + R[:, 2] * l.d
        com = np.array([*l.com, 0.0][:3])
        out.append((R.copy(), o + R @ com))
        o = o + R[:, 0] * l.a
        R = R @ _rot_x(l.alpha)
    return out


def inertia_tensor(l: description.Link) -> np.ndarray:
    if len(l.inertia) == 1:
        return np.diag([0.0, 0.0, l.inertia[0]])
    ixx, iyy, izz, ixy, ixz, iyz = l.inertia
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def fk_energy(arm: description.Arm, q: np.ndarray, dq: np.ndarray, h: float = 1e-6) -> tuple[float, float]:
    """Kinetic energy from central differences of the kinematics along dq, and U = -sum m g.p."""
    grav = np.array([*arm.gravity, 0.0][:3])
    plus, minus, now = dh_bodies(arm, q + h * dq), dh_bodies(arm, q - h * dq), dh_bodies(arm, q)
    kin = pot = 0.0
    for l, (Rp, pp), (Rm, pm), (R, p) in zip(arm.links, plus, minus, now):
        v = (pp - pm) / (2 * h)
        W = (Rp - Rm) / (2 * h) @ R.T  # skew(omega)
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        kin += 0.5 * l.m * v @ v + 0.5 * w @ R @ inertia_tensor(l) @ R.T @ w
        pot -= l.m * grav @ p
    return kin, pot


def rigid_fn(arm: description.Arm):
    """The derivation's M, C, g as a numpy function of (q, dq) (CasADi, no compilation)."""
    k = next(k for k in derive.kernels(arm) if k.name == "rigid").function
    pv, n = np.array(description.param_values(arm)), arm.n

    def f(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.concatenate([np.zeros(2 * n), q, np.zeros(2 * n), dq])
        M, C, g = (np.array(v).ravel() for v in k(pv, x))
        return M.reshape(n, n), C.reshape(n, n), g
    return f


def c_rigid_fn(lib: library.ArmLibrary, p: object):
    n = lib.n

    def f(q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return lib.rigid(p, np.concatenate([np.zeros(2 * n), q, np.zeros(2 * n), dq]))
    return f


# ---- rigid body ----

def test_rigid_matches_closed_form_two_link(lib2: library.ArmLibrary, arm2: description.Arm) -> None:
    rng = np.random.default_rng(3)
    for arm in (arm2, variant(arm2)):
        pl = plant.Planar2(arm)
        for _ in range(50):
            q, dq = rng.uniform(-np.pi, np.pi, 2), rng.normal(0, 3, 2)
            M, C, g = c_rigid_fn(lib2, arm)(q, dq)
            np.testing.assert_allclose(M, pl.mass_matrix(q), rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose(C @ dq, pl.coriolis(q, dq), rtol=1e-12, atol=1e-13)
            np.testing.assert_allclose(g, pl.gravity(q), rtol=1e-12, atol=1e-12)
            # the plant's scalar xdot uses the same formulas as its array functions
            x = np.concatenate([q + 0.9, q - 0.8, q, rng.normal(0, 1, 4), dq])
            tau, tK = rng.normal(0, 100, 4), rng.normal(0, 5, 2)
            T1, T2 = (plant.spring_T(x[i:i + 2] - q, 1.75, 500.0) for i in (0, 2))
            rhs = 2 * (T1 + T2) + tK - pl.coriolis(q, dq) - np.array([l.vsa.Dq for l in arm.links]) * dq - pl.gravity(q)
            np.testing.assert_allclose(pl.xdot(x, tau, tK)[10:], np.linalg.solve(pl.mass_matrix(q), rhs), rtol=1e-11)


@pytest.mark.parametrize("which", ["arm2-variant-C", "arm3-casadi"])
def test_dM_minus_2C_is_skew_symmetric(which: str, lib2: library.ArmLibrary, arm2, arm3) -> None:
    f = c_rigid_fn(lib2, variant(arm2)) if which.startswith("arm2") else rigid_fn(arm3)
    n = 2 if which.startswith("arm2") else 3
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(30):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.normal(0, 3, n)
        M, C, _ = f(q, dq)
        Mdot = (f(q + h * dq, dq)[0] - f(q - h * dq, dq)[0]) / (2 * h)
        N_ = Mdot - 2 * C
        scale = np.abs(Mdot).max() + np.abs(C).max()
        assert np.abs(N_ + N_.T).max() <= 1e-7 * scale
        assert np.abs(Mdot - C - C.T).max() <= 1e-7 * scale
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_dh_kinetic_and_potential_energy_match_kinematics(arm3: description.Arm) -> None:
    f = rigid_fn(arm3)
    rng = np.random.default_rng(6)
    for _ in range(20):
        q, dq = rng.uniform(-np.pi, np.pi, 3), rng.normal(0, 3, 3)
        M, _, g = f(q, dq)
        kin, _ = fk_energy(arm3, q, dq)
        assert abs(0.5 * dq @ M @ dq - kin) <= 1e-8 * kin
        # g = dU/dq by central differences of the kinematic potential
        h = 1e-6
        g_fd = [(fk_energy(arm3, q + h * e, dq)[1] - fk_energy(arm3, q - h * e, dq)[1]) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose(g, g_fd, rtol=1e-7, atol=1e-7 * np.abs(g).max())


@pytest.mark.parametrize("which", ["arm2-C", "arm3-casadi"])
def test_energy_of_unforced_undamped_rigid_arm_is_conserved(which: str, lib2, arm2, arm3) -> None:
    arm = variant(arm2) if which.startswith("arm2") else arm3
    f = c_rigid_fn(lib2, arm) if which.startswith("arm2") else rigid_fn(arm)
    n = arm.n

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        q, dq = s[:n], s[n:]
        M, C, g = f(q, dq)
        return np.concatenate([dq, np.linalg.solve(M, -C @ dq - g)])

    def energy(s: np.ndarray) -> float:
        kin, pot = fk_energy(arm, s[:n], s[n:])
        return kin + pot

    s0 = np.concatenate([np.linspace(0.5, 1.5, n), np.linspace(2.0, -1.0, n)])
    sol = solve_ivp(rhs, (0.0, 1.0), s0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=np.linspace(0, 1, 41))
    assert sol.success
    E = np.array([energy(s) for s in sol.y.T])
    swing = np.ptp([fk_energy(arm, s[:n], s[n:])[0] for s in sol.y.T])
    assert swing > 1.0, "the trajectory must exchange kinetic and potential energy"
    assert np.ptp(E) <= 1e-7 * swing


def test_energy_of_unforced_vsa_arm_is_conserved(lib2: library.ArmLibrary, arm2: description.Arm) -> None:
    """Full model (19) with D = Dq = 0 and tau = 0: ddq from the generated outputs (y block 2),
    energy (motors, links, gravity, springs) from the independent plant. Springs differ per
    side and per joint (k1, k2 of each joint's VSA)."""
    ks = ((450.0, 560.0), (520.0, 480.0))
    links = tuple(description.Link(a=l.a, m=l.m, com=l.com, inertia=l.inertia,
                                   vsa=description.Vsa(l.vsa.r_over_l, *kj, l.vsa.B, 0.0, 0.0))
                  for l, kj in zip(arm2.links, ks))
    arm = arm2.replace(links=links)
    p, pl = lib2.arm_params(arm), plant.Planar2(arm)
    rl, B = 1.75, 7.3
    k1, k2 = np.array([k[0] for k in ks]), np.array([k[1] for k in ks])

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        y = lib2.arm_outputs(p, x)[0]
        th1, th2, q = x[0:2], x[2:4], x[4:6]
        ddth = [-2 * plant.spring_T(th - q, rl, k) / B for th, k in ((th1, k1), (th2, k2))]
        return np.concatenate([x[6:12], *ddth, y[4:6]])

    x0 = np.array([0.9, 0.8, -0.8, -0.9, 0.3, -0.2, 0, 0, 0, 0, 1.0, -2.0])
    sol = solve_ivp(rhs, (0.0, 0.5), x0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=np.linspace(0, 0.5, 26))
    assert sol.success
    E = np.array([pl.energy(x) for x in sol.y.T])
    kin = np.array([0.5 * x[10:12] @ pl.mass_matrix(x[4:6]) @ x[10:12] for x in sol.y.T])
    assert np.ptp(kin) > 1.0
    assert np.ptp(E) <= 1e-8 * np.abs(E).max()


# ---- output derivatives ----

def test_output_derivatives_match_finite_differences(lib2: library.ArmLibrary, arm2: description.Arm) -> None:
    """Along a trajectory of the independent plant under smooth torques, the generated
    y = (q, dq, ddq, d3q, sigma, dsigma) and (d4q, ddsigma) = b + A tau equal the time
    derivatives of the simulated motion (central differences of the lower derivatives)."""
    arm = variant(arm2)
    p, pl = lib2.arm_params(arm), plant.Planar2(arm)
    q0 = np.array([0.2, -0.3])
    x0 = np.concatenate([q0 + 0.9, q0 - 0.9, q0, np.zeros(6)])
    tau0 = np.concatenate([2 * plant.spring_T(x0[0:2] - x0[4:6], 1.75, 500.0),
                           2 * plant.spring_T(x0[2:4] - x0[4:6], 1.75, 500.0)])

    def tau(t: float) -> np.ndarray:
        return tau0 + np.array([30 * np.sin(3 * t), -20 * np.cos(2 * t) + 20, 25 * np.sin(4 * t + 1), 10 * np.sin(t)])

    sol = solve_ivp(lambda t, x: pl.xdot(x, tau(t), np.zeros(2)), (0.0, 1.0), x0, method="DOP853",
                    rtol=1e-13, atol=1e-13, dense_output=True)
    assert sol.success
    h = 2e-5
    pairs: dict[str, list] = {}
    for t in np.linspace(0.1, 0.9, 9):
        ys = [lib2.arm_outputs(p, sol.sol(t + s * h)) for s in (-1, 0, 1)]
        (ym, _, _, _), (y, b, A, _), (yp, _, _, _) = ys
        fd = lambda k: (yp[2 * k:2 * k + 2] - ym[2 * k:2 * k + 2]) / (2 * h)  # noqa: E731
        top = b + A @ tau(t)
        np.testing.assert_allclose(y[4:6], pl.xdot(sol.sol(t), tau(t), np.zeros(2))[10:12], rtol=1e-10)
        for got, want, what in ((y[2:4], fd(0), "dq"), (y[4:6], fd(1), "ddq"), (y[6:8], fd(2), "d3q"),
                                (top[0:2], fd(3), "d4q"), (y[10:12], fd(4), "dsigma"), (top[2:4], fd(5), "ddsigma")):
            pairs.setdefault(what, []).append((got, want))
    # Error relative to the quantity's size along the trajectory. Measured worst: 3.2e-6 (d4q)
    # (truncation h^2 and the dense output's interpolation error); a wrong term is O(1).
    for what, gw in pairs.items():
        got, want = (np.array([g for g, _ in gw]), np.array([w for _, w in gw]))
        err = np.abs(got - want).max() / np.abs(got).max()
        assert err < 1e-5, f"{what}: relative error {err:.2e}"
    assert len(pairs) == 6 and all(len(v) == 9 for v in pairs.values())


def test_det_matches_numpy_and_closed_form(lib2: library.ArmLibrary, arm2: description.Arm) -> None:
    one = compiled.load("f64")
    pl = plant.Planar2(arm2)
    rng = np.random.default_rng(8)
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, 2)
        ph1, ph2 = rng.uniform(0.1, 1.0, 2), -rng.uniform(0.1, 1.0, 2)
        x = np.concatenate([q + ph1, q + ph2, q, rng.normal(0, 2, 6)])
        _, _, A, det = lib2.arm_outputs(arm2, x)
        s1 = [one.spring(params.PAPER, 1, v) for v in ph1]
        s2 = [one.spring(params.PAPER, 2, v) for v in ph2]
        closed = np.prod([4 * (a[2] * b[3] - b[2] * a[3]) / 7.3 ** 2 for a, b in zip(s1, s2)])
        closed /= np.linalg.det(pl.mass_matrix(q))
        np.testing.assert_allclose(det, np.linalg.det(A), rtol=1e-9)
        np.testing.assert_allclose(det, closed, rtol=1e-12)


# ---- the 1-dof special case ----

@pytest.fixture(scope="module")
def one_link(tmp_path_factory: pytest.TempPathFactory) -> tuple[library.ArmLibrary, description.Arm]:
    """N = 1 arm equal to the 1-dof preset: a rod of m = 30 g with the centre of mass at
    d = 0.05 m and Izz = M - m d^2 about it (M = 0.1 kg m mm about the joint), gravity
    mgd / (m d) = 9.81 along +x, the paper's VSA-II."""
    P = params.PAPER
    m, d = 30.0, 0.05
    arm = description.Arm(
        name="one", kind="planar", gravity=(P.mgd / (m * d), 0.0),
        links=(description.Link(a=0.1, m=m, com=(d, 0.0), inertia=(P.M - m * d * d,),
                                vsa=description.Vsa(P.r_over_l, P.k1, P.k2, P.B, 0.4, P.Dq)),))
    out = tmp_path_factory.mktemp("one")
    core.write(render.render(arm), out)
    return library.load(arm, "f64", out), arm


def test_one_link_arm_reproduces_the_one_dof_code(one_link) -> None:
    lib1, arm = one_link
    one = compiled.load("f64")
    P = params.PAPER.replace(D=0.4)
    rng = np.random.default_rng(9)
    kq, ks, kr = [1.6e5, 3.2e4, 2400.0, 80.0], [900.0, 60.0], [2.2e5, 1.5e4, 220.0]
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi)
        x = np.array([q + rng.uniform(0.1, 1.1), q - rng.uniform(0.1, 1.1), q, *rng.normal(0, 2, 3)])
        y, b, A, _ = lib1.arm_outputs(arm, x)
        y1, b1, A1 = one.outputs(P, x)
        for got, want in ((y, y1), (b, b1), (A, A1)):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
        qd, sd = rng.normal(0, 1, 5), [2000.0, *rng.normal(0, 10, 2)]
        np.testing.assert_allclose(lib1.arm_track(arm, kq, ks, x, qd, sd), one.track(P, kq, ks, x, qd, sd), rtol=1e-11)
        r = rng.normal(0, 5)
        np.testing.assert_allclose(lib1.arm_react(arm, kr, [2e3], ks, x, [r], sd),
                                   one.react(P, kr, 2e3, ks, x, r, sd), rtol=1e-11)
    x0 = np.array([0.9, -0.9, 0.1, 0, 0, 0])
    oa, o1 = lib1.arm_observer(arm, [300.0], 1e-3, x0), one.observer(P, 300.0, 1e-3, x0)
    for _ in range(50):
        x, tau = x0 + rng.normal(0, 0.01, 6), rng.normal(0, 50, 2)
        np.testing.assert_allclose(oa.step(x, tau)[0], o1.step(x, tau), rtol=1e-11, atol=1e-9)


# ---- vector residual ----

def test_residual_vector_filters_the_external_torque(lib2: library.ArmLibrary, arm2: description.Arm) -> None:
    """Plant with constant motor torques and a step of external joint torque tau_K at t0:
    r_k follows tau_K (1 - alpha^k) per joint, as (22) discretised, and is ~0 before."""
    arm = variant(arm2)
    p, pl = lib2.arm_params(arm), plant.Planar2(arm)
    dt, kI, t0 = 1e-3, np.array([100.0, 150.0]), 0.1
    tau_K = np.array([4.0, -3.0])
    q0 = np.array([0.2, -0.3])
    x = np.concatenate([q0 + 0.9, q0 - 0.9, q0, np.zeros(4), [0.5, -0.5]])
    tau = np.array([330.0, 280.0, -230.0, -280.0])  # about 2 T(0.9) (the preload), unbalanced at joint 1
    obs = lib2.arm_observer(p, kI, dt, x)
    alpha = np.exp(-kI * dt)
    worst_before, worst_after = 0.0, 0.0
    for k in range(1, 301):
        t = (k - 1) * dt
        ext = tau_K if t >= t0 - 1e-12 else np.zeros(2)
        sol = solve_ivp(lambda _t, s: pl.xdot(s, tau, ext), (t, t + dt), x, method="DOP853", rtol=1e-11, atol=1e-11)
        x = sol.y[:, -1]
        r = obs.step(x, tau)
        if t < t0 - 1e-12:
            worst_before = max(worst_before, np.abs(r).max())
        else:
            k0 = round(t0 / dt)
            want = tau_K * (1 - alpha ** (k - k0))
            worst_after = max(worst_after, np.abs(r - want).max())
    assert np.abs(x[4:6] - q0).max() > 0.05  # the arm moved
    print(f"residual: worst |r| before {worst_before:.2e}, worst |r - filtered tau_K| after {worst_after:.2e}")
    assert worst_before < 0.02, worst_before
    assert worst_after < 0.02 * np.abs(tau_K).max(), worst_after
