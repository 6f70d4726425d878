"""The scenarios of `vsa2gen simulate`: the paper's Figs. 4-17 and the studies around them.

Each `run_<name>(ctx)` runs one scenario, writes `<out>/<name>.json` and `<out>/<name>.png`
and returns the JSON dict. The JSON holds "scenario", "params", "gains", "rate_hz",
"precision", "metrics" (names are a contract: scripts and tests read them), "claims" (the
paper's statement next to the measured number, for the report) and everything needed to
rerun: runtime configuration, plant (obstacle, perturbation), initial state, sensor, step.

Choices the paper leaves open (NOTES.md) are the fields of `Design`, printed in every JSON.
"""
from __future__ import annotations

import io
import json
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import compiled, gains, params as params_mod
from ..params import Params
from ..runtime import Reference, RuntimeConfig
from . import SCENARIO_NAMES, accuracy, contact, plots
from .loop import Progress, Sensor, Trace, matched_state, simulate, substeps
from .plant import Obstacle, Plant, spring_terms
from .plots import Panel, Series

DEG = math.pi / 180


@dataclass(frozen=True)
class Design:
    """This project's choices for what the paper does not give (units of the preset).

    rate_hz: firmware rate [Hz]. track_q_poles/track_s_poles: tracking poles of (13) [1/s]
    (the paper's (-1,-1,-10,-10)/(-10,-10) are kept for Figs. 9-10 and the rate study; at
    1 kHz they give 0.4 rad of sampling error, see rate-study). react_poles, kR, kI: the
    paper's reaction and observer (Figs. 11-14). ref: eq. (18) with errata resolved;
    sigma_init = 3000, sigma_drop = 500 keep sigma_d in [2500, 3000] N mm/rad: far above the
    lowest feasible stiffness 4 sigma(0) = 281 N mm/rad and above the reaction level
    sigma_react = 2000 (the paper's Fig. 12), so the drop is visible, and below 4 sigma(phi_guard).
    obstacle: reached at t = 2.5997 s (q_d(2.6) = 0.9404 rad, the paper's t_K ~ 2.6 s); its
    stiffness (200 N mm/rad, 2 N mm/rad per degree) is soft enough that the springs can hold
    the link against it under the tracking law (contact-stability: from about 300 N mm/rad up the
    law asks for more torque than the springs give within the guard), damping 5 N mm s/rad.
    r_coll: detection threshold [torque], 10^4 above the free-motion residual (matched).
    h_max: largest RK4 step of the plant [s] (accuracy measured in `matched`).
    """

    rate_hz: float = 1000.0
    track_q_poles: tuple[float, ...] = (-30.0, -30.0, -50.0, -50.0)
    track_s_poles: tuple[float, ...] = (-50.0, -50.0)
    paper_q_poles: tuple[float, ...] = (-1.0, -1.0, -10.0, -10.0)
    paper_s_poles: tuple[float, ...] = (-10.0, -10.0)
    react_poles: tuple[float, ...] = (-110.0, -87.0, -23.0)
    kR: float = 2e5
    kI: float = 1e3
    ref: Reference = field(default_factory=lambda: Reference(sigma_init=3000.0, sigma_drop=500.0))
    sigma_react: float = 2000.0
    t_drop: float = 0.05
    r_coll: float = 1.0
    tau_max: float = 2000.0
    phi_guard: float = 1.1
    guard_omega: float = 200.0
    obstacle: Obstacle = field(default_factory=lambda: Obstacle(q_obs=0.94, stiffness=200.0, damping=5.0))
    h_max: float = 2e-5
    t_end: float = 5.0

    def config(self, params: Params, rate_hz: float, q_poles: tuple[float, ...] | None = None,
               s_poles: tuple[float, ...] | None = None, **changes: Any) -> RuntimeConfig:
        kq, ks = gains.tracking_gains(q_poles or self.track_q_poles, s_poles or self.track_s_poles)
        dt = 1.0 / rate_hz
        cfg = RuntimeConfig(params=params, ref=self.ref, dt=dt, kq=kq, ks=ks,
                            kr=gains.reaction_gains(self.react_poles), kR=self.kR, kI=self.kI, r_coll=self.r_coll,
                            sigma_react=self.sigma_react, t_drop=self.t_drop, tau_max=self.tau_max,
                            phi_guard=self.phi_guard, guard_omega=min(self.guard_omega, 0.5 / dt))
        return cfg.replace(**changes) if changes else cfg

    def gains_dict(self, q_poles: tuple[float, ...] | None = None, s_poles: tuple[float, ...] | None = None) -> dict:
        qp, sp = q_poles or self.track_q_poles, s_poles or self.track_s_poles
        kq, ks = gains.tracking_gains(qp, sp)
        return {"track_q_poles_1_s": list(qp), "track_sigma_poles_1_s": list(sp), "kq": list(kq), "ks": list(ks),
                "react_poles_1_s": list(self.react_poles), "kr": list(gains.reaction_gains(self.react_poles)),
                "kR": self.kR, "kI_1_s": self.kI}


DESIGN = Design()

# The perturbation of Figs. 15-17: the controller's (and observer's) model has the link and motor
# inertias 30 % above the plant's, and the plant's springs are +5 % / -5 % on sides 1 / 2.
PERTURB_INERTIA = 1.3
PERTURB_K_SCALE = (1.05, 0.95)
PERTURB_R_FILTER_HZ = 50.0
PERTURB_R_COLL = 50.0


@dataclass(frozen=True)
class Context:
    """Where and how to run: output folder, rate [Hz] (None = the scenario's default),
    controller precision ("f64"/"f32"), preset name (None = the scenario's default)."""

    out_dir: Path
    rate_hz: float | None = None
    precision: str = "f64"
    preset: str | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.precision not in compiled.PRECISIONS:
            raise ValueError(f"precision {self.precision!r} is invalid: must be one of {', '.join(compiled.PRECISIONS)}")
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and 100.0 <= self.rate_hz <= 1e6):
            raise ValueError(f"rate {self.rate_hz!r} Hz is invalid: must be in [100, 1e6] Hz")
        if self.preset is not None:
            params_mod.preset(self.preset)  # KeyError listing the valid names

    @property
    def rate(self) -> float:
        return self.rate_hz if self.rate_hz is not None else DESIGN.rate_hz

    def params(self, default: str = "paper") -> tuple[str, Params]:
        name = self.preset or default
        return name, params_mod.preset(name)


# -- helpers ------------------------------------------------------------------------------------

def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, Path):
        return str(v)
    return v


