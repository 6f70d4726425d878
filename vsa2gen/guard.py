"""The firmware runtime's deflection guard (c_runtime/rt_safety.c), derived from the motor equation of model.py.

A second-order exponential barrier on h = phi_guard - s phi_i (s = +1: the upper bound of phi_i, -1: the
lower), h'' + 2 w h' + w^2 h >= 0, keeps h >= 0 (critically damped approach). With the motor equation of
model (6), ddtheta_i = (tau_i - D dtheta_i - 2 T(phi_i)) / B, and ddphi_i = ddtheta_i - ddq, the barrier is
affine in tau_i, so it is an interval on tau_i; its bounds, where the barrier is 0, are affine in the
per-step quantities v_i = (ddq, q, dq, dtheta_i, T(phi_i), theta_i) (ddq: the link acceleration the law
follows, T: the law's spring torque) and in phi_guard:

    bound_i = mid_i + s half,   mid_i = sum_j c_j v_ij,   half = B w^2 phi_guard.

`kernels()` gives the two C functions of generated/vsa2_runtime_config.h: `guard_constants`, the
coefficients c_j and half (and 1 / M, the link acceleration per unit contact torque, which the paper law
adds to ddq) from the parameters and the configuration, once at init; `guard_mid`, the centres mid_i from
them per step, static inline (the runtime's step inlines it: no call, no constants redone per step). The
coefficients are the Jacobian of the bound, simplified: a coefficient that is a constant is a literal,
one that is a parameter is read from the parameters, one that is minus an earlier one is subtracted;
the rest are the fields of vsa2_guard (GUARD_FIELDS, with half, inv_m, and inner: the law's half-width
towards the singular line, which its init sets).

`joint_kernel()` gives the arm runtime's guard (vsa2gen/arm/render.py puts it, static inline, into the
arm's .c): the same bounds in a joint's quantities (`joint_guard`), with the law's spring compensation
comp_i = D dtheta_i + 2 T(phi_i) in place of T(phi_i) and the joint's own B.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .derive import Kernel
from .geometry import ACTIVE, Geometry
from .model import Model, build

_FN_OPTS = {"cse": True}
# The per-step quantities of motor i, by name: ddq is aux[4], T(phi_i) aux[2 + i] (the law's aux).
COLUMNS = ("ddq", "q", "dq", "dtheta", "tau_J", "theta")


@dataclass(frozen=True)
class Barrier:
    """The guard's bounds as SX of x, the spring torques T, the link acceleration ddq, the parameters p, the
    bandwidth w and phi_guard: lo[i], hi[i] the interval of tau_i."""

    model: Model
    T: ca.SX
    ddq: ca.SX
    w: ca.SX
    phi_guard: ca.SX
    lo: tuple[ca.SX, ca.SX]
    hi: tuple[ca.SX, ca.SX]

    def columns(self, i: int) -> ca.SX:
        """v_i in COLUMNS order."""
        x = self.model.x
        return ca.vertcat(self.ddq, x[2], x[5], x[3 + i], self.T[i], x[i])


def barrier(geometry: Geometry = ACTIVE) -> Barrier:
    """The bounds on tau_i where h'' + 2 w h' + w^2 h = 0, h = phi_guard -/+ phi_i, from model.xdot."""
    m = build(geometry)
    x = m.x
    T = ca.vertcat(m.z[0], m.z[5])  # the model's spring-torque symbols of its motor equation
    ddq, w, pg = ca.SX.sym("ddq"), ca.SX.sym("w"), ca.SX.sym("phi_guard")
    bounds = {}
    for i in range(2):
        phi, dphi, ddphi = m.phi[i], x[3 + i] - x[5], m.xdot[3 + i] - ddq
        for s in (1, -1):
            h, dh, ddh = pg - s * phi, -s * dphi, -s * ddphi
            b = ddh + 2 * w * dh + w * w * h
            slope = ca.jacobian(b, m.tau[i])
            if ca.depends_on(slope, m.tau):
                raise ValueError("the motor equation is not affine in tau")
            bounds[i, s] = -ca.substitute(b, m.tau[i], ca.SX(0)) / slope
    return Barrier(m, T, ddq, w, pg, (bounds[0, -1], bounds[1, -1]), (bounds[0, 1], bounds[1, 1]))


@dataclass(frozen=True)
class Coefficient:
    """How guard_mid reads the coefficient of a column: a literal, a parameter, a field of vsa2_guard, or
    minus the field of an earlier column (sign -1)."""

    column: str
    expr: ca.SX
    literal: float | None = None
    param: str | None = None
    field: str | None = None
    sign: int = 1


