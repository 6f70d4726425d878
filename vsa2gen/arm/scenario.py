"""`arm2-collision`: the 2-link arm (arms/arm2.toml) meets a compliant post with its second link.

Closed loop as the firmware runs it: every sample (rate_hz) the generated C (vsa2_arm2, in the
chosen precision) gets the sampled state and returns motor torques, held over the sample; the
vector residual (21) runs at the same rate. The plant is vsa2gen.arm.plant (closed-form
2-link dynamics, written independently of the derivation) integrated by classical RK4 with
`substeps` steps per sample, plus the contact force of the post.

Free motion: both joints track eq. (18)-shaped references (vsa2_reference of the 1-dof code:
q_d = q_init + q_amp s(t), sigma_d = sigma_init - sigma_drop 4 s (1 - s)). Contact: a fixed
circular post (centre, radius) in the plane; penetration delta of link 2's segment gives the
normal force F = max(0, K delta + Dc d(delta)/dt) at the closest point, tau_K = J^T F n.
Detection: max_j |r_j| > r_coll. Reaction: law (17) with the residual vector (the arm is pushed
along the detected collision torque) and every joint's stiffness reference moved (quintic
blend over t_drop) to its lowest feasible level:
    sigma_low_j = 2 (sigma(phi_hi) + sigma(phi_min)),  2 (T(phi_hi) - T(phi_min)) = |g_j(q_D)|,
the least stiffness with which joint j still holds its gravity torque at the detection pose
while both sides keep at least phi_min of antagonistic deflection (away from the singular
line theta1 = theta2 and the phi = 0 stop). T, sigma from the generated 1-dof vsa2_spring,
g from vsa2_arm2_rigid: the controller's own model, as on the firmware.

Units of arms/arm2.toml: torque N mm, length m (so forces in mN), time s.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import compiled, params
from ..gains import FIRMWARE_TRACKING, PAPER_REACTION, reaction_gains, tracking_gains
from . import description, library, plant, render

NAME = "arm2-collision"
DEFAULT_RATE_HZ = 1000.0


@dataclass(frozen=True)
class Scenario:
    """Every choice of the scenario (units of arms/arm2.toml; angles rad, time s)."""

    duration: float = 5.0
    substeps: int = 10                      # RK4 steps per control sample
    q_amp: tuple[float, float] = (math.pi / 2, math.pi / 4)   # eq. (18) shape per joint, from q = 0
    a: float = 4.0
    t_mid: float = 2.5
    sigma_init: float = 2000.0             # both joints [N mm/rad]; symmetric preload at rest
    sigma_drop: float = 500.0              # "soft when fast" [N mm/rad]
    q_poles: tuple[float, ...] = FIRMWARE_TRACKING.q
    s_poles: tuple[float, ...] = FIRMWARE_TRACKING.s
    r_poles: tuple[float, ...] = PAPER_REACTION              # the paper's reaction poles
    kR: tuple[float, float] = (1.0e4, 1.0e4)                 # reaction gain per joint [1/(s^4 N mm)]
    kI: tuple[float, float] = (1.0e3, 1.0e3)                 # observer gain (paper: 1e3) [1/s]
    r_coll: float = 2.0                    # detection threshold on max_j |r_j| [N mm]
    phi_min: float = 0.3                   # least antagonistic deflection at the lowest stiffness [rad]
    t_drop: float = 0.05                   # stiffness blend time after detection [s]
    post_radius: float = 0.05              # [m]; well above the penetration (about 7 mm)
    post_s: float = 0.08                   # the post is met by the point 0.08 m along link 2 ...
    t_touch: float = 2.6                   # ... of the reference pose at this time (paper: t_K = 2.6 s)
    K_contact: float = 5.0e4               # post stiffness [mN/m] (50 N/m: a padded post)
    D_contact: float = 50.0                # post damping [mN s/m]


def _logistic(sc: Scenario, t: float) -> float:
    return 1.0 / (1.0 + math.exp(sc.a * (sc.t_mid - t)))


def post_centre(sc: Scenario, pl: plant.Planar2) -> np.ndarray:
    """Centre of the post: one radius beyond the reference pose's point post_s along link 2 at
    t_touch, in the direction that point moves (so first contact is close to t_touch)."""
    s = _logistic(sc, sc.t_touch)
    q = np.array(sc.q_amp) * s
    dq = np.array(sc.q_amp) * sc.a * s * (1 - s)
    p, J = pl.point_on_link2(q, sc.post_s)
    v = J @ dq
    return p + sc.post_radius * v / np.linalg.norm(v)


@dataclass
class Contact:
    """The post: penetration of link 2's segment and the joint torque of the contact force.
    Scalar arithmetic: it is evaluated at every RK4 stage."""

    pl: plant.Planar2
    centre: np.ndarray
    radius: float
    K: float
    D: float

    def closest(self, q: np.ndarray) -> tuple[float, tuple[float, float], tuple[float, float, float, float]]:
        """(penetration delta, outward normal n, Jacobian (J11, J12, J21, J22) of the closest
        material point of link 2)."""
        a1, a2 = self.pl.arm.links[0].a, self.pl.arm.links[1].a
        q1, q2 = float(q[0]), float(q[1])
        ex, ey = a1 * math.cos(q1), a1 * math.sin(q1)
        ux, uy = math.cos(q1 + q2), math.sin(q1 + q2)
        cx, cy = float(self.centre[0]), float(self.centre[1])
        s = min(max((cx - ex) * ux + (cy - ey) * uy, 0.0), a2)
        px, py = ex + s * ux, ey + s * uy
        dx, dy = px - cx, py - cy
        dist = math.hypot(dx, dy)
        # d p / d q1 = rot90(p), d p / d q2 = rot90(s u)
        return self.radius - dist, (dx / dist, dy / dist), (-py, -s * uy, px, s * ux)

    def torque(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(tau_K, normal force F >= 0 [mN], penetration delta [m])."""
        delta, (nx, ny), (j11, j12, j21, j22) = self.closest(q)
        if delta <= 0:
            return np.zeros(2), 0.0, delta
        dq1, dq2 = float(dq[0]), float(dq[1])
        ddelta = -(nx * (j11 * dq1 + j12 * dq2) + ny * (j21 * dq1 + j22 * dq2))
        F = max(0.0, self.K * delta + self.D * ddelta)
        return np.array([F * (j11 * nx + j21 * ny), F * (j12 * nx + j22 * ny)]), F, delta


