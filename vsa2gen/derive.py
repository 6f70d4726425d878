"""CasADi Functions of the 1-dof controller, observer terms and references (paper eqs. 8-18).

Every Function here is a kernel: dense inputs and outputs, no C knowledge. The emitter turns
each into a straight-line C function; the templates wrap them with validation.

Outputs (eqs. 8-11, stiffness sign of docs/errata.md):
  y = (q, dq, ddq, d3q, sigma, dsigma), (d4q, ddsigma) = b(x) + A(x) tau, A row-major 2x2.
Tracking (12)+(13): tau = A^-1 (v - b), the kernels return A and w = v - b; the 2x2 solve with
its singularity test is hand-written in the template (one place, shared by both laws).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .geometry import ACTIVE, Geometry
from .model import Model, build, lie, spring
from .robust import robust, robust_newton, robust_springs, static_map

# CSE merges repeated sin/cos/asin/sqrt nodes produced by differentiation.
_FN_OPTS = {"cse": True}


@dataclass(frozen=True)
class Outputs:
    """Output derivatives of the model as SX expressions of (x, tau) and parameters."""

    y: ca.SX       # (q, dq, ddq, d3q, sigma, dsigma)
    b: ca.SX       # (b1, b2)
    A: ca.SX       # 2x2
    margin: ca.SX  # domain margins of the two sides


def outputs(m: Model) -> Outputs:
    q, dq = m.x[2], m.x[5]
    ddq = lie(dq, m)
    d3q = lie(ddq, m)
    d4q = lie(d3q, m)
    sigma = m.sigma
    dsigma = lie(sigma, m)
    ddsigma = lie(dsigma, m)
    top = ca.vertcat(d4q, ddsigma)
    b = ca.substitute(top, m.tau, ca.SX.zeros(2))
    A = ca.jacobian(top, m.tau)
    margin = ca.vertcat(m.springs[0].margin, m.springs[1].margin)
    y = ca.vertcat(q, dq, ddq, d3q, sigma, dsigma)
    return Outputs(m.expand(y), m.expand(b), m.expand(A), margin)


def row_major(A: ca.SX) -> ca.SX:
    return ca.reshape(A.T, A.numel(), 1)


def _dense(*exprs: ca.SX) -> list[ca.SX]:
    return [ca.densify(e) for e in exprs]


def tracking_v(o: Outputs, kq: ca.SX, ks: ca.SX, qd: ca.SX, sd: ca.SX) -> ca.SX:
    """Eq. (13): v1 = qd4 + sum k_qi (qd_i - q^(i)); v2 = sd2 + sum k_si (sd_i - sigma^(i))."""
    y = o.y
    v1 = qd[4] + sum(kq[i] * (qd[i] - y[i]) for i in range(4))
    return ca.vertcat(v1, stiffness_v(o, ks, sd))


def stiffness_v(o: Outputs, ks: ca.SX, sd: ca.SX) -> ca.SX:
    y = o.y
    return sd[2] + ks[1] * (sd[1] - y[5]) + ks[0] * (sd[0] - y[4])


def reaction_v(o: Outputs, kr: ca.SX, kR: ca.SX, ks: ca.SX, r: ca.SX, sd: ca.SX) -> ca.SX:
    """Eq. (17): v1 = -k_q3 d3q - k_q2 ddq - k_q1 dq + k_R r, kr = (k_q1, k_q2, k_q3); v2 as in (13)."""
    y = o.y
    v1 = -kr[2] * y[3] - kr[1] * y[2] - kr[0] * y[1] + kR * r
    return ca.vertcat(v1, stiffness_v(o, ks, sd))


def switch_delta(kq: ca.SX, ks: ca.SX, qd: ca.SX, sd_track: ca.SX, kr: ca.SX, kR: ca.SX, y: ca.SX, r: ca.SX,
                 sd: ca.SX) -> ca.SX:
    """The change of w = v - b from (13) to (17) at the same outputs y = (q, dq, ddq, d3q), b cancelling:
    (17)'s v1 at r minus (13)'s at qd; the stiffness channels are the same function of the reference,
    affine in it, so theirs is its derivative along sd - sd_track (sigma, dsigma cancel exactly)."""
    o = Outputs(ca.vertcat(y, ca.SX.zeros(2)), ca.SX(), ca.SX(), ca.SX())
    dv1 = reaction_v(o, kr, kR, ks, r, sd)[0] - tracking_v(o, kq, ks, qd, sd_track)[0]
    return ca.vertcat(dv1, ca.jtimes(stiffness_v(o, ks, sd), sd, sd - sd_track))


def smoothstep_expressions(order: int, a: ca.SX, d: ca.SX, u: ca.SX, T: ca.SX) -> ca.SX:
    """a + d S(u) over a duration T and its first 2 order time derivatives, at u = (t - t0) / T in [0, 1).

    S is the smoothstep whose first `order` derivatives vanish at both ends: S' = c P^order with
    P = u w, w = 1 - u, c normalising S(1) = 1 (order 2: the quintic 30 u^2 w^2 of the stiffness drop; 4:
    the C4 smoothstep 630 u^4 w^4 of the paths the robust law feeds forward up to d4q). S itself is
    its Bernstein form, sum over k > order of binom(2 order + 1, k) u^k w^(2 order + 1 - k): every term
    is positive on [0, 1], so S is accurate to a few roundings at both ends (the power form's
    126 - 420 u + ... cancels near u = 1: 160 ulp off a + d in float). The derivatives differentiate
    S' as a polynomial in P and Q = w - u (dP/du = Q, dQ/du = -2): each keeps a factor of P, so it
    vanishes exactly at both ends without cancellation near them. Each time derivative divides by T
    once (the runtime's durations may be tiny: never T^k)."""
    from math import comb

    n = 2 * order + 1
    w = 1 - u
    # Horner in u over the coefficients binom(n, k) w^(n - k), k = order + 1 .. n, times u^(order + 1).
    H = ca.SX(float(comb(n, n)))
    for k in range(n - 1, order, -1):
        H = H * u + float(comb(n, k)) * w ** (n - k)
    S = u ** (order + 1) * H
    c = comb(n, order + 1) * (order + 1)  # S' = c P^order: 630 for order 4, 30 for order 2
    # S^(k) as {(i, j): coefficient} of P^i Q^j: d/du P^i Q^j = i P^(i-1) Q^(j+1) - 2 j P^i Q^(j-1).
    P, Q = u * w, w - u
    Pk, Qk = [ca.SX(1.0), P], [ca.SX(1.0), Q]
    terms, out = {(order, 0): float(c)}, [a + d * S]
    for k in range(1, order + 1):
        while len(Pk) <= max(i for i, _ in terms):
            Pk.append(Pk[-1] * P)
        while len(Qk) <= max(j for _, j in terms):
            Qk.append(Qk[-1] * Q)
        v = d * sum((cf * Pk[i] * Qk[j] for (i, j), cf in sorted(terms.items())), ca.SX(0.0))
        for _ in range(k):
            v = v / T
        out.append(v)
        nxt: dict[tuple[int, int], float] = {}
        for (i, j), cf in terms.items():
            if i:
                nxt[(i - 1, j + 1)] = nxt.get((i - 1, j + 1), 0.0) + i * cf
            if j:
                nxt[(i, j - 1)] = nxt.get((i, j - 1), 0.0) - 2 * j * cf
        terms = {ij: cf for ij, cf in nxt.items() if cf}
    return ca.vertcat(*out)


def reference_expressions(rp: ca.SX, t: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Eq. (18) with the errata of docs/errata.md; rp = (q_init, q_amp, a, t_mid, sigma_init, sigma_drop).

    q_d = q_init + q_amp s(t), s = 1/(1 + exp(a (t_mid - t))) (paper: q_amp = pi/2, a = 4,
    t_mid = 2.5). sigma_d = sigma_init - sigma_drop * 4 s (1 - s): 4 s (1 - s) = dq_d / max dq_d is
    the normalised speed, so sigma_d is sigma_init at rest and sigma_init - sigma_drop at peak
    speed ("stiff when slow, soft when fast"), smooth and bounded (the printed 1/dq_d is not).
    Derivatives are polynomials in w = s c and u = c - s (c = 1 - s), chained with dw/dt = a w u and
    du/dt = -2 a w (ds/dt = a w), so the C code evaluates one exp, never forms exp/(1+exp)^2, which
    overflows to NaN for large |t|, and takes 36 operations for the eight outputs (61 as polynomials
    in s and c).
    """
    q_init, q_amp, a, t_mid, s_init, s_drop = (rp[i] for i in range(6))
    e = ca.exp(a * (t_mid - t))
    # s = 1/(1 + e), c = e/(1 + e) = 1/(1 + 1/e): no inf/inf when e overflows, no second exp; c is
    # not 1 - s, which in float rounds to 0 long before c does.
    s, c = 1 / (1 + e), 1 / (1 + 1 / e)
    w, u = s * c, c - s
    wu, g1, g2 = w * u, q_amp * a, a * a
    # ds/dt = a w, then d/dt of w, w u, w (u^2 - 2 w) by the chain rule above
    # (tests/test_core_reference.py checks them against finite differences).
    v2, v8 = u * u - 2 * w, u * u - 8 * w
    qd = ca.vertcat(q_init + q_amp * s, g1 * w, (g1 * a) * wu, (g1 * g2) * (w * v2), (g1 * g2 * a) * (wu * v8))
    m = -4 * s_drop
    sd = ca.vertcat(s_init + m * w, (m * a) * wu, (m * g2) * (w * v2))
    return qd, sd


@dataclass(frozen=True)
class Kernel:
    """A kernel: its CasADi Function and a one-line description for the C comment.

    emit=False keeps a Function as the symbolic reference of a C function that is computed
    with another kernel (tests compare the C with it), without emitting its code.
    """

    name: str
    function: ca.Function
    doc: str
    emit: bool = True


def kernels(geometry: Geometry = ACTIVE) -> list[Kernel]:
    """All kernels of the 1-dof device, in emission order. A new kernel is one entry here."""
    m = build(geometry)
    o = outputs(m)
    p, x = m.p, m.x
    kq, ks, kr = ca.SX.sym("kq", 4), ca.SX.sym("ks", 2), ca.SX.sym("kr", 3)
    kR, r = ca.SX.sym("kR"), ca.SX.sym("r")
    qd, sd = ca.SX.sym("qd", 5), ca.SX.sym("sd", 3)
    A = row_major(o.A)

    def fn(name: str, ins: dict[str, ca.SX], outs: dict[str, ca.SX]) -> ca.Function:
        return ca.Function(name, list(ins.values()), _dense(*outs.values()), list(ins), list(outs), _FN_OPTS)

    phi, k_side = ca.SX.sym("phi"), ca.SX.sym("k")
    gp = {s.name: m.param(s.name) for s in geometry.params}
    sp = spring(geometry, phi, gp, k_side)
    rp, t = ca.SX.sym("rp", 6), ca.SX.sym("t")
    qd_t, sd_t = reference_expressions(rp, t)
    w_track = tracking_v(o, kq, ks, qd, sd) - o.b
    w_react = reaction_v(o, kr, kR, ks, r, sd) - o.b
    # By-products a firmware loop needs at the same state; CSE makes them almost free.
    aux = ca.vertcat(m.p_sum, m.h, m.tau_J[0], m.tau_J[1], o.y[2])
    sd_track, y4 = ca.SX.sym("sd_track", 3), ca.SX.sym("y", 4)
    sa, sdel, su, sT = ca.SX.sym("a"), ca.SX.sym("d"), ca.SX.sym("u"), ca.SX.sym("T")
    phi0, tj, kf = ca.SX.sym("phi0", 2), ca.SX.sym("tj", 3), ca.SX.sym("kf", 2)
    rb = robust(m, qd, sd, tj, phi0, kf)
    rs = robust_springs(m, phi0)
    s0 = ca.SX.sym("s0", 8)
    rn = robust_newton(m, qd, sd, tj, phi0, kf, s0)
    return [
        Kernel("outputs", fn("outputs", {"p": p, "x": x}, {"y": o.y, "b": o.b, "A": A, "margin": o.margin}),
               "y = (q, dq, ddq, d3q, sigma, dsigma), b, A of (d4q, ddsigma) = b + A tau; domain margins"),
        Kernel("track", fn("track", {"p": p, "kq": kq, "ks": ks, "x": x, "qd": qd, "sd": sd},
                           {"A": A, "w": w_track, "margin": o.margin, "aux": ca.vertcat(aux, o.y[3])}),
               "tracking law (13): A and w = v - b, so that tau = A^-1 w (12); aux = (p_sum, h, tau_J1, tau_J2, ddq, "
               "d3q), the public laws' aux and d3q, which with ddq turns w into (17)'s on the step that switches"),
        Kernel("react", fn("react", {"p": p, "kr": kr, "kR": kR, "ks": ks, "x": x, "r": r, "sd": sd},
                           {"A": A, "w": w_react, "margin": o.margin, "aux": aux}),
               "reaction law (17), stiffness channel as (13): A and w = v - b; aux as for track. "
               "Not emitted: (17) is (13) with q_d = 0, k_q0 = 0 and k_R r added to v1, so vsa2_react "
               "evaluates the track kernel (one law in flash)", emit=False),
        Kernel("switch", fn("switch", {"kq": kq, "ks": ks, "qd": qd, "sd_track": sd_track, "kr": kr, "kR": kR,
                                        "y": y4, "r": r, "sd": sd},
                            {"dw": switch_delta(kq, ks, qd, sd_track, kr, kR, y4, r, sd)}),
               "the step that switches: (17)'s w minus (13)'s at the same outputs y = (q, dq, ddq, d3q), (13) at "
               "the free reference qd, sd_track, (17) at r and the dropping sd, so that vsa2_rt_switch turns the "
               "tracking law's w into (17)'s without a second model evaluation"),
        Kernel("smoothstep", fn("smoothstep", {"a": sa, "d": sdel, "u": su, "T": sT},
                                {"v": smoothstep_expressions(4, sa, sdel, su, sT)}),
               "the C4 smoothstep from a to a + d over a duration T at u = (t - t0) / T in [0, 1): a + d S(u) "
               "and its time derivatives up to the 4th (S' = 630 u^4 (1 - u)^4), the robust law's retract and "
               "start paths"),
        Kernel("drop", fn("drop", {"a": sa, "d": sdel, "u": su, "T": sT},
                          {"v": smoothstep_expressions(2, sa, sdel, su, sT)}),
               "the stiffness drop from a to a + d over a duration T at u in [0, 1): the quintic a + d S(u) and "
               "its first two time derivatives (S' = 30 u^2 (1 - u)^2)"),
        Kernel("robust", fn("robust", {"p": p, "x": x, "qd": qd, "sd": sd, "tj": tj, "phi0": phi0, "kf": kf},
                            {"phi": rb.phi, "dphi": rb.dphi, "ddphi": rb.ddphi, "comp": rb.comp, "J": rb.J, "dv": rb.dv,
                             "A": A, "margin": o.margin, "tsp": rb.tsp,
                             "tref": rb.tref}),
               "robust law (vsa2gen/robust.py): Newton step phi* of the inverse static map from phi0 (springs "
               "scaled by kf) and its derivatives along the reference, spring compensation D dtheta + 2 kf T(phi), "
               "J at phi0; A, the paper law's decoupling matrix at the measured state, for the same singular test; "
               "the model's 2 T(phi) and the torque target tau* + tj. Not emitted: vsa2_rt_robust composes it from "
               "robust_springs, the spring kernel at phi0 where the expansion does not apply, and robust_newton",
               emit=False),
        Kernel("robust_springs", fn("robust_springs", {"p": p, "x": x, "phi0": phi0},
                                    {"s0": rs.s0, "d": rs.d, "tsp": rs.tsp, "A": rs.a_rows, "margin": o.margin}),
               "robust law, the springs (vsa2gen/robust.py): at the measured deflections the model's 2 T(phi), "
               "the paper law's decoupling matrix A without its rows' constant factors 2/(B M), 2/B (its "
               "row-scaled singular test does not see them), domain margins; at phi0 the terms "
               "(T, sigma, sigma', sigma'') per side expanded from there, and d = phi0 - phi, the expansion's step"),
        Kernel("robust_newton", fn("robust_newton", {"p": p, "qd": qd, "sd": sd, "tj": tj, "phi0": phi0, "kf": kf,
                                                     "s0": s0},
                                   {"phi": rn[0], "dphi": rn[1], "ddphi": rn[2], "J": rn[3], "dv": rn[4],
                                    "tref": rn[5]}),
               "robust law, the inverse map (vsa2gen/robust.py): Newton step phi* from phi0 with the spring terms "
               "s0 there (scaled by kf), its derivatives along the reference, J at phi0, dv = J^-1 (1, 0) and the "
               "torque target tau* + tj"),
        Kernel("static_map", fn("static_map", {"p": p, "x": x}, {"y": static_map(m.springs), "margin": o.margin}),
               "the static map y = (tau_J, sigma) = (2 (T1 + T2), 2 (sigma1 + sigma2)) at the measured deflections "
               "and their domain margins (the robust law's bumpless start)"),
        Kernel("law_aux", fn("law_aux", {"p": p, "x": x}, {"aux": aux}),
               "aux as for track at the measured state, for vsa2_robust_aux: apart from the robust kernel, whose "
               "runtime caller needs none of it per step (the observer has its own momentum kernel)"),
        Kernel("spring", fn("spring", {"p": p, "k": k_side, "phi": phi},
                            {"s": ca.vertcat(sp.beta, sp.T, sp.sigma, sp.dsigma, sp.ddsigma), "margin": sp.margin}),
               "one side of spring constant k (p->k1 or p->k2): beta, T = k beta beta', sigma = T', sigma', "
               "sigma'' at deflection phi"),
        Kernel("momentum", fn("momentum", {"p": p, "x": x}, {"ph": ca.vertcat(m.p_sum, m.h)}),
               "p_sum = B (dtheta1 + dtheta2) + M dq (14) and h = tau_D + mgd sin q"),
        Kernel("reference", fn("reference", {"rp": rp, "t": t}, {"qd": qd_t, "sd": sd_t}),
               "reference (18), errata resolved: q_d and 4 derivatives, sigma_d and 2 derivatives"),
        Kernel("phi_max", fn("phi_max", {"p": p}, {"phi_max": geometry.phi_max(gp)}),
               "deflection limit: the model holds for |theta_i - q| < phi_max"),
    ]
