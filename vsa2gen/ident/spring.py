"""The four-bar spring of one side per unit spring constant, f(phi; rho) = beta beta' (T = k f),
and its derivative in rho = R/L, for the fit (numpy, elementwise). The simulation plant has its own
closed forms (vsa2gen/sim/plant.py); a test compares them."""
from __future__ import annotations

import numpy as np


def f_and_drho(phi: np.ndarray, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """(f, df/drho) at deflections phi [rad] for R/L = rho; ValueError outside |phi| < 2 asin(1/rho).

    beta = asin(rho s) - phi/2, beta' = rho c / (2 sqrt(w)) - 1/2 with s = sin(phi/2), c = cos(phi/2),
    w = 1 - rho^2 s^2; d beta/d rho = s / sqrt(w), d beta'/d rho = c / (2 w^(3/2))."""
    phi = np.asarray(phi, float)
    s, c = np.sin(0.5 * phi), np.cos(0.5 * phi)
    w = 1.0 - rho * rho * s * s
    if not np.all(w > 0):
        raise ValueError(f"a deflection reaches the four-bar's limit phi_max = {2 * np.arcsin(1 / rho):.4f} rad "
                         f"for r_over_l = {rho:.6g}")
    rw = np.sqrt(w)
    beta = np.arcsin(rho * s) - 0.5 * phi
    dbeta = 0.5 * rho * c / rw - 0.5
    return beta * dbeta, (s / rw) * dbeta + beta * (0.5 * c / (w * rw))
