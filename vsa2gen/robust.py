"""The robust law: a motor-position cascade through the inverted static map (CasADi SX).

The paper's law (12)+(13) linearizes the whole chain up to d4q, so it cancels the link pole
-Dq/M and differentiates q three times: with the printed data it is unstable in any contact,
singular under the paper's own perturbation and ruined by encoder quantization
(docs/robust.md). This law keeps the paper's promise, independent control of link position
and device stiffness, with the structure the variable-stiffness literature uses:

1. Static map. Per side the springs give y(phi) = (tau_J, sigma) = (2 (T(phi1) + T(phi2)),
   2 (sigma(phi1) + sigma(phi2))). Its Jacobian J = dy/dphi comes from CasADi differentiation;
   J is regular on the antagonistic side phi1 > 0 > phi2 (det J < 0 there).
2. Link feedforward. The joint torque that moves the link along q_d(t) in free motion,
   tau* = M ddq_d + Dq dq_d + mgd sin q_d, and its two time derivatives along the reference.
3. Inverse map. phi* = phi0 + J(phi0)^-1 ((tau*, sigma_d) - y(phi0)): one Newton step from
   phi0, the caller's previous phi* (the target moves little per sample, so one step per
   sample tracks the exact inverse; the runtime keeps phi0). Its derivatives follow from
   F(phi*(t)) = y*(t): J dphi* = dy*, J ddphi* = ddy* - (dJ/dt) dphi*.
4. Motors. Each motor follows theta_i* = q_v + phi_i* with a PD of poles km and the spring
   torque compensated with the measured deflection: tau_i = D dtheta_i + 2 T(phi_i)
   + B (ddtheta_i* + k_d (dtheta_i* - dtheta_i) + k_p (theta_i* - theta_i)). A motor that
   follows a position reference is a position source: the link and whatever it touches form
   a passive spring-mass system driven through the springs, stable against any passive
   environment. q_v = q_d, except that the template limits q_v - q so that the deflections
   (q_v - q) + phi_i* stay inside the band phi_lo <= phi1 <= phi_hi, -phi_hi <= phi2 <= -phi_lo
   (the joint torque is limited, the stiffness kept).

This module builds steps 1-3 and the compensation; the limit and the PD (a clamp and a few
multiply-adds) are written in the template, like the 2x2 solve of the paper's law.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .model import Model, Spring, spring


@dataclass(frozen=True)
class Robust:
    """Outputs of the robust kernel, SX expressions of (p, x, qd, sd, phi0).

    phi, dphi, ddphi: phi* and its first two time derivatives [rad, rad/s, rad/s^2];
    comp: D dtheta_i + 2 kf_i T(phi_i) at the measured deflections [torque]; J: the static map's
    Jacobian at phi0 (expand_spring), row-major (d tau_J/d phi_i, d sigma/d phi_i); dv = J^-1 (1, 0);
    tsp: 2 T(phi_i) of the model's spring (kf = 1) at the measured deflections [torque], the
    regressor of the runtime's spring estimate; tref: the joint-torque target tau* + tj[0] [torque].
    """

    phi: ca.SX
    dphi: ca.SX
    ddphi: ca.SX
    comp: ca.SX
    J: ca.SX
    dv: ca.SX
    tsp: ca.SX
    tref: ca.SX


def static_map(sides: tuple[Spring, Spring]) -> ca.SX:
    """y = (tau_J, sigma) of the device for the two sides' spring terms."""
    s1, s2 = sides
    return ca.vertcat(2 * (s1.T + s2.T), 2 * (s1.sigma + s2.sigma))


def link_feedforward(m: Model, qd: ca.SX) -> ca.SX:
    """(tau*, dtau*, ddtau*): joint torque of the free link along q_d and its time derivatives.

    tau* = M ddq_d + Dq dq_d + mgd sin q_d (model (6) solved for 2 (T1 + T2) with tau_K = 0);
    derivatives by CasADi along the chain d(qd_i)/dt = qd_{i+1}, qd = (q_d, ..., d4q_d).
    """
    M, Dq, mgd = (m.param(n) for n in ("M", "Dq", "mgd"))
    tau = M * qd[2] + Dq * qd[1] + mgd * ca.sin(qd[0])
    shift = ca.vertcat(qd[1:], 0)
    dtau = ca.jtimes(tau, qd, shift)
    ddtau = ca.jtimes(dtau, qd, shift)
    return ca.vertcat(tau, dtau, ddtau)


