"""Transmission geometry beta(phi) of one antagonistic side, as a CasADi expression.

Conventions (see README, "Conventions"): phi is the deflection theta_i - q in rad, beta the
spring angle in rad. A geometry owns its own parameters (for the VSA-II four-bar: R/L) and
its domain, written as a static bound |phi| < phi_bound plus a margin expression that is
positive exactly inside the domain. The margin lets generated code test the domain with the
sub-expressions it computes anyway (no extra transcendental call).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

import casadi as ca

from .spec import ParamSpec

BetaFn = Callable[[ca.SX, Mapping[str, ca.SX]], ca.SX]
# (phi, params) -> (beta and its first four derivatives in phi).
BetaDerivativesFn = Callable[[ca.SX, Mapping[str, ca.SX]], tuple[ca.SX, ...]]


@dataclass(frozen=True)
class Geometry:
    """An antagonistic transmission geometry.

    name: identifier used in docs; params: its parameters (they come first in the C params
    struct); beta(phi, p): spring angle; margin(phi, p): > 0 inside the domain;
    phi_bound: static bound on |phi| checked before any evaluation;
    phi_max(p): the domain's half-width |phi| < phi_max, an SX expression of the parameters;
    derivatives(phi, p): optional closed forms of beta and its first four derivatives (fewer
    operations than differentiating beta); None: CasADi differentiates beta. Tests compare
    a closed form with CasADi's differentiation.
    """

    name: str
    params: tuple[ParamSpec, ...]
    beta: BetaFn
    margin: BetaFn
    phi_bound: float
    phi_max: Callable[[Mapping[str, ca.SX]], ca.SX]
    derivatives: BetaDerivativesFn | None = None


def _four_bar_beta(phi: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
    # Paper eq. (1).
    return ca.asin(p["r_over_l"] * ca.sin(phi / 2)) - phi / 2


def _four_bar_margin(phi: ca.SX, p: Mapping[str, ca.SX]) -> ca.SX:
    # 1 - u^2 with u = (R/L) sin(phi/2): the radicand of asin's derivative, > 0 iff |u| < 1,
    # which for |phi| < pi is |phi| < phi_max = 2 asin(L/R).
    u = p["r_over_l"] * ca.sin(phi / 2)
    return 1 - u * u


def _four_bar_derivatives(phi: ca.SX, p: Mapping[str, ca.SX]) -> tuple[ca.SX, ...]:
    """beta and its derivatives d^k beta / dphi^k, k = 1..4, of eq. (1) in closed form.

    With t = phi/2, u = R sin t, g = R cos t (so u_t = g, g_t = -u, u^2 + g^2 = R^2), the
    domain factor v = 1/(1 - u^2), w = sqrt(v), m = w v, K = R^2 - 1 and n = 1 + 3 u^2 v,
    the t derivatives of asin(u) are g w, K u m, K g m n and K u m ((3 g^2 v - 1) n + 6 g^2 v^2)
    (using g^2 - 1 + u^2 = K and 1 + u^2 v = v); each phi derivative is half the t one. One
    sqrt and one division per side serve all orders.
    """
    rl = p["r_over_l"]
    t = phi / 2
    u, g = rl * ca.sin(t), rl * ca.cos(t)
    w = 1 / ca.sqrt(1 - u * u)
    v = w * w
    m = w * v
    big_k = rl * rl - 1
    kum = big_k * u * m
    n = 1 + 3 * (u * u) * v
    g2v = g * g * v
    return (ca.asin(u) - t,
            (g * w - 1) / 2,
            kum / 4,
            big_k * g * m * n / 8,
            kum * ((3 * g2v - 1) * n + 6 * g2v * v) / 16)


def _four_bar_phi_max(p: Mapping[str, ca.SX]) -> ca.SX:
    return 2 * ca.asin(1 / p["r_over_l"])


VSA2_FOUR_BAR = Geometry(
    name="vsa2_four_bar",
    params=(ParamSpec("r_over_l", "R/L of the four-bar linkage", "1", lower=1.0, strict=True, default=1.75),),
    beta=_four_bar_beta,
    margin=_four_bar_margin,
    phi_bound=math.pi,
    phi_max=_four_bar_phi_max,
    derivatives=_four_bar_derivatives,
)

# The registered geometries by name (`vsa2gen generate --geometry NAME`); a new one is one entry.
GEOMETRIES: Mapping[str, Geometry] = {g.name: g for g in (VSA2_FOUR_BAR,)}

# The 1-dof device's geometry: the fields of Params (its parameters first), the default of
# `vsa2gen generate` and the reference plant's spring (vsa2gen/sim/plant_spring.py). The arms keep
# the four-bar (their descriptions carry R/L).
ACTIVE: Geometry = VSA2_FOUR_BAR


def geometry(name: str) -> Geometry:
    """A registered geometry; raises KeyError listing the valid names."""
    try:
        return GEOMETRIES[name]
    except KeyError:
        raise KeyError(f"unknown geometry {name!r}; valid: {', '.join(sorted(GEOMETRIES))}") from None
