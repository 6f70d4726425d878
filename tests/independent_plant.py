"""The one independent implementation of the VSA-II model (6) and eq. (1) (numpy/sympy): the
expectation of the core tests and of the reference plant's spring (vsa2gen/sim/plant.py, which
takes beta from the model's geometry).

Nothing here imports vsa2gen's symbolic layer (model, derive, geometry): beta's derivatives
come from sympy differentiating eq. (1) on its own, T, sigma, sigma', sigma'' from the closed
forms of docs/errata.md, and model (6) is typed in from the paper. Tests compare the generated C
against this code, so an error in the CasADi derivation cannot cancel out.

Units are those of the parameter set used (paper: N mm, kg m mm, s). State
x = (theta1, theta2, q, dtheta1, dtheta2, dq); phi_i = theta_i - q.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np
import sympy as sp


@lru_cache(maxsize=None)
def _beta_derivatives() -> Callable[..., list]:
    """numpy function (phi, rl) -> [b0, b1, b2, b3, b4], b_n = d^n beta / dphi^n, eq. (1)."""
    phi, rl = sp.symbols("phi rl", real=True)
    beta = sp.asin(rl * sp.sin(phi / 2)) - phi / 2
    ders = [beta]
    for _ in range(4):
        ders.append(sp.diff(ders[-1], phi))
    return sp.lambdify((phi, rl), ders, "numpy")


def beta_derivatives(phi: np.ndarray | float, rl: float) -> np.ndarray:
    """Array of shape (5, ...) with beta and its first four derivatives at phi [rad]
    (phi may be complex, for complex-step checks)."""
    phi = np.asarray(phi) + 0.0
    return np.array([np.broadcast_to(d, phi.shape) for d in _beta_derivatives()(phi, rl)])


def spring(phi: np.ndarray | float, rl: float, k: float) -> np.ndarray:
    """(beta, T, sigma, sigma', sigma'') of one side by the closed forms of docs/errata.md."""
    b0, b1, b2, b3, b4 = beta_derivatives(phi, rl)
    return np.array([b0, k * b0 * b1, k * (b1**2 + b0 * b2), k * (3 * b1 * b2 + b0 * b3),
                     k * (3 * b2**2 + 4 * b1 * b3 + b0 * b4)])


def phi_max(rl: float) -> float:
    """Deflection limit 2 asin(L/R) [rad]: where (R/L) sin(phi/2) reaches 1."""
    return 2.0 * np.arcsin(1.0 / rl)


@dataclass(frozen=True)
class Plant:
    """Model (6) with parameters in the C struct's order (r_over_l, k1, k2, B, D, M, Dq, mgd)."""

    r_over_l: float
    k1: float
    k2: float
    B: float
    D: float
    M: float
    Dq: float
    mgd: float

    @classmethod
    def from_values(cls, values) -> "Plant":
        return cls(*(float(v) for v in values))

    def k(self, side: int) -> float:
        """Spring constant of side 1 or 2."""
        return (self.k1, self.k2)[side - 1]

    def torque(self, phi: np.ndarray | float, side: int) -> np.ndarray:
        """Deflection torque of one side, T_i(phi) = k_i beta beta' (eq. 2)."""
        return spring(phi, self.r_over_l, self.k(side))[1]

    def stiffness(self, x: np.ndarray) -> np.ndarray:
        """Device stiffness 2(sigma_1(phi1) + sigma_2(phi2)) [torque/rad]."""
        x = np.asarray(x, dtype=float)
        return 2 * (spring(x[0] - x[2], self.r_over_l, self.k1)[2] + spring(x[1] - x[2], self.r_over_l, self.k2)[2])

    def f(self, x: np.ndarray, tau: np.ndarray, tau_K: float = 0.0) -> np.ndarray:
        """dx/dt of model (6) for motor torques tau and external link torque tau_K."""
        th1, th2, q, dth1, dth2, dq = x
        tj1, tj2 = self.torque(th1 - q, 1), self.torque(th2 - q, 2)
        return np.array([
            dth1, dth2, dq,
            (tau[0] - self.D * dth1 - 2 * tj1) / self.B,
            (tau[1] - self.D * dth2 - 2 * tj2) / self.B,
            (2 * (tj1 + tj2) + tau_K - self.Dq * dq - self.mgd * np.sin(q)) / self.M,
        ])

    def momentum(self, x: np.ndarray) -> float:
        """p_sum = B(dtheta1 + dtheta2) + M dq, eq. (14)."""
        return self.B * (x[3] + x[4]) + self.M * x[5]

    def h(self, x: np.ndarray) -> float:
        """tau_D + mgd sin q, the known non-input part of dp_sum/dt."""
        return self.Dq * x[5] + self.D * (x[3] + x[4]) + self.mgd * np.sin(x[2])


@dataclass(frozen=True)
class SmoothTorque:
    """tau_i(t) = c_i + sum_j a_ij sin(w_ij t + p_ij), with its exact mean over an interval."""

    c: np.ndarray   # (2,)
    a: np.ndarray   # (2, n)
    w: np.ndarray   # (2, n), rad/s
    p: np.ndarray   # (2, n), rad

    @classmethod
    def random(cls, rng: np.random.Generator, offset: np.ndarray, amplitude: float, n: int = 3,
               w_max: float = 20.0) -> "SmoothTorque":
        return cls(np.asarray(offset, float), rng.uniform(-amplitude, amplitude, (2, n)) / n,
                   rng.uniform(1.0, w_max, (2, n)), rng.uniform(0, 2 * np.pi, (2, n)))

    def __call__(self, t: float) -> np.ndarray:
        return self.c + np.sum(self.a * np.sin(self.w * t + self.p), axis=1)

    def mean(self, t0: float, t1: float) -> np.ndarray:
        """(1/(t1 - t0)) * integral of tau over [t0, t1], in closed form."""
        integral = -self.a / self.w * (np.cos(self.w * t1 + self.p) - np.cos(self.w * t0 + self.p))
        return self.c + np.sum(integral, axis=1) / (t1 - t0)


def preload_state(plant: Plant, p: float, q: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Rest state with deflections (p, -p) and the motor torques holding it (link in
    equilibrium only if mgd sin q = 0). Returns (x, tau)."""
    x = np.array([q + p, q - p, q, 0.0, 0.0, 0.0])
    return x, 2 * np.array([plant.torque(p, 1), plant.torque(-p, 2)])


def operating_states(rng: np.random.Generator, rl: float, n: int, frac: float = 0.95) -> np.ndarray:
    """n states (rows) across the operating region: |phi_i| <= frac * phi_max, the first half
    antagonistic (phi1 > 0 > phi2), the second half with arbitrary signs; q uniform in
    [-pi, pi], velocities normal with 2 rad/s standard deviation."""
    pm = frac * phi_max(rl)
    half = n // 2
    mag = rng.uniform(0.02 * pm, pm, (half, 2))
    phi = np.vstack([mag * np.array([1.0, -1.0]), rng.uniform(-pm, pm, (n - half, 2))])
    q = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([phi[:, 0] + q, phi[:, 1] + q, q, rng.normal(0.0, 2.0, (n, 3))])


def rk4(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of dx/dt = f(x) over h (the arm tests' plant integrator)."""
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
