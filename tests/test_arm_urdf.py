"""URDF input (vsa2gen.arm.urdf, `generate --urdf`) and the N-dof rigid-body dynamics against
Pinocchio, an independent implementation (its own URDF parser and recursive algorithms):
M(q), C(q, dq) dq and g(q) of the generated C for arm2, arm3 and arms/wrist3.urdf."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import cli
from vsa2gen import render as core
from vsa2gen.arm import derive, description, library, render, urdf
from vsa2gen.paths import repo_root

pin = pytest.importorskip("pinocchio")

ARMS = (repo_root() or Path(__file__).resolve().parents[1]) / "arms"
WRIST = ARMS / "wrist3.urdf"
WRIST_VSA = ARMS / "wrist3_vsa.toml"
RTOL = 1e-10


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def pin_model_of(arm: description.Arm) -> "pin.Model":
    """A Pinocchio model of a description, built from the DH convention of docs/arm.md
    (body_j = body_{j-1} Tx(a_{j-1}) Rx(alpha_{j-1}) Rz(theta_offset_j) Tz(d_j) Rz(q_j))."""
    model = pin.Model()
    parent, prev = 0, None
    for j, link in enumerate(arm.links):
        a, alpha = (prev.a, prev.alpha) if prev is not None else (0.0, 0.0)
        R = _rx(alpha) @ _rz(link.theta_offset)
        p = np.array([a, 0.0, 0.0]) + _rx(alpha) @ np.array([0.0, 0.0, link.d])
        jid = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(R, p), f"joint{j}")
        com = np.array([*link.com, 0.0][:3])
        if len(link.inertia) == 1:
            inertia = np.diag([0.0, 0.0, link.inertia[0]])
        else:
            ixx, iyy, izz, ixy, ixz, iyz = link.inertia
            inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        model.appendBodyToJoint(jid, pin.Inertia(link.m, com, inertia), pin.SE3.Identity())
        parent, prev = jid, link
    model.gravity.linear = np.array([*arm.gravity, 0.0][:3])
    return model


def pin_terms(model: "pin.Model", q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M(q), C(q, dq) dq, g(q)) by Pinocchio: CRBA, RNEA with zero acceleration minus gravity."""
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    cdq = pin.rnea(model, data, q, dq, np.zeros(model.nv)) - g
    return M, cdq, g


def _rel(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-300))


def _compare(lib: library.ArmLibrary, model: "pin.Model", scale: float, seed: int, count: int = 60,
             arm: description.Arm | None = None) -> dict:
    """Worst relative (normwise) differences of the generated C (with the parameters of `arm`,
    default the library's) against Pinocchio x scale."""
    n = lib.n
    params = lib.default_params() if arm is None else description.param_values(arm)
    rng = np.random.default_rng(seed)
    worst = {"M": 0.0, "Cdq": 0.0, "g": 0.0}
    for _ in range(count):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.uniform(-3.0, 3.0, n)
        M, C, g = lib.rigid(params, np.concatenate([np.zeros(2 * n), q, np.zeros(2 * n), dq]))
        Mp, cp, gp = pin_terms(model, q, dq)
        for k, (a, b) in {"M": (M, scale * Mp), "Cdq": (C @ dq, scale * cp), "g": (g, scale * gp)}.items():
            worst[k] = max(worst[k], _rel(a, b))
    return worst


@pytest.fixture(scope="module")
def wrist() -> description.Arm:
    return urdf.load(WRIST, WRIST_VSA)


def _built(arm: description.Arm, tmp: Path) -> library.ArmLibrary:
    core.write(render.render(arm, laws=derive.LAWS), tmp)   # rigid() is part of the paper-law build
    return library.load(arm, "f64", tmp, opt="-O0")


def test_arm2_against_pinocchio() -> None:
    """Measured worst over 60 states: M 4e-16, C dq 5e-13, g 4e-16 (arm3: 4e-16, 1.3e-13, 5e-16;
    wrist3: 8e-16, 3e-13, 9e-15)."""
    arm = description.load(render.arm_file("arm2"))
    worst = _compare(library.load(arm, "f64"), pin_model_of(arm), 1.0, seed=1)
    assert max(worst.values()) < RTOL, worst


def test_arm3_against_pinocchio(tmp_path: Path) -> None:
    arm = description.load(render.arm_file("arm3"))
    worst = _compare(_built(arm, tmp_path), pin_model_of(arm), 1.0, seed=2)
    assert max(worst.values()) < RTOL, worst