def reference(ref: Reference, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(qd[5], sd[3]) of eq. (18) at t [s] from the generated vsa2_reference (double)."""
    qd, sd = compiled.load("f64").reference(asdict(ref), t)
    return np.asarray(qd, float), np.asarray(sd, float)


def _params_json(name: str, p: Params) -> dict:
    return {"preset": name, **p.as_dict()}


def _config_json(cfg: RuntimeConfig) -> dict:
    d = cfg.as_dict()
    d["reaction_enabled"] = bool(cfg.reaction_enabled)
    return d


def _claim(figure: str, paper: str, measured: str, verdict: str) -> dict:
    return {"figure": figure, "paper": paper, "measured": measured, "verdict": verdict}


def _verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("reproduced" if ok else "NOT reproduced")


def _write(ctx: Context, name: str, result: dict) -> dict:
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    result = _jsonable(result)
    (ctx.out_dir / f"{name}.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def _base(name: str, ctx: Context, pname: str, p: Params, gains_d: dict, rate: float | None, **extra: Any) -> dict:
    return {"scenario": name, "params": _params_json(pname, p), "gains": gains_d, "rate_hz": rate,
            "precision": ctx.precision,
            "units": {"torque": "N mm", "inertia": "kg m mm", "stiffness": "N mm/rad", "damping": "N mm s/rad",
                      "angle": "rad (unless _deg)", "time": "s", "preset_units": p.units},
            **extra}


def _run_json(tr: Trace, plant: Plant, cfg: RuntimeConfig, x0: np.ndarray, sensor: Sensor = Sensor()) -> dict:
    """What is needed to rerun one closed-loop run (and what it cost)."""
    return {"runtime_config": _config_json(cfg), "plant": plant.as_dict(), "x0": x0, "sensor": sensor.as_dict(),
            "h_max_s": DESIGN.h_max, "rk4_substeps": substeps(cfg.dt, DESIGN.h_max),
            "steps": len(tr.t) - 1, "wall_s": tr.wall_s, "stopped": tr.stopped, "fault_rc": tr.fault_rc,
            "faults": int(tr.faults.max()) if len(tr.faults) else 0}


def _progress(ctx: Context, label: str, total: int) -> Progress:
    return Progress(label, total, stream=None if ctx.progress else io.StringIO())


def _f3(v: float | None) -> str:
    return "none" if v is None else f"{v:.3g}"


def _fault_names(bits: int) -> list[str]:
    names = {1: "nonfinite", 2: "range", 4: "singular", 8: "saturated", 16: "guard"}
    return [n for b, n in names.items() if bits & b]


def tracking_errors(tr: Trace, t_from: float = 0.0) -> tuple[float, float]:
    """Peak |q - q_d| [rad] and |sigma - sigma_d| [torque/rad] over samples with t >= t_from."""
    sel = tr.t >= t_from - 1e-12
    sel[-1] = sel[-1] and tr.stopped is None
    if not np.any(sel):
        return math.nan, math.nan
    return float(np.max(np.abs(tr.x[sel, 2] - tr.qd[sel]))), float(np.max(np.abs(tr.sigma[sel] - tr.sigma_d[sel])))


def ideal_residual(tr: Trace, kI: float) -> np.ndarray:
    """The residual of eq. (16) driven by the true tau_K: r_k = a r_{k-1} + (1 - a) * (mean tau_K over
    the sample), a = exp(-kI dt): what an exact observer sampled like vsa2_observer returns."""
    a = math.exp(-kI * tr.dt)
    out = np.zeros_like(tr.impulse)
    for k in range(1, len(out)):
        out[k] = a * out[k - 1] + (1 - a) * tr.impulse[k] / tr.dt
    return out


# -- det (Fig. 4) ------------------------------------------------------------------------------

def run_det(ctx: Context) -> dict:
    pname, p = ctx.params()
    lib = compiled.load(ctx.precision)
    t0 = time.perf_counter()
    lim = 1.0  # [rad]: det A grows without bound towards phi_max = 1.2165; this keeps the plot readable
    phis = np.linspace(-lim, lim, 81)
    n = len(phis)
    det_c = np.zeros((n, n))
    for i, a in enumerate(phis):
        for j, b in enumerate(phis):
            _, _, A = lib.outputs(p, [a, b, 0.0, 0.0, 0.0, 0.0])
            det_c[i, j] = float(np.linalg.det(np.asarray(A, float)))
    s = spring_terms(phis, p.r_over_l, p.k)
    sig, dsig = s[2], s[3]
    # det A = (2 sigma1/(M B)) (2 sigma2'/B) - (2 sigma2/(M B)) (2 sigma1'/B), closed form.
    det_h = 4 / (p.M * p.B**2) * (np.outer(sig, dsig) - np.outer(dsig, sig))
    scale = float(np.max(np.abs(det_h)))
    off = np.abs(phis[:, None] - phis[None, :]) > 1e-9
    diff = np.abs(det_c - det_h) / scale
    sign_ok = np.sign(det_c[off]) == np.sign(phis[None, :] - phis[:, None])[off]
    pre = float(np.interp(DESIGN.ref.sigma_init, 4 * sig[phis >= 0], phis[phis >= 0]))
    _, _, A0 = lib.outputs(p, [pre, -pre, 0, 0, 0, 0])
    metrics = {
        "det_range": [float(det_c.min()), float(det_c.max())],
        "max_abs_det_on_singular_line": float(np.max(np.abs(np.diag(det_c)))),
        "max_rel_error_vs_closed_form": float(diff.max()),
        "sign_equals_sign_of_phi2_minus_phi1_fraction": float(np.mean(sign_ok)),
        "nonsingular_off_line": bool(np.all(sign_ok)),
        "det_at_sigma_init_preload": float(np.linalg.det(np.asarray(A0, float))),
        "sigma_init_preload_rad": pre,
        "grid": {"phi_min_rad": -lim, "phi_max_rad": lim, "n": n},
        "wall_s": time.perf_counter() - t0,
    }
    k = np.arange(n)
    plots.surface_and_side(ctx.out_dir / "det.png", *np.meshgrid(phis, phis, indexing="ij"), det_c,
                           "Fig. 4: det A(theta1 - q, theta2 - q), generated vsa2_outputs "
                           f"({ctx.precision})", "phi1 = theta1 - q [rad]", "phi2 = theta2 - q [rad]",
                           "det A [1/(N mm s^6)]", line=(phis, phis, det_c[k, k]))
    claims = [_claim("Fig. 4", "A is always nonsingular unless theta1 = theta2",
                     f"det A = 0 on the line (max |det| there {metrics['max_abs_det_on_singular_line']:.2g}); "
                     f"sign(det) = sign(phi2 - phi1) at {100 * metrics['sign_equals_sign_of_phi2_minus_phi1_fraction']:.1f} % "
                     f"of the {int(off.sum())} off-line grid points; generated C vs closed form: "
                     f"{metrics['max_rel_error_vs_closed_form']:.1e} (relative to max |det|)",
                     _verdict(metrics["nonsingular_off_line"]))]
    res = _base("det", ctx, pname, p, {}, None, metrics=metrics, claims=claims, wall_s=metrics["wall_s"])
    return _write(ctx, "det", res)


# -- matched (Figs. 5-8) -----------------------------------------------------------------------

def _matched_run(p: Params, rate: float, precision: str, q_poles=None, s_poles=None, t_end: float | None = None
                 ) -> tuple[Trace, Plant, RuntimeConfig, np.ndarray]:
    cfg = DESIGN.config(p, rate, q_poles, s_poles)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0)
    plant = Plant(p)
    return simulate(plant, cfg, precision, t_end or DESIGN.t_end, x0, DESIGN.h_max), plant, cfg, x0


def run_matched(ctx: Context, t_end: float | None = None, integrator_window: tuple[float, float] = (2.4, 2.6)) -> dict:
    pname, p = ctx.params()
    t0 = time.perf_counter()
    runs: dict[str, Any] = {}
    traces = {}
    for prec in dict.fromkeys((ctx.precision, "f64", "f32")):
        tr, plant, cfg, x0 = _matched_run(p, ctx.rate, prec, t_end=t_end)
        eq, es = tracking_errors(tr)
        traces[prec] = tr
        runs[prec] = {"max_q_error_rad": eq, "max_sigma_error": es, "wall_s": tr.wall_s, "fault_rc": tr.fault_rc,
                      "max_abs_residual": float(np.max(np.abs(tr.r)))}
    tr = traces[ctx.precision]
    eq, es = tracking_errors(tr)
    dE = float(tr.energy[-1] - tr.energy[0])
    dW = float(tr.work[-1, 0] - tr.work[-1, 1])
    phimax = p.phi_max
    defl = np.abs(tr.x[:, :2] - tr.x[:, 2:3])
    k0, k1 = (int(round(t / tr.dt)) for t in integrator_window)
    k1 = min(k1, len(tr.t) - 1)
    integ = accuracy.integrator_study(plant, tr.x[k0], tr.tau[k0:k1], tr.dt)
    f32, f64 = runs["f32"], runs["f64"]
    metrics = {
        "max_q_error_rad": eq, "max_sigma_error": es,
        "rms_q_error_rad": float(np.sqrt(np.mean((tr.x[:, 2] - tr.qd) ** 2))),
        "max_abs_tau": float(np.max(np.abs(tr.tau))),
        "max_abs_tau_J": float(np.max(np.abs(2 * np.column_stack([tr.tau_J1, tr.tau_J2])))),
        "max_abs_residual": float(np.max(np.abs(tr.r))),
        "max_abs_deflection_rad": float(defl.max()), "phi_max_rad": phimax,
        "min_deflection_gap_rad": float(np.min(np.abs(tr.x[:, 0] - tr.x[:, 1]))),
        "energy_change": dE, "net_work_in": dW,
        "energy_balance_rel_error": abs(dE - dW) / max(abs(tr.work[-1, 0]), abs(tr.work[-1, 1]), 1e-300),
        "faults": _fault_names(int(tr.faults.max())),
        "f64": f64, "f32": f32,
        "f32_over_f64_q_error": f32["max_q_error_rad"] / f64["max_q_error_rad"],
        "f32_over_f64_sigma_error": f32["max_sigma_error"] / f64["max_sigma_error"],
        "acceptance": {"q_error_below_1e-3_rad_f64": f64["max_q_error_rad"] < 1e-3,
                       "sigma_error_below_1_f64": f64["max_sigma_error"] < 1.0,
                       "f32_within_2x": f32["max_q_error_rad"] < 2e-3 and f32["max_sigma_error"] < 2.0},
        "integrator": integ,
        "wall_s": time.perf_counter() - t0,
    }
    t = tr.t
    panels = [
        Panel("Fig. 5: position q (matched initial state)", "q [rad]",
              [Series(t, tr.qd, "q_d", "k--"), Series(t, tr.x[:, 2], "q")]),
        Panel("q - q_d", "[rad]", [Series(t, tr.x[:, 2] - tr.qd, ctx.precision)]
              + ([Series(traces["f32"].t, traces["f32"].x[:, 2] - traces["f32"].qd, "f32", "-")]
                 if ctx.precision != "f32" else [])),
        Panel("Fig. 6: stiffness sigma", "sigma [N mm/rad]",
              [Series(t, tr.sigma_d, "sigma_d", "k--"), Series(t, tr.sigma, "sigma")]),
        Panel("Fig. 7: motor torques", "tau [N mm]",
              [Series(t, tr.tau[:, 0], "tau1"), Series(t, tr.tau[:, 1], "tau2")]),
        Panel("Fig. 8: deflection torques", "tau_J [N mm]",
              [Series(t, 2 * tr.tau_J1, "2 T(phi1)"), Series(t, 2 * tr.tau_J2, "2 T(phi2)")]),
    ]
    plots.figure(ctx.out_dir / "matched.png", panels,
                 f"matched: {ctx.rate:g} Hz, {ctx.precision}, poles {DESIGN.track_q_poles}/{DESIGN.track_s_poles}")
    acc = metrics["acceptance"]
    claims = [
        _claim("Figs. 5-6", "matched initial state: the error stays zero (perfect reproduction)",
               f"peak |q - q_d| = {eq:.2e} rad, |sigma - sigma_d| = {es:.3g} N mm/rad at {ctx.rate:g} Hz "
               f"({ctx.precision}); f64 {f64['max_q_error_rad']:.2e} / f32 {f32['max_q_error_rad']:.2e} rad "
               "(sampling, not the law: see rate-study)", _verdict(acc["q_error_below_1e-3_rad_f64"]
                                                                  and acc["sigma_error_below_1_f64"])),
        _claim("Figs. 7-8", "torques bounded, theta1 != theta2 throughout (A never singular)",
               f"max |tau| = {metrics['max_abs_tau']:.4g} N mm, max |tau_J| = {metrics['max_abs_tau_J']:.4g} N mm, "
               f"min |theta1 - theta2| = {metrics['min_deflection_gap_rad']:.3f} rad",
               _verdict(metrics["min_deflection_gap_rad"] > 0.1)),
    ]
    res = _base("matched", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
                run=_run_json(tr, plant, DESIGN.config(p, ctx.rate), tr.x[0]), reference=asdict(DESIGN.ref),
                wall_s=metrics["wall_s"])
    return _write(ctx, "matched", res)


# -- initial-error (Figs. 9-10) ----------------------------------------------------------------

INITIAL_Q_ERROR = 10 * DEG
INITIAL_SIGMA_ERROR = 50.0


def linear_error(coeffs: tuple[float, ...], e0: tuple[float, ...], t: np.ndarray) -> np.ndarray:
    """Error of the exactly linearized continuous-time loop: e^(n) + c_{n-1} e^(n-1) + ... + c_0 e = 0
    (coefficients lowest order first, as the gains) from e(0), e'(0), ... = e0, at the uniform times t."""
    from scipy.linalg import expm

    n = len(coeffs)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -np.asarray(coeffs, float)
    step = expm(A * (t[1] - t[0]))
    out = np.empty(len(t))
    z = np.asarray(e0, float)
    for i in range(len(t)):
        out[i] = z[0]
        z = step @ z
    return out


def run_initial_error(ctx: Context, t_end: float | None = None, high_rate: float = 20000.0) -> dict:
    pname, p = ctx.params()
    t0 = time.perf_counter()
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0 + np.array([INITIAL_Q_ERROR, 0, 0, 0, 0]), sd0 + np.array([INITIAL_SIGMA_ERROR, 0, 0]))
    plant = Plant(p)
    T = t_end or DESIGN.t_end
    variants = [("paper gains", ctx.rate, DESIGN.paper_q_poles, DESIGN.paper_s_poles),
                ("paper gains", high_rate, DESIGN.paper_q_poles, DESIGN.paper_s_poles),
                ("default gains", ctx.rate, DESIGN.track_q_poles, DESIGN.track_s_poles)]
    runs, traces = [], []
    with _progress(ctx, "initial-error", len(variants)) as prog:
        for label, rate, qp, sp in variants:
            cfg = DESIGN.config(p, rate, qp, sp)
            tr = simulate(plant, cfg, ctx.precision, T, x0, DESIGN.h_max)
            eq, es = tracking_errors(tr, 1.0)
            err = np.abs(tr.x[:, 2] - tr.qd)
            above = np.nonzero(err > 1e-2)[0]
            e_lin = linear_error(cfg.kq, (INITIAL_Q_ERROR, 0, 0, 0), tr.t)
            s_lin = linear_error(cfg.ks, (INITIAL_SIGMA_ERROR, 0), tr.t)
            late = tr.t >= 1.0
            runs.append({"label": label, "rate_hz": rate, "q_poles": qp, "s_poles": sp, "max_q_error_rad": eq,
                         "linear_theory_max_q_error_rad": float(np.max(np.abs(e_lin[late]))),
                         "linear_theory_max_sigma_error": float(np.max(np.abs(s_lin[late]))),
                         "max_abs_dev_from_linear_theory_q_rad": float(np.max(np.abs(tr.x[:, 2] - tr.qd - e_lin))),
                         "max_abs_dev_from_linear_theory_sigma": float(np.max(np.abs(tr.sigma - tr.sigma_d - s_lin))),
                         "max_sigma_error": es, "recovery_time_1e-2_rad_s": float(tr.t[above[-1]]) if len(above) else 0.0,
                         "max_abs_tau": float(np.max(np.abs(tr.tau))), "faults": _fault_names(int(tr.faults.max())),
                         "fault_rc": tr.fault_rc, "wall_s": tr.wall_s})
            traces.append(tr)
            prog.tick(f"{label} {rate:g} Hz")
    main = runs[0]
    metrics = {"max_q_error_rad": main["max_q_error_rad"], "max_sigma_error": main["max_sigma_error"],
               "after_s": 1.0, "initial_q_error_rad": INITIAL_Q_ERROR, "initial_sigma_error": INITIAL_SIGMA_ERROR,
               "runs": runs, "wall_s": time.perf_counter() - t0}
    panels = [Panel("Fig. 9: position q, initial error 10 deg", "q [rad]",
                    [Series(traces[0].t, traces[0].qd, "q_d", "k--")]
                    + [Series(tr.t, tr.x[:, 2], f"{r['label']}, {r['rate_hz']:g} Hz") for tr, r in zip(traces, runs)]),
              Panel("Fig. 10: stiffness sigma, initial error 50 N mm/rad", "sigma [N mm/rad]",
                    [Series(traces[0].t, traces[0].sigma_d, "sigma_d", "k--")]
                    + [Series(tr.t, tr.sigma, f"{r['label']}, {r['rate_hz']:g} Hz") for tr, r in zip(traces, runs)]),
              Panel("|q - q_d| (log); dotted: continuous-time linear error dynamics", "[rad]",
                    [Series(tr.t, np.abs(tr.x[:, 2] - tr.qd) + 1e-12, f"{r['label']}, {r['rate_hz']:g} Hz")
                     for tr, r in zip(traces, runs)]
                    + [Series(traces[0].t, np.abs(linear_error(DESIGN.config(p, ctx.rate, qp, sp).kq,
                                                               (INITIAL_Q_ERROR, 0, 0, 0), traces[0].t)) + 1e-12,
                              f"linear theory {lab}", "k:") for lab, qp, sp in
                       (("paper", DESIGN.paper_q_poles, DESIGN.paper_s_poles),
                        ("default", DESIGN.track_q_poles, DESIGN.track_s_poles))],
                    logy=True, ylim=(1e-8, 2.0))]
    plots.figure(ctx.out_dir / "initial-error.png", panels, f"initial-error ({ctx.precision})")
    hi = runs[1]
    claims = [_claim("Figs. 9-10", "after a short transient both q and sigma recover the reference "
                     "(poles -1,-1,-10,-10 / -10,-10)",
                     f"after 1 s: peak |q - q_d| = {main['max_q_error_rad']:.3g} rad at {main['rate_hz']:g} Hz, "
                     f"{hi['max_q_error_rad']:.3g} rad at {hi['rate_hz']:g} Hz (paper gains; the continuous-time "
                     f"linear error dynamics alone give {hi['linear_theory_max_q_error_rad']:.3g} rad: poles at -1 "
                     f"decay in seconds; deviation of the {hi['rate_hz']:g} Hz run from them "
                     f"{hi['max_abs_dev_from_linear_theory_q_rad']:.2g} rad); "
                     f"{runs[2]['max_q_error_rad']:.2e} rad with the default gains at {runs[2]['rate_hz']:g} Hz; "
                     f"sigma: {main['max_sigma_error']:.3g} / {hi['max_sigma_error']:.3g} / {runs[2]['max_sigma_error']:.3g} N mm/rad",
                     "partly: at high rates q follows the (slow, poles at -1) continuous-time error dynamics; "
                     "at the default rate sampling dominates"
                     if hi["max_q_error_rad"] > 1e-2 else _verdict(True))]
    res = _base("initial-error", ctx, pname, p, DESIGN.gains_dict(DESIGN.paper_q_poles, DESIGN.paper_s_poles), ctx.rate,
                metrics=metrics, claims=claims, x0=x0, reference=asdict(DESIGN.ref),
                run=_run_json(traces[0], plant, DESIGN.config(p, ctx.rate, DESIGN.paper_q_poles, DESIGN.paper_s_poles), x0),
                wall_s=metrics["wall_s"])
    return _write(ctx, "initial-error", res)


