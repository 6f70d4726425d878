"""The robust law of an N-dof arm (docs/arm.md, "Robust law"): the 1-dof cascade of vsa2gen/robust.py
at every joint, with the link feedforward from the arm's inverse dynamics.

Per joint j the static map of its VSA-II is inverted by one Newton step from phi0_j (the caller's
previous commanded deflections), exactly as the 1-dof law does (robust.inverse_map_sides, with
dv = J^-1 (1, 0), the direction that changes tau_J at constant sigma), with the joint-torque target
(tau*_j, dtau*_j, ddtau*_j) + tj_j; the motors are position-controlled to theta_i* = q + phi_i* +
c_j dv_i with the spring torque compensated at the measured deflection, c_j the contact torque of the
1-dof law's second version (the contact torque, its band limit and the PD are in the template).
tau* is the torque that moves the free rigid arm along q_d, rnea(q_d, dq_d, ddq_d) + Dq dq_d
(vsa2gen/arm/rnea.py), and its two time derivatives along the reference, so q_d needs its
derivatives up to d4q_d: the paper law's reference layout qd[5N].

The kernel needs no M^-1, no output derivatives and no Christoffel symbols: its size grows linearly
in N (the paper's law (19) grows as N^2 to N^3).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..geometry import VSA2_FOUR_BAR, Geometry
from ..model import spring
from ..robust import inverse_map_sides
from .description import Arm
from .rnea import feedforward


@dataclass(frozen=True)
class ArmRobust:
    """Outputs of the arm's robust kernel, SX of (p, x, qd, sd, tj, phi0); blocks of N in joint
    order, sides as {side 1[N], side 2[N]}.

    phi, dphi, ddphi: phi* and its first two time derivatives (2N each) [rad, rad/s, rad/s^2];
    comp: D dtheta_i + 2 T(phi_i) at the measured deflections (2N) [torque]; J: per joint the static
    map's Jacobian at phi0, row-major (4N, joint-major); margin, margin0: spring domain margins at the
    measured deflections and at phi0 (2N each, > 0 inside); ff: (tau*, dtau*, ddtau*) (3N), without tj;
    dv: per joint J^-1 (1, 0) at phi0 (2N) [rad/torque].
    """

    phi: ca.SX
    dphi: ca.SX
    ddphi: ca.SX
    comp: ca.SX
    J: ca.SX
    margin: ca.SX
    margin0: ca.SX
    ff: ca.SX
    dv: ca.SX


def joint_function(geometry: Geometry = VSA2_FOUR_BAR) -> ca.Function:
    """One joint's part of the law, the same for every joint (emitted once, called N times):
    (jp = (r_over_l, k1, k2, D), xj = (theta1, theta2, q, dtheta1, dtheta2), phi0[2], u = (tau*, dtau*,
    ddtau*) + tj, sd[3]) -> (phi[2], dphi[2], ddphi[2], comp[2], J[4] row-major, margin[2], margin0[2],
    dv[2]): robust.inverse_map_sides from phi0 (the 1-dof kernel's closed-form J and curvature, and
    dv = J^-1 (1, 0)), the spring compensation D dtheta_i + 2 T(phi_i) at the measured deflections,
    the spring domain margins at both."""
    jp, xj, phi0 = ca.SX.sym("jp", 4), ca.SX.sym("xj", 5), ca.SX.sym("phi0", 2)
    u, sd = ca.SX.sym("u", 3), ca.SX.sym("sd", 3)
    rl, ks, D = jp[0], (jp[1], jp[2]), jp[3]
    sides0 = tuple(spring(geometry, phi0[i], {"r_over_l": rl}, ks[i]) for i in range(2))
    phi, dphi, ddphi, J, dv = inverse_map_sides(sides0, phi0, u, sd)
    sides = tuple(spring(geometry, xj[i] - xj[2], {"r_over_l": rl}, ks[i]) for i in range(2))
    comp = ca.vertcat(*[D * xj[3 + i] + 2 * sides[i].T for i in range(2)])
    return ca.Function("joint", [jp, xj, phi0, u, sd],
                       [phi, dphi, ddphi, comp, ca.reshape(J.T, 4, 1), ca.vertcat(sides[0].margin, sides[1].margin),
                        ca.vertcat(sides0[0].margin, sides0[1].margin), dv],
                       ["jp", "xj", "phi0", "u", "sd"], ["phi", "dphi", "ddphi", "comp", "J", "margin", "margin0", "dv"],
                       {"cse": True})


def spring_function(geometry: Geometry = VSA2_FOUR_BAR) -> ca.Function:
    """One joint's two springs at given deflections, for the arm runtime (its bumpless start and
    its stiffness ranges): (jp = (r_over_l, k1, k2, D), ph[2] = (phi1, phi2)) -> (T[2] [torque],
    sigma[2] [torque/rad], margin[2] (> 0 inside the spring's domain)); D is not read."""
    jp, ph = ca.SX.sym("jp", 4), ca.SX.sym("ph", 2)
    sides = tuple(spring(geometry, ph[i], {"r_over_l": jp[0]}, jp[1 + i]) for i in range(2))
    return ca.Function("spring", [jp, ph], [ca.vertcat(*[s.T for s in sides]), ca.vertcat(*[s.sigma for s in sides]),
                                            ca.vertcat(*[s.margin for s in sides])],
                       ["jp", "ph"], ["T", "sigma", "margin"], {"cse": True})


def build(arm: Arm, P: dict, x: ca.SX, qd: ca.SX, sd: ca.SX, tj: ca.SX, phi0: ca.SX,
          geometry: Geometry = VSA2_FOUR_BAR) -> ArmRobust:
    """The whole law's expressions (ArmRobust) for the symbols given (layouts of docs/arm.md): the
    reference the tests compare the C with, which evaluates feedforward once and joint_function
    per joint."""
    n = arm.n
    ff = feedforward(arm, P, qd)
    u = ff + tj
    jf = joint_function(geometry)
    per = [jf(ca.vertcat(P["r_over_l"][j], P["k1"][j], P["k2"][j], P["D"][j]), x[j::n][:5],
              ca.vertcat(phi0[j], phi0[n + j]), u[j::n], sd[j::n]) for j in range(n)]
    sides = lambda o: ca.vertcat(*[per[j][o][0] for j in range(n)], *[per[j][o][1] for j in range(n)])
    return ArmRobust(phi=sides(0), dphi=sides(1), ddphi=sides(2), comp=sides(3),
                     J=ca.vertcat(*[per[j][4] for j in range(n)]), margin=sides(5), margin0=sides(6), ff=ff,
                     dv=sides(7))
