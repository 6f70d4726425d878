"""Stability of the tracking law (12)+(13) while the link rests against a compliant obstacle.

The law is designed for tau_K = 0. In the linearizing coordinates
z = Phi(x) = (q, dq, ddq^, d3q^, sigma, dsigma^), where ^ marks the values the law computes
from the state with the free-motion model, the closed loop with a contact torque is exactly

    z' = A_cl z + c + G(x) tau_K(z),      G(x) = dPhi/dx(x) e_6 / M,

with A_cl the two Hurwitz chains of (13) and e_6 the direction in which tau_K enters (the link
acceleration). Hence, at an equilibrium z* in contact (tau_K* != 0),

    J_z = A_cl + G(x*) dtau_K/dz + tau_K* dG/dx(x*) (dPhi/dx(x*))^-1,

whose eigenvalues are those of the closed loop's Jacobian in x (a similarity transform).
G's entries are G = (0, 1/M, -Dq/M^2, c3/M, 0, -2(sigma'(phi1) + sigma'(phi2))/M) with
c3 = d(d3q^)/d(dq) = (Dq^2/M - sigma - mgd cos q)/M: with the printed M = 0.1 and Dq = 100
the contact enters the third derivative of q with the gain Dq^2/M^3 = 1e7 (the law cancels
the link's damping pole -Dq/M = -1000 1/s; the contact disturbs it three integrators up).

Everything here is hand-derived from model (6) with the spring closed forms of `plant`;
`closed_loop_jacobian_fd` (finite differences through the generated C law and the numpy
plant) is the independent check used by the tests and printed by the scenario.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..params import Params
from .plant import Obstacle, Plant, preload_for_stiffness, spring_terms


@dataclass(frozen=True)
class ContactEquilibrium:
    """Rest state x* [rad] of the tracking loop against the obstacle and its contact torque [torque]."""

    x: np.ndarray
    tau_K: float
    penetration: float
    residual: float  # max |equilibrium equation| at the solution (solver check)


def _sides(params: Params, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return spring_terms(x[0] - x[2], params, params.k1), spring_terms(x[1] - x[2], params, params.k2)


def _solve_sides(params: Params, tau_link: float, sigma_target: Any, guess: np.ndarray) -> np.ndarray | None:
    """Deflections (phi1, phi2) with 2(T1 + T2) = tau_link and 2(sigma1 + sigma2) = sigma_target(phi)
    by Newton's method from `guess`; None if it leaves the domain or does not converge."""
    k1, k2 = params.k1, params.k2
    pm = params.phi_max
    ph = np.array(guess, float)
    for _ in range(60):
        if np.any(np.abs(ph) >= pm):
            return None
        s1, s2 = spring_terms(ph[0], params, k1), spring_terms(ph[1], params, k2)
        target, dtarget = sigma_target(s1, s2)
        F = np.array([2 * (s1[1] + s2[1]) - tau_link, 2 * (s1[2] + s2[2]) - target])
        Jm = np.array([[2 * s1[2], 2 * s2[2]], [2 * s1[3] - dtarget[0], 2 * s2[3] - dtarget[1]]])
        try:
            step = np.linalg.solve(Jm, F)
        except np.linalg.LinAlgError:
            return None
        # Damped so a step never jumps across the singular line phi1 = phi2 or out of the domain.
        lim = 0.05
        scale = min(1.0, lim / max(1e-300, float(np.max(np.abs(step)))))
        ph = ph - scale * step
        if np.max(np.abs(F)) < 1e-10 * max(1.0, abs(tau_link), abs(target)):
            return ph if np.all(np.abs(ph) < pm) else None
    return None


