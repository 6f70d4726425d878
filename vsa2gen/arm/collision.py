"""`arm-collision`: any arm description (`--arm FILE` or `--urdf FILE`) moves, meets a sphere with one
of its links, detects it by the vector residual (21) and reacts, on the builtin plant or in MuJoCo.

    vsa2gen simulate arm-collision --arm arms/arm2.toml --engine mujoco --law robust --out DIR

Closed loop as the firmware runs it: every control period (1 kHz) the generated C of the arm (compiled
with cffi, in double) gets the sampled state and returns the motor torques, held over the period; the
residual runs at the same rate. Free motion: every joint follows a C4 smoothstep from q_start to q_goal
(derivatives up to d4q, the kernels' reference layout) at a constant device stiffness sigma; the start is
at rest and matched (each joint's two deflections hold its gravity torque at that stiffness). The
obstacle is a sphere touching link `link`'s surface at the fraction `s` of its length at the reference
pose of time t_touch, placed along that point's velocity (so the link runs into it).

Controllers. Robust law: the generated arm runtime (vsa2gen.arm.runtime, `vsa2_<arm>_step`: clock,
residual (21), detection on |r_j| > r_coll_j, stiffness drop to sigma_react over t_drop, retract by
`retract` along the residual's direction over t_retract, guard, saturation, safe output), configured
from Config; its move is the same smoothstep. Paper law (N <= 2): tracking (12)+(13) and the
directional reaction (17) with the residual vector over the generated kernels, detection as above,
stiffness blended to each joint's lowest level that still holds gravity at the detection pose with
phi_min of antagonistic deflection (scenario.lowest_feasible_sigma); the runtime does not run it.

Pass (the campaign's rule): detected, not before the first contact, within 10 ms of it; no fault (no latched
runtime fault, every paper-law call returned 0, the plant stayed inside the model's domain); at the end out of
contact and at rest (max |dq| over the last 0.1 s below rest_tol).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import compiled, params
from ..gains import (
    FIRMWARE_TRACKING,
    PAPER_REACTION,
    reaction_gains,
    tracking_gains,
)
from . import engines, mjcf
from .description import Arm
from .kernel_loop import KernelLoop

NAME = "arm-collision"
LAWS = ("robust", "paper")
KEYS = ("engine", "law", "fault_rc", "detect_delay_s", "max_tracking_error_rad", "sigma_final", "realtime_factor")
DETECT_WITHIN_S = 0.010
TIME_TOL = 1e-9     # [s] below a physics step: times compared are sums of steps (float)
FAULT_DOMAIN = -2   # VSA2_E_RANGE: the plant left |theta_i - q| < phi_max (the C's code for a deflection out of range)


@dataclass(frozen=True)
class Placement:
    """Where the obstacle is: on link `link` (0-based), at fraction s of its length, touching at the
    reference pose of time t_touch [s]; radius [length]."""

    link: int
    s: float
    t_touch: float
    radius: float


@dataclass(frozen=True)
class Config:
    """Every choice of one run (angles rad, time s, the arm's units otherwise). Tuples are per joint."""

    q_start: tuple[float, ...]
    q_goal: tuple[float, ...]
    sigma: float                          # device stiffness reference of every joint in free motion
    r_coll: tuple[float, ...]             # detection thresholds [torque]
    placement: Placement | None
    link_radius: float
    t_move: float = 0.2                   # the move starts here ...
    move_time: float = 1.5                # ... and lasts this long
    duration: float = 2.5
    rate_hz: float = 1000.0
    kI: float = 1000.0                    # residual gain [1/s]
    retract: float = 0.1                  # reaction: joint-space retraction along r / |r| [rad]
    t_retract: float = 0.3
    t_drop: float = 0.05                  # stiffness blend after detection
    phi_min: float = 0.3                  # least antagonistic deflection at the lowest stiffness
    lim: tuple[float, float] = (0.05, 1.05)   # robust law's deflection band (phi_lo, phi_hi)
    rest_tol: float = 0.01                # [rad/s]
    substeps: int = 1                     # physics steps per control period (RK4: 1 ms at 1 kHz)
    solref: tuple[float, float] = (0.005, 1.0)
    kR: float = 1.0e4                     # paper law's reaction gain
    sigma_react: tuple[float, ...] = ()   # robust law (runtime): stiffness after detection per joint
    tau_max: float = 2000.0               # robust law (runtime): motor torque limit [torque]


def default_config(arm: Arm, placement: Placement | None | str = "default") -> Config:
    """The scenario's choices for `arm`: arm2 (planar 2-link) the free move of the robust-law test
    (q 0 -> (60, 30) deg at 2000 N mm/rad), obstacle at 0.8 of link 2; the UR5 (6 joints) about its upright
    pose; any other arm a 0.3 rad move of every joint from q = 0 at its springs' stiffness at +-0.5 rad.
    placement: "default" (the arm's default obstacle), None (no obstacle) or a Placement."""
    n = arm.n
    if arm.kind == "planar" and n == 2:
        cfg = Config(q_start=(0.0, 0.0), q_goal=(math.pi / 3, math.pi / 6), sigma=2000.0, r_coll=(2.0, 2.0),
                     placement=None, link_radius=0.01)
        default = Placement(link=1, s=0.8, t_touch=0.2 + 0.75, radius=0.03)
    elif n == 6 and arm.name.startswith("ur5"):
        up = (0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0)
        cfg = Config(q_start=up, q_goal=tuple(u + d for u, d in zip(up, (0.4, 0.25, -0.3, 0.3, 0.4, 0.5))),
                     sigma=1.2e5, r_coll=(50.0,) * 6, placement=None, link_radius=0.04, retract=0.05,
                     duration=4.0, tau_max=1.0e5, sigma_react=(0.85 * 1.2e5,) * 6)
        default = Placement(link=2, s=0.7, t_touch=0.2 + 0.8, radius=0.05)
    else:
        sig = 2 * sum(float(_side_sigma(arm, 0, side, phi)) for side, phi in ((1, 0.5), (2, -0.5)))
        cfg = Config(q_start=(0.0,) * n, q_goal=(0.3,) * n, sigma=sig, r_coll=(2.0,) * n, placement=None,
                     link_radius=0.01)
        default = Placement(link=n - 1, s=0.8, t_touch=0.2 + 0.75, radius=0.03)
    if not cfg.sigma_react:
        cfg = replace(cfg, sigma_react=(0.6 * cfg.sigma,) * n)
    return replace(cfg, placement=default if placement == "default" else placement)


def _p1(arm: Arm, j: int) -> params.Params:
    v = arm.links[j].vsa
    return params.Params(r_over_l=v.r_over_l, k1=v.k1, k2=v.k2, B=v.B, D=v.D, Dq=v.Dq)


def _side_sigma(arm: Arm, j: int, side: int, phi: float) -> float:
    return float(compiled.load("f64").spring(_p1(arm, j), side, phi)[2])


# ---- reference and kinematics ----

def smoothstep(t: float, t0: float, T: float) -> np.ndarray:
    """C4 smoothstep s(u), u = (t - t0)/T clipped to [0, 1], and its four time derivatives (5)."""
    u = min(max((t - t0) / T, 0.0), 1.0)
    inside = 0.0 < u < 1.0
    s = u ** 5 * (126 - 420 * u + 540 * u ** 2 - 315 * u ** 3 + 70 * u ** 4)
    d1 = 630 * u ** 4 * (1 - u) ** 4 / T if inside else 0.0
    d2 = 2520 * u ** 3 * (1 - u) ** 3 * (1 - 2 * u) / T ** 2 if inside else 0.0
    d3 = 2520 * u ** 2 * (1 - u) ** 2 * (3 - 14 * u + 14 * u * u) / T ** 3 if inside else 0.0
    d4 = 15120 * u * (1 - u) * (1 - 2 * u) * (1 - 7 * u + 7 * u * u) / T ** 4 if inside else 0.0
    return np.array([s, d1, d2, d3, d4])


def move(a: np.ndarray, b: np.ndarray, t: float, t0: float, T: float) -> np.ndarray:
    """qd[5N] (derivative-major) of the smoothstep from a to b starting at t0, lasting T."""
    return Move(a, b, t0, T)(t)


class Move:
    """move() with its constant parts made once (it is evaluated every control period)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, t0: float, T: float):
        n = len(a)
        self.t0, self.T, self.n = t0, T, n
        self.base = np.concatenate([np.asarray(a, float), np.zeros(4 * n)])
        self.span = np.tile(np.asarray(b, float) - np.asarray(a, float), 5)

    def __call__(self, t: float) -> np.ndarray:
        return self.base + self.span * np.repeat(smoothstep(t, self.t0, self.T), self.n)


def link_frames(arm: Arm, q: np.ndarray) -> list[np.ndarray]:
    """World frames (4x4) of the link bodies at q (mjcf.body_offsets with the joint rotations)."""
    out, T = [], np.eye(4)
    for off, qj in zip(mjcf.body_offsets(arm), q):
        c, s = math.cos(qj), math.sin(qj)
        R = np.eye(4)
        R[:2, :2] = [[c, -s], [s, c]]
        T = T @ off @ R
        out.append(T)
    return out


def segments(arm: Arm, q: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(link, start, end) of every link capsule's axis in the world at q (as mjcf._capsules)."""
    out = []
    for j, (T, link) in enumerate(zip(link_frames(arm, q), arm.links)):
        o = T[:3, 3]
        if link.d != 0.0:
            out.append((j, o - T[:3, 2] * link.d, o))
        if link.a != 0.0:
            out.append((j, o, o + T[:3, 0] * link.a))
    return out


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    u = min(max(float((p - a) @ ab / (ab @ ab)), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + u * ab)))


