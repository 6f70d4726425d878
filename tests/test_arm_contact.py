"""The arm robust law's stiffness-preserving contact limit (docs/arm.md, "Robust law"): one joint of
arm2 (the closed-form plant vsa2gen/arm/plant.py) or of the 3-joint arm3 (Pinocchio's forward dynamics,
its own implementation of the rigid body, with the VSA-II motors and springs) presses against a stiff
joint-space obstacle, the runtime at its defaults with the reaction off, until at rest. Expected: that
joint's device stiffness, from the plant's deflections through the independent springs of
tests/independent_plant.py, stays within 2 % of sigma_d, and its joint torque reaches 95 % of the
largest the band reaches at sigma_d (a search of the band's level curve with the same independent
springs), or, with tau_contact_max, lies in [0.9, 1.05] times the bound."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import independent_plant as ip
from vsa2gen import compiled
from vsa2gen import render as core
from vsa2gen.arm import collision, description, library, plant, render, runtime
from vsa2gen.sim.plant import Spring

DT = 1e-3
Q_OBS = 0.3        # the obstacle on the pressing joint [rad], from a start at q = 0
Q_PRESS = 0.9      # that joint's goal: 0.6 rad past the obstacle; the other joints go to Q_OBS
T_END = 2.5


def band_max_torque(rl: float, k1: float, k2: float, lo: float, hi: float, sigma: float) -> float:
    """The largest joint torque 2 (T1 + T2) over the band lo <= phi1 <= hi, -hi <= phi2 <= -lo on the
    level curve 2 (sigma1 + sigma2) = sigma: the curve sampled along phi1 (phi2 solved, 801 points)
    and its ends on the edges phi2 = -lo, -hi (phi1 solved), by the independent springs."""
    T = lambda p, k: float(ip.spring(p, rl, k)[1])
    S = lambda p, k: float(ip.spring(p, rl, k)[2])

    def solve(f, a: float, b: float) -> float | None:
        fa, fb = f(a), f(b)
        return None if fa * fb > 0 else brentq(f, a, b, xtol=1e-15)

    points = []
    for p1 in np.linspace(lo, hi, 801):
        p2 = solve(lambda p: S(p, k2) - (sigma / 2 - S(p1, k1)), -hi, -lo)
        points += [(p1, p2)] if p2 is not None else []
    for p2 in (-lo, -hi):
        p1 = solve(lambda p: S(p, k1) - (sigma / 2 - S(p2, k2)), lo, hi)
        points += [(p1, p2)] if p1 is not None else []
    return max(2 * (T(a, k1) + T(b, k2)) for a, b in points)


def _device(arm: description.Arm, x: np.ndarray, j: int) -> tuple[float, float]:
    """(tau_J, sigma) of joint j at the plant state x, by the independent springs."""
    n, v = arm.n, arm.links[j].vsa
    q = x[2 * n + j]
    s1, s2 = ip.spring(x[j] - q, v.r_over_l, v.k1), ip.spring(x[n + j] - q, v.r_over_l, v.k2)
    return float(2 * (s1[1] + s2[1])), float(2 * (s1[2] + s2[2]))


def _arm2_plant(arm: description.Arm):
    pl = plant.Planar2(arm)
    return (lambda x, tau, tK: pl.xdot(x, tau, tK)), np.zeros(arm.n), 5


def _arm3_plant(arm: description.Arm):
    """Pinocchio's articulated-body forward dynamics (pin.aba) of arm3 built from its DH description,
    the motors B ddtheta + D dtheta + 2 T = tau, the springs of the reference plant (vsa2gen/sim/plant.py)."""
    pin = pytest.importorskip("pinocchio")
    from test_arm_urdf import pin_model_of
    model = pin_model_of(arm)
    data = model.createData()
    n = arm.n
    springs = [Spring(l.vsa.r_over_l) for l in arm.links]
    k = [(l.vsa.k1, l.vsa.k2) for l in arm.links]
    B, D, Dq = (np.array([getattr(l.vsa, f) for l in arm.links]) for f in ("B", "D", "Dq"))

    def xdot(s: np.ndarray, tau: np.ndarray, tK: np.ndarray) -> np.ndarray:
        q, dq = s[2 * n:3 * n], s[5 * n:]
        T1 = np.array([springs[j].terms(s[j] - q[j], k[j][0])[1] for j in range(n)])
        T2 = np.array([springs[j].terms(s[n + j] - q[j], k[j][1])[1] for j in range(n)])
        ddq = pin.aba(model, data, q, dq, 2 * (T1 + T2) - Dq * dq + tK)
        return np.concatenate([s[3 * n:5 * n], dq, (tau[:n] - D * s[3 * n:4 * n] - 2 * T1) / B,
                               (tau[n:] - D * s[4 * n:5 * n] - 2 * T2) / B, ddq])

    g = pin.computeGeneralizedGravity(model, data, np.zeros(n)).copy()
    return xdot, g, 2


_LIBS: dict[tuple[str, str], runtime.ArmRuntimeLib] = {}


def _runtime_lib(name: str, precision: str, tmp_path_factory: pytest.TempPathFactory) -> runtime.ArmRuntimeLib:
    """arm2 from generated/; arm3 rendered robust-only and built at -O0 (fast to compile)."""
    if (name, precision) not in _LIBS:
        if name == "arm2":
            _LIBS[name, precision] = runtime.load_runtime("arm2", precision)
        else:
            arm = description.load(render.arm_file(name))
            out = tmp_path_factory.mktemp(name)
            core.write(render.render(arm, laws=("robust",)), out)
            _LIBS[name, precision] = runtime.ArmRuntimeLib(library.load(arm, precision, out, opt="-O0"))
    return _LIBS[name, precision]


def _press(rl: runtime.ArmRuntimeLib, j: int, K: float, tcmax: float = 0.0):
    """Every joint moves from rest at q = 0 (matched: deflections holding gravity at sigma_d) over 0.8 s
    from 0.2 s, joint j to Q_PRESS through the obstacle tau_K,j = -K (q_j - Q_OBS) for q_j > Q_OBS
    (no damping), the others to Q_OBS; runtime defaults, reaction off. Returns the last state, the
    telemetry and the configuration."""
    arm, n = rl.arm, rl.n
    xdot, g, sub = (_arm2_plant if arm.name == "arm2" else _arm3_plant)(arm)
    cfg = rl.default_config(DT).replace(
        reaction_enabled=0, move_start=0.2, move_duration=0.8,
        q_move=tuple(Q_PRESS if i == j else Q_OBS for i in range(n)),
        tau_contact_max=tuple(tcmax if i == j else 0.0 for i in range(n)))
    x = collision.matched_start(compiled.load("f64"), arm, np.zeros(n), g, cfg.sigma_d[0])
    rt = rl.runtime(cfg, x)

    def f(s: np.ndarray, tau: np.ndarray) -> np.ndarray:
        tK = np.zeros(n)
        tK[j] = -K * max(s[2 * n + j] - Q_OBS, 0.0)
        return xdot(s, tau, tK)

    for _ in range(round(T_END / DT)):
        tau = rt.step(x).astype(float)
        for _ in range(sub):
            x = ip.rk4(lambda s, tau=tau: f(s, tau), x, DT / sub)
    return x, rt.telemetry(), cfg


def _check(rl: runtime.ArmRuntimeLib, j: int, K: float, tcmax: float = 0.0) -> tuple[float, float]:
    arm, n = rl.arm, rl.n
    x, tel, cfg = _press(rl, j, K, tcmax)
    assert tel["fault_rc"] == 0 and tel["limited"] >> j & 1, tel
    assert np.abs(x[5 * n:]).max() < 1e-2, x[5 * n:]                    # at rest
    assert K * (x[2 * n + j] - Q_OBS) > 0.5 * (tcmax or 100.0)          # pressing the obstacle
    tau_J, sigma = _device(arm, x, j)
    err = abs(sigma / cfg.sigma_d[j] - 1)
    assert err <= 0.02, (sigma, cfg.sigma_d[j])
    v = arm.links[j].vsa
    if tcmax:
        ratio = tau_J / tcmax
        assert 0.9 <= ratio <= 1.05, (tau_J, tcmax)
    else:
        ratio = tau_J / band_max_torque(v.r_over_l, v.k1, v.k2, cfg.phi_lim[j], cfg.phi_lim[n + j], cfg.sigma_d[j])
        assert ratio >= 0.95, ratio
    return err, ratio


def test_band_max_torque_against_an_optimizer() -> None:
    """The expectation's own check: scipy's SLSQP maximising tau_J over the band with sigma = sigma_d as
    an equality constraint, from a 5 x 5 grid of starts, finds the same largest torque (1e-6 relative),
    and no point of a 401^2 grid of the band within 0.5 % of sigma_d exceeds it by more than that
    window allows (1 %)."""
    from scipy.optimize import minimize
    rl, k, lo, hi, sigma = 1.75, 500.0, 0.05, 1.05, 1702.96
    best = band_max_torque(rl, k, k, lo, hi, sigma)
    y = lambda p: 2 * (ip.spring(p[0], rl, k)[1:3] + ip.spring(p[1], rl, k)[1:3])
    found = -np.inf
    for a in np.linspace(lo, hi, 5):
        for b in np.linspace(-hi, -lo, 5):
            r = minimize(lambda p: -y(p)[0] / 100, (a, b), method="SLSQP", bounds=((lo, hi), (-hi, -lo)),
                         constraints=({"type": "eq", "fun": lambda p: y(p)[1] / sigma - 1},),
                         options={"ftol": 1e-14, "maxiter": 200})
            if r.success and abs(y(r.x)[1] / sigma - 1) < 1e-9:
                found = max(found, float(y(r.x)[0]))
    assert found == pytest.approx(best, rel=1e-6), (found, best)
    p1, p2 = np.meshgrid(np.linspace(lo, hi, 401), -np.linspace(lo, hi, 401))
    s1, s2 = ip.spring(p1, rl, k), ip.spring(p2, rl, k)
    near = np.abs(2 * (s1[2] + s2[2]) / sigma - 1) < 5e-3
    assert float((2 * (s1[1] + s2[1]))[near].max()) <= 1.01 * best


@pytest.mark.parametrize("joint, K", [(1, 1e3), (1, 1e4), (1, 1e5), (0, 1e3)])
def test_arm2_presses_at_sigma_d_with_the_bands_torque(joint: int, K: float,
                                                       tmp_path_factory: pytest.TempPathFactory) -> None:
    """arm2 (printed Dq = 100), joint 2 against K = 1e3, 1e4, 1e5 N mm/rad, joint 1 against 1e3 (the
    softest: the farthest from its reference): |sigma/sigma_d - 1| <= 2 %, tau_J >= 95 % of the band's
    largest at sigma_d (measured values in docs/arm.md). The contact tests take about 20 s together:
    the acceptance's matrix, 2.5 s of closed loop each."""
    _check(_runtime_lib("arm2", "f64", tmp_path_factory), joint, K)


