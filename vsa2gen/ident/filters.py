"""Gaussian smoothing of the model's equations (docs/identify.md, "Filtering the equations").

Every term of an equation is convolved with one kernel h, a Gaussian of width sigma_t, so that
derivatives move onto the kernel: (h * x'')(t) = (h'' * x)(t) and (h * x')(t) = (h' * x)(t) for
a compact kernel. The encoders' quantised angles are never differentiated themselves.

Sample conventions: angles are point samples x_k = x(t_k); torques are held over [t_k, t_k + dt)
(zero-order hold, as a digital controller applies them), so their kernel is the exact integral
of h over each hold interval. Outputs are at the centres t_c = t_0 + (H + j stride) dt of the
valid range (H = the kernel's half-length in samples).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

# Half-length of the kernel in units of sigma_t: exp(-7^2/2) = 2e-11 of the peak is cut. The angles are
# large (~1 rad) against their filtered second derivative, so the cut tails of h'' must leave no
# measurable response to a constant (4.5 sigma_t leaked 2 % of the spring torque into k).
SUPPORT = 7.0


@dataclass(frozen=True)
class Kernel:
    """Sampled Gaussian kernels of width sigma_t [s] on a grid of step dt [s]: point kernels for
    h, h', h'' (times dt) and the hold kernel for zero-order-hold signals; half = H samples."""

    sigma_t: float
    dt: float
    half: int
    h: np.ndarray
    dh: np.ndarray
    ddh: np.ndarray
    hold: np.ndarray

    @classmethod
    def gaussian(cls, sigma_t: float, dt: float) -> "Kernel":
        """The kernels of width sigma_t [s] at step dt [s] (sigma_t >= 2 dt), reaching SUPPORT sigma_t."""
        if not (sigma_t > 0 and dt > 0 and sigma_t >= 2 * dt):
            raise ValueError(f"filter width sigma_t = {sigma_t} s is invalid: must be >= 2 sample periods ({2 * dt} s)")
        half = int(math.ceil(SUPPORT * sigma_t / dt)) + 1
        u = np.arange(-half, half + 1) * dt  # u = t_c - t_k
        s2 = sigma_t * sigma_t
        g = np.exp(-0.5 * u * u / s2) / (math.sqrt(2 * math.pi) * sigma_t)
        hold = ndtr(u / sigma_t) - ndtr((u - dt) / sigma_t)  # int_{t_k}^{t_k + dt} h(t_c - s) ds
        return cls(sigma_t, dt, half, g * dt, -u / s2 * g * dt, (u * u / s2 - 1) / s2 * g * dt, hold)

    def apply(self, x: np.ndarray, which: str, stride: int) -> np.ndarray:
        """sum_k x_k w(t_c - t_k) at every stride-th valid centre; which: h, dh, ddh or hold."""
        w = getattr(self, which)
        # np.convolve(x, w)[j] = sum_i x[j + i] w[L - 1 - i]: with w indexed by u = (m - half) dt this is
        # sum_k x_k w(t_c - t_k) at the centre c = j + half.
        return np.convolve(np.asarray(x, float), w, mode="valid")[::stride]

    def centres(self, n: int, stride: int) -> np.ndarray:
        """Sample indices of the output centres for a signal of n samples."""
        return self.half + np.arange(0, n - 2 * self.half, stride)
