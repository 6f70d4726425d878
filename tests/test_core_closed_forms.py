"""The cheap derivation against the direct one (CasADi differentiation of the whole model).

derive.py takes Lie derivatives with the spring values as chain-rule symbols and substitutes
the four-bar's closed-form derivatives of beta (geometry.py); here the same outputs are formed
the direct way: beta differentiated by CasADi, substituted into model (6), and the Lie
derivatives taken of the full expressions. Both in double at operating and near-limit states.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

import independent_plant as cp
from vsa2gen import derive, params
from vsa2gen.geometry import VSA2_FOUR_BAR
from vsa2gen.model import build


def _direct_outputs(m) -> ca.SX:
    """y, b, A of (10) by jtimes over the state of the fully substituted model."""
    phi = ca.SX.sym("phi")
    gp = {"r_over_l": m.param("r_over_l")}
    beta = VSA2_FOUR_BAR.beta(phi, gp)
    k = ca.SX.sym("k")
    sig = ca.jacobian(k * beta * ca.jacobian(beta, phi), phi)
    xdot = ca.substitute(m.expand(m.xdot), m.tau_K, ca.SX(0))
    lie = lambda e: ca.jtimes(e, m.x, xdot)  # noqa: E731
    side = lambda i: ca.substitute(sig, ca.vertcat(phi, k), ca.vertcat(m.phi[i], m.param(f"k{i + 1}")))  # noqa: E731
    sigma = 2 * (side(0) + side(1))
    ddq = xdot[5]
    d3q = lie(ddq)
    top = ca.vertcat(lie(d3q), lie(lie(sigma)))
    y = ca.vertcat(m.x[2], m.x[5], ddq, d3q, sigma, lie(sigma))
    return ca.vertcat(y, ca.substitute(top, m.tau, ca.SX.zeros(2)), ca.vec(ca.jacobian(top, m.tau).T))


def test_beta_closed_forms_match_differentiation() -> None:
    phi, rl = ca.SX.sym("phi"), ca.SX.sym("rl")
    d = [VSA2_FOUR_BAR.beta(phi, {"r_over_l": rl})]
    for _ in range(4):
        d.append(ca.jacobian(d[-1], phi))
    f = ca.Function("f", [phi, rl], [ca.vertcat(*d) - ca.vertcat(*VSA2_FOUR_BAR.derivatives(phi, {"r_over_l": rl})),
                                     ca.vertcat(*d)])
    rng = np.random.default_rng(5)
    for _ in range(300):
        r = rng.uniform(1.01, 6.0)
        pm = 2 * np.arcsin(1 / r)
        diff, ref = (np.array(v).ravel() for v in f(rng.uniform(-0.999, 0.999) * pm, r))
        assert np.all(np.abs(diff) <= 1e-12 * np.maximum(np.abs(ref), 1.0))


def test_outputs_match_direct_derivation() -> None:
    m = build()
    direct = ca.Function("direct", [m.p, m.x], [_direct_outputs(m)])
    o = derive.outputs(m)
    cheap = ca.Function("cheap", [m.p, m.x], [ca.vertcat(o.y, o.b, derive.row_major(o.A))])
    rng = np.random.default_rng(11)
    for p in (params.PAPER, params.Params(r_over_l=1.4, k1=250.0, k2=310.0, B=2.0, D=0.3, M=1.5, Dq=4.0, mgd=-30.0)):
        for x in cp.operating_states(rng, p.r_over_l, 300):
            want = np.array(direct(p.as_tuple(), x)).ravel()
            got = np.array(cheap(p.as_tuple(), x)).ravel()
            # Normwise per output group: y, b, A.
            for sl in (slice(0, 6), slice(6, 8), slice(8, 12)):
                assert np.linalg.norm(got[sl] - want[sl]) <= 1e-12 * np.linalg.norm(want[sl]), (x, sl)
