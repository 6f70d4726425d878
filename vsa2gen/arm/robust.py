"""The robust law of an N-dof arm (docs/arm.md, "Robust law"): the 1-dof cascade of vsa2gen/robust.py
at every joint, with the link feedforward from the arm's inverse dynamics.

Per joint j the static map of its VSA-II is inverted by one Newton step from phi0_j (the caller's
previous phi*), exactly as the 1-dof law does (robust.inverse_map), with the joint-torque target
(tau*_j, dtau*_j, ddtau*_j) + tj_j; the motors are position-controlled to theta_i* = q_v + phi_i* with
the spring torque compensated at the measured deflection (the band and the PD are in the template).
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
from ..robust import inverse_map, static_map
from .description import Arm
from .rnea import feedforward


@dataclass(frozen=True)
class ArmRobust:
    """Outputs of the arm's robust kernel, SX of (p, x, qd, sd, tj, phi0); blocks of N in joint
    order, sides as {side 1[N], side 2[N]}.

    phi, dphi, ddphi: phi* and its first two time derivatives (2N each) [rad, rad/s, rad/s^2];
    comp: D dtheta_i + 2 T(phi_i) at the measured deflections (2N) [torque]; J: per joint the static
    map's Jacobian at phi0, row-major (4N, joint-major); margin, margin0: spring domain margins at the
    measured deflections and at phi0 (2N each, > 0 inside); ff: (tau*, dtau*, ddtau*) (3N), without tj.
    """

    phi: ca.SX
    dphi: ca.SX
    ddphi: ca.SX
    comp: ca.SX
    J: ca.SX
    margin: ca.SX
    margin0: ca.SX
    ff: ca.SX


def joint_function(geometry: Geometry = VSA2_FOUR_BAR) -> ca.Function:
    """One joint's inverse map (robust.inverse_map) as a Function of (phi0[2], r_over_l, k, u[3],
    sd[3]) -> (phi, dphi, ddphi, J row-major, margin0): called per joint, it inlines into the kernel."""
    phi0, rl, k = ca.SX.sym("phi0", 2), ca.SX.sym("rl"), ca.SX.sym("k")
    u, sd = ca.SX.sym("u", 3), ca.SX.sym("sd", 3)
    sides0 = tuple(spring(geometry, phi0[i], {"r_over_l": rl}, k) for i in range(2))
    phi, dphi, ddphi, J = inverse_map(static_map(sides0), phi0, u, sd)
    margin0 = ca.vertcat(sides0[0].margin, sides0[1].margin)
    return ca.Function("joint_robust", [phi0, rl, k, u, sd], [phi, dphi, ddphi, ca.reshape(J.T, 4, 1), margin0])


def side_function(geometry: Geometry = VSA2_FOUR_BAR) -> ca.Function:
    """(phi, r_over_l, k) -> (T(phi), margin) of one side's spring."""
    phi, rl, k = ca.SX.sym("phi"), ca.SX.sym("rl"), ca.SX.sym("k")
    sp = spring(geometry, phi, {"r_over_l": rl}, k)
    return ca.Function("side", [phi, rl, k], [sp.T, sp.margin])


def build(arm: Arm, P: dict, x: ca.SX, qd: ca.SX, sd: ca.SX, tj: ca.SX, phi0: ca.SX,
          geometry: Geometry = VSA2_FOUR_BAR) -> ArmRobust:
    """The kernel's expressions (ArmRobust) for the symbols given (layouts of docs/arm.md)."""
    n = arm.n
    blk = lambda v, i: v[i * n:(i + 1) * n]  # noqa: E731 - block i of a stacked vector
    ff = feedforward(arm, P, qd)
    u = ff + tj
    jf, sf = joint_function(geometry), side_function(geometry)
    rl, k, D = P["r_over_l"], P["k"], P["D"]
    q = blk(x, 2)
    per = [jf(ca.vertcat(phi0[j], phi0[n + j]), rl[j], k[j], u[j::n], sd[j::n]) for j in range(n)]
    side = [[sf(blk(x, i)[j] - q[j], rl[j], k[j]) for j in range(n)] for i in range(2)]
    col = lambda o, r: ca.vertcat(*[per[j][o][r] for j in range(n)])  # noqa: E731 - row r of output o, all joints
    return ArmRobust(
        phi=ca.vertcat(col(0, 0), col(0, 1)), dphi=ca.vertcat(col(1, 0), col(1, 1)),
        ddphi=ca.vertcat(col(2, 0), col(2, 1)),
        comp=ca.vertcat(*[D[j] * blk(x, 3 + i)[j] + 2 * side[i][j][0] for i in range(2) for j in range(n)]),
        J=ca.vertcat(*[per[j][3] for j in range(n)]),
        margin=ca.vertcat(*[side[i][j][1] for i in range(2) for j in range(n)]),
        margin0=ca.vertcat(col(4, 0), col(4, 1)),
        ff=ff,
    )

