"""Recursive Newton-Euler inverse dynamics of the arm's links, symbolic (CasADi SX).

    rnea(q, dq, ddq) = M(q) ddq + C(q, dq) dq + g(q)

with the frames of description.py (standard DH, revolute): body frame j is
B_j = B_{j-1} Tx(a_{j-1}) Rx(alpha_{j-1}) Rz(q_j + theta_offset_j) Tz(d_j), B_0 the base, so the
rotation from B_{j-1} to B_j is Rx(alpha_{j-1}) Rz(q_j + theta_offset_j) and the origin of B_j in
B_{j-1} is (a_{j-1}, 0, 0) + Rx(alpha_{j-1}) (0, 0, d_j). Joint j turns about z of B_j. Every
quantity is expressed in its own body frame (Luh-Walker-Paul): the forward pass carries angular
velocity and acceleration and the linear acceleration of each origin, starting from -gravity at
the base (gravity as a fictitious upward acceleration); the backward pass sums forces and moments
from the tip, and tau_j is the moment about z_j.

The operation count is linear in N (dynamics.py's M and Christoffel C grow as N^3 to N^4), which is
what makes the robust law's feedforward and the momentum residual scale to 6 joints. The same
expressions give M dq (zero velocity and gravity, ddq = dq), C dq (zero acceleration and gravity)
and, through dM/dt = C + C^T, C^T dq (momentum below) and the Christoffel C itself (christoffel).
"""
from __future__ import annotations

from typing import Mapping

import casadi as ca

from .description import Arm
from .dynamics import _com, _cos_sin, _inertia


def _rz_of(q: ca.SX, offset: float) -> ca.SX:
    """Rz(q + offset); a quarter-turn offset folds exactly into signs and swaps of cos q, sin q."""
    co, so = _cos_sin(offset)
    c, s = ca.cos(q), ca.sin(q)
    cq, sq = (c * co - s * so, s * co + c * so) if (co, so) != (1.0, 0.0) else (c, s)
    return ca.blockcat([[cq, -sq, 0], [sq, cq, 0], [0, 0, 1]])


def _rx_const(angle: float) -> ca.DM:
    c, s = _cos_sin(angle)
    return ca.DM([[1, 0, 0], [0, c, -s], [0, s, c]])


def rnea(arm: Arm, P: Mapping[str, ca.SX], q: ca.SX, dq: ca.SX, ddq: ca.SX, gravity: bool = True) -> ca.SX:
    """Joint torques M(q) ddq + C(q, dq) dq (+ g(q) if gravity) of `arm` with parameters P
    (dynamics.parameters). No friction: Dq dq is the caller's."""
    n = arm.n
    ez = ca.DM([0, 0, 1])
    grav = ca.vertcat(P["gravity"], ca.SX.zeros(3 - P["gravity"].numel()))
    w, dw = ca.SX.zeros(3), ca.SX.zeros(3)
    acc = -grav if gravity else ca.SX.zeros(3)
    rots, origins, forces, moments, coms = [], [], [], [], []
    prev_a, prev_alpha = None, 0.0
    for j, link in enumerate(arm.links):
        R = ca.mtimes(_rx_const(prev_alpha), _rz_of(q[j], link.theta_offset))
        p = ca.vertcat(P["a"][j - 1] if prev_a is not None else 0, 0, 0)
        if arm.kind == "dh":
            p = p + ca.mtimes(_rx_const(prev_alpha), ca.vertcat(0, 0, P["d"][j]))
        Rt = R.T
        acc = ca.mtimes(Rt, acc + ca.cross(dw, p) + ca.cross(w, ca.cross(w, p)))
        w_in = ca.mtimes(Rt, w)
        w = w_in + dq[j] * ez
        dw = ca.mtimes(Rt, dw) + ddq[j] * ez + ca.cross(w_in, dq[j] * ez)
        c, I = _com(arm, P, j), _inertia(arm, P, j)
        ac = acc + ca.cross(dw, c) + ca.cross(w, ca.cross(w, c))
        forces.append(P["m"][j] * ac)
        moments.append(ca.mtimes(I, dw) + ca.cross(w, ca.mtimes(I, w)))
        rots.append(R)
        origins.append(p)
        coms.append(c)
        prev_a, prev_alpha = link.a, link.alpha
    tau = [ca.SX(0)] * n
    f, m = ca.SX.zeros(3), ca.SX.zeros(3)
    for j in reversed(range(n)):
        if j < n - 1:
            fr, mr = ca.mtimes(rots[j + 1], f), ca.mtimes(rots[j + 1], m)
            m = moments[j] + mr + ca.cross(coms[j], forces[j]) + ca.cross(origins[j + 1], fr)
            f = forces[j] + fr
        else:
            m = moments[j] + ca.cross(coms[j], forces[j])
            f = forces[j]
        tau[j] = m[2]
    return ca.vertcat(*tau)