@pytest.mark.parametrize("K", [1e3, 1e4, 1e5])
def test_arm3_presses_at_sigma_d_with_the_bands_torque(K: float, tmp_path_factory: pytest.TempPathFactory) -> None:
    """arm3 (3 DH joints, Dq = 10), its last joint against K = 1e3, 1e4, 1e5 N mm/rad on Pinocchio's
    dynamics with gravity: the same bounds."""
    _check(_runtime_lib("arm3", "f64", tmp_path_factory), 2, K)


@pytest.mark.parametrize("name, joint, precision", [("arm2", 1, "f64"), ("arm2", 0, "f32"), ("arm3", 0, "f64")])
def test_tau_contact_max_bounds_the_joint_torque(name: str, joint: int, precision: str,
                                                 tmp_path_factory: pytest.TempPathFactory) -> None:
    """tau_contact_max = 150 N mm at the pressing joint (K = 1e4; arm3: its vertical axis): tau_J in
    [0.9, 1.05] x 150, sigma within 2 % of sigma_d."""
    _check(_runtime_lib(name, precision, tmp_path_factory), joint, 1e4, tcmax=150.0)


def test_tau_contact_max_is_checked(tmp_path_factory: pytest.TempPathFactory) -> None:
    """A negative bound is refused, naming the field; 0 (the default) is the band's limit."""
    rl = _runtime_lib("arm2", "f64", tmp_path_factory)
    cfg = rl.default_config(DT)
    assert cfg.tau_contact_max == (0.0, 0.0)
    x = collision.matched_start(compiled.load("f64"), rl.arm, np.zeros(2), np.zeros(2), cfg.sigma_d[0])
    with pytest.raises(ValueError, match="arm runtime config field tau_contact_max=.* >= 0"):
        rl.runtime(cfg.replace(tau_contact_max=(-1.0, 0.0)), x)
