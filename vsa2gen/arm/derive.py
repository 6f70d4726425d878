"""CasADi Functions of an N-dof arm with a VSA-II at every joint (paper Sect. VI).

Model (19) with the erratum 2(tau_J1 + tau_J2) and link friction Dq (dynamics.py):
    B ddtheta_i + D dtheta_i + 2 tau_Ji = tau_i                     (i = 1, 2; N-vectors)
    M(q) ddq + C(q, dq) dq + Dq dq + g(q) = 2 (tau_J1 + tau_J2) + tau_K,
tau_Ji,j = T_i(theta_i,j - q_j) per joint, T_i = k_i beta beta' of the 1-dof spring (model.spring), k1/k2 per side.
All vectors are blocks of N, joint order inside a block:
    x   = (theta1, theta2, q, dtheta1, dtheta2, dq)            6N
    tau = (tau1, tau2)                                           2N
    y   = (q, dq, ddq, d3q, sigma, dsigma)                       6N
    (d4q, ddsigma) = b(x) + A(x) tau,  A row-major 2N x 2N       (relative degrees 4 and 2)
sigma_j = 2 (sigma(phi1_j) + sigma(phi2_j)) > 0, the device stiffness of docs/errata.md.

The output derivatives are not taken by differentiating a symbolic M^-1: with a = ddq and
j = d3q kept as symbols, G = M a + C dq + Dq dq + g - tau_J = 0 is differentiated along the
motion (dG = M j + R1 = 0, ddG = M d4q + R2 = 0), and each of a, j, d4q is one solve with
the same symbolic LDL^T factorisation of M. The emitted code computes a and j once.
The LDL^T pivots of M are returned as domain margins (> 0 iff M is positive definite).

det A = prod_j 4 (sigma(phi1_j) sigma'(phi2_j) - sigma(phi2_j) sigma'(phi1_j)) / B_j^2 / det M,
because A = [[M^-1 P, M^-1 Q], [R, S]] with diagonal P, Q, R, S: singular iff theta1_j =
theta2_j at some joint, as in the 1-dof case.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca

from ..derive import _FN_OPTS, Kernel, row_major
from ..geometry import VSA2_FOUR_BAR, Geometry
from ..model import Spring, spring
from . import rnea
from . import robust as arm_robust
from .description import Arm
from .dynamics import Rigid, parameters, rigid


class LDL:
    """Symbolic LDL^T factorisation of a symmetric positive definite matrix (no pivoting)."""

    def __init__(self, M: ca.SX):
        n = M.shape[0]
        L = [[ca.SX(0)] * n for _ in range(n)]
        d: list[ca.SX] = []
        inv_d: list[ca.SX] = []
        for i in range(n):
            for j in range(i):
                L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), ca.SX(0))) * inv_d[j]
            d.append(M[i, i] - sum((L[i][k] * L[i][k] * d[k] for k in range(i)), ca.SX(0)))
            inv_d.append(1 / d[i])
        self.n, self.L, self.d, self.inv_d = n, L, d, inv_d

    def solve(self, b: ca.SX) -> ca.SX:
        """M^-1 b for b with n rows (any number of columns)."""
        cols = []
        for c in range(b.shape[1]):
            y: list[ca.SX] = []
            for i in range(self.n):
                y.append(b[i, c] - sum((self.L[i][k] * y[k] for k in range(i)), ca.SX(0)))
            x: list[ca.SX] = [ca.SX(0)] * self.n
            for i in reversed(range(self.n)):
                x[i] = y[i] * self.inv_d[i] - sum((self.L[k][i] * x[k] for k in range(i + 1, self.n)), ca.SX(0))
            cols.append(ca.vertcat(*x))
        return ca.horzcat(*cols)

    def det(self) -> ca.SX:
        out = ca.SX(1)
        for di in self.d:
            out = out * di
        return out


@dataclass(frozen=True)
class ArmModel:
    """Model (19) of `arm` with its symbols; named: parameter slices (description.param_fields)."""

    arm: Arm
    p: ca.SX
    named: dict[str, ca.SX]
    x: ca.SX
    tau: ca.SX
    rigid: Rigid
    phi: tuple[ca.SX, ca.SX]
    springs: tuple[Spring, Spring]   # per side, each field an N-vector
    tau_J: ca.SX                     # 2 (tau_J1 + tau_J2), N
    ddtheta: tuple[ca.SX, ca.SX]     # motor accelerations (inputs tau enter here)
    sigma: ca.SX                     # device stiffness per joint, N
    p_sum: ca.SX                     # B (dtheta1 + dtheta2) + M dq, eq. (20)
    h: ca.SX                         # D (dtheta1 + dtheta2) + Dq dq + g - C^T dq: dp_sum/dt = tau1 + tau2 - h + tau_K


def build(arm: Arm, geometry: Geometry = VSA2_FOUR_BAR,
          symbols: tuple[ca.SX, dict[str, ca.SX], ca.SX] | None = None) -> ArmModel:
    """Model (19) of `arm`; symbols: (p, named slices of p, x) to build on, fresh ones if None."""
    if [s.name for s in geometry.params] != ["r_over_l"]:
        raise ValueError(f"geometry {geometry.name!r}: the arm's params struct carries r_over_l only")
    n = arm.n
    p, P, x = symbols if symbols is not None else (*parameters(arm), ca.SX.sym("x", 6 * n))
    tau = ca.SX.sym("tau", 2 * n)
    th1, th2, q, dth1, dth2, dq = ca.vertsplit(x, [i * n for i in range(7)])
    rb = rigid(arm, P, q, dq)
    phi1, phi2 = th1 - q, th2 - q

    # One scalar spring, substituted per joint: differentiation stays per side (as model.build).
    phis, rls, ks = ca.SX.sym("phi"), ca.SX.sym("rl"), ca.SX.sym("k")
    sp = spring(geometry, phis, {"r_over_l": rls}, ks)
    names = ("beta", "T", "sigma", "dsigma", "ddsigma", "margin")

    def at(ph: ca.SX, k: ca.SX) -> Spring:
        per = [ca.vertcat(*ca.substitute([getattr(sp, f) for f in names], [phis, rls, ks],
                                         [ph[j], P["r_over_l"][j], k[j]])) for j in range(n)]
        return Spring(*(ca.vertcat(*[per[j][i] for j in range(n)]) for i in range(len(names))))

    s1, s2 = at(phi1, P["k1"]), at(phi2, P["k2"])
    B, D, Dq = P["B"], P["D"], P["Dq"]
    ddth1 = (tau[:n] - D * dth1 - 2 * s1.T) / B
    ddth2 = (tau[n:] - D * dth2 - 2 * s2.T) / B
    return ArmModel(
        arm=arm, p=p, named=P, x=x, tau=tau, rigid=rb, phi=(phi1, phi2), springs=(s1, s2),
        tau_J=2 * (s1.T + s2.T), ddtheta=(ddth1, ddth2), sigma=2 * (s1.sigma + s2.sigma),
        p_sum=B * (dth1 + dth2) + ca.mtimes(rb.M, dq),
        h=D * (dth1 + dth2) + Dq * dq + rb.g - ca.mtimes(rb.C.T, dq),
    )


@dataclass(frozen=True)
class Outputs:
    """Output derivatives as SX of (x, tau) and parameters; ldl is M's factorisation."""

    y: ca.SX       # (q, dq, ddq, d3q, sigma, dsigma), 6N
    b: ca.SX       # 2N
    A: ca.SX       # 2N x 2N
    det: ca.SX     # det A
    margin: ca.SX  # spring margins (2N) and LDL^T pivots of M (N): all > 0 inside the domain


