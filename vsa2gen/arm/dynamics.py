"""Rigid-body model of the arm's links, symbolic (CasADi SX): M(q), C(q, dq), g(q).

M(q) = sum_j m_j Jv_j^T Jv_j + Jw_j^T R_j I_j R_j^T Jw_j from the forward kinematics of
description.py; C from the Christoffel symbols of M,
    C_ik = sum_l 1/2 (dM_ik/dq_l + dM_il/dq_k - dM_kl/dq_i) dq_l,
so that dM/dt - 2C is skew-symmetric and dM/dt = C + C^T (the property the residual (21)
uses); g = dU/dq with U = -sum_j m_j gravity . p_cj. Link equations (19) of the paper, plus
link viscous friction Dq (as in the 1-dof model (6)):
    M(q) ddq + C(q, dq) dq + Dq dq + g(q) = 2 (tau_J1 + tau_J2) + tau_K.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import casadi as ca

from .description import Arm, param_fields


@dataclass(frozen=True)
class Rigid:
    """Symbolic rigid-body terms of the links. q, dq: N x 1 symbols."""

    q: ca.SX
    dq: ca.SX
    M: ca.SX            # N x N inertia matrix
    C: ca.SX            # N x N Christoffel factorisation of the Coriolis/centrifugal terms
    g: ca.SX            # N gravity torques dU/dq
    kinetic: ca.SX      # 1/2 dq^T M dq
    potential: ca.SX    # U(q)
    com: tuple[ca.SX, ...]      # centres of mass in the base frame (3 x 1 each)
    origins: tuple[ca.SX, ...]  # joint origins o_0 .. o_{N-1} and the tool point o_N (3 x 1)


def parameters(arm: Arm) -> tuple[ca.SX, dict[str, ca.SX]]:
    """The kernel parameter vector p (param_fields order) and its named slices."""
    fs = param_fields(arm)
    p = ca.SX.sym("p", sum(f.size for f in fs))
    named, i = {}, 0
    for f in fs:
        named[f.name] = p[i:i + f.size]
        i += f.size
    return p, named


def _cos_sin(angle: float) -> tuple[float, float]:
    """cos, sin of a structural angle; exact for multiples of pi/2 (so zeros fold away)."""
    turns = angle / (math.pi / 2)
    if abs(turns - round(turns)) < 1e-12:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(turns)) % 4]
    return math.cos(angle), math.sin(angle)


def _rz(c: ca.SX, s: ca.SX) -> ca.SX:
    return ca.blockcat([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rx(angle: float) -> ca.SX:
    c, s = _cos_sin(angle)
    return ca.SX(ca.DM([[1, 0, 0], [0, c, -s], [0, s, c]]))


def _inertia(arm: Arm, P: Mapping[str, ca.SX], j: int) -> ca.SX:
    if arm.kind == "planar":
        return ca.diagcat(0, 0, P["Izz"][j])
    ixx, iyy, izz, ixy, ixz, iyz = (P[n][j] for n in ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"))
    return ca.blockcat([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _com(arm: Arm, P: Mapping[str, ca.SX], j: int) -> ca.SX:
    cz = P["cz"][j] if arm.kind == "dh" else 0
    return ca.vertcat(P["cx"][j], P["cy"][j], cz)


def rigid(arm: Arm, P: Mapping[str, ca.SX], q: ca.SX | None = None, dq: ca.SX | None = None) -> Rigid:
    """M, C, g of `arm` with parameters P (see parameters()); q, dq symbols made if not given."""
    n = arm.n
    q = ca.SX.sym("q", n) if q is None else q
    dq = ca.SX.sym("dq", n) if dq is None else dq
    R_base = ca.SX.eye(3)        # rotation up to the last non-zero twist
    angle: ca.SX = ca.SX(0)      # accumulated joint angle about the current z axis since then
    o = ca.SX.zeros(3)
    grav = ca.vertcat(P["gravity"], ca.SX.zeros(3 - P["gravity"].numel()))
    M = ca.SX.zeros(n, n)
    U = ca.SX(0)
    z_axes: list[ca.SX] = []
    coms, origins = [], []
    for j, link in enumerate(arm.links):
        # Parallel consecutive axes (twist 0): sum the angles, so that planar chains get
        # cos(q1 + q2) instead of products of cosines.
        angle = angle + q[j] + link.theta_offset
        R = ca.mtimes(R_base, _rz(ca.cos(angle), ca.sin(angle)))
        z = R_base[:, 2]
        origins.append(o)
        if arm.kind == "dh":
            o = o + z * P["d"][j]
        z_axes.append(z)
        pc = o + ca.mtimes(R, _com(arm, P, j))
        coms.append(pc)
        Jv = ca.jacobian(pc, q)
        Jw = ca.horzcat(*z_axes, ca.SX.zeros(3, n - j - 1))
        I0 = ca.mtimes([R, _inertia(arm, P, j), R.T])
        M += P["m"][j] * ca.mtimes(Jv.T, Jv) + ca.mtimes([Jw.T, I0, Jw])
        U -= P["m"][j] * ca.dot(grav, pc)
        o = o + R[:, 0] * P["a"][j]
        if _cos_sin(link.alpha) != (1.0, 0.0):
            R_base = ca.mtimes(R, _rx(link.alpha))
            angle = ca.SX(0)
    origins.append(o)
    g = ca.gradient(U, q)
    return Rigid(q, dq, M, christoffel(M, q, dq), g, 0.5 * ca.bilin(M, dq, dq), U, tuple(coms), tuple(origins))


def christoffel(M: ca.SX, q: ca.SX, dq: ca.SX) -> ca.SX:
    """C(q, dq) with C_ik = sum_l c_ikl dq_l, c_ikl = 1/2 (M_ik,l + M_il,k - M_kl,i)."""
    n = q.numel()
    dM = [ca.jacobian(M[:, k], q) for k in range(n)]  # dM[k][i, l] = dM_ik / dq_l
    C = ca.SX.zeros(n, n)
    for i in range(n):
        for k in range(n):
            C[i, k] = sum(0.5 * (dM[k][i, l] + dM[l][i, k] - dM[l][k, i]) * dq[l] for l in range(n))
    return C
