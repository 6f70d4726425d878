"""The four-bar spring of one side per unit spring constant, f(phi; rho) = beta beta' (T = k f),
and its derivative in rho = R/L, for the fit (numpy, elementwise): the reference plant's spring
(vsa2gen/sim/plant.py), so the fit and the devices it is tested on share one source of eq. (1)."""
from __future__ import annotations

import numpy as np

from ..sim.plant import spring_dgeom


def f_and_drho(phi: np.ndarray, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """(f, df/drho) at deflections phi [rad] for R/L = rho; ValueError naming phi_max outside
    |phi| < 2 asin(1/rho)."""
    f, df = spring_dgeom(phi, rho)
    return f, df[0]
