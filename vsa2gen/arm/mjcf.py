"""MJCF (MuJoCo's model format) of an arm description: the links, the two motors of every joint and
an obstacle, for vsa2gen.arm.mujoco_plant.

Built from the same Arm as the generated C (description.py, `--arm FILE` or `--urdf FILE`):

- Links: one body per link, nested as the chain, its hinge about the body's z axis. Body j is placed in
  its parent by the description's frames, body_j = T_{j-1} Rz(theta_offset_j) Tz(d_j) Rz(q_j) (Rz(q)
  and Tz(d) commute, so this is description.py's T_{j-1} Rz(q_j + theta_offset_j) Tz(d_j)), with
  T_j = body_j Tx(a_j) Rx(alpha_j). Mass, centre of mass and the inertia tensor about it are the
  link's, in its body frame. A planar link gives only Izz; its Ixx = Iyy = Izz are placeholders
  (the hinges are parallel to a principal axis, so they never enter the motion) that satisfy
  MuJoCo's triangle inequality.
- Motors: two rotor bodies per joint (side 1, side 2) on the world, each with a hinge and inertia B
  about it, not coupled to the links by the rigid-body dynamics (model (19): the motors' inertia
  only enters B ddtheta_i + D dtheta_i + 2 T(phi_i) = tau_i). The springs T(phi_i), phi_i = theta_i - q,
  are not in the MJCF: MuJoCo has no nonlinear joint coupling, so mujoco_plant adds them as passive
  forces at every evaluation of the dynamics (mujoco_springs.c).
- Friction: link hinge damping Dq, rotor hinge damping D (viscous, as in the model).
- Contacts: a capsule of radius `link_radius` along each link (joint j-1's origin to joint j's,
  via the offset d_j along joint axis j) and the obstacle sphere; only link-obstacle pairs collide
  (contype/conaffinity), in MuJoCo's own soft contact model (solref, solimp as given).

Degrees of freedom in order: q[N] (the chain), theta1[N], theta2[N]; hinge joints only, so qpos and
qvel have the same indices.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from .description import Arm

INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


@dataclass(frozen=True)
class Obstacle:
    """A fixed sphere in the base frame [length units of the arm]; solref = (time constant [s],
    damping ratio) and solimp of MuJoCo's contact model (its documentation: "Contact")."""

    centre: tuple[float, float, float]
    radius: float
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float] = (0.9, 0.95, 0.001)

    def __post_init__(self) -> None:
        if len(self.centre) != 3 or not all(math.isfinite(c) for c in self.centre):
            raise ValueError(f"obstacle centre = {self.centre!r} is invalid: must be 3 finite numbers [length]")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"obstacle radius = {self.radius!r} is invalid: must be > 0 [length]")


@dataclass(frozen=True)
class Options:
    """Physics options: integrator (one of INTEGRATORS), timestep [s], link capsule radius [length]."""

    timestep: float = 1e-4
    integrator: str = "RK4"
    link_radius: float = 0.01

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator {self.integrator!r} is invalid: must be one of {', '.join(INTEGRATORS)}")
        if not (math.isfinite(self.timestep) and 0 < self.timestep <= 0.01):
            raise ValueError(f"timestep = {self.timestep!r} is invalid: must be in (0, 0.01] s")
        if not (math.isfinite(self.link_radius) and self.link_radius > 0):
            raise ValueError(f"link_radius = {self.link_radius!r} is invalid: must be > 0 [length]")


def _cos_sin(angle: float) -> tuple[float, float]:
    """cos, sin, exact for multiples of pi/2 (as the derivation folds them, dynamics._cos_sin)."""
    turns = angle / (math.pi / 2)
    if abs(turns - round(turns)) < 1e-12:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(turns)) % 4]
    return math.cos(angle), math.sin(angle)


def _rz(angle: float) -> np.ndarray:
    c, s = _cos_sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _rx(angle: float) -> np.ndarray:
    c, s = _cos_sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def body_offsets(arm: Arm) -> list[np.ndarray]:
    """Per link, its body frame in its parent's at q = 0 (4x4): the world for link 1, body j-1 else."""
    out, after = [], np.eye(4)   # after: T_{j-1} in body j-1's frame (identity for the base)
    for link in arm.links:
        out.append(after @ _rz(link.theta_offset) @ _trans(0.0, 0.0, link.d))
        after = _trans(link.a, 0.0, 0.0) @ _rx(link.alpha)
    return out