def equilibrium(params: Params, kq: Sequence[float], ks: Sequence[float], q_ref: float, sigma_ref: float,
                obstacle: Obstacle) -> ContactEquilibrium | None:
    """Equilibrium of the law (12)+(13) with constant references (q_ref, sigma_ref) pressing on `obstacle`.

    Velocities are zero there; in z: z2 = -tau_K/M, z3 = Dq tau_K/M^2, and z3' = 0, z5' = 0 read
    v1 + (c3/M) tau_K = 0 and v2 + G5 tau_K = 0, with the link in static balance
    2(T1 + T2) - mgd sin q + tau_K = 0. For each penetration delta the last two equations fix
    (phi1, phi2); the first is then a scalar equation in delta, bracketed on a logarithmic grid
    of delta in [1e-13, 1.5 (q_ref - q_obs)] and solved by brentq. Returns the equilibrium of
    smallest penetration, or None when none exists inside |phi_i| < phi_max (the law then
    presses harder than the springs can: the deflection guard decides what happens).
    """
    from scipy.optimize import brentq

    if not q_ref > obstacle.q_obs:
        raise ValueError(f"q_ref must exceed the obstacle position q_obs = {obstacle.q_obs} (got {q_ref})")
    p = params
    M, Dq, mgd, Kc = p.M, p.Dq, p.mgd, obstacle.stiffness
    if not Kc > 0:
        raise ValueError(f"obstacle stiffness must be > 0 for a contact equilibrium (got {Kc})")
    k0, _, k2, k3 = (float(v) for v in kq)
    s0 = float(ks[0])
    pre = preload_for_stiffness(sigma_ref, p, p.k1, p.k2)
    guess = [np.array([pre, -pre])]

    def sides(delta: float) -> tuple[np.ndarray, float] | None:
        q = obstacle.q_obs + delta
        tK = -Kc * delta

        def target(s1: np.ndarray, s2: np.ndarray) -> tuple[float, np.ndarray]:
            g5 = -2 * (s1[3] + s2[3]) / M
            return sigma_ref + g5 * tK / s0, -2 * tK / (M * s0) * np.array([s1[4], s2[4]])

        ph = _solve_sides(p, mgd * math.sin(q) - tK, target, guess[0])
        if ph is None:
            ph = _solve_sides(p, mgd * math.sin(q) - tK, target, np.array([pre, -pre]))
        if ph is not None:
            guess[0] = ph
        return None if ph is None else (ph, tK)

    def e1(delta: float) -> float:
        sol = sides(delta)
        if sol is None:
            return math.nan
        (ph1, ph2), tK = sol
        q = obstacle.q_obs + delta
        s1, s2 = spring_terms(ph1, p, p.k1), spring_terms(ph2, p, p.k2)
        c3 = (Dq**2 / M - 2 * (s1[2] + s2[2]) - mgd * math.cos(q)) / M
        return (-k0 * (q - q_ref) + k2 * tK / M - k3 * Dq * tK / M**2 + c3 * tK / M) / k0

    grid = np.geomspace(1e-13, 1.5 * (q_ref - obstacle.q_obs), 80)
    prev_d, prev_v = None, None
    for d in grid:
        v = e1(float(d))
        if not math.isfinite(v):  # no deflections for this force: skip (beyond the springs' reach)
            prev_d, prev_v = None, None
            continue
        if prev_v is not None and (v == 0 or (prev_v > 0) != (v > 0)):
            delta = brentq(e1, prev_d, float(d), xtol=1e-16, rtol=1e-14)
            sol = sides(delta)
            assert sol is not None
            (ph1, ph2), tK = sol
            q = obstacle.q_obs + delta
            return ContactEquilibrium(x=np.array([ph1 + q, ph2 + q, q, 0.0, 0.0, 0.0]), tau_K=tK,
                                      penetration=delta, residual=abs(e1(delta)))
        prev_d, prev_v = float(d), v
    return None