def _rk4(f, x: np.ndarray, h: float, n: int) -> np.ndarray:
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def symmetric_preload(one: compiled.Library, p1: Any, sigma: float) -> float:
    """Deflection p with device stiffness 2 (sigma_1(p) + sigma_2(-p)) = sigma (bisection on the 1-dof spring)."""
    lo, hi = 0.0, 0.99 * p1.phi_max

    def stiffness(a: float) -> float:
        return 2 * (one.spring(p1, 1, a)[2] + one.spring(p1, 2, -a)[2])

    if not stiffness(lo) < sigma < stiffness(hi):
        raise ValueError(f"sigma_init = {sigma} is not reachable by a symmetric preload")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stiffness(mid) < sigma else (lo, mid)
    return 0.5 * (lo + hi)


def lowest_feasible_sigma(one: compiled.Library, p1: Any, tau_hold: float, phi_min: float) -> float:
    """2 (sigma_1(phi_hi) + sigma_2(phi_min)) with 2 (T_1(phi_hi) - T_2(phi_min)) = |tau_hold| (module doc)."""
    target = abs(tau_hold) / 2 + one.spring(p1, 2, phi_min)[1]
    lo, hi = phi_min, 0.99 * p1.phi_max
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if one.spring(p1, 1, mid)[1] < target else (lo, mid)
    return 2 * (one.spring(p1, 1, 0.5 * (lo + hi))[2] + one.spring(p1, 2, phi_min)[2])