def clearance(arm: Arm, q: np.ndarray, ob: mjcf.Obstacle, link_radius: float) -> float:
    """Least distance between the link capsules and the obstacle at q [length] (< 0: penetration)."""
    c = np.array(ob.centre)
    return min(_point_segment(c, a, b) for _, a, b in segments(arm, q)) - ob.radius - link_radius


def link_point(arm: Arm, q: np.ndarray, link: int, s: float) -> np.ndarray:
    """The point at fraction s along link `link`'s segments (the d part, then the a part)."""
    segs = [(a, b) for j, a, b in segments(arm, q) if j == link]
    if not segs:
        raise ValueError(f"placement link = {link} is invalid: link {link + 1} has no length (a = d = 0)")
    lengths = [float(np.linalg.norm(b - a)) for a, b in segs]
    at = s * sum(lengths)
    for i, ((a, b), L) in enumerate(zip(segs, lengths)):
        if at <= L or i == len(segs) - 1:
            return a + (b - a) * min(at / L, 1.0)
        at -= L
    raise ValueError(f"placement s = {s} is invalid: must be in [0, 1]")


def point_speed(arm: Arm, cfg: Config) -> float:
    """Speed of cfg.placement's point at t_touch along the free reference [length/s]."""
    pm = cfg.placement
    a, b = np.array(cfg.q_start), np.array(cfg.q_goal)
    eps = 1e-4
    p = [link_point(arm, move(a, b, pm.t_touch + e, cfg.t_move, cfg.move_time)[:arm.n], pm.link, pm.s) for e in (-eps, eps)]
    return float(np.linalg.norm(p[1] - p[0]) / (2 * eps))