# -- collision (Figs. 11-14) -------------------------------------------------------------------

def collision_metrics(tr: Trace, plant: Plant, cfg: RuntimeConfig) -> dict:
    """Contact, detection, reaction and rest numbers of a run with an obstacle (module docstring)."""
    ob = plant.obstacle
    assert ob is not None
    t_c = tr.onsets[0] if tr.onsets else None
    in_contact = tr.tau_K != 0
    ok = tr.stopped is None
    before = tr.t < (t_c if t_c is not None else math.inf)
    det_k = np.nonzero(tr.mode == 1)[0]
    t_det = tr.t_detect
    after = tr.t >= (t_c if t_c is not None else math.inf)
    q_peak = float(np.max(tr.x[after, 2])) if np.any(after) else math.nan
    tail = tr.t >= tr.t[-1] - 0.5
    r_ideal = ideal_residual(tr, cfg.kI)
    sig_rel = abs(tr.sigma[-1] - cfg.sigma_react) / cfg.sigma_react
    out_2 = np.nonzero(np.abs(tr.sigma - cfg.sigma_react) > 0.02 * cfg.sigma_react)[0]
    return {
        "t_contact_s": t_c,
        "t_detect_s": t_det,
        "detection_delay_s": (t_det - t_c) if (t_det is not None and t_c is not None) else None,
        "false_alarm_before_contact": bool(t_det is not None and (t_c is None or t_det < t_c)),
        "max_abs_residual_before_contact": float(np.max(np.abs(tr.r_filtered[before]))) if np.any(before) else None,
        "contact_onsets": len(tr.onsets),
        "contact_duration_s": float(np.count_nonzero(in_contact) * tr.dt),
        "peak_contact_torque": float(np.max(tr.peak_tau_K)),
        "q_peak_rad": q_peak,
        "bounce_back_deg": (q_peak - float(tr.x[-1, 2])) / DEG if ok else None,
        "rest_distance_from_obstacle_deg": (ob.q_obs - float(tr.x[-1, 2])) / DEG,
        "sigma_final": float(tr.sigma[-1]),
        "sigma_final_rel_error_to_react": sig_rel if bool(det_k.size) else None,
        "sigma_settle_time_2pct_s": float(tr.t[out_2[-1]]) if (det_k.size and out_2.size) else None,
        "q_final_rad": float(tr.x[-1, 2]),
        "dq_final_rad_s": float(tr.x[-1, 5]),
        "max_abs_dq_last_0.5s_rad_s": float(np.max(np.abs(tr.x[tail, 5]))),
        "in_contact_at_end": bool(in_contact[-1]),
        "max_residual_error": float(np.max(np.abs(tr.r - tr.tau_K))),
        "max_residual_error_vs_ideal_observer": float(np.max(np.abs(tr.r - r_ideal))),
        "r_final": float(tr.r[-1]), "r_filtered_final": float(tr.r_filtered[-1]), "tau_K_final": float(tr.tau_K[-1]),
        "max_abs_tau": float(np.max(np.abs(tr.tau))),
        "max_abs_deflection_rad": float(np.max(np.abs(tr.x[:, :2] - tr.x[:, 2:3]))),
        "faults": _fault_names(int(tr.faults.max())), "fault_rc": tr.fault_rc, "stopped": tr.stopped,
        "wall_s": tr.wall_s,
    }


