"""Generated C against CasADi's own numeric evaluation of the same Functions (derive.kernels()).

Every public function is called at thousands of states across the operating region
(|phi_i| <= 0.95 phi_max, antagonistic and arbitrary signs, random q and velocities, random
gains and references). Errors are normwise per output array: ||c - ref|| / ||ref||.

Double: within 1e-12. Float: the reference is CasADi in double at the float-rounded inputs
(params and state rounded to float first), so the number measured is the arithmetic error of
the float build, not the quantisation of its inputs. The bounds below are 4x the maximum
measured on these fixed samples (gcc 12, glibc 2.36, x86-64); the margin covers a different
libm or compiler. The errors are dominated by the conditioning of the model, not by the code:
with the paper's Dq/M = 1000 1/s, ddq and d3q are small differences of large terms
(Dq dq / M vs. the spring torques), and near phi_max the derivatives of beta grow like
(1 - u^2)^(-7/2) with u = (R/L) sin(phi/2).

For the laws, tau from C is compared with numpy.linalg.solve(A, w) of the CasADi kernel's A
and w. The forward error of any 2x2 solve grows with the condition number of A, so the double
bound is 1e-12 * max(1, cond(A) / 100); the singular-test decision (row-scaled |det| < 1e-4,
vsa2.h) is recomputed in numpy and must agree.
"""
from __future__ import annotations

import numpy as np
import pytest

import independent_plant as cp
from vsa2gen import params

N_STATES = 4000
DOUBLE_TOL = 1e-12

# Max normwise relative float errors measured on the samples of this file; bound = 4x these.
FLOAT_MEASURED = {
    "outputs.y": 1.23e-4, "outputs.b": 4.23e-4, "outputs.A": 6.41e-6,
    "track.tau": 2.41e-4, "react.tau": 1.91e-4, "laws.aux": 6.43e-6,
    "spring.s": 7.53e-6, "reference.qd": 1.30e-7, "reference.sd": 3.29e-7, "phi_max": 4.52e-7,
}
MARGIN = 4.0

OTHER = params.Params(r_over_l=1.4, k1=250.0, k2=310.0, B=2.0, D=0.3, M=1.5, Dq=4.0, mgd=-30.0)


def _round(a: np.ndarray, dtype) -> np.ndarray:
    return np.asarray(a, dtype=float).astype(dtype).astype(float)