def _values(exprs: list[ca.SX], syms: list[ca.SX], n: int = 4) -> np.ndarray:
    """exprs at the same n random positive points of syms (the parameters, w, phi_guard are positive) on
    every call, one row per point."""
    rng = np.random.default_rng(0)
    f = ca.Function("f", syms, [ca.vertcat(*exprs)])
    return np.array([np.array(f(*(rng.uniform(0.5, 2.0, s.numel()) for s in syms))).ravel() for _ in range(n)])


def coefficients(b: Barrier) -> list[Coefficient]:
    """The coefficients c_j of mid_i (the same for both motors: checked), classified for guard_mid."""
    m = b.model
    syms = [m.p, b.w, b.phi_guard]
    per_motor = []
    for i in range(2):
        v = b.columns(i)
        mid = ca.substitute(b.hi[i], b.phi_guard, ca.SX(0))
        c = [ca.simplify(ca.jacobian(mid, v)[j]) for j in range(v.numel())]
        state = ca.vertcat(m.x, b.ddq, m.z)
        if any(ca.depends_on(e, state) for e in c):
            raise ValueError("the guard's bound is not affine in the per-step quantities")
        rest = ca.substitute(mid, v, ca.SX.zeros(v.numel()))
        if np.any(_values([rest], [*syms, state]) != 0):
            raise ValueError("the guard's bound has a term outside its columns")
        lo_mid = ca.substitute(b.lo[i], b.phi_guard, ca.SX(0))
        if not np.allclose(*(_values([e], [*syms, state]) for e in (lo_mid, mid)), rtol=1e-12, atol=0):
            raise ValueError("the guard's two bounds have different centres")
        per_motor.append(c)
    if not np.allclose(_values(per_motor[0], syms), _values(per_motor[1], syms), rtol=1e-14, atol=0):
        raise ValueError("the guard's coefficients differ between the motors")
    names = [s.name for s in m.specs]
    out: list[Coefficient] = []
    for col, e in zip(COLUMNS, per_motor[0]):
        val = _values([e], syms)[:, 0]
        earlier = [o for o in out if o.field and np.allclose(val, -_values([o.expr], syms)[:, 0], rtol=1e-14)]
        if e.is_constant():
            out.append(Coefficient(col, e, literal=float(e)))
        elif e.is_symbolic() and (hit := [n for k, n in enumerate(names) if ca.is_equal(e, m.p[k])]):
            out.append(Coefficient(col, e, param=hit[0]))
        elif earlier:
            out.append(Coefficient(col, e, field=earlier[0].field, sign=-1))
        else:
            out.append(Coefficient(col, e, field="c_" + col))
    return out


def half_width(b: Barrier) -> ca.SX:
    """hi - mid = mid - lo: B w^2 phi_guard (checked the same both ways, both motors)."""
    hw = [ca.simplify(ca.jacobian(b.hi[i], b.phi_guard) * b.phi_guard) for i in range(2)]
    lw = [ca.simplify(-ca.jacobian(b.lo[i], b.phi_guard) * b.phi_guard) for i in range(2)]
    vals = _values([*hw, *lw], [b.model.p, b.w, b.phi_guard])
    if not np.allclose(vals, vals[:, :1], rtol=1e-14, atol=0):
        raise ValueError("the guard's interval is not symmetric about mid")
    return hw[0]


# What the columns stand for in the C comments (vsa2_guard's).
_COLUMN_TEXT = {"ddq": "ddq", "q": "q", "dq": "dq", "dtheta": "dtheta_i", "tau_J": "T(phi_i)", "theta": "theta_i"}


def _text(b: Barrier, e: ca.SX) -> str:
    """e as CasADi prints it, the parameters by name."""
    names = [s.name for s in b.model.specs]
    return str(ca.substitute(e, b.model.p, ca.vertcat(*(ca.SX.sym(n) for n in names))))


def fields(geometry: Geometry = ACTIVE) -> list[tuple[str, str]]:
    """(name, C comment) of vsa2_guard's fields that guard_constants computes, in struct order (its output
    g's); `inner` follows them (the law's)."""
    b = barrier(geometry)
    out = [(c.field, f"the coefficient of {_COLUMN_TEXT[c.column]} in mid_i: {_text(b, c.expr)}")
           for c in coefficients(b) if c.field and c.sign == 1]
    return out + [("half", f"the half-width of the interval: {_text(b, half_width(b))}"),
                  ("inv_m", f"the link acceleration per unit contact torque, {_text(b, _inv_m(b.model))} "
                            "(the paper law adds r inv_m to ddq)")]