def outputs(m: ArmModel) -> Outputs:
    n = m.arm.n
    rb = m.rigid
    q, dq = rb.q, rb.dq
    a, j, s = ca.SX.sym("a", n), ca.SX.sym("j", n), ca.SX.sym("s", n)
    z = ca.vertcat(m.x, a, j)
    zdot = ca.vertcat(m.x[3 * n:], *m.ddtheta, a, j, s)
    ldl = LDL(rb.M)
    # G(z) = 0 along free motion; a = -M^-1 (G at a = 0).
    G = ca.mtimes(rb.M, a) + ca.mtimes(rb.C, dq) + m.named["Dq"] * dq + rb.g - m.tau_J
    a_x = -ldl.solve(ca.substitute(G, a, ca.SX.zeros(n)))
    dG = ca.jtimes(G, z, zdot)                       # = M j + R1(x, a)
    j_xa = -ldl.solve(ca.substitute(dG, j, ca.SX.zeros(n)))
    ddG = ca.jtimes(dG, z, zdot)                     # = M d4q + R2(x, a, j, tau)
    R2 = ca.substitute(ddG, s, ca.SX.zeros(n))
    A_top = -ldl.solve(ca.jacobian(R2, m.tau))
    b_top = -ldl.solve(ca.substitute(R2, m.tau, ca.SX.zeros(2 * n)))

    sig = m.sigma
    dsig = ca.jtimes(sig, z, zdot)
    ddsig = ca.jtimes(dsig, z, zdot)
    A_bot = ca.jacobian(ddsig, m.tau)
    b_bot = ca.substitute(ddsig, m.tau, ca.SX.zeros(2 * n))

    # Back to functions of x only: j depends on a, the rest on both.
    j_x = ca.substitute(j_xa, a, a_x)
    top = ca.vertcat(b_top, ca.vec(A_top), b_bot, ca.vec(A_bot), dsig)
    top = ca.substitute(ca.substitute(top, j, j_x), a, a_x)
    b_top, A_top, b_bot, A_bot, dsig = ca.vertsplit(top, [0, n, n + 2 * n * n, 2 * n + 2 * n * n, 2 * n + 4 * n * n,
                                                         3 * n + 4 * n * n])
    A = ca.vertcat(ca.reshape(A_top, n, 2 * n), ca.reshape(A_bot, n, 2 * n))
    s1, s2 = m.springs
    B = m.named["B"]
    det = ca.SX(1)
    for i in range(n):
        det = det * 4 * (s1.sigma[i] * s2.dsigma[i] - s2.sigma[i] * s1.dsigma[i]) / (B[i] * B[i])
    det = det / ldl.det()
    margin = ca.vertcat(s1.margin, s2.margin, *ldl.d)
    y = ca.vertcat(q, dq, a_x, j_x, sig, dsig)
    return Outputs(y, ca.vertcat(b_top, b_bot), A, det, margin)