def test_urdf_arm_against_pinocchio_reading_the_same_file(wrist: description.Arm, tmp_path: Path) -> None:
    """Pinocchio parses the URDF itself (fixed joints merged, rpy origins, unaligned axes); our
    reader converts it to DH and the generated C evaluates it. URDF kg are read as g (x 1000)."""
    model = pin.buildModelFromUrdf(str(WRIST))
    assert [model.names[i] for i in range(1, model.njoints)] == ["shoulder_yaw", "shoulder_pitch", "wrist_roll"]
    lib = _built(wrist, tmp_path)
    worst = _compare(lib, model, urdf.MASS_SCALE, seed=3)
    assert max(worst.values()) < RTOL, worst
    # The table's gravity is in the URDF root frame; the arm's base frame (z on joint 1) is turned
    # against it by the mount and the DH choice of x: a tilted gravity checks that rotation.
    table = tmp_path / "g.toml"
    table.write_text("gravity = [1.5, -2.0, -9.5]\n")
    tilted = urdf.load(WRIST, table)
    assert tilted.gravity != (1.5, -2.0, -9.5)
    model.gravity.linear = np.array([1.5, -2.0, -9.5])
    worst = _compare(lib, model, urdf.MASS_SCALE, seed=4, arm=tilted)
    assert max(worst.values()) < RTOL, worst


def test_urdf_generates_the_code_of_its_toml(wrist: description.Arm) -> None:
    """The URDF arm is an ordinary dh description: written as TOML and read back it is the same
    Arm and renders the same C."""
    back = description.from_dict(tomllib.loads(urdf.to_toml(wrist)), "wrist3.toml")
    assert back == wrist
    assert render.render(back, source="s") == render.render(wrist, source="s")
    assert [(l.vsa.k1, l.vsa.k2) for l in wrist.links] == [(500.0, 500.0), (500.0, 500.0), (300.0, 300.0)]  # [joint.wrist_roll] k
    assert wrist.links[0].vsa.Dq == 10.0 and wrist.units == urdf.UNITS


def test_generate_urdf_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["generate", "--urdf", str(WRIST), "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    # The arm's sources and the static float math they include.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vsa2_fast_math.h", "vsa2_wrist3.c", "vsa2_wrist3.h"]
    # Every default the conversion used is printed.
    for text in ("name = 'wrist3' (default", "gravity = [0.0, 0.0, -9.81] (default", "vsa.k1 = 500.0 (default", "vsa.k2 = 500.0 (default"):
        assert text in err, err
    assert cli.main(["generate", "--vsa", str(WRIST_VSA)]) == 2
    assert "--vsa applies only with --urdf" in capsys.readouterr().err


_JOINT = ('<joint name="{name}" type="{type}"><parent link="{parent}"/><child link="{child}"/>'
          '<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
_LINK = ('<link name="{0}"><inertial><mass value="0.1"/>'
         '<inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def _urdf(tmp_path: Path, joints: list[tuple[str, str, str, str]]) -> Path:
    names = {"base"} | {j[3] for j in joints}
    text = ('<robot name="t">' + "".join(_LINK.format(n) for n in sorted(names))
            + "".join(_JOINT.format(name=a, type=b, parent=c, child=d) for a, b, c, d in joints) + "</robot>")
    path = tmp_path / "t.urdf"
    path.write_text(text)
    return path


def test_urdf_errors_name_the_joint_or_key(tmp_path: Path) -> None:
    p = _urdf(tmp_path, [("j1", "revolute", "base", "l1"), ("j2", "prismatic", "l1", "l2")])
    with pytest.raises(ValueError, match=r"t.urdf: joint 'j2'.type = 'prismatic' is invalid: must be revolute"):
        urdf.load(p)
    p = _urdf(tmp_path, [("j1", "revolute", "base", "l1"), ("j2", "revolute", "base", "l2")])
    with pytest.raises(ValueError, match=r"joint 'j\d' = 'revolute' is invalid: must be on the serial chain"):
        urdf.load(p)
    p = _urdf(tmp_path, [("j1", "revolute", "base", "l1"), ("j2", "revolute", "l1", "l2")])
    assert urdf.load(p).n == 2
    table = tmp_path / "v.toml"
    table.write_text("[vsa]\nk = 500.0\nstiffness = 3.0\n")
    with pytest.raises(ValueError, match=r"v.toml: vsa.stiffness = 3.0 is invalid: must be absent"):
        urdf.load(p, table)
    table.write_text("[joint.elbow]\nk = 300.0\n")
    with pytest.raises(ValueError, match=r"v.toml: joint.elbow = .* is invalid: must be absent: the revolute joints "
                                         r"are j1, j2"):
        urdf.load(p, table)
    table.write_text("[vsa]\nk = -1.0\n")
    with pytest.raises(ValueError, match=r"v.toml: vsa.k = -1.0 is invalid: must be > 0"):
        urdf.load(p, table)
    with pytest.raises(FileNotFoundError):
        urdf.load(tmp_path / "missing.urdf")