def mid_text(geometry: Geometry = ACTIVE) -> str:
    """mid_i as guard_mid computes it, for the C comments."""
    parts = []
    for c in coefficients(barrier(geometry)):
        k = repr(c.literal).removesuffix(".0") if c.literal is not None else c.param or c.field
        parts.append(("- " if c.sign < 0 else "+ ") + f"{k} {_COLUMN_TEXT[c.column]}")
    return " ".join(parts).removeprefix("+ ")


def _inv_m(m: Model) -> ca.SX:
    """The link acceleration per unit contact torque, d ddq / d tau_K of the model's link equation."""
    return ca.simplify(ca.jacobian(m.xdot[5], m.tau_K))


def kernels(geometry: Geometry = ACTIVE) -> list[Kernel]:
    """guard_constants (p, w, phi_guard -> g, the fields of guard_fields) and guard_mid (g, p, x, aux -> mid)."""
    b = barrier(geometry)
    m = b.model
    cs = coefficients(b)
    fields = [c for c in cs if c.field and c.sign == 1]
    g_out = ca.vertcat(*(c.expr for c in fields), half_width(b), _inv_m(m))
    constants = ca.Function("guard_constants", [m.p, b.w, b.phi_guard], [ca.densify(g_out)],
                            ["p", "w", "phi_guard"], ["g"], _FN_OPTS)
    g = ca.SX.sym("g", g_out.numel())
    slot = {c.field: k for k, c in enumerate(fields)}
    names = [s.name for s in m.specs]
    x, aux = ca.SX.sym("x", 6), ca.SX.sym("aux", 5)
    mids = []
    for i in range(2):
        v = [aux[4], x[2], x[5], x[3 + i], aux[2 + i], x[i]]
        acc = None
        for c, vj in zip(cs, v):
            k = (ca.SX(c.literal) if c.literal is not None else m.p[names.index(c.param)] if c.param
                 else g[slot[c.field]])
            term = k * vj
            acc = term if acc is None else (acc + term if c.sign == 1 else acc - term)
        mids.append(acc)
    mid = ca.Function("guard_mid", [g, m.p, x, aux], [ca.densify(ca.vertcat(*mids))],
                      ["g", "p", "x", "aux"], ["mid"], _FN_OPTS)
    return [
        Kernel("guard_constants", constants,
               "the deflection guard's constants (vsa2gen/guard.py) from the parameters, the bandwidth w and "
               "phi_guard: the coefficients of mid_i that are neither constants nor parameters, the half-width "
               "B w^2 phi_guard of the interval, and 1 / M, the link acceleration per unit contact torque"),
        Kernel("guard_mid", mid,
               "the centres mid_i of the guard's intervals on tau_i (vsa2gen/guard.py), x the state, aux[2 + i] "
               "the spring torque T(phi_i), aux[4] the link acceleration: the barrier h'' + 2 w h' + w^2 h = 0 "
               "on h = phi_guard -/+ phi_i at tau_i = mid_i +/- half"),
    ]


@dataclass(frozen=True)
class JointGuard:
    """The guard's interval for one joint of an arm (the joint's motors have the 1-dof motor equation,
    its link acceleration is the joint's ddq): mid_i = comp_i + B sum_j k_j u_ij over the columns u_i =
    (ddq, phi_i, dphi_i) and half = B w^2 phi_guard; k_j are functions of w only (SX of b.w)."""

    barrier: Barrier
    k: tuple[ca.SX, ca.SX, ca.SX]
    half: ca.SX


def _param(m: Model, name: str) -> ca.SX:
    return m.p[[s.name for s in m.specs].index(name)]


