"""The runtime's math generated from CasADi (vsa2gen/derive.py): the paths (the C4 smoothstep, the
stiffness drop) and the switching step's (13) -> (17) delta, in C through their runtime entry points
(tests/c/rt_kernels.c), both precisions, against independent expectations: the smoothsteps' closed
forms, finite differences of each derivative, their ends and symmetry; the switch against the two
laws' v of derive.py at the full outputs (sigma and dsigma included) and a numpy 2x2 solve."""
from __future__ import annotations

import functools
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from vsa2gen import compiled, derive

TC = Path(__file__).parent / "c"
PRECISIONS = ("f64", "f32")


@functools.cache
def _lib(precision: str):
    base = compiled.vsa2_spec(extra_sources=[TC / "rt_kernels.c"], extra_headers=[TC / "rt_kernels.h"],
                              include_dirs=[TC])
    ffi, lib = compiled.build(compiled.BuildSpec("vsa2rtk", base.headers, base.sources, base.include_dirs,
                                                 base.cflags), precision)
    return ffi, lib, "double" if precision == "f64" else "float"


def _eval(precision: str, name: str, a: float, d: float, u: float, T: float) -> np.ndarray:
    ffi, lib, real = _lib(precision)
    n = 5 if name == "smoothstep" else 3
    v = ffi.new(f"{real}[{n}]")
    getattr(lib, f"rtk_{name}")(a, d, u, T, v)
    return np.array(list(v))


def _closed_form(name: str, a: float, d: float, u: float, T: float) -> np.ndarray:
    """The textbook smoothsteps, factored: S' = 630 (u w)^4 (C4) and 30 (u w)^2 (quintic), w = 1 - u."""
    w, p = 1.0 - u, u * (1.0 - u)
    if name == "smoothstep":
        s = u**5 * (126 - 420 * u + 540 * u**2 - 315 * u**3 + 70 * u**4)
        ds = [630 * p**4, 2520 * p**3 * (w - u), 2520 * p**2 * (3 - 14 * p), 15120 * p * (w - u) * (1 - 7 * p)]
    else:
        s = u**3 * (10 - 15 * u + 6 * u**2)
        ds = [30 * p**2, 60 * p * (w - u)]
    return np.array([a + d * s] + [d * x / T ** (k + 1) for k, x in enumerate(ds)])


def _scale(name: str, d: float, T: float) -> np.ndarray:
    """The size of each output's terms: |d| times the sum of S's coefficients' magnitudes (Horner), the
    largest coefficient of S^(k), over T^k."""
    top = (1471, 630, 2520, 7560, 15120) if name == "smoothstep" else (31, 30, 60)
    return np.array([abs(d) * c / T**k for k, c in enumerate(top)])


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", ["smoothstep", "drop"])
def test_path_kernels_match_the_closed_forms(precision: str, name: str) -> None:
    rng = np.random.default_rng(7)
    eps = float(np.finfo(np.float32 if precision == "f32" else np.float64).eps)
    worst = 0.0
    for _ in range(400):
        a, d = rng.uniform(-3, 3), rng.uniform(-5, 5)
        u, T = rng.uniform(0, 1), 10 ** rng.uniform(-3, 0.5)
        a, d, u, T = (float(np.float32(v)) if precision == "f32" else v for v in (a, d, u, T))
        got, want = _eval(precision, name, a, d, u, T), _closed_form(name, a, d, u, T)
        err = np.abs(got - want) / (_scale(name, d, T) + abs(a) * np.eye(len(got))[0])
        worst = max(worst, float(err.max()))
    # A few dozen roundings per output, each relative to the terms' size.
    assert worst < 64 * eps, worst
    # A wrong coefficient is far outside that (the measure can fail).
    wrong = _closed_form(name, 0.0, 1.0, 0.3, 0.5) * np.r_[1.0, 1.0, 1.0 + 1e-3, np.ones(2)][: (5 if name == "smoothstep" else 3)]
    assert np.max(np.abs(_eval("f64", name, 0.0, 1.0, 0.3, 0.5) - wrong) / _scale(name, 1.0, 0.5)) > 1e4 * 64 * 2.0**-52


