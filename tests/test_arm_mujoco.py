"""MuJoCo in the loop: the MJCF of an arm description against independent dynamics, the spring callback
against the independent plant's springs, MuJoCo against the builtin plant, and the arm-collision scenario
and campaign (short runs; the 200-placement campaigns are `make arm-collision-campaign`)."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import cli
from vsa2gen.arm import collision, description, engines, mjcf, plant, render, urdf

ARMS = Path(__file__).resolve().parent.parent / "arms"


def _mujoco():
    return pytest.importorskip("mujoco", reason="needs the python package mujoco (requirements.txt)")


@pytest.fixture(scope="module")
def arm2() -> description.Arm:
    return description.load(render.arm_file("arm2"))


@pytest.fixture(scope="module")
def ur5() -> description.Arm:
    return urdf.load(ARMS / "ur5.urdf", ARMS / "ur5_vsa.toml")


def _random_state(arm: description.Arm, g: np.random.Generator) -> np.ndarray:
    n = arm.n
    q = g.uniform(-1.5, 1.5, n)
    return np.concatenate([q + g.uniform(0.2, 0.9, n), q - g.uniform(0.2, 0.9, n), q, g.uniform(-2, 2, 3 * n)])


def test_spring_callback_is_the_models_characteristic(arm2) -> None:
    """The callback's generalised forces (vsa2_spring of the generated C) against the four-bar's closed form
    of the one independent implementation (tests/independent_plant.py, SymPy): rotor i of joint j gets
    -2 T(phi_i), link j gets 2 (T1 + T2)."""
    _mujoco()
    from independent_plant import spring

    from vsa2gen.arm.mujoco_plant import MujocoPlant

    mp = MujocoPlant(arm2)
    g = np.random.default_rng(3)
    rl, k = np.array([l.vsa.r_over_l for l in arm2.links]), np.array([l.vsa.k1 for l in arm2.links])
    for _ in range(20):
        x = _random_state(arm2, g)
        mp.set_state(x)
        f = mp.spring_forces(mp.data.qpos)
        T1, T2 = (np.array([spring(x[o + j] - x[4 + j], rl[j], k[j])[1] for j in range(2)]) for o in (0, 2))
        np.testing.assert_allclose(f[2:4], -2 * T1, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f[4:6], -2 * T2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f[0:2], 2 * (T1 + T2), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("which", ["arm2", "ur5"])
def test_mjcf_dynamics_match_independent_references(which, arm2, ur5) -> None:
    """MuJoCo's accelerations of the MJCF, put into independent equations of motion: arm2 into the
    closed-form 2-link plant (plant.Planar2.xdot), the UR5 into Pinocchio's RNEA of the URDF itself
    (its own parser; x 1000 for urdf.py's g units) with the model's springs and the link friction.
    Both relative 1e-9 (measured: 1e-14 and 3e-13)."""
    mujoco = _mujoco()
    from vsa2gen.arm.mujoco_plant import MujocoPlant

    arm = arm2 if which == "arm2" else ur5
    n = arm.n
    mp = MujocoPlant(arm)
    g = np.random.default_rng(5)
    if which == "ur5":
        pin = pytest.importorskip("pinocchio", reason="needs pin (Pinocchio, requirements.txt)")
        # ur5.urdf prints pi/2 as 1.570796325, which urdf.py takes as the exact quarter turn: so does Pinocchio here.
        model = pin.buildModelFromXML((ARMS / "ur5.urdf").read_text().replace("1.570796325", repr(math.pi / 2)))
        model.gravity.linear = np.array(urdf.DEFAULT_GRAVITY)
        data = model.createData()
    for _ in range(10):
        x = _random_state(arm, g)
        tau = g.uniform(-300, 300, 2 * n)
        mp.set_state(x)
        mp.data.qfrc_applied[n:3 * n] = tau
        mujoco.mj_forward(mp.model, mp.data)
        acc = np.concatenate([mp.data.qacc[n:3 * n], mp.data.qacc[:n]])   # dtheta1, dtheta2, dq
        if which == "arm2":
            ref = plant.Planar2(arm).xdot(x, tau, np.zeros(2))[6:]
            np.testing.assert_allclose(acc, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
            continue
        q, dq, ddq = x[2 * n:3 * n], x[5 * n:], acc[2 * n:]
        f = mp.spring_forces(mp.data.qpos)
        link = 1000.0 * pin.rnea(model, data, q, dq, ddq) + np.array([l.vsa.Dq for l in arm.links]) * dq
        np.testing.assert_allclose(link, f[:n], rtol=1e-9, atol=1e-9 * np.abs(link).max())
        B, D = (np.tile([getattr(l.vsa, a) for l in arm.links], 2) for a in ("B", "D"))
        np.testing.assert_allclose(B * acc[:2 * n] + D * x[3 * n:5 * n], tau + f[n:3 * n], rtol=1e-9, atol=1e-9)


def test_mujoco_agrees_with_the_builtin_plant(arm2) -> None:
    """Acceptance: a contact-free 2 s run of arm2, the same torques (the robust law through the arm
    runtime, closed on the builtin plant at RK4 0.1 ms) replayed in MuJoCo at its scenario setting (RK4,
    1 ms): the link angles agree within 1e-6 rad (measured 6e-11)."""
    _mujoco()
    cfg = collision.default_config(arm2, None)
    dt, n = 1.0 / cfg.rate_hz, arm2.n
    x0 = collision.matched_start(collision.compiled.load("f64"), arm2, np.zeros(n), np.zeros(n), cfg.sigma)
    ctl = collision.RuntimeController(arm2, cfg, x0, dt)
    ref = engines.BuiltinPlant(arm2, None, engines.Physics(substeps=10), dt)
    mj = engines.MujocoEngine(arm2, None, engines.Physics(substeps=cfg.substeps), dt)
    ref.set_state(x0)
    mj.set_state(x0)
    worst = moved = 0.0
    for _ in range(2000):
        tau = ctl.step(ref.state())
        ref.step(tau, dt)
        mj.step(tau, dt)
        worst = max(worst, float(np.abs(ref.state()[4:6] - mj.state()[4:6]).max()))
        moved = max(moved, float(np.abs(ref.state()[4:6]).max()))
    assert moved > 0.9 and worst < 1e-6, (moved, worst)


def test_simulate_arm_collision_writes_the_contract(tmp_path: Path) -> None:
    """`vsa2gen simulate arm-collision` on arm2 (printed Dq = 100) in MuJoCo, robust law: OUT/arm-collision.json
    has exactly the contract's keys; free-motion tracking <= 1e-3 rad, detection within 10 ms of the first
    contact, no fault, at rest out of contact (the details file)."""
    _mujoco()
    assert cli.main(["simulate", "arm-collision", "--arm", str(ARMS / "arm2.toml"), "--engine", "mujoco",
                     "--law", "robust", "--out", str(tmp_path), "--quiet"]) == 0
    res = json.loads((tmp_path / "arm-collision.json").read_text())
    assert list(res) == list(collision.KEYS)
    assert res["engine"] == "mujoco" and res["law"] == "robust" and res["fault_rc"] == 0
    assert res["max_tracking_error_rad"] <= 1e-3 and 0.0 <= res["detect_delay_s"] <= 0.010
    assert len(res["sigma_final"]) == 2 and res["realtime_factor"] > 0
    d = json.loads((tmp_path / "arm-collision-details.json").read_text())
    assert d["pass"] and not d["in_contact_at_end"] and d["at_rest"] and d["clearance_at_end"] > 0
    # the stiffness ends at the reaction's level (the runtime's sigma_react), measured on the plant's springs
    np.testing.assert_allclose(res["sigma_final"], d["config"]["sigma_react"], rtol=1e-3)
    assert (tmp_path / "arm-collision.png").stat().st_size > 10_000


def test_builtin_engine_runs_the_same_scenario(tmp_path: Path, arm2) -> None:
    """The builtin engine runs the same scenario (its own compliant contact), without MuJoCo: same free
    motion as MuJoCo's to 1e-6 rad of tracking error when both run (the plants agree), collision passed."""
    res = collision.run(tmp_path, arm2, "builtin", "robust")
    assert res["fault_rc"] == 0 and res["details"]["pass"], res
    assert res["max_tracking_error_rad"] <= 1e-3
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return
    m = collision.simulate(arm2, collision.default_config(arm2), "mujoco", "robust")
    assert abs(m["max_tracking_error_rad"] - res["max_tracking_error_rad"]) < 1e-6


def test_ur5_in_mujoco(ur5) -> None:
    """Acceptance on the 6-joint UR5 (arms/ur5.urdf with arms/ur5_vsa.toml), robust law in MuJoCo: free-motion
    tracking <= 1e-3 rad (measured 1.8e-4), detection within 10 ms, no fault, at rest out of contact.
    Takes about 10 s on a cold build folder (rendering and compiling the UR5's C, cached after), the one
    6-joint closed loop of the default suite."""
    _mujoco()
    res = collision.simulate(ur5, collision.default_config(ur5), "mujoco", "robust")
    assert res["max_tracking_error_rad"] <= 1e-3 and res["pass"], {k: res[k] for k in list(res)[:20]}


def test_campaign_draws_are_reproducible_and_pass() -> None:
    """Three placements of the arm-collision campaign (the function the Dask tasks run): each a pure function
    of (seed, index), each passing; other indices give other placements."""
    _mujoco()
    from vsa2gen.campaign import arm_collision as ac
    from vsa2gen.campaign.evaluate import evaluate_batch

    spec = ac.ArmSpec(law="robust", engine="mujoco", seed=7)
    recs = evaluate_batch(spec, (0, 1, 2))   # the dispatch of campaign.evaluate
    assert [r["index"] for r in recs] == [0, 1, 2] and all(r["passed"] for r in recs), recs
    assert ac.placement(spec, 1) == ac.placement(spec, 1) != ac.placement(spec, 2)
    assert recs[1]["placement"]["t_touch"] == ac.placement(spec, 1).t_touch


def test_errors_name_what_is_wrong(ur5, arm2, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="engine 'builtin' is invalid.*planar 2-link"):
        engines.make("builtin", ur5, None, engines.Physics(), 1e-3)
    with pytest.raises(ValueError, match="law 'paper' is invalid.*N <= 2"):
        collision.run(tmp_path, ur5, "mujoco", "paper")
    with pytest.raises(ValueError, match="engine 'ode' is invalid"):
        engines.make("ode", arm2, None, engines.Physics(), 1e-3)
    with pytest.raises(ValueError, match="radius"):
        mjcf.Obstacle((0.0, 0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="integrator"):
        mjcf.Options(integrator="RK45")
    with pytest.raises(ValueError, match="placement link = 5"):
        collision.place(arm2, dataclasses.replace(collision.default_config(arm2),
                                                  placement=collision.Placement(5, 0.5, 1.0, 0.03)))
    with pytest.raises(ValueError, match="does not move at t_touch"):
        cfg = collision.default_config(arm2)
        collision.place(arm2, dataclasses.replace(cfg, placement=collision.Placement(1, 0.8, cfg.t_move, 0.03)))
    assert cli.main(["simulate", "arm-collision", "--arm", str(ARMS / "arm2.toml"), "--urdf", str(ARMS / "ur5.urdf"),
                     "--out", str(tmp_path)]) == 2
    assert cli.main(["simulate", "det", "--engine", "builtin", "--out", str(tmp_path)]) == 2
    assert cli.main(["campaign", "--law", "robust", "--draws", "2", "--engine", "builtin", "--out", str(tmp_path)]) == 2


def test_mjcf_places_the_description_frames(ur5) -> None:
    """The MJCF's body frames at random q equal the description's DH forward kinematics (collision.link_frames,
    which the obstacle placement uses): MuJoCo's xpos/xmat against numpy, 1e-12."""
    mujoco = _mujoco()
    from vsa2gen.arm.mujoco_plant import MujocoPlant

    mp = MujocoPlant(ur5)
    g = np.random.default_rng(11)
    for _ in range(5):
        x = _random_state(ur5, g)
        mp.set_state(x)
        for j, T in enumerate(collision.link_frames(ur5, x[12:18])):
            b = mujoco.mj_name2id(mp.model, mujoco.mjtObj.mjOBJ_BODY, f"link{j + 1}")
            np.testing.assert_allclose(mp.data.xpos[b], T[:3, 3], atol=1e-12)
            np.testing.assert_allclose(mp.data.xmat[b].reshape(3, 3), T[:3, :3], atol=1e-12)
    assert math.isfinite(mp.distance()) is False   # no obstacle in this model


def test_paper_law_in_mujoco(arm2) -> None:
    """The paper's law over the kernels: with the paper-law scenario's Dq = 1 it passes in MuJoCo with the
    builtin plant's free-motion tracking (2.7e-4 rad, the same to 1e-6: the plants agree); with the printed
    Dq = 100 it leaves the deflection domain at the contact (fault_rc VSA2_E_RANGE), the documented finding."""
    _mujoco()
    from vsa2gen.arm import scenario

    arm = scenario.paper_arm()
    m = collision.simulate(arm, collision.default_config(arm), "mujoco", "paper")
    b = collision.simulate(arm, collision.default_config(arm), "builtin", "paper")
    assert m["pass"] and m["fault_rc"] == 0 and m["max_tracking_error_rad"] <= 1e-3, m
    assert abs(m["max_tracking_error_rad"] - b["max_tracking_error_rad"]) < 1e-6
    printed = collision.simulate(arm2, collision.default_config(arm2), "mujoco", "paper")
    assert printed["fault_rc"] == collision.FAULT_DOMAIN and not printed["pass"]
