"""Numbers of a closed-loop run (a `Trace`) that more than one scenario or test reads."""
from __future__ import annotations

import math

import numpy as np

from .loop import Trace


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

