"""URDF input: a serial chain of revolute joints, a VSA-II at every joint -> an Arm (kind "dh").

    vsa2gen generate --urdf robot.urdf [--vsa vsa.toml]

The URDF is read with yourdfpy. From the root link, the moving joints (revolute or continuous;
prismatic, planar and floating joints are rejected) must form one chain; links attached by fixed
joints are merged into the moving link they hang from (their masses, centres of mass and
inertias combined about the common centre of mass), and whatever is fixed to the root is the
base. Joint limits, dynamics, mimic tags, visuals and collisions are ignored.

Kinematics become standard DH (the kind "dh" of description.py) at q = 0: frame 0 has its z
axis on joint 1 (gravity is expressed in it), each x axis is the common normal of two
consecutive joint axes (for parallel axes the one through the previous origin, for intersecting
ones their cross product), so a >= 0 and alpha, theta_offset, d follow; the joint angle is the
URDF's (positive about the URDF axis, zero at the URDF's zero pose). Inertial data are moved to
each link's DH body frame. The arm therefore generates exactly the code a TOML description of
the same chain would.

Units: URDF is SI (kg, m, kg m^2). Masses and inertias are multiplied by 1000 (g, g m^2 =
kg m mm), lengths stay in m, so torques come out in N mm: the unit set of the paper and of the
shipped arms, in which the VSA-II parameters below are given.

The VSA table (TOML, optional; every key optional, each default used is reported in `notes`):
    name = "robot"          # C prefix vsa2_<name>; default: the URDF robot name, made a C name
    gravity = [0, 0, -9.81] # [m/s^2] in the URDF root frame; default (0, 0, -9.81) (z up)
    [vsa]                   # every joint's VSA-II; defaults: the paper's (DEFAULT_VSA)
    r_over_l = 1.75
    k = 500.0               # [N mm/rad], both sides; or k1 = ..., k2 = ... per side
    B = 7.3                 # [kg m mm]
    D = 0.0                 # [N mm s/rad]
    Dq = 100.0              # link viscous friction [N mm s/rad]
    [joint.NAME]            # per-joint overrides of [vsa], NAME a URDF joint name
    k = 800.0
"""
from __future__ import annotations

import math
import re
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .description import VSA_SPECS, Arm, Link, Vsa, _bad, _check, _numbers, _table, _unknown, even_springs

MASS_SCALE = 1000.0          # kg -> g (and kg m^2 -> g m^2 = kg m mm)
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
DEFAULT_VSA = Vsa()          # the paper's VSA-II: R/L 1.75, k1 = k2 = 500 N mm/rad, B 7.3 kg m mm, D 0, Dq 100
UNITS = "URDF SI scaled: mass g (URDF kg x 1000), length m, time s: torque N mm, inertia kg m mm"
MOVING = ("revolute", "continuous")
_TABLE_KEYS = ("name", "gravity", "vsa", "joint")
_VSA_KEYS = tuple(s.name for s in VSA_SPECS) + ("k",)   # k: both springs (description.even_springs)


def c_name(name: str) -> str:
    """A valid arm name ([a-z][a-z0-9_]*, at most 31 characters) made from a URDF robot name."""
    s = re.sub(r"[^a-z0-9_]+", "_", name.lower()).strip("_") or "urdf"
    return (s if s[0].isalpha() else "r_" + s)[:31]


# ---- rigid-body helpers (homogeneous 4x4 transforms, numpy) ----

def _inertial(link: Any) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], centre of mass (3,), inertia about it (3, 3)) in the link frame."""
    ine = link.inertial
    if ine is None or not ine.mass:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    T = np.eye(4) if ine.origin is None else np.asarray(ine.origin, float)
    I = np.zeros((3, 3)) if ine.inertia is None else np.asarray(ine.inertia, float)
    R = T[:3, :3]
    return float(ine.mass), T[:3, 3].copy(), R @ I @ R.T


def _combine(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Bodies (mass, com, inertia about com), one frame -> one body (parallel-axis theorem)."""
    m = sum(p[0] for p in parts)
    if m == 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = sum(p[0] * p[1] for p in parts) / m
    I = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        r = ci - c
        I += Ii + mi * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return m, c, I


