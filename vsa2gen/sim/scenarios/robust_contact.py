"""robust-contact: the robust law's second version against its acceptance (docs/robust.md): sustained
contact keeps the stiffness and presses with the band's torque, the link integrator and the online
spring estimate hold q and sigma under model error. Runtime defaults (`RuntimeConfig(law="robust",
dt=...)`, reaction off), printed data, both rates and both precisions unless shortened; the figure
is the reachable set {(tau_J, sigma)} of the deflection band and the contact runs."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ... import params as params_mod
from ...params import Params
from ...runtime import RuntimeConfig, fault_names
from .. import plots
from ..design import reference
from ..loop import Trace, matched_state, simulate
from ..markdown import table
from ..options import Options
from ..plant import Obstacle, Plant, spring_terms
from ..plots import Panel, Series
from ._common import base, claim, progress, run_json, write

NAME = "robust-contact"
TITLE = "Robust law: stiffness in contact, link and springs under model error"
ORDER = 87
OPTIONS = ("precision",)
METRICS = ("band", "contact", "model_error", "acceptance")

Q_OBS = 0.94  # [rad]: the obstacle of the table (the design's position, no damping)
STIFFNESSES = (1e3, 1e4, 1e5)  # [N mm/rad]
TAU_CONTACT_MAX = 150.0  # [N mm]: the user bound of the acceptance
RATES = (1000.0, 10000.0)
PRECISIONS = ("f64", "f32")
REST_TOL = 1e-2  # [rad/s]: at rest = |dq| below this over the last 0.5 s
T_END = 5.0


@dataclass(frozen=True)
class ModelCase:
    """A model error: the controller's model `inertia` times the plant's M and B, the plant's springs
    k_scale times the model's."""

    name: str
    inertia: float = 1.0
    k_scale: tuple[float, float] = (1.0, 1.0)


MODEL_CASES = (ModelCase("Figs. 15-17 perturbation (inertias x1.3, springs x(1.05, 0.95))", 1.3, (1.05, 0.95)),
               ModelCase("springs x(1.10, 0.90)", 1.0, (1.10, 0.90)),
               ModelCase("springs x(0.92, 0.92)", 1.0, (0.92, 0.92)))