def _collision_run(p: Params, rate: float, precision: str, t_end: float | None = None, **changes: Any
                   ) -> tuple[Trace, Plant, RuntimeConfig, np.ndarray]:
    cfg = DESIGN.config(p, rate, **changes)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0)
    plant = Plant(p, obstacle=DESIGN.obstacle)
    return simulate(plant, cfg, precision, t_end or DESIGN.t_end, x0, DESIGN.h_max), plant, cfg, x0


def _collision_panels(tr: Trace, ob: Obstacle, cfg: RuntimeConfig, label: str, figs: tuple[str, ...],
                      filtered: bool = False) -> list[Panel]:
    t = tr.t
    vl = [(tr.onsets[0], "contact")] if tr.onsets else []
    if tr.t_detect is not None:
        vl.append((tr.t_detect, "detection"))
    rr = tr.r_filtered if filtered else tr.r
    return [
        Panel(f"{figs[0]}: position q {label}", "q [rad]",
              [Series(t, tr.qd, "q_d (frozen at detection)", "k--"), Series(t, tr.x[:, 2], "q")],
              hlines=[(ob.q_obs, "obstacle")], vlines=vl),
        Panel(f"{figs[1]}: stiffness sigma {label}", "sigma [N mm/rad]",
              [Series(t, tr.sigma_d, "sigma_d", "k--"), Series(t, tr.sigma, "sigma")], vlines=vl),
        Panel(f"{figs[2]}: collision torque tau_K and residual r{' (50 Hz low-pass)' if filtered else ''}",
              "[N mm]", [Series(t, tr.tau_K, "tau_K"), Series(t, rr, "r_filtered" if filtered else "r", "--")],
              vlines=vl),
        Panel(f"{figs[3]}: motor torques {label}", "tau [N mm]",
              [Series(t, tr.tau[:, 0], "tau1"), Series(t, tr.tau[:, 1], "tau2")], vlines=vl),
    ]


def run_collision(ctx: Context, t_end: float | None = None) -> dict:
    pname, p = ctx.params()
    t0 = time.perf_counter()
    tr, plant, cfg, x0 = _collision_run(p, ctx.rate, ctx.precision, t_end)
    m = collision_metrics(tr, plant, cfg)
    second_name = "paper-m1"
    second = None
    if pname != second_name and second_name in params_mod.PRESETS:
        tr2, plant2, cfg2, _ = _collision_run(params_mod.preset(second_name), ctx.rate, ctx.precision, t_end)
        second = {"preset": second_name, **collision_metrics(tr2, plant2, cfg2)}
    delay = m["detection_delay_s"]
    metrics = {**m, "second_preset": second,
               "acceptance": {
                   "detected_within_10ms": delay is not None and 0 <= delay <= 0.010,
                   "no_false_alarm": not m["false_alarm_before_contact"],
                   "sigma_within_2pct_of_react": m["sigma_final_rel_error_to_react"] is not None
                   and m["sigma_final_rel_error_to_react"] < 0.02,
                   "at_rest_out_of_contact": (not m["in_contact_at_end"]) and m["max_abs_dq_last_0.5s_rad_s"] < 1e-3},
               "wall_s": time.perf_counter() - t0}
    panels = _collision_panels(tr, plant.obstacle, cfg, "(collision and reaction)",  # type: ignore[arg-type]
                               ("Fig. 11", "Fig. 12", "Fig. 13", "Fig. 14"))
    zoom = Panel("zoom on the contact: tau_K, r and the ideal observer (16)", "[N mm]",
                 [Series(tr.t, tr.tau_K, "tau_K"), Series(tr.t, tr.r, "r", "--"),
                  Series(tr.t, ideal_residual(tr, cfg.kI), "ideal r (16)", ":")],
                 xlim=((m["t_contact_s"] or 2.5) - 0.01, (m["t_contact_s"] or 2.5) + 0.08))
    plots.figure(ctx.out_dir / "collision.png", panels + [zoom],
                 f"collision: {pname}, {ctx.rate:g} Hz, {ctx.precision}, obstacle K = {DESIGN.obstacle.stiffness:g} "
                 f"N mm/rad at {DESIGN.obstacle.q_obs:g} rad", ncols=2)
    acc = metrics["acceptance"]
    claims = [
        _claim("Fig. 11", "collision around t_K = 2.6 s; the reaction moves the link back by about 8 deg",
               f"contact at {m['t_contact_s']:.4f} s; link pushed back {m['bounce_back_deg']:.1f} deg from its "
               f"deepest point (rests {m['rest_distance_from_obstacle_deg']:.1f} deg before the obstacle)"
               if m["bounce_back_deg"] is not None else "run stopped", "partly: "
               "obstacle data are not printed; the bounce depends on them" if m["bounce_back_deg"] is not None
               and abs(m["bounce_back_deg"] - 8) > 2 else _verdict(m["bounce_back_deg"] is not None)),
        _claim("Fig. 12", "the stiffness drops to 2000 N mm/rad after detection",
               f"sigma at 5 s = {m['sigma_final']:.2f} N mm/rad "
               f"({100 * (m['sigma_final_rel_error_to_react'] or math.nan):.3g} % from {cfg.sigma_react:g}); "
               f"within 2 % from t = {m['sigma_settle_time_2pct_s']} s", _verdict(acc["sigma_within_2pct_of_react"])),
        _claim("Fig. 13", "the residual closely follows tau_K; both return to zero",
               f"detected {1e3 * (delay if delay is not None else math.nan):.2f} ms after contact, no false alarm: "
               f"{acc['no_false_alarm']}; max |r - tau_K| = {m['max_residual_error']:.3g} N mm (peak tau_K "
               f"{m['peak_contact_torque']:.3g} N mm; the lag of (16) with k_I = {cfg.kI:g}); vs the ideal sampled (16): "
               f"{m['max_residual_error_vs_ideal_observer']:.2e} N mm; r at 5 s = {m['r_final']:.2e}",
               _verdict(acc["detected_within_10ms"] and acc["no_false_alarm"])),
        _claim("Fig. 14", "torques switch at detection; at the end they hold the link against gravity",
               f"max |tau| = {m['max_abs_tau']:.4g} N mm (limit {cfg.tau_max:g}); faults {m['faults']}; "
               f"at rest out of contact: {acc['at_rest_out_of_contact']} (|dq| <= {m['max_abs_dq_last_0.5s_rad_s']:.1e} "
               "rad/s over the last 0.5 s)", _verdict(acc["at_rest_out_of_contact"])),
    ]
    res = _base("collision", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
                obstacle={**asdict(DESIGN.obstacle), "q_obs_unit": "rad", "stiffness_unit": "N mm/rad",
                          "damping_unit": "N mm s/rad"},
                sigma_init=DESIGN.ref.sigma_init, r_coll=cfg.r_coll, reference=asdict(DESIGN.ref),
                run=_run_json(tr, plant, cfg, x0), wall_s=metrics["wall_s"])
    return _write(ctx, "collision", res)


# -- perturbed (Figs. 15-17) -------------------------------------------------------------------