def inverse_map_sides(sides0: tuple[Spring, Spring], phi0: ca.SX, u: ca.SX, sd: ca.SX
                      ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Step 3 of the module docstring for one joint (the 1-dof law, and the arm's once per joint):
    (phi*, dphi*, ddphi*, J, dv) from phi0 for the static map y0 = static_map(sides0) at phi0, the
    joint-torque target u = (tau*, dtau*, ddtau*) and sd = (sigma_d, dsigma_d, ddsigma_d).

    Each side enters y only through its own deflection, so J = 2 [[sigma_1, sigma_2],
    [sigma_1', sigma_2']] and the curvature term of ddphi*, (dJ/dphi . v) v at v = dphi*, is
    2 (sigma_1' v1^2 + sigma_2' v2^2, sigma_1'' v1^2 + sigma_2'' v2^2): from the sides' closed-form
    derivatives, where CasADi's differentiation of y0 rebuilt every order of each side's spring from
    the chain rule (a graph of some 520 operations with 19 transcendental calls in the 1-dof kernel);
    these forms share one beta expansion per side.
    dv = J^-1 (1, 0), the direction that changes tau_J at constant sigma (the templates' contact
    torque), from the same reciprocal of det J."""
    s1, s2 = sides0
    y0 = static_map(sides0)
    J = 2 * ca.vertcat(ca.horzcat(s1.sigma, s2.sigma), ca.horzcat(s1.dsigma, s2.dsigma))
    det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    Jinv = ca.vertcat(ca.horzcat(J[1, 1], -J[0, 1]), ca.horzcat(-J[1, 0], J[0, 0])) / det
    phi = phi0 + Jinv @ (ca.vertcat(u[0], sd[0]) - y0)
    dphi = Jinv @ ca.vertcat(u[1], sd[1])
    v2 = dphi * dphi
    curv = 2 * ca.vertcat(s1.dsigma * v2[0] + s2.dsigma * v2[1], s1.ddsigma * v2[0] + s2.ddsigma * v2[1])
    ddphi = Jinv @ (ca.vertcat(u[2], sd[2]) - curv)
    return phi, dphi, ddphi, J, Jinv[:, 0]


# Largest |phi0_i - phi_i| [rad] (Newton start minus measured deflection) for which the robust law
# takes side i's spring terms at phi0 from their expansion about the measured deflection
# (expand_spring); beyond it (the motors far from their references: an impact, the reaction's
# stiffness drop, a caller's arbitrary phi0) it evaluates the spring at phi0. At 0.01 rad the
# expansion's error is at most 2.5e-3 N mm in T and 6e-4 of sigma over the band (at its stiff end;
# tests/test_robust_law.py).
EXPAND_MAX = 0.01


def spring_values(s: Spring) -> ca.SX:
    """(T, sigma, sigma', sigma'') of one side: what the Newton step needs of it."""
    return ca.vertcat(s.T, s.sigma, s.dsigma, s.ddsigma)


def expand_spring(s: Spring, d: ca.SX) -> ca.SX:
    """spring_values at phi + d from those of s at phi by their Taylor expansions (T to third
    order, sigma to second, sigma' to first, sigma'' held).

    The robust law evaluates each spring at the measured deflection (the compensation, the spring
    estimate's regressor and the paper law's singular test need it exactly there) and takes the
    terms at the Newton start phi0 = the measured deflection + d from there when |d| <= EXPAND_MAX:
    d is the motor's tracking error of the last commanded deflection, at most 2.1e-4 rad in the
    recorded free motion and 0 at rest and at the start, where the expansion is exact (the error of
    T is about its fourth derivative times d^4 / 24: at most 1.5e-4 N mm at d = 5e-3 rad over the
    band). That replaces a second evaluation of each spring (a sin/cos pair, an asin, a square root
    and the four derivatives of beta) in every step of free motion."""
    T = s.T + d * (s.sigma + d * (s.dsigma * 0.5 + d * (s.ddsigma * (1.0 / 6.0))))
    sigma = s.sigma + d * (s.dsigma + d * (s.ddsigma * 0.5))
    return ca.vertcat(T, sigma, s.dsigma + d * s.ddsigma, s.ddsigma)


@dataclass(frozen=True)
class RobustSprings:
    """The robust law's spring evaluation, SX expressions of (p, x, phi0): s0 = spring_values of
    each side at phi0 by expand_spring (side 1, then side 2; the model's spring constants, kf not
    applied), d = phi0 - the measured deflections (the expansion's step) [rad], tsp = 2 T(phi_i)
    of the model's springs at the measured deflections [torque], a_rows = (sigma_1, sigma_2, dsigma_1,
    dsigma_2) there: the paper law's A (model.outputs) row-major without its rows' factors 2/(B M)
    and 2/B, which the row-scaled singular test does not see."""

    s0: ca.SX
    d: ca.SX
    tsp: ca.SX
    a_rows: ca.SX


def robust_springs(m: Model, phi0: ca.SX) -> RobustSprings:
    """The springs at the measured deflections, and their terms at phi0 expanded from there."""
    d = ca.vertcat(*(phi0[i] - m.phi[i] for i in range(2)))
    s0 = ca.vertcat(*(expand_spring(m.springs[i], d[i]) for i in range(2)))
    sp = m.springs
    return RobustSprings(s0, d, ca.vertcat(2 * sp[0].T, 2 * sp[1].T),
                         ca.vertcat(sp[0].sigma, sp[1].sigma, sp[0].dsigma, sp[1].dsigma))


def robust_newton(m: Model, qd: ca.SX, sd: ca.SX, tj: ca.SX, phi0: ca.SX, kf: ca.SX, s0: ca.SX
                  ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Steps 2-3 of the module docstring from the spring terms s0 at phi0 (RobustSprings.s0, or the
    spring evaluated there): (phi*, dphi*, ddphi*, J row-major, dv, tref = tau* + tj[0])."""
    zero = ca.SX(0)
    sides0 = tuple(Spring(zero, *(kf[i] * s0[4 * i + j] for j in range(4)), zero) for i in range(2))
    u = link_feedforward(m, qd) + tj
    phi, dphi, ddphi, J, dv = inverse_map_sides(sides0, phi0, u, sd)
    return phi, dphi, ddphi, ca.reshape(J.T, 4, 1), dv, u[0]


def robust(m: Model, qd: ca.SX, sd: ca.SX, tj: ca.SX, phi0: ca.SX, kf: ca.SX) -> Robust:
    """Steps 1-3 of the module docstring and the spring compensation (see there), as the C code
    composes them: robust_springs, each side's terms at phi0 evaluated there instead when
    |phi0_i - phi_i| > EXPAND_MAX, then robust_newton.

    tj = (tau_off, dtau_off, ddtau_off): a joint-torque offset added to the link feedforward and
    its derivatives (the runtime's bumpless start and link integrator). kf = (kf1, kf2): factors on
    each side's spring constant (the runtime's online estimate; 1 = the model's spring)."""
    gp = {s.name: m.param(s.name) for s in m.geometry.params}
    ks = (m.param("k1"), m.param("k2"))
    rs = robust_springs(m, phi0)
    s0 = ca.vertcat(*(ca.if_else(ca.fabs(rs.d[i]) <= EXPAND_MAX, rs.s0[4 * i:4 * i + 4],
                                 spring_values(spring(m.geometry, phi0[i], gp, ks[i])))
                      for i in range(2)))
    phi, dphi, ddphi, J, dv, tref = robust_newton(m, qd, sd, tj, phi0, kf, s0)
    x, D = m.x, m.param("D")
    comp = ca.vertcat(D * x[3] + kf[0] * rs.tsp[0], D * x[4] + kf[1] * rs.tsp[1])
    return Robust(phi, dphi, ddphi, comp, J, dv, rs.tsp, tref)