def place(arm: Arm, cfg: Config) -> mjcf.Obstacle | None:
    """The obstacle of cfg.placement (module doc); ValueError if it touches the arm at the start pose."""
    pm = cfg.placement
    if pm is None:
        return None
    if not 0 <= pm.link < arm.n:
        raise ValueError(f"placement link = {pm.link} is invalid: must be in [0, {arm.n - 1}]")
    a, b = np.array(cfg.q_start), np.array(cfg.q_goal)
    q = lambda t: move(a, b, t, cfg.t_move, cfg.move_time)[:arm.n]  # noqa: E731
    eps = 1e-4
    p = link_point(arm, q(pm.t_touch), pm.link, pm.s)
    v = (link_point(arm, q(pm.t_touch + eps), pm.link, pm.s) - link_point(arm, q(pm.t_touch - eps), pm.link, pm.s))
    if float(np.linalg.norm(v)) < 1e-12:
        raise ValueError(f"placement {pm} is invalid: the point does not move at t_touch")
    c = p + (pm.radius + cfg.link_radius) * v / np.linalg.norm(v)
    if arm.kind == "planar":
        c[2] = 0.0
    ob = mjcf.Obstacle(tuple(float(x) for x in c), pm.radius, solref=cfg.solref)
    if clearance(arm, a, ob, cfg.link_radius) <= 0:
        raise ValueError(f"placement {pm} is invalid: the obstacle touches the arm at the start pose")
    return ob