def _f(v: float) -> str:
    return repr(float(v))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _frame(T: np.ndarray) -> str:
    """pos and xyaxes attributes of a 4x4 frame (exact: no quaternion round trip)."""
    R = T[:3, :3]
    return f'pos="{_vec(T[:3, 3])}" xyaxes="{_vec(R[:, 0])} {_vec(R[:, 1])}"'


def _inertial(arm: Arm, j: int) -> str:
    link = arm.links[j]
    com = tuple(link.com) + (0.0,) * (3 - len(link.com))
    if arm.kind == "planar":
        izz = link.inertia[0]
        full = (izz, izz, izz, 0.0, 0.0, 0.0)
    else:
        full = link.inertia   # Ixx, Iyy, Izz, Ixy, Ixz, Iyz: MuJoCo's fullinertia order
    return f'<inertial pos="{_vec(com)}" mass="{_f(link.m)}" fullinertia="{_vec(full)}"/>'


def _capsules(arm: Arm, j: int, radius: float, contact: str) -> list[str]:
    """Link j's segments in its body frame: from the previous joint frame's origin (0, 0, -d_j) along
    axis j, then along x to the next joint's origin (a_j, 0, 0); zero-length segments are left out.
    contact: the solref/solimp attributes (the obstacle's, so that MuJoCo's mix of the pair is them)."""
    link = arm.links[j]
    segs = []
    if link.d != 0.0:
        segs.append(((0.0, 0.0, -link.d), (0.0, 0.0, 0.0)))
    if link.a != 0.0:
        segs.append(((0.0, 0.0, 0.0), (link.a, 0.0, 0.0)))
    return [f'<geom name="link{j + 1}_{k}" type="capsule" fromto="{_vec(a)} {_vec(b)}" size="{_f(radius)}" '
            f'contype="1" conaffinity="0"{contact}/>' for k, (a, b) in enumerate(segs)]


def rotor_name(side: int, j: int) -> str:
    """Body and joint name of motor `side` (1 or 2) of joint j (0-based)."""
    return f"theta{side}_{j + 1}"


def build(arm: Arm, obstacle: Obstacle | None = None, options: Options | None = None) -> str:
    """The MJCF text of `arm` (module doc), with `obstacle` if given."""
    o = options or Options()
    n = arm.n
    grav = tuple(arm.gravity) + (0.0,) * (3 - len(arm.gravity))
    lines = [f"<mujoco model={quoteattr(arm.name)}>",
             '  <compiler angle="radian" autolimits="true" boundmass="0" boundinertia="0"/>',
             f'  <option timestep="{_f(o.timestep)}" integrator="{o.integrator}" gravity="{_vec(grav)}">',
             '    <flag warmstart="enable"/>',
             "  </option>",
             "  <worldbody>"]
    offsets = body_offsets(arm)
    contact = (f' solref="{_vec(obstacle.solref)}" solimp="{_vec(obstacle.solimp)}"' if obstacle is not None else "")
    indent = "    "
    for j, link in enumerate(arm.links):
        lines.append(f'{indent}<body name="link{j + 1}" {_frame(offsets[j])}>')
        lines.append(f'{indent}  <joint name="q{j + 1}" type="hinge" axis="0 0 1" damping="{_f(link.vsa.Dq)}" '
                     f'armature="0" frictionloss="0"/>')
        lines.append(f"{indent}  {_inertial(arm, j)}")
        lines += [f"{indent}  {g}" for g in _capsules(arm, j, o.link_radius, contact)]
        indent += "  "
    for j in reversed(range(n)):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    # The rotors: world-mounted, far from the links, without geometry (no contacts, no drawing).
    for side in (1, 2):
        for j, link in enumerate(arm.links):
            B = link.vsa.B
            lines.append(f'    <body name="{rotor_name(side, j)}" pos="0 0 {_f(-10.0 * (1 + j + n * (side - 1)))}">')
            lines.append(f'      <joint name="{rotor_name(side, j)}" type="hinge" axis="0 0 1" '
                         f'damping="{_f(link.vsa.D)}" armature="0" frictionloss="0"/>')
            lines.append(f'      <inertial pos="0 0 0" mass="1" diaginertia="{_vec((B, B, B))}"/>')
            lines.append("    </body>")
    if obstacle is not None:
        lines.append(f'    <geom name="obstacle" type="sphere" pos="{_vec(obstacle.centre)}" '
                     f'size="{_f(obstacle.radius)}" contype="0" conaffinity="1"{contact}/>')
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)