def _transform(parts: tuple[float, np.ndarray, np.ndarray], T: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """A body given in frame B, expressed in frame A, with T = A <- B."""
    m, c, I = parts
    R = T[:3, :3]
    return m, R @ c + T[:3, 3], R @ I @ R.T


# ---- the chain ----

def _chain(robot: Any, where: str) -> tuple[list[Any], dict[str, np.ndarray], dict[str, tuple]]:
    """The moving joints root -> tip, the world pose (at q = 0) of every link, and the merged
    inertial of every moving link (in its own URDF frame)."""
    joints = robot.joints
    children: dict[str, list[Any]] = {}
    for j in joints:
        if j.type not in MOVING + ("fixed",):
            raise _bad(where, f"joint {j.name!r}.type", j.type, "revolute, continuous or fixed (a chain of revolute "
                       "joints with a VSA-II at each)")
        children.setdefault(j.parent, []).append(j)
    child_links = {j.child for j in joints}
    roots = [l.name for l in robot.links if l.name not in child_links]
    if len(roots) != 1:
        raise _bad(where, "robot", roots, "one tree with a single root link")
    links = {l.name: l for l in robot.links}
    pose: dict[str, np.ndarray] = {roots[0]: np.eye(4)}
    owner: dict[str, str | None] = {roots[0]: None}   # the moving link whose body a link belongs to
    chain: list[Any] = []
    stack = [roots[0]]
    while stack:
        name = stack.pop()
        for j in children.get(name, []):
            T = np.eye(4) if j.origin is None else np.asarray(j.origin, float)
            pose[j.child] = pose[name] @ T
            if j.type == "fixed":
                owner[j.child] = owner[name]
            else:
                if chain and owner[name] != chain[-1].child or not chain and owner[name] is not None:
                    raise _bad(where, f"joint {j.name!r}", j.type, "on the serial chain (no branches of moving joints)")
                owner[j.child] = j.child
                chain.append(j)
            stack.append(j.child)
    if not chain:
        raise _bad(where, "joints", 0, "at least one revolute joint")
    bodies: dict[str, list] = {j.child: [] for j in chain}
    for name, own in owner.items():
        if own is not None:   # link `name` rides on moving link `own`: its inertial, in own's frame
            rel = np.linalg.solve(pose[own], pose[name])
            bodies[own].append(_transform(_inertial(links[name]), rel))
    return chain, pose, {k: _combine(v) for k, v in bodies.items()}


def _axis(j: Any, pose: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Joint axis (point, unit direction) in the world frame at q = 0."""
    a = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, float)
    if not (np.all(np.isfinite(a)) and np.linalg.norm(a) > 1e-12):
        raise _bad(where, f"joint {j.name!r}.axis", a.tolist(), "a non-zero direction")
    return pose[:3, 3].copy(), pose[:3, :3] @ (a / np.linalg.norm(a))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _angle(u: np.ndarray, v: np.ndarray, about: np.ndarray) -> float:
    """Angle from u to v about the unit axis `about` (u, v perpendicular to it)."""
    return math.atan2(float(np.dot(np.cross(u, v), about)), float(np.dot(u, v)))


def _snap(v: float) -> float:
    """Round-off away from the zeros and quarter turns that DH structure folds exactly."""
    for exact in (0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi):
        if abs(v - exact) < 1e-12:
            return exact
    return v


def dh_chain(axes: list[tuple[np.ndarray, np.ndarray]], tol: float = 1e-9) -> tuple[np.ndarray, list[dict]]:
    """DH parameters of revolute axes (point, unit direction) given in one frame at q = 0.

    Returns the base frame F0 (4x4: z on axis 1, origin where axis 1 meets the first common
    normal) and per joint {a, alpha, d, theta_offset, body} with `body` the pose of the link's
    DH body frame at q = 0 (module docstring; description.py for the frame convention).
    """
    n = len(axes)
    # x_j: the common normal of axes j and j+1 (from j to j+1), and its foot on each axis.
    xs, feet = [], []
    for j in range(n - 1):
        (p0, z0), (p1, z1) = axes[j], axes[j + 1]
        cr = np.cross(z0, z1)
        w = p1 - p0
        if np.linalg.norm(cr) > tol:      # skew or intersecting: the unique common normal
            A = np.array([[np.dot(z0, z0), -np.dot(z0, z1)], [np.dot(z0, z1), -np.dot(z1, z1)]])
            s, t = np.linalg.solve(A, [np.dot(w, z0), np.dot(w, z1)])
            f0, f1 = p0 + s * z0, p1 + t * z1
            x = f1 - f0 if np.linalg.norm(f1 - f0) > tol else cr
        else:                              # parallel: the normal through the previous foot
            f0 = feet[-1][1] if feet else p0
            f0 = p0 + np.dot(f0 - p0, z0) * z0
            f1 = p1 + np.dot(f0 - p1, z1) * z1
            x = f1 - f0 if np.linalg.norm(f1 - f0) > tol else None
        xs.append(None if x is None else _unit(x - np.dot(x, z0) * z0))
        feet.append((f0, f1))
    # Undetermined x (collinear axes, and the last joint): carry the previous one over.
    for j in range(n):
        if j == n - 1:
            xs.append(None)
        if xs[j] is None:
            z = axes[j][1]
            prev = xs[j - 1] if j > 0 else None
            if prev is None:
                prev = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            xs[j] = _unit(prev - np.dot(prev, z) * z)
    # Frame 0: z = axis 1, x = x_1, origin at the first foot (so d_1 = 0 and theta_offset_1 = 0).
    o_prev = feet[0][0] if n > 1 else axes[0][0]
    x_prev, z_prev = xs[0], axes[0][1]
    F0 = np.eye(4)
    F0[:3, :3] = np.column_stack([x_prev, np.cross(z_prev, x_prev), z_prev])
    F0[:3, 3] = o_prev
    out = []
    for j in range(n):
        z, x = axes[j][1], xs[j]
        foot = feet[j][0] if j < n - 1 else axes[j][0] + np.dot(o_prev - axes[j][0], z) * z
        d = float(np.dot(foot - o_prev, z))
        theta = _angle(x_prev, x, z)
        body = np.eye(4)
        body[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        body[:3, 3] = o_prev + d * z
        if j < n - 1:
            z1 = axes[j + 1][1]
            a = float(np.dot(feet[j][1] - feet[j][0], x))
            alpha = _angle(z, z1, x)
            o_prev = feet[j][1]
        else:
            a, alpha = 0.0, 0.0
        out.append({"a": max(a, 0.0), "alpha": _snap(alpha), "d": d, "theta_offset": _snap(theta), "body": body})
        x_prev = x
    return F0, out


# ---- the VSA table ----

def read_table(path: Path | str | None) -> dict[str, Any]:
    """The VSA table (module docstring) as a dict; {} without a file. ValueError for invalid TOML."""
    if path is None:
        return {}
    import tomllib

    path = Path(path)
    with path.open("rb") as fh:
        try:
            return tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: not valid TOML: {e}") from None


def _vsa_of(table: Mapping[str, Any], base: Vsa, where: str, path: str) -> Vsa:
    _unknown(_table(table, where, path, ", ".join(_VSA_KEYS)), _VSA_KEYS, where, f"{path}.")
    table = even_springs(table, where, path)
    for s in VSA_SPECS:
        if s.name in table:
            _check(s, table[s.name], where, f"{path}.{s.name}")
    return replace(base, **{k: float(v) for k, v in table.items()})


def load(urdf: Path | str, vsa: Path | str | None = None, notes: list[str] | None = None) -> Arm:
    """The Arm of a URDF file with a VSA-II at every joint (module docstring); `vsa` the
    optional VSA table file. Defaults used are appended to `notes`. ValueError naming the file
    and the field (the layout of description.from_dict) for what cannot be converted;
    FileNotFoundError for a missing file."""
    import yourdfpy

    notes = [] if notes is None else notes
    urdf = Path(urdf)
    if not urdf.is_file():
        raise FileNotFoundError(f"{urdf}: no such URDF file")
    try:
        robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False).robot
    except Exception as e:  # yourdfpy/lxml raise several types for a malformed file
        raise ValueError(f"{urdf}: not a readable URDF: {e}") from None
    where_t = str(vsa) if vsa is not None else "(VSA defaults)"
    table = read_table(vsa)
    _unknown(table, _TABLE_KEYS, where_t, "")
    where = str(urdf)
    chain, pose, bodies = _chain(robot, where)
    if not 1 <= len(chain) <= 6:
        raise _bad(where, "joints", f"{len(chain)} revolute joints", "1 to 6 revolute joints")
    if "name" in table:
        name = table["name"]
    else:
        name = c_name(robot.name or urdf.stem)
        notes.append(f"{where_t}: name = {name!r} (default: the URDF robot name)")
    if "gravity" in table:
        g_root = np.array(_numbers(table["gravity"], 3, where_t, "gravity"))
    else:
        g_root = np.array(DEFAULT_GRAVITY)
        notes.append(f"{where_t}: gravity = {list(DEFAULT_GRAVITY)} (default, m/s^2 in the URDF root frame)")
    if "vsa" in table:
        base = _vsa_of(table["vsa"], DEFAULT_VSA, where_t, "vsa")
        given = even_springs(table["vsa"], where_t, "vsa")
        missing = [s.name for s in VSA_SPECS if s.name not in given]
    else:
        base, missing = DEFAULT_VSA, [s.name for s in VSA_SPECS]
    for k in missing:
        notes.append(f"{where_t}: vsa.{k} = {getattr(DEFAULT_VSA, k)!r} (default, the paper's VSA-II)")
    per_joint = _table(table.get("joint", {}), where_t, "joint", "[joint.NAME] tables")
    names = [j.name for j in chain]
    for jn in per_joint:
        if jn not in names:
            raise _bad(where_t, f"joint.{jn}", per_joint[jn], f"absent: the revolute joints are {', '.join(names)}")
    F0, dh = dh_chain([_axis(j, pose[j.child], where) for j in chain])
    links = []
    for j, p in zip(chain, dh):
        # The link's inertial: URDF child frame -> world (q = 0) -> DH body frame.
        m, c, I = _transform(bodies[j.child], np.linalg.solve(p["body"], pose[j.child]))
        links.append(Link(
            a=p["a"], d=p["d"], alpha=p["alpha"], theta_offset=p["theta_offset"], m=MASS_SCALE * m,
            com=tuple(float(v) for v in c),
            inertia=tuple(MASS_SCALE * float(v) for v in (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])),
            vsa=_vsa_of(per_joint[j.name], base, where_t, f"joint.{j.name}") if j.name in per_joint else base))
    gravity = tuple(float(v) for v in F0[:3, :3].T @ g_root)
    return Arm(name=name, kind="dh", links=tuple(links), gravity=gravity, units=UNITS, source=where)


def to_toml(arm: Arm) -> str:
    """The TOML description (docs/arm.md) of a dh Arm: what `--urdf` generates from."""
    def num(v: float) -> str:
        return repr(float(v))

    out = [f'name = "{arm.name}"', f'kind = "{arm.kind}"', f'units = "{arm.units}"',
           f"gravity = [{', '.join(num(g) for g in arm.gravity)}]", "", "[vsa]"]
    base = arm.links[0].vsa
    out += [f"{k} = {num(v)}" for k, v in asdict(base).items()]
    for link in arm.links:
        out += ["", "[[link]]", f"length = {num(link.a)}", f"d = {num(link.d)}", f"alpha = {num(link.alpha)}",
                f"theta_offset = {num(link.theta_offset)}", f"mass = {num(link.m)}",
                f"com = [{', '.join(num(v) for v in link.com)}]",
                f"inertia = [{', '.join(num(v) for v in link.inertia)}]"]
        if link.vsa != base:
            out.append("vsa = { " + ", ".join(f"{k} = {num(v)}" for k, v in asdict(link.vsa).items()) + " }")
    return "\n".join(out) + "\n"