def _blend(t: float, t0: float, T: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quintic blend from a to b over [t0, t0 + T]: values, first and second derivatives (3N)."""
    u = min(max((t - t0) / T, 0.0), 1.0)
    s = u ** 3 * (10 - 15 * u + 6 * u * u)
    ds = 30 * u * u * (1 - u) ** 2 / T if 0 < u < 1 else 0.0
    dds = 60 * u * (1 - u) * (1 - 2 * u) / T ** 2 if 0 < u < 1 else 0.0
    return np.concatenate([a + (b - a) * s, (b - a) * ds, (b - a) * dds])


def simulate(sc: Scenario, rate_hz: float, precision: str, arm: description.Arm | None = None) -> dict[str, Any]:
    """Run the closed loop; returns the time series (arrays). arm: other values of arm2's
    parameters for what-if runs (plant and controller both use them; default arms/arm2.toml)."""
    shipped = description.load(render.arm_file("arm2"))
    arm = arm or shipped
    if (arm.kind, arm.n) != (shipped.kind, shipped.n):
        raise ValueError(f"arm {arm.name!r}: arm2-collision needs a planar 2-link arm")
    lib = library.load(shipped, precision)
    one = compiled.load("f64")          # 1-dof helpers: vsa2_reference, vsa2_spring
    p = lib.arm_params(arm)
    v = arm.links[0].vsa
    p1 = params.Params(r_over_l=v.r_over_l, k1=v.k1, k2=v.k2, B=v.B, D=v.D, Dq=v.Dq)  # joint 1's VSA (= joint 2's)
    pl = plant.Planar2(arm)
    contact = Contact(pl, post_centre(sc, pl), sc.post_radius, sc.K_contact, sc.D_contact)
    n, dt = 2, 1.0 / rate_hz
    kq1, ks1 = tracking_gains(sc.q_poles, sc.s_poles)
    kr1 = reaction_gains(sc.r_poles)
    kq, ks, kr = (np.repeat(np.array(k, dtype=float), n) for k in (kq1, ks1, kr1))
    kR = np.array(sc.kR)
    refs = [dict(q_init=0.0, q_amp=sc.q_amp[j], a=sc.a, t_mid=sc.t_mid,
                 sigma_init=sc.sigma_init, sigma_drop=sc.sigma_drop) for j in range(n)]

    def reference(t: float) -> tuple[np.ndarray, np.ndarray]:
        per = [one.reference(r, t) for r in refs]
        qd = np.array([per[j][0][i] for i in range(5) for j in range(n)])
        sd = np.array([per[j][1][i] for i in range(3) for j in range(n)])
        return qd, sd

    # Matched start at rest, hanging (gravity torque 0): symmetric preload giving sigma_init.
    pre = symmetric_preload(one, p1, sc.sigma_init)
    q0 = np.zeros(n)
    x = np.concatenate([q0 + pre, q0 - pre, q0, np.zeros(3 * n)])
    obs = lib.arm_observer(p, np.array(sc.kI), dt, x)
    steps = int(round(sc.duration * rate_hz))
    log: dict[str, list] = {k: [] for k in ("t", "x", "tau", "r", "tau_K", "F", "delta", "qd", "sd", "sigma")}
    mode, t_detect, t_contact, sd_react, sigma_low = "track", None, None, None, None
    r = np.zeros(n)
    h = dt / sc.substeps
    t_start = time.perf_counter()
    for k in range(steps + 1):
        t = k * dt
        qd, sd = reference(t)
        tK, F, delta = contact.torque(x[2 * n:3 * n], x[5 * n:])
        if k > 0:
            r = obs.step(x, tau)
        if mode == "track" and np.abs(r).max() > sc.r_coll:
            mode, t_detect = "react", t
            _, _, g = lib.rigid(p, x)
            sigma_low = np.array([lowest_feasible_sigma(one, p1, g[j], sc.phi_min) for j in range(n)])
            sd_react = sd[:n].copy()
        if mode == "track":
            tau = lib.arm_track(p, kq, ks, x, qd, sd)
        else:
            sd = _blend(t, t_detect, sc.t_drop, sd_react, sigma_low)
            tau = lib.arm_react(p, kr, kR, ks, x, r, sd)
        y = lib.arm_outputs(p, x)[0]
        for key, val in (("t", t), ("x", x), ("tau", tau), ("r", r), ("tau_K", tK), ("F", F), ("delta", delta),
                         ("qd", qd[:n]), ("sd", sd[:n]), ("sigma", y[4 * n:5 * n])):
            log[key].append(np.array(val, dtype=float))
        if k == steps:
            break
        tau_hold = np.asarray(tau, dtype=float)

        def f(s: np.ndarray) -> np.ndarray:
            tk, _, _ = contact.torque(s[2 * n:3 * n], s[5 * n:])
            return pl.xdot(s, tau_hold, tk)

        for i in range(sc.substeps):
            try:
                x = _rk4(f, x, h, 1)
            except ValueError:  # asin/sqrt of the plant's spring outside |phi| < phi_max
                raise RuntimeError(f"{NAME}: the plant left the model's domain |theta_i - q| < phi_max "
                                   f"at t = {t + i * h:.4f} s (mode {mode})") from None
            if t_contact is None and contact.closest(x[2 * n:3 * n])[0] > 0:
                t_contact = t + (i + 1) * h  # first contact, to the sub-step
    wall = time.perf_counter() - t_start
    data = {k: np.array(v) for k, v in log.items()}
    data.update(t_detect=t_detect, t_contact=t_contact, sigma_low=sigma_low, wall_s=wall,
                centre=contact.centre, kq=kq, ks=ks, kr=kr, kR=kR, pre=pre)
    return data


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def metrics(sc: Scenario, data: dict[str, Any]) -> dict[str, Any]:
    n = 2
    t, X = data["t"], data["x"]
    q, th1, th2 = X[:, 2 * n:3 * n], X[:, :n], X[:, n:2 * n]
    arm = description.load(render.arm_file("arm2"))
    pm = np.array([l.vsa.phi_max for l in arm.links])
    phi1, phi2 = th1 - q, th2 - q
    t_d, t_c = data["t_detect"], data["t_contact"]
    out: dict[str, Any] = {"t_contact_s": t_c, "t_detect_s": t_d}
    before = t < (t_c if t_c is not None else np.inf)
    out["max_q_error_before_contact_rad"] = float(np.abs(q[before] - data["qd"][before]).max())
    out["max_sigma_error_before_contact"] = float(np.abs(data["sigma"][before] - data["sd"][before]).max())
    out["false_alarm"] = bool(t_d is not None and t_c is not None and t_d < t_c)
    out["max_residual_before_contact"] = float(np.abs(data["r"][before]).max())  # free-motion noise floor
    if t_d is not None:
        i = int(np.argmin(np.abs(t - t_d)))
        out["detection_delay_ms"] = 1e3 * (t_d - t_c) if t_c is not None else None
        out["residual_at_detection"] = data["r"][i].tolist()
        out["tau_K_at_detection"] = data["tau_K"][i].tolist()
        out["residual_angle_deg"] = _angle_deg(data["r"][i], data["tau_K"][i]) \
            if np.linalg.norm(data["tau_K"][i]) > 0 else None
        # direction over the whole contact phase, weighted by |tau_K|: how well r points at tau_K
        inc = np.linalg.norm(data["tau_K"], axis=1) > 0
        out["residual_angle_in_contact_max_deg"] = max(
            (_angle_deg(r, tk) for r, tk in zip(data["r"][inc], data["tau_K"][inc]) if np.linalg.norm(r) > sc.r_coll),
            default=None)
        out["sigma_low"] = data["sigma_low"].tolist()
    out["peak_contact_force_mN"] = float(data["F"].max())
    out["peak_contact_torque"] = float(np.linalg.norm(data["tau_K"], axis=1).max())
    out["max_residual_error"] = float(np.abs(data["r"] - data["tau_K"]).max())
    out["in_contact_at_end"] = bool(data["delta"][-1] > 0)
    out["clearance_at_end_mm"] = float(-1e3 * data["delta"][-1])
    out["sigma_final"] = data["sigma"][-1].tolist()
    out["q_final_rad"] = q[-1].tolist()
    out["dq_final_rad_s"] = X[-1, 5 * n:].tolist()
    out["min_deflection_margin_rad"] = float(np.min(np.minimum(pm - np.abs(phi1), pm - np.abs(phi2))))
    out["min_antagonism_rad"] = float(min(phi1.min(), (-phi2).min()))
    out["max_abs_tau"] = float(np.abs(data["tau"]).max())
    out["wall_time_s"] = float(data["wall_s"])
    return out


def plot(sc: Scenario, data: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n, t = 2, data["t"]
    X = data["x"]
    fig, ax = plt.subplots(3, 2, figsize=(11, 10))
    for j, c in enumerate(("C0", "C1")):
        ax[0, 0].plot(t, np.degrees(X[:, 2 * n + j]), c, label=f"q{j + 1}")
        ax[0, 0].plot(t, np.degrees(data["qd"][:, j]), c + "--", lw=0.8, label=f"q{j + 1} desired")
        ax[0, 1].plot(t, data["sigma"][:, j], c, label=f"sigma{j + 1}")
        ax[0, 1].plot(t, data["sd"][:, j], c + "--", lw=0.8, label=f"sigma{j + 1} desired")
        ax[1, 0].plot(t, data["tau_K"][:, j], c, label=f"tau_K{j + 1}")
        ax[1, 0].plot(t, data["r"][:, j], c + "--", label=f"r{j + 1}")
        ax[1, 1].plot(t, data["tau"][:, j], c, label=f"tau1,{j + 1}")
        ax[1, 1].plot(t, data["tau"][:, n + j], c + ":", label=f"tau2,{j + 1}")
    for a_ in (ax[1, 0], ax[2, 0]):
        if data["t_detect"] is not None:
            a_.axvline(data["t_detect"], color="k", lw=0.6, ls=":")
    ax[0, 0].set_ylabel("link angle [deg]")
    ax[0, 1].set_ylabel("stiffness [N mm/rad]")
    ax[1, 0].set_ylabel("collision torque, residual [N mm]")
    ax[1, 1].set_ylabel("motor torques [N mm]")
    ax[2, 0].plot(t, 1e3 * data["delta"], "k")
    ax[2, 0].set_ylabel("penetration into the post [mm]")
    for a_ in (ax[0, 0], ax[0, 1], ax[1, 0], ax[1, 1], ax[2, 0]):
        a_.set_xlabel("t [s]")
    if data["t_contact"] is not None:
        lo, hi = data["t_contact"] - 0.05, data["t_contact"] + 0.4
        ax[1, 0].set_xlim(lo, hi)
        ax[2, 0].set_xlim(lo, hi)
        pen = 1e3 * max(float(data["delta"].max()), 1e-3)
        ax[2, 0].set_ylim(-3 * pen, 1.5 * pen)
    pl = plant.Planar2(description.load(render.arm_file("arm2")))
    for i in np.linspace(0, len(t) - 1, 26).astype(int):
        q = X[i, 2 * n:3 * n]
        e, _ = pl.point_on_link2(q, 0.0)
        tip, _ = pl.point_on_link2(q, pl.arm.links[1].a)
        # plot with x down: horizontal axis y, vertical axis -x
        ax[2, 1].plot([0, e[1], tip[1]], [0, -e[0], -tip[0]], "-", color=plt.cm.viridis(i / len(t)), lw=0.8)
    c = data["centre"]
    ax[2, 1].add_patch(plt.Circle((c[1], -c[0]), sc.post_radius, color="r", alpha=0.5))
    ax[2, 1].set_aspect("equal")
    ax[2, 1].set_xlabel("y [m]")
    ax[2, 1].set_ylabel("-x [m] (gravity down)")
    ax[2, 1].set_title(f"arm poses every {t[-1] / 25:.2g} s, post in red")
    sm = plt.cm.ScalarMappable(cmap=plt.cm.viridis, norm=matplotlib.colors.Normalize(0.0, float(t[-1])))
    fig.colorbar(sm, ax=ax[2, 1], label="t [s]")
    for a_ in ax.flat:
        if a_ is not ax[2, 1] and a_.get_legend_handles_labels()[0]:
            a_.legend(fontsize=7)
        a_.grid(alpha=0.3)
    fig.suptitle(f"{NAME}: 2-link arm, VSA-II at both joints")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    return v


def run(out_dir: Path, rate_hz: float | None = None, precision: str = "f64",
        scenario: Scenario | None = None) -> dict[str, Any]:
    """Run arm2-collision; writes out_dir/arm2-collision.json and .png and returns the JSON dict."""
    if precision not in compiled.PRECISIONS:
        raise ValueError(f"precision {precision!r} is invalid: must be one of {', '.join(compiled.PRECISIONS)}")
    rate = float(rate_hz) if rate_hz is not None else DEFAULT_RATE_HZ
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate_hz = {rate_hz!r} is invalid: must be > 0")
    sc = scenario or Scenario()
    data = simulate(sc, rate, precision)
    from ..sim import api  # the time series of vsa2gen.sim.run("arm2-collision")

    t = data["t"]
    api.record({"t": t, "x": data["x"], "tau": data["tau"], "r": data["r"], "q_d": data["qd"], "sigma": data["sigma"],
                "sigma_d": data["sd"], "mode": (t >= data["t_detect"]).astype(np.int8) if data["t_detect"] is not None
                else np.zeros(len(t), np.int8)})
    arm = description.load(render.arm_file("arm2"))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = {
        "scenario": NAME,
        "params": {
            "arm": "arms/arm2.toml",
            "units": arm.units,
            "arm_values": {f.name: description.param_values(arm)[i:i + f.size]
                           for f, i in zip(description.param_fields(arm),
                                           np.cumsum([0] + [f.size for f in description.param_fields(arm)]))},
            "scenario": {k: _jsonable(v) for k, v in asdict(sc).items()},
            "post_centre_m": data["centre"].tolist(),
            "initial_preload_rad": data["pre"],
            "plant": f"vsa2gen.arm.plant.Planar2, RK4, {sc.substeps} steps per sample",
        },
        "gains": {"kq": data["kq"].tolist(), "ks": data["ks"].tolist(), "kr": data["kr"].tolist(),
                  "kR": data["kR"].tolist(), "kI": list(sc.kI), "r_coll": sc.r_coll,
                  "q_poles": list(sc.q_poles), "s_poles": list(sc.s_poles), "r_poles": list(sc.r_poles)},
        "rate_hz": rate,
        "precision": precision,
        "metrics": {k: _jsonable(v) for k, v in metrics(sc, data).items()},
    }
    (out_dir / f"{NAME}.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(sc, data, out_dir / f"{NAME}.png")
    return result
