"""The arms' robust law (vsa2_<arm>_robust, docs/arm.md): its inverse dynamics against Pinocchio
(rnea, and computeRNEADerivatives for the first time derivative) and finite differences, the C against
its CasADi reference in both precisions, a one-link arm against the 1-dof vsa2_robust, error codes,
and free-motion tracking of arm2 with the printed Dq = 100 on the independent plant."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import independent_plant as ip
from vsa2gen import compiled, params
from vsa2gen import render as core
from vsa2gen.arm import derive, description, library, plant, render, urdf
from vsa2gen.gains import ROBUST_MOTOR_POLES, motor_gains
from vsa2gen.paths import repo_root

ARMS = (repo_root() or Path(__file__).resolve().parents[1]) / "arms"
KM = motor_gains(ROBUST_MOTOR_POLES)
LIM = (0.05, 1.05)
RTOL = 1e-9


def _rel(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(got) - want)) / max(np.max(np.abs(want)), 1e-300))


def _arm(name: str) -> description.Arm:
    if name == "ur5":
        return urdf.load(ARMS / "ur5.urdf")
    if name == "wrist3":
        return urdf.load(ARMS / "wrist3.urdf", ARMS / "wrist3_vsa.toml")
    return description.load(render.arm_file(name))


_LIBS: dict[str, library.ArmLibrary] = {}


def _lib(name: str, tmp_path_factory: pytest.TempPathFactory) -> library.ArmLibrary:
    """arm2 from generated/; the others rendered robust-only and built at -O0 (fast to compile)."""
    if name not in _LIBS:
        arm = _arm(name)
        if name == "arm2":
            _LIBS[name] = library.load(arm, "f64")
        else:
            out = tmp_path_factory.mktemp(name)
            core.write(render.render(arm, laws=("robust",)), out)
            _LIBS[name] = library.load(arm, "f64", out, opt="-O0")
    return _LIBS[name]


def _trajectory(n: int, seed: int):
    """A smooth reference with closed-form derivatives: q_d,j(t) = c_j + a_j sin(w_j t + p_j)."""
    rng = np.random.default_rng(seed)
    c, a = rng.uniform(-2, 2, n), rng.uniform(0.3, 1.5, n)
    w, ph = rng.uniform(1, 4, n), rng.uniform(0, 2 * np.pi, n)

    def qd(t: float, order: int = 5) -> np.ndarray:
        out = [c + a * np.sin(w * t + ph)]
        for k in range(1, order):
            out.append(a * w ** k * np.sin(w * t + ph + k * np.pi / 2))
        return np.concatenate(out)
    return qd


def _state(arm: description.Arm, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A state near the reference at a symmetric preload, and phi0 (its deflections)."""
    n = arm.n
    q = qd[:n] + 0.01
    ph = np.full(n, 0.5)
    return np.concatenate([q + ph, q - ph, q, np.zeros(3 * n)]), np.concatenate([ph, -ph])


def _ff(lib: library.ArmLibrary, qd: np.ndarray) -> np.ndarray:
    n = lib.n
    x, phi0 = _state(lib.arm, qd)
    sd = np.concatenate([np.full(n, 3000.0), np.zeros(2 * n)])
    return lib.arm_robust_aux(lib.default_params(), KM, LIM, x, qd, sd, 0, phi0)[2]


def _pin_model(name: str, arm: description.Arm):
    pin = pytest.importorskip("pinocchio")
    if name in ("ur5", "wrist3"):
        text = (ARMS / f"{name}.urdf").read_text()
        # ur5.urdf prints pi/2 as 1.570796325; the reader takes it as pi/2 (urdf.QUARTER_TURN_TOL),
        # so Pinocchio reads the same file with the exact quarter turn.
        model = pin.buildModelFromXML(text.replace("1.570796325", repr(math.pi / 2)))
        model.gravity.linear = np.array(urdf.DEFAULT_GRAVITY if name == "ur5" else (0.0, 0.0, -9.81))
        return model, urdf.MASS_SCALE
    from test_arm_urdf import pin_model_of
    return pin_model_of(arm), 1.0