def _dense(*exprs: ca.SX) -> list[ca.SX]:
    return [ca.densify(e) for e in exprs]


def tracking_v(o: Outputs, n: int, kq: ca.SX, ks: ca.SX, qd: ca.SX, sd: ca.SX) -> ca.SX:
    """Eq. (13) per joint; kq = (k_q0, .., k_q3), qd = (q_d, .., d4q_d), ks, sd likewise, blocks of N."""
    y = o.y
    blk = lambda v, i: v[i * n:(i + 1) * n]
    v1 = blk(qd, 4) + sum((blk(kq, i) * (blk(qd, i) - blk(y, i)) for i in range(4)), ca.SX.zeros(n))
    return ca.vertcat(v1, stiffness_v(o, n, ks, sd))


def stiffness_v(o: Outputs, n: int, ks: ca.SX, sd: ca.SX) -> ca.SX:
    y = o.y
    return sd[2 * n:] + ks[n:] * (sd[n:2 * n] - y[5 * n:]) + ks[:n] * (sd[:n] - y[4 * n:5 * n])


def reaction_v(o: Outputs, n: int, kr: ca.SX, kR: ca.SX, ks: ca.SX, r: ca.SX, sd: ca.SX) -> ca.SX:
    """Eq. (17) per joint with the residual vector r: v1 = -k_q3 d3q - k_q2 ddq - k_q1 dq + k_R r."""
    y = o.y
    v1 = -kr[2 * n:] * y[3 * n:4 * n] - kr[n:2 * n] * y[2 * n:3 * n] - kr[:n] * y[n:2 * n] + kR * r
    return ca.vertcat(v1, stiffness_v(o, n, ks, sd))


