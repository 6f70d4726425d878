"""Symbolic model (6) of a 1-dof arm driven by an antagonistic VSA (CasADi SX).

State x = (theta1, theta2, q, dtheta1, dtheta2, dq) in rad and rad/s; inputs tau = (tau1, tau2)
motor torques; tau_K the external (collision) torque on the link. Deflections phi_i = theta_i - q.
Per side i, T_i(phi) = k_i beta beta' (eq. 2, with a spring constant per side) and the deflection torque is tau_Ji = T(phi_i); the
link receives 2(tau_J1 + tau_J2) (eq. 4). Device stiffness, this project's sign convention
(erratum of eq. 5, docs/errata.md): sigma = -d tau_J/dq = 2(sigma(phi1) + sigma(phi2)) > 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .geometry import ACTIVE, Geometry
from .spec import ParamSpec
from .params import MODEL_PARAMS


@dataclass(frozen=True)
class Spring:
    """Spring characteristic of one side as functions of the deflection phi (all SX).

    beta: spring angle; T: torque k beta beta'; sigma = T'; dsigma = T''; ddsigma = T'''.
    margin: the geometry's domain margin (> 0 inside the domain).
    """

    beta: ca.SX
    T: ca.SX
    sigma: ca.SX
    dsigma: ca.SX
    ddsigma: ca.SX
    margin: ca.SX


@dataclass(frozen=True)
class Model:
    """Model (6) with its symbols. p is the parameter vector in `specs` order.

    Per side, the spring values (T, sigma, sigma', sigma'') enter xdot as the symbols z
    (z[0:4] side 1, z[5:9] side 2; z[4], z[9] stand for sigma''' and must not survive), with
    the chain rule d/dt z_k = z_{k+1} dphi in zdot: Lie derivatives (lie()) then stay per side
    instead of differentiating the substituted spring expressions, and expand() substitutes
    the closed forms. springs and tau_J are the substituted expressions, xdot and sigma are in z.
    """

    geometry: Geometry
    specs: tuple[ParamSpec, ...]
    p: ca.SX
    x: ca.SX
    tau: ca.SX
    tau_K: ca.SX
    xdot: ca.SX          # f(x, tau, tau_K)
    phi: tuple[ca.SX, ca.SX]
    springs: tuple[Spring, Spring]
    tau_J: tuple[ca.SX, ca.SX]   # T(phi_1), T(phi_2): the per-side deflection torques
    sigma: ca.SX         # device stiffness 2(sigma(phi1) + sigma(phi2)) > 0, in z
    p_sum: ca.SX         # momentum sum B(dtheta1 + dtheta2) + M dq, eq. (14)
    h: ca.SX             # tau_D + mgd sin q, the known non-input part of dp_sum/dt
    z: ca.SX             # spring symbols, see above
    zdot: ca.SX
    z_value: ca.SX       # what z stands for (the sigma''' slots: 0, checked by expand())

    def param(self, name: str) -> ca.SX:
        return self.p[[s.name for s in self.specs].index(name)]

    def expand(self, expr: ca.SX) -> ca.SX:
        """expr with the spring symbols replaced by their expressions of the state."""
        for side in (4, 9):
            if ca.depends_on(expr, self.z[side]):
                raise ValueError("an output needs sigma''' (a Lie derivative too many)")
        return ca.substitute(expr, self.z, self.z_value)


def beta_derivatives(geometry: Geometry, phi: ca.SX, gp: dict[str, ca.SX]) -> tuple[ca.SX, ...]:
    """beta(phi) and its first four derivatives: the geometry's closed forms if it has them,
    else CasADi differentiation of beta."""
    if geometry.derivatives is not None:
        return tuple(geometry.derivatives(phi, gp))
    out = [geometry.beta(phi, gp)]
    for _ in range(4):
        out.append(ca.jacobian(out[-1], phi))
    return tuple(out)


def spring(geometry: Geometry, phi: ca.SX, gp: dict[str, ca.SX], k: ca.SX) -> Spring:
    """T = k beta beta' and its derivatives sigma, sigma', sigma'' (Leibniz rule on the
    derivatives of beta: T = (k/2) (beta^2)')."""
    b0, b1, b2, b3, b4 = beta_derivatives(geometry, phi, gp)
    T = k * (b0 * b1)
    sigma = k * (b1 * b1 + b0 * b2)
    dsigma = k * (3 * (b1 * b2) + b0 * b3)
    ddsigma = k * (3 * (b2 * b2) + 4 * (b1 * b3) + b0 * b4)
    return Spring(b0, T, sigma, dsigma, ddsigma, geometry.margin(phi, gp))


def build(geometry: Geometry = ACTIVE) -> Model:
    """Build model (6) for `geometry` with symbolic parameters."""
    specs = geometry.params + MODEL_PARAMS
    p = ca.SX.sym("p", len(specs))
    named = {s.name: p[i] for i, s in enumerate(specs)}
    gp = {s.name: named[s.name] for s in geometry.params}
    k1, k2, B, D, M, Dq, mgd = (named[n] for n in ("k1", "k2", "B", "D", "M", "Dq", "mgd"))

    x = ca.SX.sym("x", 6)
    tau = ca.SX.sym("tau", 2)
    tau_K = ca.SX.sym("tau_K")
    th1, th2, q, dth1, dth2, dq = (x[i] for i in range(6))

    phi1, phi2 = th1 - q, th2 - q
    # Springs as functions of a scalar phi and spring constant, then substituted: differentiation
    # stays per side.
    phis, ks = ca.SX.sym("phi"), ca.SX.sym("k")
    sp = spring(geometry, phis, gp, ks)
    fields_ = ("beta", "T", "sigma", "dsigma", "ddsigma", "margin")

    def at(ph: ca.SX, k: ca.SX) -> Spring:
        return Spring(*(ca.substitute(getattr(sp, f), ca.vertcat(phis, ks), ca.vertcat(ph, k)) for f in fields_))

    s1, s2 = at(phi1, k1), at(phi2, k2)
    z1, z2 = ca.SX.sym("z1", 5), ca.SX.sym("z2", 5)  # T, sigma, sigma', sigma'', sigma'''
    tJ1, tJ2 = z1[0], z2[0]
    ddth1 = (tau[0] - D * dth1 - 2 * tJ1) / B
    ddth2 = (tau[1] - D * dth2 - 2 * tJ2) / B
    ddq = (2 * (tJ1 + tJ2) + tau_K - Dq * dq - mgd * ca.sin(q)) / M
    xdot = ca.vertcat(dth1, dth2, dq, ddth1, ddth2, ddq)
    dphi1, dphi2 = dth1 - dq, dth2 - dq
    zdot = ca.vertcat(z1[1:] * dphi1, 0, z2[1:] * dphi2, 0)
    values = lambda s: [s.T, s.sigma, s.dsigma, s.ddsigma, 0]  # noqa: E731
    return Model(
        geometry=geometry,
        specs=specs,
        p=p,
        x=x,
        tau=tau,
        tau_K=tau_K,
        xdot=xdot,
        phi=(phi1, phi2),
        springs=(s1, s2),
        tau_J=(s1.T, s2.T),
        sigma=2 * (z1[1] + z2[1]),
        p_sum=B * (dth1 + dth2) + M * dq,
        h=Dq * dq + D * (dth1 + dth2) + mgd * ca.sin(q),
        z=ca.vertcat(z1, z2),
        zdot=zdot,
        z_value=ca.vertcat(*values(s1), *values(s2)),
    )


def lie(expr: ca.SX, m: Model, tau_K: bool = False) -> ca.SX:
    """Time derivative of expr(x, z) along model (6): d expr/d(x, z) * (f(x, tau, tau_K), zdot).

    With tau_K=False the external torque is set to zero (free motion, as in the control design).
    """
    f = ca.vertcat(m.xdot, m.zdot)
    if not tau_K:
        f = ca.substitute(f, m.tau_K, ca.SX(0))
    return ca.jtimes(expr, ca.vertcat(m.x, m.z), f)
