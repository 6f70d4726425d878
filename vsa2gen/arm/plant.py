"""Independent numpy plant of a planar 2-link arm with a VSA-II at each joint.

Written from the textbook closed-form 2-link dynamics and the paper's eqs. (2), (19), with the
spring of the reference plant (vsa2gen/sim/plant.py), never from vsa2gen's symbolic layer, so the simulation and the tests check the derivation
instead of repeating it. Conventions as in description.py (planar kind): link j's centre of
mass at (cx_j, cy_j) in its body frame, absolute link angles Q1 = q1, Q2 = q1 + q2, gravity
vector (gx, gy) in the base frame.

With r2 e^{i delta2} = cx2 + i cy2 and h = m2 a1 r2:
    M11 = I1 + m1 r1^2 + I2 + m2 (a1^2 + r2^2) + 2 h cos(q2 + delta2)
    M12 = I2 + m2 r2^2 + h cos(q2 + delta2),   M22 = I2 + m2 r2^2
    C dq = -h sin(q2 + delta2) (2 dq1 dq2 + dq2^2, -dq1^2)
    U = -sum_j m_j gravity . p_cj,  g = dU/dq (by hand below)
VSA-II per joint: the reference plant's four-bar spring (vsa2gen/sim/plant.py), T = k beta beta'; motors
B ddtheta_i + D dtheta_i + 2 T(phi_i) = tau_i; link M ddq + C dq + Dq dq + g = 2 (T1 + T2) + tau_K.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..sim.plant import Spring
from .description import Arm


def _springs(rl: np.ndarray) -> list[Spring]:
    return [Spring(float(r)) for r in np.atleast_1d(rl)]


def spring_T(phi: np.ndarray, rl: np.ndarray, k: np.ndarray) -> np.ndarray:
    """T(phi) = k beta(phi) beta'(phi) of eq. (2), elementwise (rl and k broadcast against phi), by the
    reference plant's spring (vsa2gen/sim/plant.py)."""
    phi, rl, k = np.broadcast_arrays(np.asarray(phi, float), np.asarray(rl, float), np.asarray(k, float))
    return np.array([Spring(float(r)).terms(float(f), float(kk))[1] for f, r, kk in zip(phi.ravel(), rl.ravel(), k.ravel())]
                    ).reshape(phi.shape)


def spring_potential(phi: np.ndarray, rl: np.ndarray, k: np.ndarray) -> np.ndarray:
    """P(phi) = k beta^2 / 2 of one four-bar pair (T = dP/dphi), elementwise like spring_T."""
    phi, rl, k = np.broadcast_arrays(np.asarray(phi, float), np.asarray(rl, float), np.asarray(k, float))
    return np.array([0.5 * kk * Spring(float(r)).terms(float(f), 1.0)[0] ** 2
                     for f, r, kk in zip(phi.ravel(), rl.ravel(), k.ravel())]).reshape(phi.shape)