# ---- the controller's side ----

_BUILDS: dict[tuple[Arm, str], tuple[Path | None, str]] = {}


def kernel_build(arm: Arm, law: str) -> tuple[Path | None, str]:
    """(folder, optimisation) of the generated C of `arm` with `law`: generated/ (None) for the shipped
    arm2 (both laws and the runtime), else rendered once per description into the build folder
    (compiled.build_dir() / "arm-kernels", named by the text's hash) and compiled at -O1."""
    key = (arm, law)
    if key not in _BUILDS:
        import hashlib

        from ..render import write
        from . import render
        from .description import load

        shipped = load(render.arm_file("arm2"))
        if arm.name == "arm2" and shipped.replace(links=arm.links, gravity=arm.gravity) == arm:
            _BUILDS[key] = (None, "-O2")
        else:
            files = render.render(arm, laws=(law,))
            tag = hashlib.sha256("".join(files[k] for k in sorted(files)).encode()).hexdigest()[:12]
            folder = (compiled.build_dir() / "arm-kernels" / f"{arm.prefix}_{tag}").resolve()
            write(files, folder)
            _BUILDS[key] = (folder, "-O1")
    return _BUILDS[key]


def kernels(arm: Arm, law: str):
    """The compiled library (vsa2gen.arm.library, double) of kernel_build(arm, law)."""
    from . import library

    folder, opt = kernel_build(arm, law)
    return library.load(arm, "f64", folder=folder, opt=opt)