def joint_guard(geometry: Geometry = ACTIVE, b: Barrier | None = None) -> JointGuard:
    """The bounds of barrier() in the arm runtime's per-step quantities of a joint's motor i (ddq, phi_i,
    dphi_i, comp_i = D dtheta_i + 2 T(phi_i): the arm law's spring compensation, which it has): T(phi_i) by the
    motor equation's torque at zero motor acceleration comp_i (solved from model.xdot, not typed), theta_i
    and dtheta_i by phi_i + q and dphi_i + dq. Checked: the bound is comp_i plus B times a combination of
    ddq, phi_i, dphi_i with coefficients of w only (the same for both motors), nothing else. b: the bounds
    to split (default barrier(geometry)), for the tests' bent ones."""
    b = barrier(geometry) if b is None else b
    m = b.model
    x = m.x
    comp, phi, dphi = ca.SX.sym("comp", 2), ca.SX.sym("phi", 2), ca.SX.sym("dphi", 2)
    B = _param(m, "B")
    syms = [m.p, b.w]
    per_motor = []
    for i in range(2):
        acc = m.xdot[3 + i]
        tau0 = -ca.substitute(acc, m.tau[i], ca.SX(0)) / ca.jacobian(acc, m.tau[i])
        dT = ca.jacobian(tau0, b.T[i])
        if ca.depends_on(dT, ca.vertcat(x, b.T)):
            raise ValueError("the motor equation is not affine in the spring torque")
        T_of_comp = b.T[i] + (comp[i] - tau0) / dT
        mid = ca.substitute(b.hi[i], ca.vertcat(b.phi_guard, b.T[i]), ca.vertcat(ca.SX(0), T_of_comp))
        mid = ca.substitute(mid, ca.vertcat(x[i], x[3 + i]), ca.vertcat(phi[i] + x[2], dphi[i] + x[5]))
        u = ca.vertcat(b.ddq, phi[i], dphi[i], comp[i])
        c = [ca.simplify(ca.jacobian(mid, u)[j]) for j in range(4)]
        state = ca.vertcat(x, b.ddq, m.z, phi, dphi, comp)
        others = ca.vertcat(*(m.p[k] for k in range(m.p.numel()) if not ca.is_equal(m.p[k], B)))
        if any(ca.depends_on(e, ca.vertcat(state, others)) for e in c):
            raise ValueError("the joint guard's bound depends on more than B, w and its columns")
        rest = mid - sum(c[j] * u[j] for j in range(4))
        if np.any(np.abs(_values([rest], [*syms, state])) > 1e-9):
            raise ValueError("the joint guard's bound has a term outside its columns")
        if not np.allclose(_values(c[3:], syms), 1.0, rtol=1e-14, atol=0):
            raise ValueError("the joint guard's bound is not comp plus a combination")
        # Each coefficient is B times one of w alone: read k = c / B at B = 1, checked at other B.
        k = [ca.simplify(ca.substitute(e, B, ca.SX(1))) for e in c[:3]]
        if not np.allclose(_values(c[:3], syms), _values([B * e for e in k], syms), rtol=1e-14, atol=0):
            raise ValueError("the joint guard's coefficients are not proportional to B")
        per_motor.append(k)
    if not np.allclose(_values(per_motor[0], syms), _values(per_motor[1], syms), rtol=1e-14, atol=0):
        raise ValueError("the joint guard's coefficients differ between the motors")
    return JointGuard(b, tuple(per_motor[0]), half_width(b))


def joint_kernel(geometry: Geometry = ACTIVE) -> Kernel:
    """guard_joint (B, w, phi_guard, xj, comp, ddq -> lo, hi): the interval of the joint's tau_i, xj the
    joint's state in the model's order (theta_1, theta_2, q, dtheta_1, dtheta_2, dq); static inline in the
    arm's step (vsa2gen/arm/render.py)."""
    jg = joint_guard(geometry)
    b, m = jg.barrier, jg.barrier.model
    B, w, pg = ca.SX.sym("B"), ca.SX.sym("w"), ca.SX.sym("phi_guard")
    xj, comp, ddq = ca.SX.sym("xj", 6), ca.SX.sym("comp", 2), ca.SX.sym("ddq")
    k = [ca.substitute(e, b.w, w) for e in jg.k]
    half = ca.substitute(jg.half, ca.vertcat(_param(m, "B"), b.w, b.phi_guard), ca.vertcat(B, w, pg))
    if ca.depends_on(half, m.p):
        raise ValueError("the guard's half-width depends on more than B, w and phi_guard")
    lo, hi = [], []
    for i in range(2):
        u = (ddq, xj[i] - xj[2], xj[3 + i] - xj[5])
        mid = comp[i] + B * (k[0] * u[0] + k[1] * u[1] + k[2] * u[2])
        lo.append(mid - half)
        hi.append(mid + half)
    f = ca.Function("guard_joint", [B, w, pg, xj, comp, ddq], [ca.vertcat(*lo), ca.vertcat(*hi)],
                    ["B", "w", "phi_guard", "xj", "comp", "ddq"], ["lo", "hi"], _FN_OPTS)
    return Kernel("guard_joint", f,
                  "the interval [lo_i, hi_i] of a joint's tau_i from the deflection guard (vsa2gen/guard.py): the "
                  "barrier h'' + 2 w h' + w^2 h = 0 on h = phi_guard -/+ phi_i at its bounds, xj the joint's "
                  "(theta_1, theta_2, q, dtheta_1, dtheta_2, dq), comp_i = D dtheta_i + 2 T(phi_i), ddq the "
                  "link acceleration")