def _normwise(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Row-wise ||got - want|| / ||want|| (rows are samples)."""
    got, want = np.atleast_2d(got), np.atleast_2d(want)
    return np.linalg.norm(got - want, axis=1) / np.linalg.norm(want, axis=1)


def _check(name: str, err: np.ndarray, lib, record_property) -> None:
    worst = float(np.max(err))
    record_property(f"{lib.precision}:{name}", worst)
    print(f"\n{lib.precision} {name}: max relative error {worst:.3g} over {err.size} samples")
    if lib.precision == "f64":
        assert worst <= DOUBLE_TOL, name
    else:
        assert worst <= MARGIN * FLOAT_MEASURED[name], (name, worst)


def _casadi(fn, n: int, **args) -> dict[str, np.ndarray]:
    """Evaluate a kernel on n samples with Function.map. Each argument is an (n, size) array
    (one row per sample) or a 1-d array shared by all samples. Returns outputs by name, (n, size)."""
    cols = {k: np.tile(np.asarray(a, float).reshape(-1, 1), (1, n)) if np.ndim(a) == 1 else np.asarray(a, float).T
            for k, a in args.items()}
    return {k: np.array(v).T for k, v in fn.map(n)(**cols).items()}


def _poles(rng: np.random.Generator, n: int, count: int, lo: float, hi: float) -> np.ndarray:
    """Hurwitz coefficients (ascending, monic dropped) of random real poles in [-hi, -lo]."""
    out = np.empty((n, count))
    for i in range(n):
        out[i] = np.poly(-rng.uniform(lo, hi, count))[1:][::-1]
    return out


@pytest.fixture(scope="module", params=["paper", "other"])
def case(request):
    p = params.PAPER if request.param == "paper" else OTHER
    rng = np.random.default_rng(20090101 if request.param == "paper" else 777)
    return p, cp.operating_states(rng, p.r_over_l, N_STATES), rng


def test_outputs(lib, case, kernels, record_property) -> None:
    p, X, _ = case
    pv, Xr = _round(p.as_tuple(), lib.dtype), _round(X, lib.dtype)
    ref = _casadi(kernels["outputs"], len(X), p=pv, x=Xr)
    Y, Bv, A = ref["y"], ref["b"], ref["A"]
    got = [lib.outputs(pv, x) for x in Xr]
    _check("outputs.y", _normwise(np.array([g[0] for g in got]), Y), lib, record_property)
    _check("outputs.b", _normwise(np.array([g[1] for g in got]), Bv), lib, record_property)
    _check("outputs.A", _normwise(np.array([g[2].ravel() for g in got]), A), lib, record_property)


def _law_check(name: str, lib, A: np.ndarray, w: np.ndarray, call, record_property) -> None:
    """C tau (via call(i) -> (rc, tau)) against numpy.linalg.solve of the CasADi A, w."""
    A2 = A.reshape(-1, 2, 2)
    scaled = A2 / np.max(np.abs(A2), axis=2, keepdims=True)
    det = np.abs(np.linalg.det(scaled))
    cond = np.linalg.cond(A2)
    eps = float(np.finfo(lib.dtype).eps)
    tol = 1e-3 if lib.precision == "f32" else 1e-4  # VSA2_SINGULAR_TOL (vsa2.h: stricter in float)
    errs, n_ok = [], 0
    for i in range(len(A2)):
        rc, tau = call(i)
        # Decisions within a relative hair of the threshold may go either way in rounding.
        if abs(det[i] - tol) > tol * 1e3 * eps:
            assert rc == (-3 if det[i] < tol else 0), (i, rc, det[i])
        if rc == 0:
            n_ok += 1
            want = np.linalg.solve(A2[i], w[i])
            errs.append(_normwise(tau, want)[0] / max(1.0, cond[i] / 100.0))
        else:
            assert rc == -3 and not np.any(tau)
    assert n_ok >= 0.95 * len(A2)
    _check(name, np.array(errs), lib, record_property)


def test_track(lib, case, kernels, record_property) -> None:
    p, X, rng = case
    n = len(X)
    pv, Xr = _round(p.as_tuple(), lib.dtype), _round(X, lib.dtype)
    kq = _round(_poles(rng, n, 4, 1.0, 40.0), lib.dtype)
    ks = _round(_poles(rng, n, 2, 1.0, 40.0), lib.dtype)
    sig = cp.Plant.from_values(pv).stiffness(Xr.T)
    qd = _round(np.column_stack([Xr[:, 2] + rng.normal(0, 0.2, n), rng.normal(0, 1, (n, 4))]), lib.dtype)
    sd = _round(np.column_stack([sig + rng.normal(0, 50, n), rng.normal(0, 100, (n, 2))]), lib.dtype)
    ref = _casadi(kernels["track"], n, p=pv, kq=kq, ks=ks, x=Xr, qd=qd, sd=sd)
    A, w = ref["A"], ref["w"]
    _law_check("track.tau", lib, A, w,
               lambda i: lib.track(pv, kq[i], ks[i], Xr[i], qd[i], sd[i], check=False), record_property)


def test_react(lib, case, kernels, record_property) -> None:
    p, X, rng = case
    n = len(X)
    pv, Xr = _round(p.as_tuple(), lib.dtype), _round(X, lib.dtype)
    kr = _round(_poles(rng, n, 3, 10.0, 120.0), lib.dtype)
    kR = _round(rng.uniform(0.0, 2e5, n), lib.dtype)
    ks = _round(_poles(rng, n, 2, 1.0, 40.0), lib.dtype)
    r = _round(rng.normal(0, 20, n), lib.dtype)
    sig = cp.Plant.from_values(pv).stiffness(Xr.T)
    sd = _round(np.column_stack([sig + rng.normal(0, 50, n), rng.normal(0, 100, (n, 2))]), lib.dtype)
    ref = _casadi(kernels["react"], n, p=pv, kr=kr, kR=kR[:, None], ks=ks, x=Xr, r=r[:, None], sd=sd)
    A, w = ref["A"], ref["w"]
    _law_check("react.tau", lib, A, w,
               lambda i: lib.react(pv, kr[i], kR[i], ks[i], Xr[i], r[i], sd[i], check=False), record_property)


def test_spring(lib, case, kernels, record_property) -> None:
    p, X, _ = case
    pv = _round(p.as_tuple(), lib.dtype)
    phi = _round(np.concatenate([X[:, 0] - X[:, 2], X[:, 1] - X[:, 2]]), lib.dtype)
    sides = np.repeat([1, 2], len(X))  # side 1 at phi1, side 2 at phi2: its own spring constant
    ks = np.where(sides == 1, pv[1], pv[2])
    S = _casadi(kernels["spring"], len(phi), p=pv, k=ks[:, None], phi=phi[:, None])["s"]
    got = np.array([lib.spring(pv, int(s), f) for s, f in zip(sides, phi)])
    _check("spring.s", _normwise(got, S), lib, record_property)


def test_reference(lib, kernels, rng, record_property) -> None:
    """Each derivative relative to its natural size: (|q_init| + |q_amp|, |q_amp| a^k) for q_d
    and (sigma_init + sigma_drop, sigma_drop a^k) for sigma_d. Plain relative error is not
    meaningful here: q_d passes through 0 when q_init = -q_amp, and past t_mid + 17/a the float
    s rounds to 1, so the derivatives there (true size < q_amp a^k 1e-7) come out as 0."""
    n = 3000
    rp = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(0.5, 8, n),
                          rng.uniform(0, 5, n), rng.uniform(300, 5000, n), rng.uniform(1, 250, n)])
    t = rng.uniform(-2, 8, n)
    rp, t = _round(rp, lib.dtype), _round(t, lib.dtype)
    ref = _casadi(kernels["reference"], n, rp=rp, t=t[:, None])
    got = [lib.reference(rp[i], t[i]) for i in range(n)]
    a_pow = rp[:, 2:3] ** np.arange(5)
    for name, k, scale in (
            ("reference.qd", 0, np.column_stack([np.abs(rp[:, 0]) + np.abs(rp[:, 1]),
                                                 np.abs(rp[:, 1:2]) * a_pow[:, 1:]])),
            ("reference.sd", 1, np.column_stack([rp[:, 4] + rp[:, 5], rp[:, 5:6] * a_pow[:, 1:3]]))):
        err = np.abs(np.array([g[k] for g in got]) - ref["qd" if k == 0 else "sd"]) / scale
        _check(name, np.max(err, axis=1), lib, record_property)


def test_phi_max(lib, kernels, rng, record_property) -> None:
    rl = _round(np.concatenate([[1.75, 1.0001, 1e6], rng.uniform(1.001, 20, 500)]), lib.dtype)
    pv = np.tile(_round(params.PAPER.as_tuple(), lib.dtype), (rl.size, 1))
    pv[:, 0] = rl
    want = _casadi(kernels["phi_max"], rl.size, p=pv)["phi_max"]
    got = np.array([lib.phi_max(row) for row in pv])
    _check("phi_max", _normwise(got[:, None], want), lib, record_property)


def test_laws_aux(lib, case, kernels, record_property) -> None:
    """vsa2_track_aux/vsa2_react_aux: same tau as the plain laws, aux = CasADi's aux output."""
    p, X, rng = case
    n = 500
    pv, Xr = _round(p.as_tuple(), lib.dtype), _round(X[:n], lib.dtype)
    kq, ks, kr = (0.5, 2.0, 3.0, 4.0), (30.0, 11.0), (40.0, 500.0, 2000.0)
    sig = cp.Plant.from_values(pv).stiffness(Xr.T)
    qd = _round(np.column_stack([Xr[:, 2] + 0.1, rng.normal(0, 1, (n, 4))]), lib.dtype)
    sd = _round(np.column_stack([sig + 20.0, rng.normal(0, 100, (n, 2))]), lib.dtype)
    ref = _casadi(kernels["track"], n, p=pv, kq=np.array(kq), ks=np.array(ks), x=Xr, qd=qd, sd=sd)
    errs = []
    for i in range(n):
        rc, tau = lib.track(pv, kq, ks, Xr[i], qd[i], sd[i], check=False)
        rc_aux, (tau_aux, aux) = lib.track_aux(pv, kq, ks, Xr[i], qd[i], sd[i], check=False)
        rc_r, tau_r = lib.react(pv, kr, 1e3, ks, Xr[i], 0.5, sd[i], check=False)
        rc_raux, (tau_raux, aux_r) = lib.react_aux(pv, kr, 1e3, ks, Xr[i], 0.5, sd[i], check=False)
        assert (rc, rc_r) == (rc_aux, rc_raux) and np.array_equal(tau, tau_aux) and np.array_equal(tau_r, tau_raux)
        assert np.array_equal(aux, aux_r)
        if rc == 0:
            # The kernel's sixth aux entry (d3q) is for the runtime's switching step only.
            errs.append(_normwise(aux, ref["aux"][i][:5])[0])
        else:
            assert not np.any(aux)
    _check("laws.aux", np.array(errs), lib, record_property)