def shift(v: ca.SX, n: int) -> ca.SX:
    """d/dt of a derivative-major stack (x, dx, ..., d^k x) of N-blocks, the top derivative held:
    the direction of CasADi jtimes that differentiates along a reference."""
    return ca.vertcat(v[n:], ca.SX.zeros(n))


def feedforward(arm: Arm, P: Mapping[str, ca.SX], qd: ca.SX) -> ca.SX:
    """(tau*, dtau*, ddtau*), 3N: the joint torques that move the free links along the reference
    qd = (q_d, dq_d, ddq_d, d3q_d, d4q_d) (5N), tau* = rnea(q_d, dq_d, ddq_d) + Dq dq_d, and its two
    time derivatives (forward-mode differentiation along d(qd_i)/dt = qd_{i+1})."""
    n = arm.n
    tau = rnea(arm, P, qd[:n], qd[n:2 * n], qd[2 * n:3 * n]) + P["Dq"] * qd[n:2 * n]
    dtau = ca.jtimes(tau, qd, shift(qd, n))
    ddtau = ca.jtimes(dtau, qd, shift(qd, n))
    return ca.vertcat(tau, dtau, ddtau)


def momentum(arm: Arm, P: Mapping[str, ca.SX], q: ca.SX, dq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(M dq, g - C^T dq) of the Christoffel C, the terms of the residual (20)-(21): M dq =
    rnea(q, 0, dq) without gravity, and since C + C^T = dM/dt, g - C^T dq = rnea(q, dq, 0) -
    (dM/dt) dq with (dM/dt) dq = d/dq (M(q) v) dq at v = dq held."""
    n = arm.n
    zero = ca.SX.zeros(n)
    v = ca.SX.sym("v", n)
    Mv = rnea(arm, P, q, zero, v, gravity=False)
    Mdq = ca.substitute(Mv, v, dq)
    Mdot_dq = ca.substitute(ca.jtimes(Mv, q, dq), v, dq)
    return Mdq, rnea(arm, P, q, dq, zero) - Mdot_dq


def christoffel(arm: Arm, P: Mapping[str, ca.SX], q: ca.SX, dq: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(M(q), C(q, dq)) with C the Christoffel factorisation of dynamics.christoffel, from RNEA:
    column k of M is rnea(q, 0, e_k) without gravity, and C = 1/2 (dM/dt + Jm - Jm^T) with
    Jm = d(M(q) v)/dq at v = dq (C_ik = 1/2 sum_l (M_ik,l + M_il,k - M_kl,i) dq_l, M symmetric)."""
    n = arm.n
    v = ca.SX.sym("v", n)
    Mv = rnea(arm, P, q, ca.SX.zeros(n), v, gravity=False)
    M = ca.jacobian(Mv, v)                       # Mv is linear in v
    Mdot = ca.reshape(ca.jtimes(ca.vec(M), q, dq), n, n)
    Jm = ca.substitute(ca.jacobian(Mv, q), v, dq)
    return M, 0.5 * (Mdot + Jm - Jm.T)