@pytest.mark.parametrize("name", ["arm2", "arm3", "wrist3", "ur5"])
def test_inverse_dynamics_against_pinocchio(name: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    """tau* of the generated feedforward and vsa2_<arm>_inverse_dynamics against Pinocchio's rnea;
    dtau* against Pinocchio's analytic RNEA derivatives (dtau/dt = dtau/dq dq + dtau/dv ddq + M d3q);
    ddtau* against a 5-point central difference of that (h = 2.5e-4 s). Measured worst over 30
    points of a random smooth path: 5e-15 / 4e-15 / 2e-11 (ur5)."""
    pin = pytest.importorskip("pinocchio")
    arm = _arm(name)
    lib = _lib(name, tmp_path_factory)
    model, scale = _pin_model(name, arm)
    data = model.createData()
    n = arm.n
    Dq = np.array([l.vsa.Dq for l in arm.links])
    path = _trajectory(n, seed=len(name))

    def pin_dtau(t: float) -> np.ndarray:
        q = path(t)
        pin.computeRNEADerivatives(model, data, q[:n], q[n:2 * n], q[2 * n:3 * n])
        M = np.triu(data.M) + np.triu(data.M, 1).T
        return scale * (data.dtau_dq @ q[n:2 * n] + data.dtau_dv @ q[2 * n:3 * n] + M @ q[3 * n:4 * n]) \
            + Dq * q[2 * n:3 * n]

    worst = {"tau": 0.0, "id": 0.0, "dtau": 0.0, "ddtau": 0.0}
    h = 2.5e-4
    for t in np.linspace(0.0, 3.0, 30):
        qd = path(t)
        ff = _ff(lib, qd)
        tau = scale * pin.rnea(model, data, qd[:n], qd[n:2 * n], qd[2 * n:3 * n])
        worst["tau"] = max(worst["tau"], _rel(ff[:n], tau + Dq * qd[n:2 * n]))
        worst["id"] = max(worst["id"], _rel(lib.inverse_dynamics(lib.default_params(), qd[:n], qd[n:2 * n],
                                                                qd[2 * n:3 * n]), tau))
        worst["dtau"] = max(worst["dtau"], _rel(ff[n:2 * n], pin_dtau(t)))
        fd = (pin_dtau(t - 2 * h) - 8 * pin_dtau(t - h) + 8 * pin_dtau(t + h) - pin_dtau(t + 2 * h)) / (12 * h)
        worst["ddtau"] = max(worst["ddtau"], _rel(ff[2 * n:], fd))
    assert max(worst.values()) < RTOL, worst


def test_ur5_quarter_turns_chopped() -> None:
    """rpy = 1.570796325 of the published file becomes exact structure: no rounding noise in
    the description, so no sub-normal float constants in the C (the float build's strict flags)."""
    arm = _arm("ur5")
    assert [l.alpha for l in arm.links] == [math.pi / 2, 0.0, 0.0, math.pi / 2, math.pi / 2, 0.0]
    assert [l.theta_offset for l in arm.links] == [0.0, math.pi, 0.0, math.pi, math.pi, 0.0]
    values = description.param_values(arm)
    assert all(v == 0.0 or abs(v) > 1e-6 for v in values), [v for v in values if 0 < abs(v) < 1e-6]


def _random_inputs(arm: description.Arm, rng: np.random.Generator):
    n = arm.n
    pm = np.array([l.vsa.phi_max for l in arm.links])
    q = rng.uniform(-np.pi, np.pi, n)
    ph1, ph2 = rng.uniform(0.1, 0.8, n) * pm, -rng.uniform(0.1, 0.8, n) * pm
    x = np.concatenate([q + ph1, q + ph2, q, rng.normal(0, 2, 3 * n)])
    qd = np.concatenate([q + rng.normal(0, 0.05, n), rng.normal(0, 1, 4 * n)])
    sd = np.concatenate([rng.uniform(1500, 4000, n), rng.normal(0, 100, 2 * n)])
    tj = rng.normal(0, 5, 3 * n)
    phi0 = np.concatenate([ph1, ph2]) + rng.normal(0, 0.02, 2 * n)
    return x, qd, sd, tj, phi0


def _law(arm: description.Arm, fns: dict, x, qd, sd, tj, phi0, km, lim):
    """The template's contact torque, its limits and the motor PD in numpy over the CasADi kernel (the
    1-dof law's second version per joint, docs/robust.md steps 3-5, with the arm's gain
    g = VSA2_<ARM>_CONTACT_GAIN = 1, docs/arm.md)."""
    n = arm.n
    o = {k: np.array(v, float).ravel() for k, v in fns["robust"].call(
        {"p": description.param_values(arm), "x": x, "qd": qd, "sd": sd, "tj": tj, "phi0": phi0}).items()}
    ph, dph, ddph, comp, dv, ff = o["phi"], o["dphi"], o["ddphi"], o["comp"], o["dv"], o["ff"]
    B = np.array([l.vsa.B for l in arm.links])
    tau, phi, mask = np.zeros(2 * n), np.zeros(2 * n), 0
    for j in range(n):
        lo, hi = lim[j], lim[n + j]
        q = x[2 * n + j]
        c0 = 1.0 * sd[j] * (qd[j] - q)
        # The c that keep each side's line ph + c dv inside its edge of the band.
        ends = [sorted(((a - ph[s]) / dv[s], (b - ph[s]) / dv[s])) for s, (a, b) in ((j, (lo, hi)), (n + j, (-hi, -lo)))]
        blo, bhi = max(e[0] for e in ends), min(e[1] for e in ends)
        c = 0.5 * (blo + bhi) if blo > bhi else min(max(c0, blo), bhi)
        on = c != c0 or blo > bhi
        v, a = (x[5 * n + j], 0.0) if on else (qd[n + j], qd[2 * n + j])
        for i in range(2):
            s = i * n + j
            pc = ph[s] + c * dv[s]
            tau[s] = comp[s] + B[j] * (a + ddph[s] + km[n + j] * (v + dph[s] - x[(3 + i) * n + j])
                                       + km[j] * (q + pc - x[s]))
            phi[s] = min(max(pc, lo), hi) if i == 0 else min(max(pc, -hi), -lo)
        mask |= int(on) << j
    return tau, phi, mask, ff


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_robust_c_matches_casadi(precision: str) -> None:
    """vsa2_arm2_robust_aux against the CasADi law with the contact torque and its band limit in numpy,
    200 random states (the limit free at both joints in 1, active at one in 23, at both in 176).
    Measured worst: f64 4.4e-15, f32 1.2e-6 (torques)."""
    arm = description.load(render.arm_file("arm2"))
    fns = {k.name: k.function for k in derive.kernels(arm)}
    lib = library.load(arm, precision)
    rng = np.random.default_rng(7)
    n = arm.n
    km, lim = np.repeat(KM, n), np.repeat(LIM, n)
    worst, masks = 0.0, set()
    for _ in range(200):
        x, qd, sd, tj, phi0 = _random_inputs(arm, rng)
        if precision == "f32":
            x, qd, sd, tj, phi0 = (np.float32(v).astype(float) for v in (x, qd, sd, tj, phi0))
        tau, phi, ff, mask = lib.arm_robust_aux(lib.default_params(), km, lim, x, qd, sd, tj, phi0)
        want = _law(arm, fns, x, qd, sd, tj, phi0, km, lim)
        worst = max(worst, np.linalg.norm(tau - want[0]) / np.linalg.norm(want[0]))
        np.testing.assert_allclose(phi, want[1], rtol=1e-6 if precision == "f32" else 1e-14)
        assert mask == want[2]
        masks.add(mask)
        t2, p2 = lib.arm_robust(lib.default_params(), km, lim, x, qd, sd, tj, phi0)
        assert np.array_equal(t2, tau) and np.array_equal(p2, phi)
    assert len(masks) >= 3, masks            # free, one joint limited, both limited all seen
    assert worst < (1e-4 if precision == "f32" else 1e-12), worst




def test_contact_direction_keeps_sigma() -> None:
    """The kernel's J at phi0 against the independent springs' closed forms (tests/independent_plant.py:
    J = 2 [[sigma_1, sigma_2], [sigma_1', sigma_2']]) and dv = J^-1 (1, 0): a step along dv changes
    tau_J at constant sigma (to first order, here against central differences of the independent
    springs), the direction of the contact torque."""
    arm = description.load(render.arm_file("arm2"))
    fns = {k.name: k.function for k in derive.kernels(arm)}
    rng = np.random.default_rng(3)
    n, h = arm.n, 1e-5
    for _ in range(20):
        x, qd, sd, tj, phi0 = _random_inputs(arm, rng)
        o = {k: np.array(v, float).ravel() for k, v in fns["robust"].call(
            {"p": description.param_values(arm), "x": x, "qd": qd, "sd": sd, "tj": tj, "phi0": phi0}).items()}
        for j in range(n):
            v = arm.links[j].vsa
            y = lambda p1, p2: 2 * (ip.spring(p1, v.r_over_l, v.k1)[1:3] + ip.spring(p2, v.r_over_l, v.k2)[1:3])
            s1, s2 = ip.spring(phi0[j], v.r_over_l, v.k1), ip.spring(phi0[n + j], v.r_over_l, v.k2)
            J = 2 * np.array([[s1[2], s2[2]], [s1[3], s2[3]]])
            np.testing.assert_allclose(o["J"][4 * j:4 * j + 4], J.ravel(), rtol=1e-12)
            dv = np.array([o["dv"][j], o["dv"][n + j]])
            fd = (y(phi0[j] + h * dv[0], phi0[n + j] + h * dv[1]) - y(phi0[j] - h * dv[0], phi0[n + j] - h * dv[1])) / (2 * h)
            np.testing.assert_allclose(fd, (1.0, 0.0), atol=1e-6)


def test_robust_error_codes() -> None:
    arm = description.load(render.arm_file("arm2"))
    lib = library.load(arm, "f64")
    x, qd, sd, tj, phi0 = _random_inputs(arm, np.random.default_rng(1))
    n, p = arm.n, lib.default_params()
    km, lim = np.repeat(KM, n), np.repeat(LIM, n)

    def rc(**kw) -> int:
        a = dict(km=km, lim=lim, x=x, qd=qd, sd=sd, tj=tj, phi0=phi0)
        a.update(kw)
        out = lib.arm_robust_aux(p, a["km"], a["lim"], a["x"], a["qd"], a["sd"], a["tj"], a["phi0"], check=False)
        if out[0] != 0:
            assert not np.any(out[1][0]) and not np.any(out[1][1]) and not np.any(out[1][2]) and out[1][3] == 0
        return out[0]

    assert rc() == 0
    bad = qd.copy()
    bad[3] = np.nan
    assert rc(qd=bad) == -1
    assert rc(km=np.array([KM[0], -1.0, KM[1], KM[1]])) == -2
    assert rc(lim=np.array([1.2, 0.05, 1.05, 1.05])) == -2          # phi_lo > phi_hi at joint 1
    assert rc(phi0=np.array([4.0, 0.5, -0.5, -0.5])) == -2
    big = x.copy()
    big[0] = big[2 * n] + 3.5                                      # |phi| beyond the stop
    assert rc(x=big) == -2
    sing = phi0.copy()
    sing[n] = sing[0]                                              # phi1 = phi2 at joint 1: J singular
    assert rc(phi0=sing) == -3
    nan_and_range = qd.copy()
    nan_and_range[0] = np.inf
    assert rc(qd=nan_and_range, km=-np.ones(2 * n)) == -1             # NONFINITE wins over RANGE


def test_arm2_free_motion_with_printed_link_friction() -> None:
    """arm2 with the printed Dq = 100 at both joints, robust law at 1 kHz on the independent plant
    (closed-form 2-link dynamics, RK4, 5 steps per sample): a 1.5 s eq. (18)-shaped move of both
    joints (q1 0 -> 60 deg, q2 0 -> 30 deg) tracks within 1e-3 rad. Measured: 1.1e-5 rad."""
    arm = description.load(render.arm_file("arm2"))
    assert [l.vsa.Dq for l in arm.links] == [100.0, 100.0]
    lib = library.load(arm, "f64")
    pl = plant.Planar2(arm)
    n, dt, sub = 2, 1e-3, 5
    amp, T = np.array([math.pi / 3, math.pi / 6]), 1.5
    km, lim = np.repeat(KM, n), np.repeat(LIM, n)

    def ref(t: float) -> np.ndarray:
        u = min(max(t / T, 0.0), 1.0)
        s = [u ** 5 * (126 - 420 * u + 540 * u ** 2 - 315 * u ** 3 + 70 * u ** 4)]   # C4 smoothstep
        ds = 630 * u ** 4 * (1 - u) ** 4 / T if 0 < u < 1 else 0.0
        dds = 2520 * u ** 3 * (1 - u) ** 3 * (1 - 2 * u) / T ** 2 if 0 < u < 1 else 0.0
        d3 = 2520 * u ** 2 * (1 - u) ** 2 * (3 - 14 * u + 14 * u * u) / T ** 3 if 0 < u < 1 else 0.0
        d4 = 15120 * u * (1 - u) * (1 - 2 * u) * (1 - 7 * u + 7 * u * u) / T ** 4 if 0 < u < 1 else 0.0
        return np.concatenate([amp * v for v in (s[0], ds, dds, d3, d4)])

    sd = np.array([2000.0, 2000.0, 0, 0, 0, 0])
    one = compiled.load("f64")
    v = arm.links[0].vsa
    pre = _preload(one, params.Params(r_over_l=v.r_over_l, k1=v.k1, k2=v.k2, B=v.B, D=v.D, Dq=v.Dq), 2000.0)
    x = np.concatenate([np.full(n, pre), np.full(n, -pre), np.zeros(4 * n)])
    phi = x[:2 * n] - np.tile(x[2 * n:3 * n], 2)
    worst = 0.0
    for k in range(int(2.0 / dt)):
        qd = ref(k * dt)
        worst = max(worst, float(np.abs(x[2 * n:3 * n] - qd[:n]).max()))
        tau, phi = lib.arm_robust(lib.default_params(), km, lim, x, qd, sd, 0, phi)
        for _ in range(sub):
            x = ip.rk4(lambda s: pl.xdot(s, tau, np.zeros(n)), x, dt / sub)
    assert worst < 1e-3, worst


def _preload(one: compiled.Library, p1: params.Params, sigma: float) -> float:
    from vsa2gen.arm.scenario import symmetric_preload
    return symmetric_preload(one, p1, sigma)


def test_generate_laws_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--laws picks the laws; the default is robust alone from N = 3 (the UR5) and both below."""
    from vsa2gen import cli
    assert cli.main(["generate", "--urdf", str(ARMS / "ur5.urdf"), "--out", str(tmp_path)]) == 0
    h = (tmp_path / "vsa2_ur5.h").read_text()
    assert "vsa2_ur5_robust_aux(" in h and "vsa2_ur5_inverse_dynamics(" in h and "vsa2_ur5_track(" not in h
    assert cli.main(["generate", "--arm", str(render.arm_file("arm2")), "--out", str(tmp_path),
                     "--laws", "paper"]) == 0
    h = (tmp_path / "vsa2_arm2.h").read_text()
    assert "vsa2_arm2_track(" in h and "vsa2_arm2_robust(" not in h
    capsys.readouterr()
    assert cli.main(["generate", "--arm", str(render.arm_file("arm2")), "--out", str(tmp_path),
                     "--laws", "robust,fast"]) == 2
    assert "laws = robust,fast is invalid: must be one or both of robust, paper" in capsys.readouterr().err
    assert cli.main(["generate", "--laws", "robust"]) == 2
    assert "--laws applies only with --arm FILE or --urdf FILE" in capsys.readouterr().err
    assert derive.default_laws(_arm("arm3")) == ("robust",) and derive.default_laws(_arm("arm2")) == derive.LAWS
