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

Detection: max_j |r_j| / r_coll_j > 1. Reaction, robust law: every joint's stiffness reference blends
(quintic, t_drop) to its lowest level that still holds gravity at the detection pose with phi_min of
antagonistic deflection (scenario.lowest_feasible_sigma), and the position reference retracts from the
measured q_D along the residual's direction, q_D + retract r / |r| (the arm yields to the contact torque,
which points away from the obstacle), by a C4 smoothstep over t_retract, then holds. Paper law: the
directional reaction (17) with the residual vector (react kernel), stiffness as above.

Pass (the campaign's rule): detected, not before the first contact, within 10 ms of it; no fault (every C
call returned 0 and the plant stayed inside the model's domain); at the end out of contact and at rest
(max |dq| over the last 0.1 s below rest_tol).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import compiled, params
from ..gains import (FIRMWARE_TRACKING, PAPER_REACTION, ROBUST_MOTOR_POLES, motor_gains, reaction_gains,
                     tracking_gains)
from . import engines, mjcf
from .kernel_loop import KernelLoop
from .description import Arm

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


def default_config(arm: Arm, placement: Placement | None = "default") -> Config:  # type: ignore[assignment]
    """The scenario's choices for `arm`: arm2 (planar 2-link) the free move of the robust-law test
    (q 0 -> (60, 30) deg at 2000 N mm/rad), obstacle at 0.8 of link 2; the UR5 (6 joints) about its upright
    pose; any other arm a 0.3 rad move of every joint from q = 0 at its springs' stiffness at +-0.5 rad."""
    n = arm.n
    if arm.kind == "planar" and n == 2:
        cfg = Config(q_start=(0.0, 0.0), q_goal=(math.pi / 3, math.pi / 6), sigma=2000.0, r_coll=(2.0, 2.0),
                     placement=None, link_radius=0.01)
        default = Placement(link=1, s=0.8, t_touch=0.2 + 0.75, radius=0.03)
    elif n == 6 and arm.name.startswith("ur5"):
        up = (0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0)
        cfg = Config(q_start=up, q_goal=tuple(u + d for u, d in zip(up, (0.4, 0.25, -0.3, 0.3, 0.4, 0.5))),
                     sigma=1.2e5, r_coll=(300.0,) * 6, placement=None, link_radius=0.04, retract=0.05)
        default = Placement(link=2, s=0.7, t_touch=0.2 + 0.8, radius=0.05)
    else:
        sig = 2 * sum(float(_side_sigma(arm, 0, side, phi)) for side, phi in ((1, 0.5), (2, -0.5)))
        cfg = Config(q_start=(0.0,) * n, q_goal=(0.3,) * n, sigma=sig, r_coll=(2.0,) * n, placement=None,
                     link_radius=0.01)
        default = Placement(link=n - 1, s=0.8, t_touch=0.2 + 0.75, radius=0.03)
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

_KERNELS: dict[tuple[Arm, str], Any] = {}


def kernels(arm: Arm, law: str):
    """The compiled C of `arm` with `law` (vsa2gen.arm.library): generated/ for the shipped arm2,
    else rendered into the build folder (compiled.build_dir() / "arm-kernels") once per description."""
    if (arm, law) not in _KERNELS:
        _KERNELS[(arm, law)] = _kernels(arm, law)
    return _KERNELS[(arm, law)]


def _kernels(arm: Arm, law: str):
    from . import library, render
    from .description import load

    shipped = render.arm_file("arm2")
    if arm.name == "arm2" and load(shipped).replace(links=arm.links, gravity=arm.gravity) == arm:
        return library.load(arm, "f64")
    from ..render import write

    files = render.render(arm, laws=(law,))
    import hashlib

    tag = hashlib.sha256("".join(files[k] for k in sorted(files)).encode()).hexdigest()[:12]
    folder = compiled.build_dir() / "arm-kernels" / f"{arm.prefix}_{tag}"
    write(files, folder)
    return library.load(arm, "f64", folder=folder.resolve(), opt="-O1")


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


@dataclass
class Trace:
    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    qd: list = field(default_factory=list)
    dq: list = field(default_factory=list)
    r: list = field(default_factory=list)


def simulate(arm: Arm, cfg: Config, engine: str = "mujoco", law: str = "robust") -> dict[str, Any]:
    """One closed-loop run (module doc); returns the result dict (KEYS first, then details) and
    the trace under "_trace"."""
    from .scenario import _blend, lowest_feasible_sigma as lowest

    if law not in LAWS:
        raise ValueError(f"law {law!r} is invalid: must be one of {', '.join(LAWS)}")
    n, dt = arm.n, 1.0 / cfg.rate_hz
    lib = kernels(arm, law)
    one = compiled.load("f64")
    p = lib.arm_params(arm)
    a, b = np.array(cfg.q_start, float), np.array(cfg.q_goal, float)
    g0 = lib.inverse_dynamics(p, a, np.zeros(n), np.zeros(n))
    x = matched_start(one, arm, a, g0, cfg.sigma)
    ob = place(arm, cfg)
    plant = engines.make(engine, arm, ob, engines.Physics(substeps=cfg.substeps, link_radius=cfg.link_radius), dt)
    plant.set_state(x)
    k_ = KernelLoop(lib, p)
    k_.x[:] = x
    if k_.observer_init(np.full(n, cfg.kI), dt) != 0:
        raise ValueError(f"observer_init rejected the start state or kI = {cfg.kI}")
    k_.km[:] = np.repeat(np.array(motor_gains(ROBUST_MOTOR_POLES)), n)
    k_.lim[:] = np.repeat(np.array(cfg.lim), n)
    kq1, ks1 = tracking_gains(FIRMWARE_TRACKING.q, FIRMWARE_TRACKING.s)
    k_.kq[:], k_.ks[:] = np.repeat(np.array(kq1), n), np.repeat(np.array(ks1), n)
    k_.kr[:], k_.kR[:] = np.repeat(np.array(reaction_gains(PAPER_REACTION)), n), cfg.kR
    k_.phi0[:] = x[:2 * n] - np.tile(x[2 * n:3 * n], 2)
    r_coll = np.array(cfg.r_coll, float)
    sd_track = np.concatenate([np.full(n, cfg.sigma), np.zeros(2 * n)])
    ref = Move(a, b, cfg.t_move, cfg.move_time)
    steps = int(round(cfg.duration * cfg.rate_hz))
    mode, t_detect, fault, fault_where = "track", None, 0, None
    q_D = sigma_low = None
    tr = Trace()
    law_call = k_.robust if law == "robust" else k_.track
    wall0 = time.perf_counter()
    for k in range(steps):
        t = k * dt
        x = plant.state()
        k_.x[:] = x
        if k > 0:
            rc = k_.observer_step()
            if rc != 0:
                fault, fault_where = rc, "observer_step"
                break
        r = k_.r
        if mode == "track" and np.max(np.abs(r) / r_coll) > 1.0:
            mode, t_detect = "react", t
            q_D = x[2 * n:3 * n].copy()
            ref = Move(q_D, q_D + cfg.retract * r / np.linalg.norm(r), t, cfg.t_retract)
            g = lib.inverse_dynamics(p, q_D, np.zeros(n), np.zeros(n))
            sigma_low = np.array([lowest(one, _p1(arm, j), g[j], cfg.phi_min) for j in range(n)])
            if law == "paper":
                law_call = k_.react
        k_.qd[:] = ref(t)
        k_.sd[:] = sd_track if mode == "track" else _blend(t, t_detect, cfg.t_drop, sd_track[:n], sigma_low)
        rc = law_call()
        if rc != 0:
            fault, fault_where = rc, f"{law} law ({mode})"
            break
        tr.t.append(t), tr.q.append(x[2 * n:3 * n]), tr.qd.append(k_.qd[:n].copy()), tr.dq.append(x[5 * n:])
        tr.r.append(r.copy())
        try:
            plant.step(k_.tau, dt)
        except RuntimeError as e:
            fault, fault_where = FAULT_DOMAIN, str(e)
            break
    wall = time.perf_counter() - wall0
    x = plant.state()
    sim_time = len(tr.t) * dt
    t_c = plant.first_contact
    T = np.array(tr.t)
    Q, QD, DQ = (np.array(v).reshape(-1, n) for v in (tr.q, tr.qd, tr.dq))
    before = T < (t_c - TIME_TOL if t_c is not None else math.inf)
    last = T >= T[-1] - 0.1 if len(T) else T
    delay = round(t_detect - t_c, 9) + 0.0 if (t_detect is not None and t_c is not None) else None
    in_contact_end = bool(plant.in_contact()) if ob is not None else False
    clear_end = clearance(arm, x[2 * n:3 * n], ob, cfg.link_radius) if ob is not None else None
    at_rest = bool(len(T) and float(np.abs(DQ[last]).max()) < cfg.rest_tol)
    out = {
        "engine": engine,
        "law": law,
        "fault_rc": int(fault),
        "detect_delay_s": delay,
        "max_tracking_error_rad": float(np.abs(Q[before] - QD[before]).max()) if before.any() else None,
        "sigma_final": device_sigma(one, arm, x) if fault != FAULT_DOMAIN else None,
        "realtime_factor": sim_time / wall if wall > 0 else None,
        "arm": arm.name,
        "joints": n,
        "fault_where": fault_where,
        "t_contact_s": t_c,
        "t_detect_s": t_detect,
        "false_alarm": bool(t_detect is not None and (t_c is None or t_detect < t_c - TIME_TOL)),
        "in_contact_at_end": in_contact_end,
        "clearance_at_end": clear_end,
        "max_abs_dq_last_0_1_s": float(np.abs(DQ[last]).max()) if len(T) else None,
        "at_rest": at_rest,
        "max_residual_before_contact": float(np.abs(np.array(tr.r)[before]).max()) if before.any() else None,
        "sigma_low": sigma_low.tolist() if sigma_low is not None else None,
        "obstacle": None if ob is None else {"centre": list(ob.centre), "radius": ob.radius},
        "simulated_s": sim_time,
        "wall_s": wall,
    }
    out["pass"] = passed(out)
    out["_trace"] = tr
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
    """Run arm-collision; writes out_dir/arm-collision.json (KEYS, then details) and returns its dict."""
    cfg = cfg or default_config(arm)
    if rate_hz is not None:
        cfg = replace(cfg, rate_hz=float(rate_hz))
    res = simulate(arm, cfg, engine, law)
    res.pop("_trace")
    res["config"] = _jsonable(asdict(cfg))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{NAME}.json").write_text(json.dumps(_jsonable(res), indent=2) + "\n")
    return res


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