def _perturbed_run(p: Params, rate: float, precision: str, t_end: float | None = None,
                   obstacle: Obstacle | None = None) -> tuple[Trace, Plant, RuntimeConfig, np.ndarray]:
    model = p.replace(M=p.M * PERTURB_INERTIA, B=p.B * PERTURB_INERTIA)
    cfg = DESIGN.config(model, rate, reaction_enabled=False, r_filter_hz=PERTURB_R_FILTER_HZ, r_coll=PERTURB_R_COLL)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(p, qd0, sd0, PERTURB_K_SCALE)
    plant = Plant(p, k_scale=PERTURB_K_SCALE, obstacle=obstacle or DESIGN.obstacle)
    return simulate(plant, cfg, precision, t_end or DESIGN.t_end, x0, DESIGN.h_max), plant, cfg, x0


def perturbed_metrics(tr: Trace, plant: Plant, cfg: RuntimeConfig) -> dict:
    m = collision_metrics(tr, plant, cfg)
    t_c = m["t_contact_s"]
    free = tr.t < (t_c if t_c is not None else math.inf)
    after = (tr.t >= (t_c if t_c is not None else math.inf) + 0.5)
    rf, tk = m["r_final"], m["tau_K_final"]
    tail = tr.t >= tr.t[-1] - 0.5
    first_fault = np.nonzero(tr.mode == 2)[0]
    return {
        "r_final": rf, "tau_K_final": tk, "r_filtered_final": m["r_filtered_final"],
        "r_final_rel_error": abs(rf - tk) / abs(tk) if tk else None,
        "in_contact_at_end": m["in_contact_at_end"], "q_final_rad": m["q_final_rad"],
        "penetration_final_rad": m["q_final_rad"] - plant.obstacle.q_obs,  # type: ignore[union-attr]
        "max_abs_dq_last_0.5s_rad_s": m["max_abs_dq_last_0.5s_rad_s"],
        "tau_K_range_last_0.5s": [float(tr.tau_K[tail].min()), float(tr.tau_K[tail].max())],
        "max_q_error_free_motion_rad": float(np.max(np.abs(tr.x[free, 2] - tr.qd[free]))) if np.any(free) else None,
        "max_sigma_error_free_motion": float(np.max(np.abs(tr.sigma[free] - tr.sigma_d[free]))) if np.any(free) else None,
        "max_sigma_error_after_contact_0.5s": float(np.max(np.abs(tr.sigma[after] - tr.sigma_d[after])))
        if np.any(after) else None,
        "max_abs_r_filtered_before_contact": m["max_abs_residual_before_contact"],
        "t_contact_s": t_c, "t_detect_s": m["t_detect_s"], "detection_delay_s": m["detection_delay_s"],
        "false_alarm_before_contact": m["false_alarm_before_contact"],
        "contact_onsets": m["contact_onsets"], "peak_contact_torque": m["peak_contact_torque"],
        "max_abs_deflection_rad": m["max_abs_deflection_rad"],
        "t_fault_s": float(tr.t[first_fault[0]]) if first_fault.size else None,
        "faults": m["faults"], "fault_rc": m["fault_rc"], "stopped": m["stopped"], "wall_s": tr.wall_s,
    }


PERTURB_REST_TOL = 1e-2  # [rad/s]: "at rest" = |dq| below this over the last 0.5 s


def _perturbed_ok(m: dict) -> bool:
    """Figs. 15-17 reproduced: no fault, no false alarm, in contact and at rest at 5 s, r = tau_K (5 %)."""
    return (m["fault_rc"] == 0 and m["stopped"] is None and not m["false_alarm_before_contact"]
            and m["in_contact_at_end"] and m["max_abs_dq_last_0.5s_rad_s"] < PERTURB_REST_TOL
            and m["r_final_rel_error"] is not None and m["r_final_rel_error"] < 0.05)


SECOND_PRESET = "paper-m1"
M_SCAN = (0.1, 0.2, 0.3, 0.5, 0.7, 1.0)
STIFF_OBSTACLE = 1e4  # [N mm/rad]: the same obstacle 50 times stiffer, to show what the law does there


def run_perturbed(ctx: Context, t_end: float | None = None, m_scan: tuple[float, ...] = M_SCAN,
                  stiff: float = STIFF_OBSTACLE) -> dict:
    t0 = time.perf_counter()
    pname = ctx.preset or SECOND_PRESET
    p = params_mod.preset(pname)
    tr, plant, cfg, x0 = _perturbed_run(p, ctx.rate, ctx.precision, t_end)
    m = perturbed_metrics(tr, plant, cfg)
    paper_tr = None
    paper_m = None
    if pname != "paper":
        paper_tr, pplant, pcfg, _ = _perturbed_run(params_mod.PAPER, ctx.rate, ctx.precision, t_end)
        paper_m = perturbed_metrics(paper_tr, pplant, pcfg)
    ob = DESIGN.obstacle
    trk, plk, cfk, _ = _perturbed_run(p, ctx.rate, ctx.precision, t_end, Obstacle(ob.q_obs, stiff, ob.damping))
    stiff_m = {"stiffness": stiff, **perturbed_metrics(trk, plk, cfk)}
    kq, ks = gains.tracking_gains(DESIGN.track_q_poles, DESIGN.track_s_poles)
    scan = []
    with _progress(ctx, "perturbed: M scan", len(m_scan)) as prog:
        for M in m_scan:
            trs, pls, cfs, _ = _perturbed_run(params_mod.PAPER.replace(M=M), ctx.rate, ctx.precision, t_end)
            ms = perturbed_metrics(trs, pls, cfs)
            nominal = contact.analyse(params_mod.PAPER.replace(M=M), kq, ks, DESIGN.ref.q_init + DESIGN.ref.q_amp,
                                      DESIGN.ref.sigma_init, ob)
            scan.append({"M": M, "reproduces": _perturbed_ok(ms),
                         "nominal_contact_max_real_1_s": nominal.max_real if nominal else None, **{k: ms[k] for k in (
                "max_q_error_free_motion_rad", "false_alarm_before_contact", "in_contact_at_end",
                "max_abs_dq_last_0.5s_rad_s", "r_final", "tau_K_final", "r_final_rel_error", "t_fault_s", "fault_rc")}})
            prog.tick(f"M = {M:g}")
    ok_m = [s["M"] for s in scan if s["reproduces"]]
    metrics = {**m, "reproduces": _perturbed_ok(m), "rest_tolerance_rad_s": PERTURB_REST_TOL,
               "paper_preset": paper_m, "stiff_obstacle": stiff_m, "M_scan": scan,
               "smallest_M_in_scan_that_reproduces": min(ok_m) if ok_m else None,
               "perturbation": {"model_inertia_factor": PERTURB_INERTIA, "plant_k_scale": list(PERTURB_K_SCALE),
                                "r_filter_hz": PERTURB_R_FILTER_HZ, "r_coll": PERTURB_R_COLL, "reaction": False},
               "acceptance": {"r_final_within_5pct_of_tau_K": m["r_final_rel_error"] is not None
                              and m["r_final_rel_error"] < 0.05},
               "wall_s": time.perf_counter() - t0}
    panels = _collision_panels(tr, plant.obstacle, cfg, f"({pname}, perturbed, no reaction)",  # type: ignore[arg-type]
                               ("Fig. 15", "Fig. 16", "Fig. 17", "torques"), filtered=True)
    if paper_tr is not None:
        panels.append(Panel("printed data (preset paper), same perturbation", "q [rad]",
                            [Series(paper_tr.t, paper_tr.qd, "q_d", "k--"), Series(paper_tr.t, paper_tr.x[:, 2], "q")],
                            hlines=[(DESIGN.obstacle.q_obs, "obstacle")],
                            vlines=[(paper_m["t_fault_s"], "fault")] if paper_m and paper_m["t_fault_s"] else []))
    plots.figure(ctx.out_dir / "perturbed.png", panels, f"perturbed: inertias x{PERTURB_INERTIA} in the model, springs "
                 f"x{PERTURB_K_SCALE}, {ctx.rate:g} Hz, {ctx.precision}", ncols=2)
    pm = paper_m
    st = stiff_m
    sig_rel = (m["max_sigma_error_after_contact_0.5s"] or math.nan) / DESIGN.ref.sigma_init
    if pm and not _perturbed_ok(pm) and metrics["reproduces"]:
        v15 = (f"NOT reproduced with the printed data; partly with {pname}: in contact and at rest with r = tau_K, "
               f"but only because the obstacle is soft enough for the springs to hold the law's push: the link "
               f"sinks {m['penetration_final_rad']:.2f} rad into it (no 'slight bounce'); against K = {stiff:g} it "
               f"stays in contact without settling (|dq| up to {st['max_abs_dq_last_0.5s_rad_s']:.2g} rad/s, "
               f"faults {st['faults']})")
    else:
        v15 = _verdict(metrics["reproduces"])
    claims = [
        _claim("Fig. 15", "after the collision the link bounces slightly and stays in contact",
               (f"printed data: {'fault ' + str(pm['faults']) + ' at t = ' + format(pm['t_fault_s'], '.3f') + ' s, ' if pm and pm['t_fault_s'] is not None else ''}"
                f"free-motion error {pm['max_q_error_free_motion_rad']:.3g} rad"
                + (f", plant left its domain ({pm['stopped']})" if pm["stopped"] else "") + "; " if pm else "")
               + f"{pname}: in contact at 5 s: {m['in_contact_at_end']}, |dq| <= {m['max_abs_dq_last_0.5s_rad_s']:.1e} rad/s, "
               f"penetration {m['penetration_final_rad']:.3f} rad, free-motion error {m['max_q_error_free_motion_rad']:.3g} rad",
               v15),
        _claim("Fig. 16", "the stiffness profile is tracked with sufficient accuracy after the collision",
               f"{pname}: |sigma - sigma_d| <= {m['max_sigma_error_free_motion']:.3g} N mm/rad before contact, "
               f"{m['max_sigma_error_after_contact_0.5s']:.4g} N mm/rad ({100 * sig_rel:.1f} % of sigma_init) from "
               "0.5 s after contact (the contact torque couples into the stiffness channel)",
               _verdict(True) if sig_rel < 0.05 else f"partly: {100 * sig_rel:.1f} % off while pressing on the obstacle"),
        _claim("Fig. 17", "r (50 Hz low-pass) detects the collision (higher threshold needed); r(5 s) = tau_K",
               f"{pname}: max |r_f| before contact {m['max_abs_r_filtered_before_contact']:.3g} N mm (threshold "
               f"{PERTURB_R_COLL:g}), detected {1e3 * (m['detection_delay_s'] or math.nan):.1f} ms after contact; "
               f"r(5 s) = {m['r_final']:.4g}, tau_K(5 s) = {m['tau_K_final']:.4g} N mm "
               f"(|r - tau_K|/|tau_K| = {100 * (m['r_final_rel_error'] or math.nan):.3g} %)",
               _verdict(metrics["acceptance"]["r_final_within_5pct_of_tau_K"])),
    ]
    res = _base("perturbed", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
                obstacle=asdict(DESIGN.obstacle), sigma_init=DESIGN.ref.sigma_init, r_coll=PERTURB_R_COLL,
                reference=asdict(DESIGN.ref), run=_run_json(tr, plant, cfg, x0), wall_s=metrics["wall_s"])
    return _write(ctx, "perturbed", res)


