"""det (Fig. 4): det A(theta1 - q, theta2 - q) from the generated vsa2_outputs against its closed form.
With --law robust, the matrix the robust law inverts: the static map's Jacobian
J = [[2 sigma(phi1), 2 sigma(phi2)], [2 sigma'(phi1), 2 sigma'(phi2)]] from the generated vsa2_spring
(A = diag(1/(M B), 1/B) J: the same singular line)."""
from __future__ import annotations

import time

import numpy as np

from ... import compiled
from .. import plots
from ..design import DESIGN
from ..options import Options
from ..plant import spring_terms
from ..verdicts import Check, judge
from ._common import base, claim, png, write

NAME = "det"
TITLE = "Fig. 4: determinant of the decoupling matrix"
ORDER = 10
OPTIONS = ("precision", "preset", "law")
COMPARE = (("max |det| on the singular line", "max_abs_det_on_singular_line"),
           ("nonsingular off the line", "nonsingular_off_line"), ("C vs closed form", "max_rel_error_vs_closed_form"))
METRICS = ("max_abs_det_on_singular_line", "nonsingular_off_line", "max_rel_error_vs_closed_form")


def run(ctx: Options) -> dict:
    """Fig. 4: det A over the deflections; writes OUT/det.json and .png and returns the JSON dict."""
    pname, p = ctx.params()
    lib = compiled.load(ctx.precision)
    t0 = time.perf_counter()
    lim = 1.0  # [rad]: det A grows without bound towards phi_max = 1.2165; this keeps the plot readable
    phis = np.linspace(-lim, lim, 81)
    n = len(phis)
    det_c = np.zeros((n, n))
    robust = ctx.law == "robust"
    sp = [[np.asarray(lib.spring(p, side, float(a)), float) for a in phis] for side in (1, 2)] if robust else []

    def matrix(i: int, j: int, a: float, b: float) -> np.ndarray:
        if robust:
            return 2 * np.array([[sp[0][i][2], sp[1][j][2]], [sp[0][i][3], sp[1][j][3]]])
        return np.asarray(lib.outputs(p, [a, b, 0.0, 0.0, 0.0, 0.0])[2], float).reshape(2, 2)

    for i, a in enumerate(phis):
        for j, b in enumerate(phis):
            det_c[i, j] = float(np.linalg.det(matrix(i, j, a, b)))
    s1, s2 = spring_terms(phis, p, p.k1), spring_terms(phis, p, p.k2)
    # det A = (2 sigma1/(M B)) (2 sigma2'/B) - (2 sigma2/(M B)) (2 sigma1'/B), closed form; det J = M B^2 det A.
    det_h = (4 if robust else 4 / (p.M * p.B**2)) * (np.outer(s1[2], s2[3]) - np.outer(s1[3], s2[2]))
    scale = float(np.max(np.abs(det_h)))
    off = np.abs(phis[:, None] - phis[None, :]) > 1e-9
    diff = np.abs(det_c - det_h) / scale
    sign_ok = np.sign(det_c[off]) == np.sign(phis[None, :] - phis[:, None])[off]
    pre = float(np.interp(DESIGN.ref.sigma_init, 2 * (s1[2] + s2[2])[phis >= 0], phis[phis >= 0]))
    if robust:
        t1, t2 = np.asarray(lib.spring(p, 1, pre), float), np.asarray(lib.spring(p, 2, -pre), float)
        A0 = 2 * np.array([[t1[2], t2[2]], [t1[3], t2[3]]])
    else:
        A0 = matrix(0, 0, pre, -pre)
    metrics = {
        "det_range": [float(det_c.min()), float(det_c.max())],
        "max_abs_det_on_singular_line": float(np.max(np.abs(np.diag(det_c)))),
        "max_rel_error_vs_closed_form": float(diff.max()),
        "sign_equals_sign_of_phi2_minus_phi1_fraction": float(np.mean(sign_ok)),
        "nonsingular_off_line": bool(np.all(sign_ok)),
        "det_at_sigma_init_preload": float(np.linalg.det(np.asarray(A0, float).reshape(2, 2))),
        "matrix": "J (static map, robust law)" if robust else "A (decoupling matrix, paper law)",
        "sigma_init_preload_rad": pre,
        "grid": {"phi_min_rad": -lim, "phi_max_rad": lim, "n": n},
        "wall_s": time.perf_counter() - t0,
    }
    k = np.arange(n)
    plots.surface_and_side(png(ctx, NAME), *np.meshgrid(phis, phis, indexing="ij"), det_c,
                           ("det J(phi1, phi2), the robust law's static map, generated vsa2_spring" if robust else
                            "Fig. 4: det A(theta1 - q, theta2 - q), generated vsa2_outputs") + f" ({ctx.precision}, law {ctx.law})",
                           "phi1 = theta1 - q [rad]", "phi2 = theta2 - q [rad]",
                           "det J [(N mm)^2/rad^3]" if robust else "det A [1/(N mm s^6)]", line=(phis, phis, det_c[k, k]))
    mname = "J" if robust else "A"
    claims = [claim("Fig. 4", "A is always nonsingular unless theta1 = theta2",
                    f"det {mname} = 0 on the line (max |det| there {metrics['max_abs_det_on_singular_line']:.2g}); "
                    f"sign(det) = sign(phi2 - phi1) at {100 * metrics['sign_equals_sign_of_phi2_minus_phi1_fraction']:.1f} % "
                    f"of the {int(off.sum())} off-line grid points; generated C vs closed form: "
                    f"{metrics['max_rel_error_vs_closed_form']:.1e} (relative to max |det|)",
                    judge(Check.condition(f"det {mname} != 0 at every off-line grid point",
                                          metrics["nonsingular_off_line"])))]
    res = base("det", ctx, pname, p, {}, None, metrics=metrics, claims=claims, wall_s=metrics["wall_s"])
    return write(ctx, "det", res)