@dataclass(frozen=True)
class Planar2:
    """Closed-form planar 2-link rigid body and VSA-II data of `arm` (kind planar, N = 2)."""

    arm: Arm

    def __post_init__(self) -> None:
        if self.arm.kind != "planar" or self.arm.n != 2:
            raise ValueError(f"arm {self.arm.name!r}: Planar2 needs a planar 2-link arm")

    def _v(self, name: str) -> np.ndarray:
        return np.array([l.value(name) for l in self.arm.links])

    def _vsa(self, name: str) -> np.ndarray:
        return np.array([float(getattr(l.vsa, name)) for l in self.arm.links])

    @cached_property
    def _vsa_all(self) -> tuple[np.ndarray, ...]:
        return tuple(self._vsa(n) for n in ("r_over_l", "k1", "k2", "B", "D", "Dq"))

    @cached_property
    def _scalars(self) -> tuple[list[float], ...]:
        """_consts and _vsa_all as lists of Python floats (fast scalar arithmetic in xdot)."""
        return tuple(v.tolist() for v in (*self._consts, *self._vsa_all))

    @cached_property
    def _joint_springs(self) -> list[Spring]:
        """The reference plant's spring of each joint's four-bar (scalar calls in xdot)."""
        return _springs(self._vsa("r_over_l"))

    @cached_property
    def _consts(self) -> tuple:
        a, m, cx, cy, I = (self._v(n) for n in ("a", "m", "cx", "cy", "Izz"))
        r = np.hypot(cx, cy)
        delta = np.arctan2(cy, cx)
        return a, m, r, delta, I

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        a, m, r, dl, I = self._consts
        h = m[1] * a[0] * r[1]
        c = np.cos(q[1] + dl[1])
        m22 = I[1] + m[1] * r[1] ** 2
        m11 = I[0] + m[0] * r[0] ** 2 + m22 + m[1] * a[0] ** 2 + 2 * h * c
        m12 = m22 + h * c
        return np.array([[m11, m12], [m12, m22]])

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The vector C(q, dq) dq."""
        a, m, r, dl, _ = self._consts
        s = -m[1] * a[0] * r[1] * np.sin(q[1] + dl[1])
        return np.array([s * (2 * dq[0] * dq[1] + dq[1] ** 2), -s * dq[0] ** 2])

    def com(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres of mass (2-vectors) in the base frame."""
        a, _, r, dl, _ = self._consts
        Q1, Q2 = q[0], q[0] + q[1]
        elbow = a[0] * np.array([np.cos(Q1), np.sin(Q1)])
        c1 = r[0] * np.array([np.cos(Q1 + dl[0]), np.sin(Q1 + dl[0])])
        c2 = elbow + r[1] * np.array([np.cos(Q2 + dl[1]), np.sin(Q2 + dl[1])])
        return c1, c2

    def potential(self, q: np.ndarray) -> float:
        grav = np.array(self.arm.gravity)
        m = self._v("m")
        return float(-sum(mj * grav @ c for mj, c in zip(m, self.com(q))))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) = dU/dq: the derivative of p_c with respect to an absolute angle is the
        90-degree rotation of the lever from that joint, J(x, y) = (-y, x)."""
        a, m, r, dl, _ = self._consts
        grav = np.array(self.arm.gravity)
        Q1, Q2 = q[0], q[0] + q[1]
        rot = lambda v: np.array([-v[1], v[0]])  # noqa: E731
        lever1 = r[0] * np.array([np.cos(Q1 + dl[0]), np.sin(Q1 + dl[0])])
        lever2 = r[1] * np.array([np.cos(Q2 + dl[1]), np.sin(Q2 + dl[1])])
        elbow = a[0] * np.array([np.cos(Q1), np.sin(Q1)])
        g1 = -(m[0] * grav @ rot(lever1) + m[1] * grav @ rot(elbow + lever2))
        g2 = -(m[1] * grav @ rot(lever2))
        return np.array([g1, g2])

    def point_on_link2(self, q: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Point at distance s along link 2's x axis and its 2x2 position Jacobian."""
        a = self._v("a")
        Q1, Q2 = q[0], q[0] + q[1]
        elbow = a[0] * np.array([np.cos(Q1), np.sin(Q1)])
        lever = s * np.array([np.cos(Q2), np.sin(Q2)])
        p = elbow + lever
        J = np.column_stack([[-p[1], p[0]], [-lever[1], lever[0]]])
        return p, J

    def xdot(self, x: np.ndarray, tau: np.ndarray, tau_K: np.ndarray) -> np.ndarray:
        """Model (19) with link friction: x = (theta1, theta2, q, dtheta1, dtheta2, dq), blocks of 2.

        Written with scalar math (the simulation calls it ~10^5 times); the same formulas as
        mass_matrix, coriolis, gravity and spring_T, which the tests compare with it."""
        a, m, r, dl, I = self._scalars[:5]
        _, k1, k2, B, D, Dq = self._scalars[5:]
        x = x.tolist()
        tau, tau_K = tau.tolist(), tau_K.tolist()
        q1, q2 = x[4], x[5]
        dq1, dq2 = x[10], x[11]
        springs = self._joint_springs
        T = [springs[j].terms(x[i] - x[4 + j], (k1 if i < 2 else k2)[j])[1]
             for i, j in ((0, 0), (1, 1), (2, 0), (3, 1))]  # motor side i of joint j
        h = m[1] * a[0] * r[1]
        c2, s2 = math.cos(q2 + dl[1]), math.sin(q2 + dl[1])
        m22 = I[1] + m[1] * r[1] ** 2
        m12 = m22 + h * c2
        m11 = I[0] + m[0] * r[0] ** 2 + m22 + m[1] * a[0] ** 2 + 2.0 * h * c2
        cor1, cor2 = -h * s2 * (2.0 * dq1 * dq2 + dq2 * dq2), h * s2 * dq1 * dq1
        gx, gy = self.arm.gravity
        Q1, Q2 = q1, q1 + q2
        l1x, l1y = r[0] * math.cos(Q1 + dl[0]), r[0] * math.sin(Q1 + dl[0])
        l2x, l2y = r[1] * math.cos(Q2 + dl[1]), r[1] * math.sin(Q2 + dl[1])
        ex, ey = a[0] * math.cos(Q1), a[0] * math.sin(Q1)
        g2 = -m[1] * (-gx * l2y + gy * l2x)
        g1 = -m[0] * (-gx * l1y + gy * l1x) - m[1] * (-gx * (ey + l2y) + gy * (ex + l2x))
        r1 = 2.0 * (T[0] + T[2]) + tau_K[0] - cor1 - Dq[0] * dq1 - g1
        r2 = 2.0 * (T[1] + T[3]) + tau_K[1] - cor2 - Dq[1] * dq2 - g2
        det = m11 * m22 - m12 * m12
        return np.array([x[6], x[7], x[8], x[9], x[10], x[11],
                         (tau[0] - D[0] * x[6] - 2.0 * T[0]) / B[0], (tau[1] - D[1] * x[7] - 2.0 * T[1]) / B[1],
                         (tau[2] - D[0] * x[8] - 2.0 * T[2]) / B[0], (tau[3] - D[1] * x[9] - 2.0 * T[3]) / B[1],
                         (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det])

    def energy(self, x: np.ndarray) -> float:
        """Total energy: motors, links, gravity, the two four-bar pairs of each spring side."""
        th1, th2, q, dth1, dth2, dq = x[0:2], x[2:4], x[4:6], x[6:8], x[8:10], x[10:12]
        rl, k1, k2, B = (self._vsa(n) for n in ("r_over_l", "k1", "k2", "B"))
        kin = 0.5 * (B @ (dth1 ** 2 + dth2 ** 2)) + 0.5 * dq @ self.mass_matrix(q) @ dq
        springs = 2 * (spring_potential(th1 - q, rl, k1) + spring_potential(th2 - q, rl, k2)).sum()
        return float(kin + self.potential(q) + springs)