# -- rate-study --------------------------------------------------------------------------------

RATES = (100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 50000.0)


def run_rate_study(ctx: Context, rates: tuple[float, ...] = RATES, t_end: float | None = None,
                   bisect_steps: int = 5) -> dict:
    pname, p = ctx.params()
    t0 = time.perf_counter()
    sets = {"paper": (DESIGN.paper_q_poles, DESIGN.paper_s_poles), "default": (DESIGN.track_q_poles, DESIGN.track_s_poles)}
    rows = []
    err: dict[tuple[str, str], dict[float, float]] = {}
    combos = [(g, prec, r) for g in sets for prec in ("f64", "f32") for r in rates]
    with _progress(ctx, "rate-study", len(combos)) as prog:
        for g, prec, r in combos:
            tr, *_ = _matched_run(p, r, prec, *sets[g], t_end=t_end)
            eq, es = tracking_errors(tr)
            rows.append({"rate_hz": r, "gains": g, "precision": prec, "max_q_error_rad": eq, "max_sigma_error": es,
                         "fault_rc": tr.fault_rc, "wall_s": tr.wall_s})
            err.setdefault((g, prec), {})[r] = eq if tr.fault_rc == 0 else math.inf
            prog.tick(f"{g} {prec} {r:g} Hz: {eq:.2e} rad")
    # Lowest rate with error < 1e-3: bisection (in log rate) between the grid points around it.
    lowest: dict[str, float | None] = {}
    refine = [k for k in err]
    with _progress(ctx, "rate-study: bisection", len(refine) * bisect_steps) as prog:
        for key in refine:
            e = err[key]
            ok = [r for r in rates if e[r] < 1e-3]
            if not ok:
                lowest[f"{key[0]}/{key[1]}"] = None
                continue
            hi = min(ok)
            below = [r for r in rates if r < hi]
            if not below:
                lowest[f"{key[0]}/{key[1]}"] = hi
                continue
            lo = max(below)
            for _ in range(bisect_steps):
                mid = math.sqrt(lo * hi)
                tr, *_ = _matched_run(p, mid, key[1], *sets[key[0]], t_end=t_end)
                eq, _ = tracking_errors(tr)
                if tr.fault_rc == 0 and eq < 1e-3:
                    hi = mid
                else:
                    lo = mid
                prog.tick(f"{key[0]} {key[1]} {mid:.0f} Hz: {eq:.2e}")
            lowest[f"{key[0]}/{key[1]}"] = hi
    # Error ~ C rate^slope (double precision): least squares in log-log over the grid.
    slopes = {}
    for key, e in err.items():
        if key[1] != "f64":  # float errors level off at round-off: no power law to fit
            continue
        pts = [(r, v) for r, v in e.items() if math.isfinite(v) and v > 0]
        if len(pts) >= 3:
            sl, ic = np.polyfit(np.log([a for a, _ in pts]), np.log([b for _, b in pts]), 1)
            slopes[f"{key[0]}/{key[1]}"] = {"slope": float(sl), "rate_for_1e-3_hz_extrapolated":
                                            float(math.exp((math.log(1e-3) - ic) / sl)) if sl < 0 else None}
    main_key = f"default/{ctx.precision}"
    metrics = {"rows": rows, "min_rate_hz_1e-3": lowest.get(main_key), "min_rate_hz_1e-3_by_set": lowest,
               "loglog_fit": slopes,
               "gain_sets": {k: {"q_poles": v[0], "s_poles": v[1]} for k, v in sets.items()},
               "bisection_steps": bisect_steps, "wall_s": time.perf_counter() - t0}
    series_q, series_s = [], []
    for g in sets:
        for prec, st in (("f64", "o-"), ("f32", "s--")):
            rr = [r["rate_hz"] for r in rows if r["gains"] == g and r["precision"] == prec]
            series_q.append(Series(np.array(rr), np.array([r["max_q_error_rad"] for r in rows if r["gains"] == g
                                                           and r["precision"] == prec]), f"{g} {prec}", st))
            series_s.append(Series(np.array(rr), np.array([r["max_sigma_error"] for r in rows if r["gains"] == g
                                                           and r["precision"] == prec]), f"{g} {prec}", st))
    plots.figure(ctx.out_dir / "rate-study.png", [
        Panel("peak |q - q_d| over the matched motion vs control rate", "[rad]", series_q, xlabel="rate [Hz]",
              logx=True, logy=True, hlines=[(1e-3, "1e-3 rad")]),
        Panel("peak |sigma - sigma_d|", "[N mm/rad]", series_s, xlabel="rate [Hz]", logx=True, logy=True,
              hlines=[(1.0, "1 N mm/rad")])], f"rate-study ({pname})")
    claims = [_claim("(sampling)", "the law is continuous-time (exact linearization assumed)",
                     "lowest rate with peak |q - q_d| < 1e-3 rad: " + ", ".join(
                         f"{k}: {('%.0f Hz' % v) if v else '> %g Hz' % max(rates)}" for k, v in lowest.items()),
                     "n/a")]
    res = _base("rate-study", ctx, pname, p, {k: DESIGN.gains_dict(*v) for k, v in sets.items()}, None,
                metrics=metrics, claims=claims, reference=asdict(DESIGN.ref), wall_s=metrics["wall_s"])
    return _write(ctx, "rate-study", res)


# -- robustness --------------------------------------------------------------------------------

THRESHOLDS = tuple(float(v) for v in np.geomspace(0.1, 1000.0, 25))


@dataclass(frozen=True)
class RobustCase:
    name: str
    sensor: Sensor = Sensor()
    model_changes: tuple[tuple[str, float], ...] = ()   # controller's model: param *= factor
    plant_k_scale: tuple[float, float] = (1.0, 1.0)


ROBUST_CASES = (
    RobustCase("exact"),
    RobustCase("14-bit encoders, exact velocities", Sensor(encoder_bits=14)),
    RobustCase("14-bit encoders, differenced velocities", Sensor(encoder_bits=14, velocity="difference")),
    RobustCase("14-bit encoders, differenced + 100 Hz low-pass", Sensor(14, "difference", 100.0)),
    RobustCase("20-bit encoders, differenced + 100 Hz low-pass", Sensor(20, "difference", 100.0)),
    RobustCase("model M, B +10 %", model_changes=(("M", 1.1), ("B", 1.1))),
    RobustCase("plant springs +2 % / -2 %", plant_k_scale=(1.02, 0.98)),
    RobustCase("model mgd +10 %", model_changes=(("mgd", 1.1),)),
)


def detection_vs_threshold(tr: Trace, thresholds: tuple[float, ...]) -> list[dict]:
    """For each threshold: would |r_filtered| > threshold before the first contact (false alarm),
    and the delay from contact to the first sample above it (the runtime's test, on a
    detect-only run: before detection a reacting run is identical)."""
    t_c = tr.onsets[0] if tr.onsets else math.inf
    rf = np.abs(tr.r_filtered)
    out = []
    for th in thresholds:
        above = np.nonzero(rf > th)[0]
        first = float(tr.t[above[0]]) if above.size else None
        fa = first is not None and first < t_c
        out.append({"threshold": th, "false_alarm": fa,
                    "delay_s": (first - t_c) if (first is not None and not fa and math.isfinite(t_c)) else None})
    return out