def matched_start(one: compiled.Library, arm: Arm, q: np.ndarray, g: np.ndarray, sigma: float) -> np.ndarray:
    """x at rest at q: per joint the deflections (phi1, phi2) with 2 (T1 + T2) = g_j and device
    stiffness 2 (sigma1 + sigma2) = sigma (Newton on the model's springs, vsa2_spring)."""
    from .scenario import symmetric_preload

    n = arm.n
    th1, th2 = np.zeros(n), np.zeros(n)
    for j in range(n):
        p1 = _p1(arm, j)
        pm = 0.999 * p1.phi_max

        def residual(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            s1, s2 = one.spring(p1, 1, v[0]), one.spring(p1, 2, v[1])
            return (np.array([2 * (s1[1] + s2[1]) - g[j], 2 * (s1[2] + s2[2]) - sigma]),
                    2 * np.array([[s1[2], s2[2]], [s1[3], s2[3]]]))

        pre = symmetric_preload(one, p1, sigma)
        x = np.array([pre, -pre])
        F, J = residual(x)
        for _ in range(100):   # Newton with backtracking inside the domain
            step, lam = np.linalg.solve(J, F), 1.0
            while lam > 1e-6:
                y = x - lam * step
                if np.abs(y).max() < pm:
                    Fy, Jy = residual(y)
                    if np.abs(Fy).max() < np.abs(F).max() or lam < 1e-3:
                        break
                lam *= 0.5
            x, F, J = y, Fy, Jy
            if np.abs(F).max() <= 1e-9 * max(1.0, sigma, abs(g[j])):
                break
        if np.abs(F).max() > 1e-6 * max(1.0, sigma, abs(g[j])):
            raise ValueError(f"joint {j + 1}: no matched start (gravity torque {g[j]:.4g}, sigma {sigma:.4g}) "
                             "within the springs' range")
        th1[j], th2[j] = q[j] + x[0], q[j] + x[1]
    return np.concatenate([th1, th2, q, np.zeros(3 * n)])


def device_sigma(one: compiled.Library, arm: Arm, x: np.ndarray) -> list[float]:
    """2 (sigma1(phi1) + sigma2(phi2)) per joint at x (the model's springs)."""
    n = arm.n
    q = x[2 * n:3 * n]
    return [float(2 * (one.spring(_p1(arm, j), 1, x[j] - q[j])[2] + one.spring(_p1(arm, j), 2, x[n + j] - q[j])[2]))
            for j in range(n)]


class RuntimeController:
    """The robust law through the generated arm runtime (vsa2gen.arm.runtime: clock, residual,
    detection, stiffness drop and retract, guard, safe output), configured from cfg."""

    def __init__(self, arm: Arm, cfg: Config, x0: np.ndarray, dt: float):
        from . import runtime

        n = arm.n
        folder, opt = kernel_build(arm, "robust")
        rl = runtime.load_runtime(arm, "f64", folder, opt)
        rc = rl.default_config(dt=dt).replace(
            q_move=tuple(float(g - s) for g, s in zip(cfg.q_goal, cfg.q_start)), move_start=cfg.t_move,
            move_duration=cfg.move_time, sigma_d=(cfg.sigma,) * n, r_coll=tuple(cfg.r_coll), kI=(cfg.kI,) * n,
            phi_lim=(cfg.lim[0],) * n + (cfg.lim[1],) * n, sigma_react=tuple(cfg.sigma_react), t_drop=cfg.t_drop,
            retract=cfg.retract, t_retract=cfg.t_retract, tau_max=(cfg.tau_max,) * n)
        self.rt = rl.runtime(rc, x0)
        ffi = rl.ffi
        self._qd = np.frombuffer(ffi.buffer(self.rt.c.qd), dtype=float)[:n]
        self._r = np.frombuffer(ffi.buffer(self.rt.c.r_filtered), dtype=float)
        self.k_detect: int | None = None
        self.k = 0
        self.sigma_low = None

    def step(self, x: np.ndarray) -> np.ndarray:
        tau = self.rt.step(x)
        if self.k_detect is None and self.rt.c.detected:
            self.k_detect = self.k
            self.sigma_low = np.array(self.rt.cfg.sigma_react)
        self.k += 1
        return tau

    @property
    def fault_rc(self) -> int:
        return int(self.rt.c.fault_rc)

    @property
    def fault_where(self) -> str | None:
        from .runtime import fault_names

        f = int(self.rt.c.faults)
        return ", ".join(fault_names(f)) if f else None

    def qd(self) -> np.ndarray:
        return self._qd

    def residual(self) -> np.ndarray:
        return self._r


class PaperController:
    """The paper's law (tracking (12)+(13), reaction (17) with the residual vector) over the
    generated kernels, with detection and the stiffness drop of the module doc (the runtime does not
    run this law)."""

    def __init__(self, arm: Arm, cfg: Config, x0: np.ndarray, dt: float):
        from .scenario import lowest_feasible_sigma

        n = arm.n
        self.arm, self.cfg, self.n, self.dt = arm, cfg, n, dt
        self.lib = lib = kernels(arm, "paper")
        self.one = compiled.load("f64")
        self.p = lib.arm_params(arm)
        self._lowest = lowest_feasible_sigma
        self.kl = k_ = KernelLoop(lib, self.p)
        k_.x[:] = x0
        if k_.observer_init(np.full(n, cfg.kI), dt) != 0:
            raise ValueError(f"observer_init rejected the start state or kI = {cfg.kI}")
        kq1, ks1 = tracking_gains(FIRMWARE_TRACKING.q, FIRMWARE_TRACKING.s)
        k_.kq[:], k_.ks[:] = np.repeat(np.array(kq1), n), np.repeat(np.array(ks1), n)
        k_.kr[:], k_.kR[:] = np.repeat(np.array(reaction_gains(PAPER_REACTION)), n), cfg.kR
        self.ref = Move(np.array(cfg.q_start, float), np.array(cfg.q_goal, float), cfg.t_move, cfg.move_time)
        self.sd_track = np.concatenate([np.full(n, cfg.sigma), np.zeros(2 * n)])
        self.r_coll = np.array(cfg.r_coll, float)
        self.k, self.k_detect, self.fault_rc, self.fault_where = 0, None, 0, None
        self.sigma_low = None

    def step(self, x: np.ndarray) -> np.ndarray:
        from .scenario import _blend

        k_, n, t = self.kl, self.n, self.k * self.dt
        self.k += 1
        if self.fault_rc != 0:
            return np.zeros(2 * n)
        k_.x[:] = x
        if self.k > 1 and k_.observer_step() != 0:
            self.fault_rc, self.fault_where = -1, "observer_step"
            return np.zeros(2 * n)
        if self.k_detect is None and np.max(np.abs(k_.r) / self.r_coll) > 1.0:
            self.k_detect = self.k - 1
            self.t_detect = t
            q_D = x[2 * n:3 * n]
            g = self.lib.inverse_dynamics(self.p, q_D, np.zeros(n), np.zeros(n))
            self.sigma_low = np.array([self._lowest(self.one, _p1(self.arm, j), g[j], self.cfg.phi_min)
                                       for j in range(n)])
        k_.qd[:] = self.ref(t)
        if self.k_detect is None:
            k_.sd[:] = self.sd_track
            rc = k_.track()
        else:
            k_.sd[:] = _blend(t, self.t_detect, self.cfg.t_drop, self.sd_track[:n], self.sigma_low)
            rc = k_.react()
        if rc != 0:
            self.fault_rc, self.fault_where = rc, "paper law " + ("react" if self.k_detect is not None else "track")
            return np.zeros(2 * n)
        return k_.tau.copy()

    def qd(self) -> np.ndarray:
        return self.kl.qd[:self.n]

    def residual(self) -> np.ndarray:
        return self.kl.r


def simulate(arm: Arm, cfg: Config, engine: str = "mujoco", law: str = "robust") -> dict[str, Any]:
    """One closed-loop run (module doc); returns the result dict (KEYS first, then details, "pass")
    and the time series (t, q, qd, dq, r: arrays per control period) under "_trace"."""
    if law not in LAWS:
        raise ValueError(f"law {law!r} is invalid: must be one of {', '.join(LAWS)}")
    n, dt = arm.n, 1.0 / cfg.rate_hz
    one = compiled.load("f64")
    lib = kernels(arm, law)
    a = np.array(cfg.q_start, float)
    g0 = lib.inverse_dynamics(lib.arm_params(arm), a, np.zeros(n), np.zeros(n))
    x = matched_start(one, arm, a, g0, cfg.sigma)
    ob = place(arm, cfg)
    plant = engines.make(engine, arm, ob, engines.Physics(substeps=cfg.substeps, link_radius=cfg.link_radius), dt)
    plant.set_state(x)
    ctl = (RuntimeController if law == "robust" else PaperController)(arm, cfg, x, dt)
    steps = int(round(cfg.duration * cfg.rate_hz))
    T = np.arange(steps) * dt
    Q, QD, DQ, R = (np.zeros((steps, n)) for _ in range(4))
    domain = None
    done = steps
    wall0 = time.perf_counter()
    for k in range(steps):
        x = plant.state()
        tau = ctl.step(x)
        Q[k], DQ[k], QD[k], R[k] = x[2 * n:3 * n], x[5 * n:], ctl.qd(), ctl.residual()
        try:
            plant.step(tau, dt)
        except RuntimeError as e:
            domain, done = str(e), k + 1
            break
    wall = time.perf_counter() - wall0
    T, Q, QD, DQ, R = T[:done], Q[:done], QD[:done], DQ[:done], R[:done]
    x = plant.state()
    t_c = plant.first_contact
    t_detect = None if ctl.k_detect is None else ctl.k_detect * dt
    fault = ctl.fault_rc if ctl.fault_rc != 0 else (FAULT_DOMAIN if domain else 0)
    before = T < (t_c - TIME_TOL if t_c is not None else math.inf)
    last = T >= T[-1] - 0.1
    delay = round(t_detect - t_c, 9) + 0.0 if (t_detect is not None and t_c is not None) else None
    in_contact_end = bool(plant.in_contact()) if ob is not None else False
    out = {
        "engine": engine,
        "law": law,
        "fault_rc": int(fault),
        "detect_delay_s": delay,
        "max_tracking_error_rad": float(np.abs(Q[before] - QD[before]).max()) if before.any() else None,
        "sigma_final": device_sigma(one, arm, x) if domain is None else None,
        "realtime_factor": done * dt / wall,
        "arm": arm.name,
        "joints": n,
        "fault_where": domain or ctl.fault_where,
        "t_contact_s": t_c,
        "t_detect_s": t_detect,
        "false_alarm": bool(t_detect is not None and (t_c is None or t_detect < t_c - TIME_TOL)),
        "in_contact_at_end": in_contact_end,
        "clearance_at_end": clearance(arm, x[2 * n:3 * n], ob, cfg.link_radius) if ob is not None else None,
        "max_abs_dq_last_0_1_s": float(np.abs(DQ[last]).max()),
        "at_rest": bool(float(np.abs(DQ[last]).max()) < cfg.rest_tol),
        "max_residual_before_contact": float(np.abs(R[before]).max()) if before.any() else None,
        "sigma_low": None if ctl.sigma_low is None else [float(v) for v in ctl.sigma_low],
        "obstacle": None if ob is None else {"centre": list(ob.centre), "radius": ob.radius},
        "simulated_s": done * dt,
        "wall_s": wall,
    }
    out["pass"] = passed(out)
    out["_trace"] = {"t": T, "q": Q, "qd": QD, "dq": DQ, "r": R}
    return out


def passed(res: dict[str, Any]) -> bool:
    """The campaign's rule (module doc) on a result dict."""
    d = res["detect_delay_s"]
    return bool(res["fault_rc"] == 0 and d is not None and 0.0 <= d <= DETECT_WITHIN_S and not res["false_alarm"]
                and not res["in_contact_at_end"] and res["at_rest"])


def load_arm(arm_file: Path | None = None, urdf_file: Path | None = None, vsa_file: Path | None = None) -> Arm:
    """The arm of `--arm FILE` or `--urdf FILE [--vsa FILE]` (exactly one), default arms/arm2.toml."""
    from . import description, render, urdf

    if arm_file is not None and urdf_file is not None:
        raise ValueError("--arm and --urdf exclude each other: give one")
    if vsa_file is not None and urdf_file is None:
        raise ValueError("--vsa applies to --urdf only")
    if urdf_file is not None:
        return urdf.load(urdf_file, vsa_file)
    return description.load(arm_file if arm_file is not None else render.arm_file("arm2"))


def run(out_dir: Path, arm: Arm, engine: str = "mujoco", law: str = "robust", cfg: Config | None = None,
        rate_hz: float | None = None) -> dict[str, Any]:
    """Run arm-collision; writes out_dir/arm-collision.json (exactly KEYS), out_dir/arm-collision-details.json
    (the rest, the configuration, pass) and out_dir/arm-collision.png; returns the KEYS, "metrics" (the KEYS
    and pass, for the simulation report) and "details"."""
    if law == "paper" and arm.n > 2:
        raise ValueError(f"law 'paper' is invalid for arm {arm.name!r} ({arm.n} joints): the paper's law is built for "
                         "N <= 2 only (its C grows as N^3, docs/arm.md); use --law robust")
    cfg = cfg or default_config(arm)
    if rate_hz is not None:
        cfg = replace(cfg, rate_hz=float(rate_hz))
    res = simulate(arm, cfg, engine, law)
    trace = res.pop("_trace")
    from ..sim import api  # the time series of vsa2gen.sim.run("arm-collision")

    api.record({"t": trace["t"], "r": trace["r"], "q_d": trace["qd"]})
    main = {k: _jsonable(res[k]) for k in KEYS}
    details = _jsonable({k: v for k, v in res.items() if k not in KEYS})
    details["config"] = _jsonable(asdict(cfg))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{NAME}.json").write_text(json.dumps(main, indent=2) + "\n")
    (out_dir / f"{NAME}-details.json").write_text(json.dumps(details, indent=2) + "\n")
    plot(arm, res, trace, out_dir / f"{NAME}.png")
    return {**main, "metrics": {**main, "pass": bool(res["pass"])}, "details": details}


def plot(arm: Arm, res: dict[str, Any], tr: dict[str, np.ndarray], path: Path) -> None:
    """Tracking error and residual per joint against time, detection and first contact marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for j in range(arm.n):
        ax[0].plot(tr["t"], tr["q"][:, j] - tr["qd"][:, j], label=f"q{j + 1} - q{j + 1},d")
        ax[1].plot(tr["t"], tr["r"][:, j], label=f"r{j + 1}")
    for a_ in ax:
        for t, style in ((res["t_contact_s"], "--"), (res["t_detect_s"], ":")):
            if t is not None:
                a_.axvline(t, color="k", lw=0.7, ls=style)
        a_.grid(alpha=0.3)
        a_.legend(fontsize=7, ncol=min(arm.n, 3))
    ax[0].set_ylabel("tracking error [rad]")
    ax[1].set_ylabel("residual (21) [torque]")
    ax[1].set_xlabel("t [s] (dashed: first contact, dotted: detection)")
    fig.suptitle(f"{NAME}: {arm.name}, law {res['law']}, engine {res['engine']}: detection delay "
                 f"{res['detect_delay_s']} s, fault_rc {res['fault_rc']}, pass {res['pass']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v



def bench(arm: Arm, runs: int = 5, engine: str = "mujoco") -> dict[str, Any]:
    """Realtime factor of the default scenario with the robust law: `runs` runs (after one warm-up), their
    median and range (speed by medians: the machine is shared)."""
    cfg = default_config(arm)
    simulate(arm, cfg, engine, "robust")
    rtf = sorted(simulate(arm, cfg, engine, "robust")["realtime_factor"] for _ in range(runs))
    return {"arm": arm.name, "joints": arm.n, "engine": engine, "rate_hz": cfg.rate_hz, "runs": runs,
            "realtime_factor_median": float(np.median(rtf)), "min": rtf[0], "max": rtf[-1]}


if __name__ == "__main__":  # python -m vsa2gen.arm.collision [--urdf F --vsa T | --arm F]: the bench
    import argparse

    ap = argparse.ArgumentParser(description="realtime factor of arm-collision (robust law, MuJoCo): median of runs")
    ap.add_argument("--arm", type=Path)
    ap.add_argument("--urdf", type=Path)
    ap.add_argument("--vsa", type=Path)
    ap.add_argument("--runs", type=int, default=5)
    a = ap.parse_args()
    print(json.dumps(bench(load_arm(a.arm, a.urdf, a.vsa), a.runs)))