@pytest.mark.parametrize("name", ["smoothstep", "drop"])
def test_each_path_derivative_is_the_time_derivative_of_the_one_before(name: str) -> None:
    """Central differences over t = u T (double), independent of any closed form."""
    a, d, T, h = 0.4, -2.5, 0.2, 1e-6
    for u in (0.05, 0.3, 0.5, 0.71, 0.95):
        lo, hi, mid = (_eval("f64", name, a, d, u + s * h / T, T) for s in (-1, 1, 0))
        fd = (hi[:-1] - lo[:-1]) / (2 * h)
        np.testing.assert_allclose(fd, mid[1:], rtol=1e-6, atol=1e-6 * _scale(name, d, T)[1:].max())


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("name", ["smoothstep", "drop"])
def test_paths_start_exactly_and_meet_their_ends(precision: str, name: str) -> None:
    """u = 0: a and zero derivatives exactly; u -> 1: within rounding of a + d and of zero (the
    runtime's rest value from u = 1 on), so the path does not jump there; S(u) + S(1 - u) = 1."""
    eps = float(np.finfo(np.float32 if precision == "f32" else np.float64).eps)
    a, d, T = 1.25, -0.75, 0.125
    v0 = _eval(precision, name, a, d, 0.0, T)
    assert v0[0] == a and not np.any(v0[1:])
    u1 = 1.0 - (2**-20 if precision == "f32" else 2**-40)
    v1 = _eval(precision, name, a, d, u1, T)
    assert abs(v1[0] - (a + d)) <= 8 * eps
    assert np.all(np.abs(v1[1:]) <= (1e-4 if precision == "f32" else 1e-9) * _scale(name, d, T)[1:])
    for u in (0.125, 0.25, 0.375):
        s = _eval(precision, name, 0.0, 1.0, u, T)[0] + _eval(precision, name, 0.0, 1.0, 1.0 - u, T)[0]
        assert abs(s - 1.0) <= 8 * eps


class _Y:
    """derive's Outputs reduced to the outputs vector y (what tracking_v and reaction_v read)."""

    def __init__(self, y: np.ndarray):
        self.y = y


@pytest.mark.parametrize("precision", PRECISIONS)
def test_switch_turns_the_tracking_w_into_the_reaction_w(precision: str) -> None:
    """vsa2_rt_switch's tau = A^-1 (w13 + v17 - v13), the two v of derive.py at the full outputs y,
    sigma and dsigma included (the kernel is built without them: they cancel)."""
    ffi, lib, real = _lib(precision)
    rng = np.random.default_rng(11)
    dt = np.float32 if precision == "f32" else np.float64
    worst = 0.0
    for _ in range(200):
        A = rng.normal(size=4) + np.array([3.0, 0.0, 0.0, 3.0])
        w = rng.normal(size=2) * 100
        kq, ks, kr = rng.uniform(1, 1e3, 4), rng.uniform(1, 1e2, 2), rng.uniform(1, 1e3, 3)
        kR, r = rng.uniform(0, 10), rng.normal() * 5
        qd, sd_track, sd = rng.normal(size=5), rng.uniform(100, 900, 3), rng.uniform(100, 900, 3)
        x = rng.normal(size=6)
        aux = rng.normal(size=6) * 10
        ins = [v.astype(dt).astype(float) for v in (A, w, kq, ks, qd, sd_track, kr, np.array([kR]), x, aux,
                                                     np.array([r]), sd)]
        A, w, kq, ks, qd, sd_track, kr, kR, x, aux, r, sd = ins
        y = np.array([x[2], x[5], aux[4], aux[5], rng.normal() * 300, rng.normal() * 300])
        dv = (np.array(derive.reaction_v(_Y(y), kr, kR[0], ks, r[0], sd)).ravel()
              - np.array(derive.tracking_v(_Y(y), kq, ks, qd, sd_track)).ravel())
        want = np.linalg.solve(A.reshape(2, 2), w + dv)
        tau = ffi.new(f"{real}[2]")
        args = [ffi.new(f"{real}[]", list(v)) for v in (A, w, kq, ks, qd, sd_track, kr)]
        rest = [ffi.new(f"{real}[]", list(v)) for v in (x, aux)]
        rc = lib.rtk_switch(*args, kR[0], *rest, r[0], ffi.new(f"{real}[]", list(sd)), tau)
        assert rc == 0
        scale = np.abs(np.linalg.inv(A.reshape(2, 2))) @ (np.abs(w) + np.abs(dv) + 1e3 * (1 + np.abs(y[:4]).max()))
        worst = max(worst, float(np.max(np.abs(np.array(list(tau)) - want) / scale)))
    assert worst < 64 * float(np.finfo(dt).eps), worst


def test_switch_kernel_does_not_read_sigma() -> None:
    """The kernel's dw has no sigma, dsigma input: their terms of (13) and (17) cancel exactly."""
    f = {k.name: k.function for k in derive.kernels()}["switch"]
    assert f.name_in() == ["kq", "ks", "qd", "sd_track", "kr", "kR", "y", "r", "sd"] and f.size1_in(6) == 4
    ys = ca.SX.sym("y", 6)
    syms = [ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(f.name_in())]
    kq, ks, qd, sd_track, kr, kR, _, r, sd = syms
    full = derive.reaction_v(_Y(ys), kr, kR, ks, r, sd) - derive.tracking_v(_Y(ys), kq, ks, qd, sd_track)
    rng = np.random.default_rng(3)
    vals = [rng.normal(size=f.size1_in(i)) for i in range(len(syms))]
    yv = np.r_[vals[6], rng.normal(size=2) * 100]
    g = ca.Function("g", [*syms[:6], ys, *syms[7:]], [full])
    np.testing.assert_allclose(np.array(g(*vals[:6], yv, *vals[7:])).ravel(), np.array(f(*vals)).ravel(),
                               rtol=1e-12, atol=1e-9)