def _robust_case(p: Params, case: RobustCase, ctx: Context, t_end: float | None) -> tuple[dict, Trace]:
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    model = p.replace(**{k: getattr(p, k) * f for k, f in case.model_changes}) if case.model_changes else p
    cfg = DESIGN.config(model, ctx.rate, reaction_enabled=False)
    x0 = matched_state(p, qd0, sd0, case.plant_k_scale)
    plant = Plant(p, k_scale=case.plant_k_scale, obstacle=DESIGN.obstacle)
    tr = simulate(plant, cfg, ctx.precision, t_end or DESIGN.t_end, x0, DESIGN.h_max, sensor=case.sensor)
    t_c = tr.onsets[0] if tr.onsets else math.inf
    free = tr.t < t_c
    det = detection_vs_threshold(tr, THRESHOLDS)
    safe = [d for d in det if not d["false_alarm"]]
    own = detection_vs_threshold(tr, (cfg.r_coll,))[0]
    fault_k = np.nonzero(tr.mode == 2)[0]
    row = {"case": case.name, "sensor": case.sensor.as_dict(), "model_changes": dict(case.model_changes),
           "plant_k_scale": list(case.plant_k_scale),
           "max_q_error_before_contact_rad": float(np.max(np.abs(tr.x[free, 2] - tr.qd[free]))) if np.any(free) else None,
           "max_sigma_error_before_contact": float(np.max(np.abs(tr.sigma[free] - tr.sigma_d[free])))
           if np.any(free) else None,
           "false_alarm_floor": float(np.max(np.abs(tr.r_filtered[free]))) if np.any(free) else None,
           "lowest_safe_threshold": safe[0]["threshold"] if safe else None,
           "delay_at_lowest_safe_threshold_s": safe[0]["delay_s"] if safe else None,
           "t_contact_s": tr.onsets[0] if tr.onsets else None,
           "t_fault_s": float(tr.t[fault_k[0]]) if fault_k.size else None,
           "fault_before_contact": bool(fault_k.size and tr.t[fault_k[0]] < t_c),
           # The runtime's own decision at its threshold must equal the offline test on its residual.
           "runtime_t_detect_s": tr.t_detect,
           "offline_t_detect_at_r_coll_s": (own["delay_s"] + t_c) if own["delay_s"] is not None else
           ("false alarm" if own["false_alarm"] else None),
           "thresholds": det, "faults": _fault_names(int(tr.faults.max())), "fault_rc": tr.fault_rc,
           "stopped": tr.stopped, "wall_s": tr.wall_s}
    return row, tr


def run_robustness(ctx: Context, t_end: float | None = None, cases: tuple[RobustCase, ...] = ROBUST_CASES) -> dict:
    """Sensors and model errors, detect-only (no reaction): tracking, false-alarm floor of the
    residual before contact, detection delay against the threshold; for the chosen preset and,
    unless one is given, for the second preset too."""
    pname, p = ctx.params()
    t0 = time.perf_counter()
    presets = [pname] + ([SECOND_PRESET] if ctx.preset is None and pname != SECOND_PRESET else [])
    results: dict[str, list[dict]] = {}
    traces: dict[str, list[Trace]] = {}
    with _progress(ctx, "robustness", len(cases) * len(presets)) as prog:
        for name in presets:
            for case in cases:
                row, tr = _robust_case(params_mod.preset(name), case, ctx, t_end)
                results.setdefault(name, []).append(row)
                traces.setdefault(name, []).append(tr)
                prog.tick(f"{name}: {case.name}")
    metrics = {"cases": results[pname], "by_preset": results, "r_filter_hz": 0.0, "thresholds": list(THRESHOLDS),
               "wall_s": time.perf_counter() - t0}
    panels = []
    th = np.array(THRESHOLDS)
    for name in presets:
        rows, trs = results[name], traces[name]
        d_series = [Series(th, 1e3 * np.array([x["delay_s"] if x["delay_s"] is not None else np.nan
                                                for x in r["thresholds"]]), r["case"], "o-", 1.0) for r in rows]
        panels += [Panel(f"{name}: detection delay vs threshold (gaps: false alarm / no detection)", "delay [ms]",
                         d_series, xlabel="r_coll [N mm]", logx=True, logy=True),
                   Panel(f"{name}: |r| (detect-only runs)", "|r| [N mm]",
                         [Series(tr.t, np.abs(tr.r_filtered) + 1e-9, r["case"], "-", 0.8) for tr, r in zip(trs, rows)],
                         logy=True, vlines=[(trs[0].onsets[0], "contact")] if trs[0].onsets else []),
                   Panel(f"{name}: position error q - q_d", "[rad]",
                         [Series(tr.t, tr.x[:, 2] - tr.qd, r["case"], "-", 0.8) for tr, r in zip(trs, rows)],
                         ylim=(-0.2, 0.2))]
    plots.figure(ctx.out_dir / "robustness.png", panels, f"robustness ({ctx.rate:g} Hz, {ctx.precision}, detect-only)",
                 ncols=3)

    def summary(rows: list[dict]) -> str:
        return "; ".join(f"{r['case']}: q err {r['max_q_error_before_contact_rad']:.2g} rad, floor "
                         f"{r['false_alarm_floor']:.3g} N mm" + (f", fault at {r['t_fault_s']:.3f} s"
                                                                 if r["fault_before_contact"] else "")
                         for r in rows if r["false_alarm_floor"] is not None)

    claims = []
    for name in presets:
        rows = {r["case"]: r for r in results[name]}
        q14 = rows["14-bit encoders, exact velocities"]["max_q_error_before_contact_rad"]
        dif = rows["14-bit encoders, differenced velocities"]["false_alarm_floor"]
        best = rows["20-bit encoders, differenced + 100 Hz low-pass"]["false_alarm_floor"]
        ok = q14 is not None and q14 < 1e-2
        claims.append(_claim(
            "Sect. IV", "detection with encoders only (velocities possibly by numerical differentiation) and a small "
            "threshold r_coll; control robust to model errors",
            f"{name}: {summary(results[name])}",
            (f"NOT reproduced: 14-bit position quantization alone gives {q14:.2g} rad of tracking error" if not ok else
             f"partly: encoders fine ({q14:.2g} rad), but differenced velocities raise the false-alarm floor to "
             f"{dif:.3g} N mm (20-bit + 100 Hz low-pass: {best:.3g} N mm); thresholds must be set per sensor")))
    res = _base("robustness", ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
                obstacle=asdict(DESIGN.obstacle), reference=asdict(DESIGN.ref), r_coll=DESIGN.r_coll,
                wall_s=metrics["wall_s"])
    return _write(ctx, "robustness", res)


# -- contact-stability -------------------------------------------------------------------------

K_GRID = tuple(float(v) for v in np.geomspace(0.1, 1e6, 15))
M_GRID = tuple(float(v) for v in np.geomspace(0.1, 10.0, 9))


def _growth_rate(p: Params, q_poles, s_poles, ob: Obstacle, rate: float, precision: str, t_end: float,
                 nudge: float = 1e-8) -> dict:
    """Simulate the runtime's tracking loop (constant reference q_ref = pi/2, sigma_init) from the
    contact equilibrium with q nudged by `nudge` [rad]; fit the exponential rate of the envelope
    (local maxima) of |q - q*| while it is in the linear range [1e-13, 1e-4] rad."""
    ref = Reference(q_init=DESIGN.ref.q_init + DESIGN.ref.q_amp, q_amp=0.0, sigma_init=DESIGN.ref.sigma_init,
                    sigma_drop=0.0)
    kq, ks = gains.tracking_gains(q_poles, s_poles)
    eq = contact.equilibrium(p, kq, ks, ref.q_init, ref.sigma_init, ob)
    if eq is None:
        return {"equilibrium": False}
    cfg = replace(DESIGN, ref=ref).config(p, rate, q_poles, s_poles, reaction_enabled=False, r_coll=1e9)
    x0 = eq.x + np.array([0, 0, nudge, 0, 0, 0])
    tr = simulate(Plant(p, obstacle=ob), cfg, precision, t_end, x0, DESIGN.h_max)
    dev = np.abs(tr.x[:, 2] - eq.x[2])
    peaks = np.nonzero((dev[1:-1] >= dev[:-2]) & (dev[1:-1] >= dev[2:]))[0] + 1
    peaks = peaks[(dev[peaks] > 1e-13) & (dev[peaks] < 1e-4) & (tr.t[peaks] > 0.01)]
    fit = float(np.polyfit(tr.t[peaks], np.log(dev[peaks]), 1)[0]) if len(peaks) >= 4 else None
    return {"equilibrium": True, "nudge_rad": nudge, "fitted_rate_1_s": fit, "peaks_fitted": int(len(peaks)),
            "max_deviation_rad": float(dev.max()), "final_deviation_rad": float(dev[-1]), "fault_rc": tr.fault_rc,
            "rate_hz": rate, "t_end_s": t_end}