def jacobian_z(params: Params, kq: Sequence[float], ks: Sequence[float], eq: ContactEquilibrium,
               obstacle: Obstacle) -> np.ndarray:
    """Closed-loop Jacobian J_z at the contact equilibrium in linearizing coordinates (module docstring)."""
    p = params
    M, Dq, mgd = p.M, p.Dq, p.mgd
    x = eq.x
    q = x[2]
    s1, s2 = _sides(p, x)
    sg1, sg2, ds1, ds2, dds1, dds2 = s1[2], s2[2], s1[3], s2[3], s1[4], s2[4]
    sigma = 2 * (sg1 + sg2)
    c3 = (Dq**2 / M - sigma - mgd * math.cos(q)) / M
    k0, k1, k2, k3 = (float(v) for v in kq)
    s0, s1g = (float(v) for v in ks)

    A = np.zeros((6, 6))
    A[0, 1] = A[1, 2] = A[2, 3] = A[4, 5] = 1.0
    A[3, :4] = (-k0, -k1, -k2, -k3)
    A[5, 4:] = (-s0, -s1g)

    G = np.array([0.0, 1 / M, -Dq / M**2, c3 / M, 0.0, -2 * (ds1 + ds2) / M])
    dtK = np.array([-obstacle.stiffness, -obstacle.damping, 0, 0, 0, 0])

    # dPhi/dx at rest (velocities zero), rows z0..z5, columns (theta1, theta2, q, dtheta1, dtheta2, dq).
    dz2_dq = (-2 * (sg1 + sg2) - mgd * math.cos(q)) / M
    T = np.zeros((6, 6))
    T[0, 2] = 1.0
    T[1, 5] = 1.0
    T[2] = (2 * sg1 / M, 2 * sg2 / M, dz2_dq, 0, 0, -Dq / M)
    T[3] = (-Dq / M * 2 * sg1 / M, -Dq / M * 2 * sg2 / M, -Dq / M * dz2_dq, 2 * sg1 / M, 2 * sg2 / M, c3)
    T[4] = (2 * ds1, 2 * ds2, -2 * (ds1 + ds2), 0, 0, 0)
    T[5] = (0, 0, 0, 2 * ds1, 2 * ds2, -2 * (ds1 + ds2))

    # dG/dx: c3/M and G5 depend on the positions only.
    dG = np.zeros((6, 6))
    dG[3, :3] = (-2 * ds1 / M**2, -2 * ds2 / M**2, (2 * (ds1 + ds2) + mgd * math.sin(q)) / M**2)
    dG[5, :3] = (-2 * dds1 / M, -2 * dds2 / M, 2 * (dds1 + dds2) / M)
    return A + np.outer(G, dtK) + eq.tau_K * dG @ np.linalg.inv(T)


def closed_loop_rhs(lib: Any, params: Params, kq: Sequence[float], ks: Sequence[float], q_ref: float,
                    sigma_ref: float, obstacle: Obstacle) -> Any:
    """x -> dx/dt of the numpy plant driven by the generated C tracking law (constant references),
    with the linear contact torque -(K delta + D d delta/dt) for either sign of delta."""
    plant = Plant(params)
    qd = np.array([q_ref, 0, 0, 0, 0.0])
    sd = np.array([sigma_ref, 0, 0.0])

    def f(x: np.ndarray) -> np.ndarray:
        tau = np.asarray(lib.track(params, kq, ks, x, qd, sd), dtype=float)
        # Contact as the linear spring-damper of the linearization (no clamp at delta = 0, which
        # a finite-difference step could cross at the tiny penetrations of stiff obstacles).
        tK = -(obstacle.stiffness * (x[2] - obstacle.q_obs) + obstacle.damping * x[5])
        return plant.rhs(x, tau) + np.array([0, 0, 0, 0, 0, tK / params.M])

    return f


def closed_loop_jacobian_fd(f: Any, x: np.ndarray, rel: float = 1e-6) -> np.ndarray:
    """Central finite-difference Jacobian of f at x, step rel * max(1, |x_i|) (positions) or rel (velocities)."""
    x = np.asarray(x, float)
    J = np.zeros((6, 6))
    for i in range(6):
        h = rel * max(1.0, abs(x[i]))
        e = np.zeros(6)
        e[i] = h
        J[:, i] = (f(x + e) - f(x - e)) / (2 * h)
    return J


def max_real_eig(J: np.ndarray) -> float:
    """Largest real part of the eigenvalues of J [1/s]: > 0 means the linearization is unstable."""
    return float(np.max(np.linalg.eigvals(J).real))


@dataclass(frozen=True)
class StabilityPoint:
    """One analysed contact equilibrium: obstacle stiffness, link inertia, eigenvalues (contact.analyse)."""
    stiffness: float      # obstacle stiffness [torque/rad]
    M: float              # link inertia [inertia]
    max_real: float       # largest real part of the closed-loop eigenvalues [1/s]
    eigenvalues: np.ndarray
    tau_K: float          # contact torque at the equilibrium [torque]
    penetration: float    # [rad]


def analyse(params: Params, kq: Sequence[float], ks: Sequence[float], q_ref: float, sigma_ref: float,
            obstacle: Obstacle) -> StabilityPoint | None:
    """Eigenvalues of the linearized closed loop at the contact equilibrium (None: no equilibrium)."""
    eq = equilibrium(params, kq, ks, q_ref, sigma_ref, obstacle)
    if eq is None:
        return None
    J = jacobian_z(params, kq, ks, eq, obstacle)
    ev = np.linalg.eigvals(J)
    return StabilityPoint(obstacle.stiffness, params.M, float(np.max(ev.real)), ev, eq.tau_K, eq.penetration)
