"""MuJoCo as the arm's plant: the MJCF of mjcf.py, the VSA-II springs as passive forces from the
model's own spring characteristic (vsa2_spring of generated/vsa2.c, called by mujoco_springs.c at
every evaluation of the dynamics), motor torques as applied generalised forces, contacts in
MuJoCo's contact model.

    >>> pl = MujocoPlant(arm, obstacle)           # needs the mujoco package (requirements.txt)
    >>> pl.set_state(x)                           # x = (theta1, theta2, q, dtheta1, dtheta2, dq), blocks of N
    >>> pl.step(tau, 1e-3)                        # tau = (tau1[N], tau2[N]) held for 1 ms
    >>> pl.state(), pl.in_contact(), pl.contact_torque()

The integrator and timestep are mjcf.Options' (default RK4 at 0.1 ms: the same discretisation as the
builtin plant's RK4, so the two agree to round-off on a contact-free run; docs/arm.md, "MuJoCo").
One MujocoPlant drives MuJoCo's global passive callback at a time: the last one made or
`activate()`d.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .. import compiled
from ..params import Params
from ..paths import generated_dir
from . import mjcf
from .description import Arm

_HERE = Path(__file__).resolve().parent
_ACTIVE: list[Any] = []   # the springs configuration the C callback points at (kept alive while installed)


def require_mujoco() -> Any:
    """The mujoco module; ImportError naming the package and the pin when it is missing."""
    try:
        import mujoco
    except ImportError as e:
        raise ImportError(f"the MuJoCo engine needs the python package mujoco (pinned in requirements.txt): {e}") from e
    return mujoco


def _bridge() -> tuple[Any, Any]:
    """cffi build of mujoco_springs.c with generated/vsa2.c, linked to the libmujoco of the installed
    package (the one its Python bindings load, so mjcb_passive is theirs)."""
    mujoco = require_mujoco()
    root = Path(mujoco.__file__).resolve().parent
    libs = sorted(root.glob("libmujoco.so*")) + sorted(root.glob("libmujoco*.dylib"))
    if not libs:
        raise ImportError(f"mujoco: no libmujoco shared library in {root}")
    g = generated_dir()
    spec = compiled.BuildSpec(
        "vsa2_mj_springs", (g / "vsa2.h", _HERE / "mujoco_springs.h"), (g / "vsa2.c", _HERE / "mujoco_springs.c"),
        (_HERE, g, root / "include"),
        # MuJoCo's headers are C11 (anonymous unions), so the bridge is not held to the C99 pedantic set.
        ("-std=c11", "-Wall", "-Wextra", "-Werror", "-O2"),
        (str(libs[0]), f"-Wl,-rpath,{root}"))
    return compiled.build(spec, "f64")


class MujocoPlant:
    """The arm in MuJoCo (module doc). x layout of the generated C: blocks of N."""

    def __init__(self, arm: Arm, obstacle: mjcf.Obstacle | None = None, options: mjcf.Options | None = None):
        mujoco = require_mujoco()
        self._mj = mujoco
        self.arm, self.n, self.obstacle = arm, arm.n, obstacle
        self.options = options or mjcf.Options()
        self.xml = mjcf.build(arm, obstacle, self.options)
        self._ffi, self._lib = _bridge()
        # MuJoCo's compiler evaluates the model (mjcb_passive included): no springs of another plant then.
        self._lib.vsa2_mj_springs_install(self._ffi.NULL)
        _ACTIVE.clear()
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        n, m = self.n, self.model
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        links = [jid(f"q{j + 1}") for j in range(n)]
        rotors = [[jid(mjcf.rotor_name(side, j)) for j in range(n)] for side in (1, 2)]
        self._qpos = np.array([m.jnt_qposadr[i] for i in rotors[0] + rotors[1] + links])
        self._dof = np.array([m.jnt_dofadr[i] for i in rotors[0] + rotors[1] + links])
        self._rotor_dof = self._dof[:2 * n]
        self._link_dof = self._dof[2 * n:]
        # mjcf.build orders the hinges q[N], theta1[N], theta2[N]: slices, not index arrays, in the loop.
        order = np.concatenate([np.arange(n, 3 * n), np.arange(n)])
        if not (np.array_equal(self._qpos, order) and np.array_equal(self._dof, order)):
            raise AssertionError(f"MJCF joint order {self._qpos.tolist()} is not the one mjcf.build documents")
        self._x = np.zeros(6 * n)
        self._nstep: dict[float, int] = {}
        s = self._ffi.new("vsa2_mj_springs *")
        s.n = n
        for j, link in enumerate(arm.links):
            s.link_qpos[j], s.link_dof[j] = int(m.jnt_qposadr[links[j]]), int(m.jnt_dofadr[links[j]])
            for i in range(2):
                s.rotor_qpos[i][j] = int(m.jnt_qposadr[rotors[i][j]])
                s.rotor_dof[i][j] = int(m.jnt_dofadr[rotors[i][j]])
            v = link.vsa
            p = Params(r_over_l=v.r_over_l, k1=v.k1, k2=v.k2, B=v.B, D=v.D, Dq=v.Dq)
            for name, val in zip(("r_over_l", "k1", "k2", "B", "D", "M", "Dq", "mgd"), p.as_tuple()):
                setattr(s.p[j], name, val)
        self._springs = s
        self._obstacle_geom = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obstacle") if obstacle is not None
                               else -1)
        self.activate()

    def activate(self) -> None:
        """Make this plant's springs MuJoCo's passive callback. The installed configuration is also
        held here (_ACTIVE), so the C never points at a freed one when this plant is collected."""
        rc = self._lib.vsa2_mj_springs_install(self._springs)
        if rc != 0:
            raise compiled.Vsa2Error("vsa2_mj_springs_install", rc)
        _ACTIVE[:] = [self._springs]

    def close(self) -> None:
        """Remove the passive callback (MuJoCo without springs afterwards)."""
        self._lib.vsa2_mj_springs_install(self._ffi.NULL)
        _ACTIVE.clear()

    def spring_forces(self, qpos: np.ndarray) -> np.ndarray:
        """The springs' generalised forces (nv) at qpos: the callback's arithmetic."""
        qpos = np.ascontiguousarray(qpos, dtype=float)
        out = np.zeros(self.model.nv)
        self._lib.vsa2_mj_springs_eval(self._springs, self._ffi.cast("double *", qpos.ctypes.data),
                                       self._ffi.cast("double *", out.ctypes.data))
        return out

    def set_state(self, x: np.ndarray, t: float = 0.0) -> None:
        """Positions and velocities from x (6N, the generated C's layout); resets the time to t."""
        x = np.asarray(x, dtype=float)
        if x.shape != (6 * self.n,) or not np.all(np.isfinite(x)):
            raise ValueError(f"x must be {6 * self.n} finite numbers (theta1, theta2, q, dtheta1, dtheta2, dq)")
        d = self.data
        self._mj.mj_resetData(self.model, d)
        d.qpos[self._qpos] = x[:3 * self.n]
        d.qvel[self._dof] = x[3 * self.n:]
        d.time = t
        self._springs.rc = 0
        self._springs.err_count = 0
        self._mj.mj_forward(self.model, d)

    def state(self) -> np.ndarray:
        """x (6N) of the current state (a new array)."""
        n, x, d = self.n, self._x, self.data
        x[:2 * n] = d.qpos[n:3 * n]
        x[2 * n:3 * n] = d.qpos[:n]
        x[3 * n:5 * n] = d.qvel[n:3 * n]
        x[5 * n:] = d.qvel[:n]
        return x.copy()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, tau: np.ndarray, duration: float) -> None:
        """Advance by `duration` [s] (a whole number of timesteps) with the motor torques tau (2N) held.
        RuntimeError if a spring left the model's domain |theta_i - q| < phi_max on the way."""
        nstep = self._nstep.get(duration)
        if nstep is None:
            nstep = int(round(duration / self.model.opt.timestep))
            if nstep < 1 or not math.isclose(nstep * self.model.opt.timestep, duration, rel_tol=1e-9):
                raise ValueError(f"duration = {duration!r} s is invalid: must be a positive multiple of the "
                                 f"timestep {self.model.opt.timestep} s")
            self._nstep[duration] = nstep
        self.data.qfrc_applied[self.n:3 * self.n] = tau
        self._mj.mj_step(self.model, self.data, nstep)
        if self._springs.rc != 0:
            s = self._springs
            raise RuntimeError(f"MuJoCo plant: joint {s.err_joint + 1}, side {s.err_side}: the deflection left the "
                               f"model's domain |theta_i - q| < phi_max (vsa2_spring code {s.rc}) near t = "
                               f"{self.time:.4f} s")

    def in_contact(self) -> bool:
        """Whether a link touches the obstacle at the current state: MuJoCo's collision detection run
        on it (after mj_step, its contacts are those of the step's first evaluation, one timestep old)."""
        self._mj.mj_kinematics(self.model, self.data)
        self._mj.mj_collision(self.model, self.data)
        return int(self.data.ncon) > 0

    def contact_torque(self) -> np.ndarray:
        """Joint torques of the contact forces (N): MuJoCo's constraint forces at the link hinges."""
        return np.array(self.data.qfrc_constraint[self._link_dof])

    def distance(self) -> float:
        """Signed distance between the links and the obstacle [length] (negative: penetration)."""
        if self._obstacle_geom < 0:
            return math.inf
        mj, m, d = self._mj, self.model, self.data
        best = math.inf
        for g in range(m.ngeom):
            if g != self._obstacle_geom and m.geom_contype[g]:
                best = min(best, mj.mj_geomDistance(m, d, g, self._obstacle_geom, 1.0, None))
        return best