LAWS = ("robust", "paper")


def default_laws(arm: Arm) -> tuple[str, ...]:
    """The control laws generated unless asked otherwise: the robust law alone from N = 3 (the
    paper's law (19) grows as N^3 and is unstable in contact with the printed data), both below."""
    return ("robust",) if arm.n >= 3 else LAWS


def check_laws(laws: Sequence[str]) -> tuple[str, ...]:
    """laws in LAWS order; ValueError naming the parameter and the valid names otherwise."""
    bad = [w for w in laws if w not in LAWS]
    if bad or not laws or len(set(laws)) != len(laws):
        raise ValueError(f"laws = {','.join(laws) or '<empty>'} is invalid: must be one or both of "
                         f"{', '.join(LAWS)}, each once")
    return tuple(w for w in LAWS if w in laws)


def kernels(arm: Arm, geometry: Geometry = VSA2_FOUR_BAR, laws: Sequence[str] | None = None) -> list[Kernel]:
    """All kernels of `arm` for the control laws `laws` (default_laws), in emission order."""
    laws = default_laws(arm) if laws is None else check_laws(laws)
    n = arm.n
    p, P = parameters(arm)
    x = ca.SX.sym("x", 6 * n)
    qd, sd = ca.SX.sym("qd", 5 * n), ca.SX.sym("sd", 3 * n)

    def fn(name: str, ins: dict[str, ca.SX], outs: dict[str, ca.SX]) -> ca.Function:
        return ca.Function(name, list(ins.values()), _dense(*outs.values()), list(ins), list(outs), _FN_OPTS)

    out: list[Kernel] = []
    if "paper" in laws:
        out += _paper_kernels(arm, geometry, fn, p, P, x, qd, sd)
    if "robust" in laws:
        tj, phi0 = ca.SX.sym("tj", 3 * n), ca.SX.sym("phi0", 2 * n)
        rb = arm_robust.build(arm, P, x, qd, sd, tj, phi0, geometry)
        out += [
            Kernel("robust", fn("robust", {"p": p, "x": x, "qd": qd, "sd": sd, "tj": tj, "phi0": phi0},
                                {"phi": rb.phi, "dphi": rb.dphi, "ddphi": rb.ddphi, "comp": rb.comp, "J": rb.J,
                                 "margin": rb.margin, "margin0": rb.margin0, "ff": rb.ff, "dv": rb.dv}),
                   "robust law per joint (vsa2gen/arm/robust.py): Newton step phi* of the inverse static map from "
                   "phi0 and its derivatives, spring compensation, J at phi0, margins, ff = (tau*, dtau*, ddtau*), "
                   "dv = J^-1 (1, 0) per joint. "
                   "Not emitted: the C evaluates feedforward once and joint per joint", emit=False),
            Kernel("feedforward", fn("feedforward", {"p": p, "qd": qd}, {"ff": rb.ff}),
                   "tau* = rnea(q_d, dq_d, ddq_d) + Dq dq_d and its two time derivatives along qd (recursive "
                   "Newton-Euler, forward-mode differentiation): ff = (tau*, dtau*, ddtau*)"),
            Kernel("joint", arm_robust.joint_function(geometry),
                   "one joint of the robust law: Newton step of the inverse static map from phi0 towards "
                   "(u, sd), its derivatives, spring compensation D dtheta + 2 T(phi) at the measured "
                   "deflections, J at phi0, spring margins, dv = J^-1 (1, 0)"),
            Kernel("spring", arm_robust.spring_function(geometry),
                   "one joint's springs at deflections ph: T, sigma and the domain margins per side (the "
                   "runtime's bumpless start and stiffness ranges)"),
        ]
    q, dq = x[2 * n:3 * n], x[5 * n:]
    Mdq, g_CTdq = rnea.momentum(arm, P, q, dq)
    B, D, Dq = P["B"], P["D"], P["Dq"]
    dth = x[3 * n:4 * n] + x[4 * n:5 * n]
    if "paper" in laws:
        M, C = rnea.christoffel(arm, P, q, dq)
        g = rnea.rnea(arm, P, q, ca.SX.zeros(n), ca.SX.zeros(n))
        out.append(Kernel("rigid", fn("rigid", {"p": p, "x": x}, {"M": row_major(M), "C": row_major(C), "g": g}),
                          "rigid links by recursive Newton-Euler: M(q), C(q, dq) (Christoffel), g(q), row-major"))
    qs, dqs, ddqs = (ca.SX.sym(name, n) for name in ("q", "dq", "ddq"))
    out += [
        Kernel("inverse_dynamics", fn("inverse_dynamics", {"p": p, "q": qs, "dq": dqs, "ddq": ddqs},
                                      {"tau": rnea.rnea(arm, P, qs, dqs, ddqs)}),
               "M(q) ddq + C(q, dq) dq + g(q) by recursive Newton-Euler (no friction)"),
        Kernel("momentum", fn("momentum", {"p": p, "x": x}, {"ph": ca.vertcat(B * dth + Mdq, D * dth + Dq * dq + g_CTdq)}),
               "p_sum = B (dtheta1 + dtheta2) + M dq (20) and h = D (dtheta1 + dtheta2) + Dq dq + g - C^T dq, "
               "by recursive Newton-Euler"),
        Kernel("phi_max", fn("phi_max", {"p": p}, {"phi_max": ca.vertcat(
            *[geometry.phi_max({"r_over_l": P["r_over_l"][j]}) for j in range(n)])}),
               "deflection limit per joint: the model holds for |theta_i,j - q_j| < phi_max_j"),
    ]
    return out