def _map(p: Params, phi1: np.ndarray | float, phi2: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(tau_J, sigma) of the device at the deflections (hand-derived closed forms of the plant)."""
    s1, s2 = spring_terms(phi1, p, p.k1), spring_terms(phi2, p, p.k2)
    return 2 * (s1[1] + s2[1]), 2 * (s1[2] + s2[2])


def _side_sigma(p: Params, side: int, phi: float) -> float:
    return float(spring_terms(phi, p, p.k1 if side == 0 else p.k2)[2])


def _sigma_inverse(p: Params, side: int, s: float, hi: float) -> float | None:
    """The deflection phi in [0, hi] with sigma_side(phi) = s (sigma is even and grows with |phi|), or None."""
    from scipy.optimize import brentq

    f = lambda ph: _side_sigma(p, side, ph) - s  # noqa: E731
    if f(0.0) > 0 or f(hi) < 0:
        return None
    return float(brentq(f, 0.0, hi, xtol=1e-14))


def band_max_torque(p: Params, lim: tuple[float, float], sigma: float) -> tuple[float, tuple[float, float]] | None:
    """The largest joint torque at device stiffness sigma inside the band phi_lo <= phi1 <= phi_hi,
    -phi_hi <= phi2 <= -phi_lo, and its deflections; None if sigma is out of the band's reach.

    On the antagonistic side det J != 0, so tau_J has no extremum along the level curve sigma = const
    inside the band: the largest torque is at the curve's end on the band's edge, phi2 = -phi_lo (both
    springs as far towards the push as the band allows) or, for a stiffness the lower edge cannot give,
    phi1 = phi_hi. With equal springs the smallest is its negative (the band is symmetric)."""
    lo, hi = lim
    ph1 = _sigma_inverse(p, 0, sigma / 2 - _side_sigma(p, 1, lo), hi)
    if ph1 is not None and ph1 >= lo:
        phi = (ph1, -lo)
    else:
        ph2 = _sigma_inverse(p, 1, sigma / 2 - _side_sigma(p, 0, hi), hi)
        if ph2 is None or ph2 < lo:
            return None
        phi = (hi, -ph2)
    return float(_map(p, *phi)[0]), phi


def reachable_set(p: Params, lim: tuple[float, float], n: int = 200) -> dict:
    """The image of the band's four edges under (tau_J, sigma) (the boundary of the reachable set,
    since the map is regular inside) and the stiffness range S(phi_lo) .. S(phi_hi),
    S(a) = 2 (sigma_1(a) + sigma_2(a))."""
    lo, hi = lim
    t = np.linspace(lo, hi, n)
    edges = {"phi1 = phi_hi": (np.full(n, hi), -t), "phi2 = -phi_lo": (t, np.full(n, -lo)),
             "phi1 = phi_lo": (np.full(n, lo), -t), "phi2 = -phi_hi": (t, np.full(n, -hi))}
    out = {name: tuple(np.asarray(v) for v in _map(p, *ph)) for name, ph in edges.items()}
    return {"edges": out, "sigma_range": tuple(2 * (_side_sigma(p, 0, a) + _side_sigma(p, 1, a)) for a in lim)}


def _run(p: Params, rate: float, precision: str, k_scale=(1.0, 1.0), model: Params | None = None,
         obstacle: Obstacle | None = None, t_end: float = T_END, **changes) -> tuple[Trace, Plant, RuntimeConfig,
                                                                                     np.ndarray]:
    cfg = RuntimeConfig(law="robust", dt=1.0 / rate, reaction_enabled=False, params=model or p, **changes)
    qd0, sd0 = reference(cfg.ref, 0.0)
    x0 = matched_state(p, qd0, sd0, k_scale)
    plant = Plant(p, k_scale=k_scale, obstacle=obstacle)
    return simulate(plant, cfg, precision, t_end, x0), plant, cfg, x0


def contact_row(p: Params, rate: float, precision: str, stiffness: float, tau_cmax: float,
                t_end: float = T_END) -> tuple[dict, Trace]:
    """Sustained contact against Obstacle(Q_OBS, stiffness): stiffness and joint torque at the end."""
    tr, plant, cfg, _ = _run(p, rate, precision, obstacle=Obstacle(Q_OBS, stiffness, 0.0), t_end=t_end,
                             tau_contact_max=tau_cmax)
    tail = tr.t >= tr.t[-1] - 0.5
    sigma_d = float(tr.sigma_d[-1])
    best = band_max_torque(p, cfg.phi_lim, sigma_d)
    tau_J = float(2 * (tr.tau_J1[-1] + tr.tau_J2[-1]))
    x = tr.x[-1]
    return {"rate_hz": rate, "precision": precision, "stiffness": stiffness, "tau_contact_max": tau_cmax,
            "fault_rc": tr.fault_rc, "faults": fault_names(int(tr.faults.max())),
            "at_rest": bool(float(np.max(np.abs(tr.x[tail, 5]))) < REST_TOL), "in_contact": bool(tr.tau_K[-1] != 0),
            "sigma": float(tr.sigma[-1]), "sigma_d": sigma_d, "sigma_rel_error": float(tr.sigma[-1]) / sigma_d - 1,
            "tau_J": tau_J, "band_max_tau_J": best[0] if best else None,
            "tau_J_over_band_max": tau_J / best[0] if best else None,
            "phi": [float(x[0] - x[2]), float(x[1] - x[2])], "q_final_rad": float(x[2])}, tr


def model_row(p: Params, rate: float, precision: str, case: ModelCase, t_end: float = T_END) -> tuple[dict, Trace]:
    """Free motion along the reference under a model error: link and stiffness errors."""
    model = p.replace(M=p.M * case.inertia, B=p.B * case.inertia)
    tr, plant, cfg, _ = _run(p, rate, precision, k_scale=case.k_scale, model=model, t_end=t_end)
    after = tr.t >= 1.0
    return {"rate_hz": rate, "precision": precision, "case": case.name, "inertia": case.inertia,
            "k_scale": list(case.k_scale), "fault_rc": tr.fault_rc, "faults": fault_names(int(tr.faults.max())),
            "max_q_error_rad": float(np.max(np.abs(tr.x[:, 2] - tr.qd))),
            "max_sigma_rel_error_after_1s": float(np.max(np.abs(tr.sigma[after] / tr.sigma_d[after] - 1)))}, tr


def run(ctx: Options, t_end: float | None = None, rates: tuple[float, ...] = RATES,
        precisions: tuple[str, ...] | None = None, stiffnesses: tuple[float, ...] = STIFFNESSES,
        cases: tuple[ModelCase, ...] = MODEL_CASES) -> dict:
    """Every contact row (stiffnesses x (0, TAU_CONTACT_MAX)) and model-error row at every rate and
    precision (default both; ctx.precision alone if it is not the default f64); writes
    OUT/robust-contact.{json,png}."""
    t0 = time.perf_counter()
    p = params_mod.PAPER
    t_end = t_end or T_END
    precisions = precisions or (PRECISIONS if ctx.precision == "f64" else (ctx.precision,))
    lim = RuntimeConfig().phi_lim
    band = reachable_set(p, lim)
    sigma_ref = RuntimeConfig().ref.sigma_init
    best = band_max_torque(p, lim, sigma_ref)
    contact, model, traces = [], [], {}
    total = len(rates) * len(precisions) * (2 * len(stiffnesses) + len(cases))
    with progress(ctx, NAME, total) as prog:
        for rate in rates:
            for prec in precisions:
                for tcm in (0.0, TAU_CONTACT_MAX):
                    for k in stiffnesses:
                        row, tr = contact_row(p, rate, prec, k, tcm, t_end)
                        contact.append(row)
                        traces[("contact", rate, prec, k, tcm)] = tr
                        prog.tick(f"{rate:g} Hz {prec} K = {k:g} tau_contact_max = {tcm:g}")
                for case in cases:
                    row, tr = model_row(p, rate, prec, case, t_end)
                    model.append(row)
                    traces[("model", rate, prec, case.name)] = tr
                    prog.tick(f"{rate:g} Hz {prec} {case.name}")

    def contact_ok(r: dict) -> bool:
        if not (r["fault_rc"] == 0 and r["at_rest"] and r["in_contact"] and abs(r["sigma_rel_error"]) <= 0.02):
            return False
        if r["tau_contact_max"] > 0:
            return 0.9 * r["tau_contact_max"] <= r["tau_J"] <= 1.05 * r["tau_contact_max"]
        return r["tau_J_over_band_max"] is not None and r["tau_J_over_band_max"] >= 0.95

    def model_ok(r: dict) -> bool:
        spring_only = r["inertia"] == 1.0
        return (r["fault_rc"] == 0 and r["max_q_error_rad"] <= 1e-3
                and (not spring_only or r["max_sigma_rel_error_after_1s"] <= 0.01))

    acc = {"contact_rows_ok": all(contact_ok(r) for r in contact), "model_rows_ok": all(model_ok(r) for r in model)}
    for r in contact:
        r["ok"] = contact_ok(r)
    for r in model:
        r["ok"] = model_ok(r)
    metrics = {"band": {"phi_lim": list(lim), "sigma_range": list(band["sigma_range"]), "sigma_d": sigma_ref,
                        "max_tau_J_at_sigma_d": best[0] if best else None,
                        "deflections_of_max": list(best[1]) if best else None},
               "contact": contact, "model_error": model, "acceptance": acc, "wall_s": time.perf_counter() - t0}
    r0, p0 = rates[0], precisions[0]
    edge_series = [Series(tau, sig, name) for name, (tau, sig) in band["edges"].items()]
    rows0 = [r for r in contact if r["rate_hz"] == r0 and r["precision"] == p0]
    pts = [Series(np.array([r["tau_J"] for r in rows0 if bool(r["tau_contact_max"]) == bounded]),
                  np.array([r["sigma"] for r in rows0 if bool(r["tau_contact_max"]) == bounded]), label, "ko" if bounded else "k^")
           for bounded, label in ((False, "contact at rest, K = 1e3..1e5"),
                                  (True, f"same, tau_contact_max = {TAU_CONTACT_MAX:g}"))]
    panels = [Panel(f"reachable (tau_J, sigma) of the band phi in [{lim[0]:g}, {lim[1]:g}] (printed data)",
                    "sigma [N mm/rad]", edge_series + pts, xlabel="tau_J [N mm]",
                    hlines=[(sigma_ref, "sigma_d")]),
              Panel(f"contact at {Q_OBS} rad, {r0:g} Hz {p0}: q", "q [rad]",
                    [Series(traces[("contact", r0, p0, k, 0.0)].t, traces[("contact", r0, p0, k, 0.0)].x[:, 2],
                            f"K = {k:g}") for k in stiffnesses], hlines=[(Q_OBS, "obstacle")]),
              Panel("contact: device stiffness / sigma_d - 1", "[-]",
                    [Series(traces[("contact", r0, p0, k, tcm)].t,
                            traces[("contact", r0, p0, k, tcm)].sigma / traces[("contact", r0, p0, k, tcm)].sigma_d - 1,
                            f"K = {k:g}, tcm = {tcm:g}") for k in stiffnesses for tcm in (0.0, TAU_CONTACT_MAX)]),
              Panel("model error, free motion: q - q_d", "[rad]",
                    [Series(traces[("model", r0, p0, c.name)].t,
                            traces[("model", r0, p0, c.name)].x[:, 2] - traces[("model", r0, p0, c.name)].qd, c.name)
                     for c in cases], hlines=[(1e-3, "1e-3"), (-1e-3, "")])]
    plots.figure(ctx.out_dir / f"{NAME}.png", panels, "contact and model error (runtime defaults), law robust", ncols=2)
    tr0 = traces[("contact", r0, p0, stiffnesses[0], 0.0)]
    worst_c = max(contact, key=lambda r: abs(r["sigma_rel_error"]))
    worst_m = max(model, key=lambda r: r["max_q_error_rad"])
    claims = [claim("Sect. I (independent stiffness)", "the stiffness is set independently of the link's motion",
                    f"in sustained contact (K {', '.join(f'{k:g}' for k in stiffnesses)}): |sigma/sigma_d - 1| <= "
                    f"{abs(worst_c['sigma_rel_error']):.2g}, tau_J >= "
                    f"{min(r['tau_J_over_band_max'] for r in contact if not r['tau_contact_max']):.4f} of the band's "
                    f"largest at sigma_d ({best[0] if best else math.nan:.1f} N mm)",
                    "reproduced" if acc["contact_rows_ok"] else "NOT reproduced"),
              claim("Figs. 15-17 (model error)", "the law tracks the link under the perturbed model",
                    f"max |q - q_d| {worst_m['max_q_error_rad']:.2g} rad over {len(model)} runs",
                    "reproduced" if acc["model_rows_ok"] else "NOT reproduced")]
    res = base(NAME, ctx, "paper", p, {}, None, metrics=metrics, claims=claims, rates_hz=list(rates),
               precisions=list(precisions), obstacle={"q_obs": Q_OBS, "damping": 0.0},
               run=run_json(tr0, Plant(p, obstacle=Obstacle(Q_OBS, stiffnesses[0], 0.0)),
                            RuntimeConfig(law="robust", dt=1.0 / r0, reaction_enabled=False), tr0.x[0]),
               wall_s=metrics["wall_s"])
    return write(ctx, NAME, res)


def details(res: dict) -> list[str]:
    """The report's tables of every row."""
    m = res["metrics"]
    out = [""] + table(["rate [Hz]", "precision", "K [N mm/rad]", "tau_contact_max", "sigma/sigma_d - 1", "tau_J [N mm]",
                        "of band max", "at rest", "ok"],
                       [(r["rate_hz"], r["precision"], r["stiffness"], r["tau_contact_max"], r["sigma_rel_error"],
                         r["tau_J"], r["tau_J_over_band_max"], r["at_rest"], r["ok"]) for r in m["contact"]])
    out += [""] + table(["rate [Hz]", "precision", "case", "max abs(q - q_d) [rad]", "max abs(sigma/sigma_d - 1) after 1 s",
                         "ok"],
                        [(r["rate_hz"], r["precision"], r["case"], r["max_q_error_rad"],
                          r["max_sigma_rel_error_after_1s"], r["ok"]) for r in m["model_error"]])
    return out
