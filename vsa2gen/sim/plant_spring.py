"""The reference plant's spring, one side, as a CasADi Function of the registered geometry.

The plant (plant.c, plant.py) takes its spring from here, so a geometry is one entry in
vsa2gen/geometry.py for the controller and the plant alike. What the plant shares with the
controller is the geometry's beta(phi) only: the derivatives come from CasADi's automatic
differentiation of beta, never from the geometry's hand-derived closed forms (which the generated
kernels use), and nothing of model (6), the laws or the observer. `vsa2gen generate` prints this
Function in double into generated/vsa2_plant_spring.h, which plant.c includes; Python calls that C
(plant.py), so Python and C evaluate one source. Eq. (1) itself is checked against the one
independent implementation of the model, tests/independent_plant.py (sympy).
"""
from __future__ import annotations

import casadi as ca

from ..geometry import ACTIVE, Geometry

# Derivative orders of beta the plant evaluates: beta .. beta'''' (T = k beta beta', sigma = T',
# sigma' and sigma'' need up to the fourth).
N_DERIVATIVES = 4


def function(geometry: Geometry = ACTIVE) -> ca.Function:
    """spring(g, phi) -> (b, db_dg, margin, phi_max): b = (beta, beta', ..., beta'''') at phi [rad]
    by CasADi's differentiation of geometry.beta; db_dg = (d beta/dg_i, d beta'/dg_i) for each
    parameter g_i in turn (for fits of the geometry's parameters); margin > 0 exactly inside the domain;
    phi_max [rad] the domain's half-width."""
    g = ca.SX.sym("g", len(geometry.params))
    phi = ca.SX.sym("phi")
    gp = {s.name: g[i] for i, s in enumerate(geometry.params)}
    b = [geometry.beta(phi, gp)]
    for _ in range(N_DERIVATIVES):
        b.append(ca.jacobian(b[-1], phi))
    db_dg = ca.jacobian(ca.vertcat(b[0], b[1]), g)  # column i: d/dg_i of (beta, beta')
    return _function("spring", [g, phi], [ca.vertcat(*b), ca.vec(db_dg), geometry.margin(phi, gp), geometry.phi_max(gp)],
                     ["b", "db_dg", "margin", "phi_max"])


def rhs_function(geometry: Geometry = ACTIVE) -> ca.Function:
    """spring01(g, phi) -> (b, margin): beta and beta' only, and the margin, for the plant's
    right-hand side (evaluated four times per RK4 step and side: a third of `function`'s cost)."""
    g = ca.SX.sym("g", len(geometry.params))
    phi = ca.SX.sym("phi")
    gp = {s.name: g[i] for i, s in enumerate(geometry.params)}
    beta = geometry.beta(phi, gp)
    return _function("spring01", [g, phi], [ca.vertcat(beta, ca.jacobian(beta, phi)), geometry.margin(phi, gp)],
                     ["b", "margin"])


def _function(name: str, ins: list[ca.SX], outs: list[ca.SX], names: list[str]) -> ca.Function:
    # Dense outputs: a polynomial geometry has structurally zero higher derivatives.
    return ca.Function(name, ins, [ca.densify(ca.SX(v)) for v in outs], ["g", "phi"], names, {"cse": True})