def _paper_kernels(arm: Arm, geometry: Geometry, fn: Callable[..., ca.Function], p: ca.SX, P: dict, x: ca.SX,
                   qd: ca.SX, sd: ca.SX) -> list[Kernel]:
    """Kernels of the paper's law (19): outputs, track and (reference only) react."""
    n = arm.n
    m = build(arm, geometry, (p, P, x))
    o = outputs(m)
    kq, ks, kr = ca.SX.sym("kq", 4 * n), ca.SX.sym("ks", 2 * n), ca.SX.sym("kr", 3 * n)
    kR, r = ca.SX.sym("kR", n), ca.SX.sym("r", n)
    A = row_major(o.A)
    w_track = tracking_v(o, n, kq, ks, qd, sd) - o.b
    w_react = reaction_v(o, n, kr, kR, ks, r, sd) - o.b
    return [
        Kernel("outputs", fn("outputs", {"p": p, "x": x},
                             {"y": o.y, "b": o.b, "A": A, "det": o.det, "margin": o.margin}),
               "y = (q, dq, ddq, d3q, sigma, dsigma), b, A of (d4q, ddsigma) = b + A tau, det A; margins"),
        Kernel("track", fn("track", {"p": p, "kq": kq, "ks": ks, "x": x, "qd": qd, "sd": sd},
                           {"A": A, "w": w_track, "margin": o.margin}),
               "tracking law (13) per joint: A and w = v - b, so that tau = A^-1 w (12)"),
        Kernel("react", fn("react", {"p": p, "kr": kr, "kR": kR, "ks": ks, "x": x, "r": r, "sd": sd},
                           {"A": A, "w": w_react, "margin": o.margin}),
               "reaction law (17) per joint with the residual vector, stiffness channel as (13). Not emitted: "
               "(17) is (13) with q_d = 0, k_q0 = 0 and k_R r added to v1, so the C evaluates it with the "
               "track kernel (one law in flash)", emit=False),
    ]