def run_contact_stability(ctx: Context, k_grid: tuple[float, ...] = K_GRID, m_grid: tuple[float, ...] = M_GRID,
                          sim_rate: float = 20000.0, sim_t_end: float = 1.0) -> dict:
    pname, p = ctx.params()
    t0 = time.perf_counter()
    ob0 = DESIGN.obstacle
    sets = {"default": (DESIGN.track_q_poles, DESIGN.track_s_poles), "paper": (DESIGN.paper_q_poles, DESIGN.paper_s_poles)}
    q_ref = DESIGN.ref.q_init + DESIGN.ref.q_amp
    s_ref = DESIGN.ref.sigma_init
    grids: dict[str, np.ndarray] = {}
    with _progress(ctx, "contact-stability", len(sets) * len(m_grid)) as prog:
        for g, (qp, sp) in sets.items():
            kq, ks = gains.tracking_gains(qp, sp)
            Z = np.full((len(m_grid), len(k_grid)), np.nan)
            for i, M in enumerate(m_grid):
                pm = p.replace(M=M)
                for j, K in enumerate(k_grid):
                    pt = contact.analyse(pm, kq, ks, q_ref, s_ref, Obstacle(ob0.q_obs, K, ob0.damping))
                    if pt is not None:
                        Z[i, j] = pt.max_real
                prog.tick(f"{g} M = {M:.3g}")
            grids[g] = Z

    def first_unstable(Z: np.ndarray, i: int) -> float | None:
        js = [j for j in range(len(k_grid)) if np.isfinite(Z[i, j]) and Z[i, j] > 0]
        return k_grid[js[0]] if js else None

    i_p = int(np.argmin(np.abs(np.log(np.array(m_grid) / p.M))))
    # The same at the printed M for an undamped obstacle (NOTES.md's finding does not name the damping).
    undamped = {}
    for g, (qp, sp) in sets.items():
        kq, ks = gains.tracking_gains(qp, sp)
        vals = [contact.analyse(p, kq, ks, q_ref, s_ref, Obstacle(ob0.q_obs, K, 0.0)) for K in k_grid]
        undamped[g] = [v.max_real if v is not None else None for v in vals]
    # Independent check: the same Jacobian by finite differences through the generated C law.
    lib = compiled.load("f64")
    checks = []
    for M, K, g in ((p.M, ob0.stiffness, "default"), (p.M, 10.0, "paper"), (1.0, 100.0, "default"), (1.0, ob0.stiffness, "default")):
        qp, sp = sets[g]
        kq, ks = gains.tracking_gains(qp, sp)
        pm = p.replace(M=M)
        ob = Obstacle(ob0.q_obs, K, ob0.damping)
        eq = contact.equilibrium(pm, kq, ks, q_ref, s_ref, ob)
        if eq is None:
            checks.append({"M": M, "stiffness": K, "gains": g, "equilibrium": False})
            continue
        ev = np.sort_complex(np.linalg.eigvals(contact.jacobian_z(pm, kq, ks, eq, ob)))
        f = contact.closed_loop_rhs(lib, pm, kq, ks, q_ref, s_ref, ob)
        evfd = np.sort_complex(np.linalg.eigvals(contact.closed_loop_jacobian_fd(f, eq.x)))
        checks.append({"M": M, "stiffness": K, "gains": g, "equilibrium": True, "tau_K": eq.tau_K,
                       "penetration_rad": eq.penetration, "max_real": float(ev.real.max()),
                       "max_real_fd": float(evfd.real.max()),
                       "max_rel_eig_diff": float(np.max(np.abs(ev - evfd)) / np.max(np.abs(ev))),
                       "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
                       "closed_loop_rhs_at_equilibrium": float(np.max(np.abs(f(eq.x))))})
    sims = {"printed_M": _growth_rate(p, *sets["default"], ob0, sim_rate, ctx.precision, sim_t_end),
            "second_preset": _growth_rate(params_mod.preset(SECOND_PRESET), *sets["default"], ob0, sim_rate,
                                          ctx.precision, sim_t_end)}
    pt0 = contact.analyse(p, *gains.tracking_gains(*sets["default"]), q_ref, s_ref, ob0)
    pt2 = contact.analyse(params_mod.preset(SECOND_PRESET), *gains.tracking_gains(*sets["default"]), q_ref, s_ref, ob0)
    sims["printed_M"]["predicted_max_real_1_s"] = pt0.max_real if pt0 else None
    sims["second_preset"]["predicted_max_real_1_s"] = pt2.max_real if pt2 else None
    stable_M = [m_grid[i] for i in range(len(m_grid))
                if np.isfinite(grids["default"][i, int(np.argmin(np.abs(np.log(np.array(k_grid) / ob0.stiffness))))])
                and grids["default"][i, int(np.argmin(np.abs(np.log(np.array(k_grid) / ob0.stiffness))))] < 0]
    metrics = {
        "stiffness_grid": list(k_grid), "M_grid": list(m_grid),
        "max_real_eig": {g: [[None if not np.isfinite(v) else float(v) for v in row] for row in Z] for g, Z in grids.items()},
        "printed_M_unstable_from_stiffness": {g: first_unstable(Z, i_p) for g, Z in grids.items()},
        "printed_M_undamped_obstacle_max_real": undamped,
        "printed_M_undamped_unstable_from_stiffness": {
            g: next((K for K, v in zip(k_grid, vals) if v is not None and v > 0), None) for g, vals in undamped.items()},
        "printed_M_max_real_at_obstacle": pt0.max_real if pt0 else None,
        "second_preset_max_real_at_obstacle": pt2.max_real if pt2 else None,
        "smallest_grid_M_stable_at_obstacle_default_gains": min(stable_M) if stable_M else None,
        "fd_checks": checks, "simulated_growth": sims,
        "q_ref_rad": q_ref, "sigma_ref": s_ref, "obstacle": asdict(ob0),
        "wall_s": time.perf_counter() - t0}
    marks = [(ob0.stiffness, p.M, "printed M, scenario obstacle"),
             (ob0.stiffness, params_mod.preset(SECOND_PRESET).M, SECOND_PRESET)]
    for g, Z in grids.items():
        lines = [Series(np.array(k_grid), np.array([Z[i, j] for j in range(len(k_grid))]), f"M = {m_grid[i]:.3g}", "o-", 1)
                 for i in range(0, len(m_grid), 2)]
        plots.heatmap(ctx.out_dir / (f"contact-stability-{g}.png" if g != "default" else "contact-stability.png"),
                      np.array(k_grid), np.array(m_grid), Z,
                      f"max Re(eig) of the tracking loop in contact, {g} gains {sets[g][0]}/{sets[g][1]}",
                      "obstacle stiffness K [N mm/rad]", "link inertia M [kg m mm]", "max Re [1/s]", marks,
                      [Panel("max Re(eig) vs K", "[1/s]", lines, xlabel="K [N mm/rad]", logx=True,
                             hlines=[(0.0, "")])])
    up = metrics["printed_M_unstable_from_stiffness"]
    sim0 = sims["printed_M"]
    und = metrics["printed_M_undamped_unstable_from_stiffness"]
    g = sim0.get("fitted_rate_1_s")
    claims = [_claim("(NOTES.md)", "with printed M, Dq the tracking law in contact has an eigenvalue with positive real "
                     "part from obstacle stiffness 1 N mm/rad up",
                     f"printed M = {p.M:g}, obstacle damping {ob0.damping:g} N mm s/rad: unstable from K = "
                     f"{_f3(up['default'])} (default gains), {_f3(up['paper'])} (paper gains) on the grid "
                     f"{k_grid[0]:g}..{k_grid[-1]:g} N mm/rad; undamped obstacle: from K = {_f3(und['default'])} "
                     f"(default gains), {_f3(und['paper'])} (paper gains); at the scenario obstacle max Re = "
                     f"{metrics['printed_M_max_real_at_obstacle']:.4g} 1/s, closed-loop simulation at {sim_rate:g} Hz grows "
                     f"at {_f3(g)} 1/s; {SECOND_PRESET}: max Re = {_f3(metrics['second_preset_max_real_at_obstacle'])} 1/s; "
                     f"analytic vs finite-difference eigenvalues: max rel. difference "
                     f"{max(c.get('max_rel_eig_diff', 0) for c in checks):.1e}",
                     "reproduced (with the obstacle's damping: from the lowest stiffness tested, both gain sets)"
                     if up["paper"] is not None and up["paper"] <= 1.0 and up["default"] is not None
                     and up["default"] <= 1.0 else "partly (threshold differs)")]
    res = _base("contact-stability", ctx, pname, p, {g: DESIGN.gains_dict(*v) for g, v in sets.items()}, None,
                metrics=metrics, claims=claims, wall_s=metrics["wall_s"])
    return _write(ctx, "contact-stability", res)


# -- arm2-collision (N-dof, Sect. VI) ----------------------------------------------------------

def run_arm2_collision(ctx: Context) -> dict:
    try:
        from ..arm import scenario as arm_scenario
    except ImportError as e:  # the N-dof area is optional for the 1-dof scenarios
        raise FileNotFoundError(f"arm2-collision needs vsa2gen.arm.scenario, which is not importable: {e}") from e
    return arm_scenario.run(ctx.out_dir, ctx.rate_hz, ctx.precision)


SCENARIOS: dict[str, Callable[[Context], dict]] = {
    "det": run_det,
    "matched": run_matched,
    "initial-error": run_initial_error,
    "collision": run_collision,
    "perturbed": run_perturbed,
    "rate-study": run_rate_study,
    "robustness": run_robustness,
    "contact-stability": run_contact_stability,
    "arm2-collision": run_arm2_collision,
}
if tuple(SCENARIOS) != SCENARIO_NAMES:  # the CLI lists SCENARIO_NAMES without importing this module
    raise RuntimeError(f"SCENARIOS {tuple(SCENARIOS)} != vsa2gen.sim.SCENARIO_NAMES {SCENARIO_NAMES}")
