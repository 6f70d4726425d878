"""Float and double accuracy of the core kernels (outputs, track, react, spring, reference, phi_max
and the laws' aux) against CasADi's own evaluation in double, at the rounded inputs, over their domain.

`python tests/core_accuracy.py` (a few minutes for both precisions) measures it on a dense random
sweep of each kernel's domain plus an adversarial search (random walks from the worst samples that
keep any step that raises the error), and writes tests/core_accuracy.json; tests/test_core_casadi.py
bounds the error of its own samples, for any seed, by the measured worst case times a stated margin,
and README.md quotes the numbers. Re-run it after a change of a kernel or of the float functions.
The robust kernel has its own measurement, tests/robust_accuracy.py, with the same design.

The error is per output entry, relative to the size of what the entry is built from:
|c - ref| / E with E the first-order running error bound of CasADi's instruction graph divided by
the unit roundoff (Higham, Accuracy and Stability of Numerical Algorithms, 3.3): every instruction's
result |r| is rounded once and the errors of its operands propagate through the instruction's
derivative, e(r) = |dr/da| e(a) + |dr/db| e(b) + |r|, inputs exact. For a sum this is the summed size
of its terms (the robust kernel's measure, one level down the graph); here it is applied over the
whole graph, because the large cancelling terms (Dq dq / M against the spring torques, near phi_max
derivatives of beta growing like (1 - u^2)^(-7/2)) sit inside b and A, not at the top. For the laws'
torques tau = A^-1 w (the runtime's 2x2 solve) E = |A^-1| (E_w + E_A |tau| + |A| |tau| + |w|). A plain
relative error is unbounded where terms cancel (the review's seeds: react.tau at 8.7x a one-seed
measurement); this ratio is bounded by about the unit roundoff times a small factor for any state.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import casadi as ca
import independent_plant as cp
import numpy as np

from vsa2gen import compiled, derive, params

RESULT = Path(__file__).resolve().with_suffix(".json")  # tests/core_accuracy.json, next to its producer
OTHER = params.Params(r_over_l=1.4, k1=250.0, k2=310.0, B=2.0, D=0.3, M=1.5, Dq=4.0, mgd=-30.0)
PRESETS = {"paper": params.PAPER, "other": OTHER}
NAMES = ("outputs.y", "outputs.b", "outputs.A", "track.tau", "react.tau", "laws.aux",
         "spring.s", "reference.qd", "reference.sd", "phi_max")
E_SINGULAR = -3


# ---------------------------------------------------------------- running error of a CasADi graph
def _unary(op: int, a: np.ndarray, r: np.ndarray) -> np.ndarray:
    """|dr/da| of a unary instruction."""
    if op == ca.OP_SQRT:
        return 0.5 / np.abs(r)
    if op == ca.OP_SQ:
        return 2 * np.abs(a)
    if op == ca.OP_TWICE:
        return np.full_like(a, 2.0)
    if op == ca.OP_NEG:
        return np.ones_like(a)
    if op == ca.OP_SIN:
        return np.abs(np.cos(a))
    if op == ca.OP_COS:
        return np.abs(np.sin(a))
    if op == ca.OP_ASIN:
        return 1 / np.sqrt(1 - a * a)
    if op == ca.OP_INV:
        return 1 / (a * a)
    if op == ca.OP_EXP:
        return np.abs(r)
    raise NotImplementedError(f"running error of CasADi op {op}")


_VALUE = {ca.OP_SQRT: np.sqrt, ca.OP_SQ: np.square, ca.OP_TWICE: lambda a: 2 * a, ca.OP_NEG: np.negative,
          ca.OP_SIN: np.sin, ca.OP_COS: np.cos, ca.OP_ASIN: np.arcsin, ca.OP_INV: lambda a: 1 / a, ca.OP_EXP: np.exp}


def evaluate(fn: ca.Function, args: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Values and running error bounds / u of fn's outputs at n samples (args: name -> (n, nnz) or
    (nnz,) shared), in double, vectorised over the samples. Outputs as (n, nnz) in CasADi's nonzero
    order."""
    n = max(np.atleast_2d(a).shape[0] if np.ndim(a) == 2 else 1 for a in args.values())
    ins = [np.broadcast_to(np.asarray(args[name], float).reshape(-1, fn.nnz_in(i)) if np.ndim(args[name]) == 2
                           else np.asarray(args[name], float).reshape(1, -1), (n, fn.nnz_in(i)))
           for i, name in enumerate(fn.name_in())]
    w = [None] * fn.sz_w()
    e = [None] * fn.sz_w()
    vals = [np.zeros((n, fn.nnz_out(i))) for i in range(fn.n_out())]
    errs = [np.zeros((n, fn.nnz_out(i))) for i in range(fn.n_out())]
    zero = np.zeros(n)
    for k in range(fn.n_instructions()):
        op, i, o = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_INPUT:
            w[o[0]], e[o[0]] = ins[i[0]][:, i[1]], zero
        elif op == ca.OP_OUTPUT:
            vals[o[0]][:, o[1]], errs[o[0]][:, o[1]] = w[i[0]], e[i[0]]
        elif op == ca.OP_CONST:
            c = fn.instruction_constant(k)
            w[o[0]], e[o[0]] = np.full(n, c), np.full(n, 0.0 if float(np.float32(c)) == c else abs(c))
        elif op in (ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_DIV):
            a, b, ea, eb = w[i[0]], w[i[1]], e[i[0]], e[i[1]]
            if op == ca.OP_ADD:
                r, g = a + b, ea + eb
            elif op == ca.OP_SUB:
                r, g = a - b, ea + eb
            elif op == ca.OP_MUL:
                r, g = a * b, np.abs(b) * ea + np.abs(a) * eb
            else:
                r = a / b
                g = ea / np.abs(b) + np.abs(r / b) * eb
            w[o[0]], e[o[0]] = r, g + np.abs(r)
        else:
            a = w[i[0]]
            r = _VALUE[op](a)
            # TWICE and NEG are exact; every other instruction rounds its result once.
            own = 0.0 if op in (ca.OP_TWICE, ca.OP_NEG) else np.abs(r)
            w[o[0]], e[o[0]] = r, _unary(op, a, r) * e[i[0]] + own
    return dict(zip(fn.name_out(), vals)), dict(zip(fn.name_out(), errs))


def ratio(got: np.ndarray, want: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Per sample: max over entries of |got - want| / scale (0/0 = 0)."""
    d = np.abs(np.asarray(got, float) - want)
    return np.max(np.where(d == 0, 0.0, d / np.where(scale > 0, scale, 1e-300)), axis=1)


def _mat(v: np.ndarray) -> np.ndarray:
    """(n, 4) -> (n, 2, 2): the kernels' A is a 4-vector, row-major (vsa2.h)."""
    return v.reshape(-1, 2, 2)


def solve_scale(A: np.ndarray, EA: np.ndarray, w: np.ndarray, Ew: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """tau = A^-1 w and its running error bound / u: the errors of w and A, and the solve's own."""
    tau = np.linalg.solve(A, w[..., None])[..., 0]
    Ai = np.abs(np.linalg.inv(A))
    inner = Ew + np.einsum("nij,nj->ni", EA + np.abs(A), np.abs(tau)) + np.abs(w)
    return tau, np.einsum("nij,nj->ni", Ai, inner)


# ---------------------------------------------------------------- the domain
def round_to(a, dtype) -> np.ndarray:
    """a rounded to dtype (float32 or float64), returned as double."""
    return np.asarray(a, dtype=float).astype(dtype).astype(float)


def _poles(rng: np.random.Generator, n: int, count: int, lo: float, hi: float) -> np.ndarray:
    """Hurwitz coefficients (ascending, monic dropped) of random real poles in [-hi, -lo]."""
    out = np.empty((n, count))
    for i in range(n):
        out[i] = np.poly(-rng.uniform(lo, hi, count))[1:][::-1]
    return out


def sample(rng: np.random.Generator, preset: str, n: int) -> dict[str, np.ndarray]:
    """n samples of every kernel's inputs (double). States: tests/independent_plant.operating_states
    (|phi_i| <= 0.95 phi_max, half antagonistic, |q| <= pi, rates N(0, 2)); tracking poles in
    [-40, -1], reaction poles in [-120, -10], kR in [0, 2e5], references near the state; spring at both
    deflections; the reference at its parameter box and t in [-2, 8]; phi_max at R/L in [1.001, 20]."""
    p = PRESETS[preset]
    X = cp.operating_states(rng, p.r_over_l, n)
    sig = cp.Plant.from_values(p.as_tuple()).stiffness(X.T)
    return {
        "X": X,
        "kq": _poles(rng, n, 4, 1.0, 40.0), "ks": _poles(rng, n, 2, 1.0, 40.0),
        "qd": np.column_stack([X[:, 2] + rng.normal(0, 0.2, n), rng.normal(0, 1, (n, 4))]),
        "sd": np.column_stack([sig + rng.normal(0, 50, n), rng.normal(0, 100, (n, 2))]),
        "kr": _poles(rng, n, 3, 10.0, 120.0), "kR": rng.uniform(0.0, 2e5, n),
        "ks_r": _poles(rng, n, 2, 1.0, 40.0), "r": rng.normal(0, 20, n),
        "sd_r": np.column_stack([sig + rng.normal(0, 50, n), rng.normal(0, 100, (n, 2))]),
        "rp": np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(0.5, 8, n),
                               rng.uniform(0, 5, n), rng.uniform(300, 5000, n), rng.uniform(1, 250, n)]),
        "t": rng.uniform(-2, 8, n), "rl": rng.uniform(1.001, 20, n),
    }


def in_domain(preset: str, s: dict[str, np.ndarray]) -> np.ndarray:
    """Per sample: whether a (perturbed) sample lies in sample's domain (normal draws to 5 sigma)."""
    p = PRESETS[preset]
    pm = 0.95 * cp.phi_max(p.r_over_l)
    X = s["X"]
    ph = X[:, :2] - X[:, 2:3]
    sig = cp.Plant.from_values(p.as_tuple()).stiffness(X.T)
    rp = s["rp"]
    ok = (np.all(np.abs(ph) <= pm, axis=1) & (np.abs(X[:, 2]) <= np.pi) & np.all(np.abs(X[:, 3:]) <= 10, axis=1)
          & (np.abs(s["qd"][:, 0] - X[:, 2]) <= 1.0) & np.all(np.abs(s["qd"][:, 1:]) <= 5, axis=1)
          & (np.abs(s["sd"][:, 0] - sig) <= 250) & np.all(np.abs(s["sd"][:, 1:]) <= 500, axis=1)
          & (np.abs(s["sd_r"][:, 0] - sig) <= 250) & np.all(np.abs(s["sd_r"][:, 1:]) <= 500, axis=1)
          & (s["kR"] >= 0) & (s["kR"] <= 2e5) & (np.abs(s["r"]) <= 100)
          & np.all(np.abs(rp[:, :2]) <= 3, axis=1) & (rp[:, 2] >= 0.5) & (rp[:, 2] <= 8) & (rp[:, 3] >= 0)
          & (rp[:, 3] <= 5) & (rp[:, 4] >= 300) & (rp[:, 4] <= 5000) & (rp[:, 5] >= 1) & (rp[:, 5] <= 250)
          & (s["t"] >= -2) & (s["t"] <= 8) & (s["rl"] >= 1.001) & (s["rl"] <= 20))
    return ok


# ---------------------------------------------------------------- the error of each output
def errors(lib: compiled.Library, kern: dict, preset: str, s: dict[str, np.ndarray],
           singular: list | None = None) -> dict[str, np.ndarray]:
    """Per output name, the error measure of each sample (nan where the C law returns SINGULAR),
    the inputs (and parameters) rounded to the library's precision first. `singular`, if given,
    collects (name, rc, row-scaled |det| of the CasADi A, tau, aux) of the laws' samples."""
    dt = lib.dtype
    r = {k: round_to(v, dt) for k, v in s.items()}
    pv = round_to(PRESETS[preset].as_tuple(), dt)
    X, n = r["X"], len(r["X"])
    out = {}
    ref, E = evaluate(kern["outputs"], {"p": pv, "x": X})
    got = [lib.outputs(pv, x) for x in X]
    out["outputs.y"] = ratio([g[0] for g in got], ref["y"], E["y"])
    out["outputs.b"] = ratio([g[1] for g in got], ref["b"], E["b"])
    out["outputs.A"] = ratio([g[2].ravel() for g in got], ref["A"], E["A"])

    def law(name, ref, E, call):
        A, EA = _mat(ref["A"]), _mat(E["A"])
        tau, Et = solve_scale(A, EA, ref["w"], E["w"])
        res = np.full(n, np.nan)
        aux = np.full(n, np.nan)
        for i in range(n):
            rc, (t, a) = call(i)
            if singular is not None:
                sc = A[i] / np.max(np.abs(A[i]), axis=1, keepdims=True)
                singular.append((name, rc, abs(np.linalg.det(sc)), t, a))
            if rc == 0:
                res[i] = ratio(t[None], tau[i:i + 1], Et[i:i + 1])[0]
                # The kernel's sixth aux entry (d3q) is for the runtime's switching step only.
                aux[i] = ratio(a[None], ref["aux"][i:i + 1, :5], E["aux"][i:i + 1, :5])[0]
        out[name] = res
        return aux

    ref, E = evaluate(kern["track"], {"p": pv, "kq": r["kq"], "ks": r["ks"], "x": X, "qd": r["qd"], "sd": r["sd"]})
    aux_t = law("track.tau", ref, E, lambda i: lib.track_aux(pv, r["kq"][i], r["ks"][i], X[i], r["qd"][i], r["sd"][i],
                                                              check=False))
    ref, E = evaluate(kern["react"], {"p": pv, "kr": r["kr"], "kR": r["kR"][:, None], "ks": r["ks_r"], "x": X,
                                      "r": r["r"][:, None], "sd": r["sd_r"]})
    aux_r = law("react.tau", ref, E, lambda i: lib.react_aux(pv, r["kr"][i], r["kR"][i], r["ks_r"][i], X[i], r["r"][i],
                                                              r["sd_r"][i], check=False))
    out["laws.aux"] = np.fmax(aux_t, aux_r)

    phi = np.concatenate([X[:, 0] - X[:, 2], X[:, 1] - X[:, 2]])
    phi = round_to(phi, dt)
    sides = np.repeat([1, 2], n)  # side 1 at phi1, side 2 at phi2: its own spring constant
    k = np.where(sides == 1, pv[1], pv[2])
    ref, E = evaluate(kern["spring"], {"p": pv, "k": k[:, None], "phi": phi[:, None]})
    got = np.array([lib.spring(pv, int(sd), f) for sd, f in zip(sides, phi)])
    out["spring.s"] = np.fmax(*ratio(got, ref["s"], E["s"]).reshape(2, n))

    ref, E = evaluate(kern["reference"], {"rp": r["rp"], "t": r["t"][:, None]})
    got = [lib.reference(r["rp"][i], r["t"][i]) for i in range(n)]
    out["reference.qd"] = ratio([g[0] for g in got], ref["qd"], E["qd"])
    out["reference.sd"] = ratio([g[1] for g in got], ref["sd"], E["sd"])

    pvs = np.tile(pv, (n, 1))
    pvs[:, 0] = r["rl"]
    ref, E = evaluate(kern["phi_max"], {"p": pvs})
    got = np.array([[lib.phi_max(row)] for row in pvs])
    out["phi_max"] = ratio(got, ref["phi_max"], E["phi_max"])
    return out


def _perturb(rng: np.random.Generator, s: dict[str, np.ndarray], scale: float) -> dict[str, np.ndarray]:
    """A random step of relative size `scale` in every input but the gains (poles)."""
    keep = ("kq", "ks", "kr", "ks_r")
    return {k: v if k in keep else v + scale * np.abs(v + 1.0) * rng.standard_normal(v.shape) for k, v in s.items()}


def _take(s: dict[str, np.ndarray], idx) -> dict[str, np.ndarray]:
    return {k: v[idx] for k, v in s.items()}


def measure(precision: str = "f32", n: int = 100_000, walks: int = 20, steps: int = 300, seed: int = 1) -> dict:
    """Worst error per output over n random samples per preset, then over random walks from the
    `walks` worst samples of each output (all walkers of a preset step together)."""
    lib, rng = compiled.load(precision), np.random.default_rng(seed)
    kern = {k.name: k.function for k in derive.kernels()}
    res = {name: {"sweep_worst": 0.0, "worst": 0.0} for name in NAMES}
    singular = 0
    for preset in PRESETS:
        s = sample(rng, preset, n)
        errs = errors(lib, kern, preset, s)
        singular += int(np.sum(np.isnan(errs["track.tau"])) + np.sum(np.isnan(errs["react.tau"])))
        # The walkers: the `walks` worst samples of every output, each walking for its own output.
        own = np.repeat(np.arange(len(NAMES)), walks)
        idx = np.concatenate([np.argsort(-np.nan_to_num(errs[name], nan=-1.0))[:walks] for name in NAMES])
        cur = _take(s, idx)
        ce = np.array([np.nan_to_num(errs[NAMES[j]][i], nan=-1.0) for j, i in zip(own, idx)])
        for _ in range(steps):
            t = _perturb(rng, cur, 1e-3)
            et_all = errors(lib, kern, preset, t)
            et = np.nan_to_num(np.array([et_all[NAMES[j]][i] for i, j in enumerate(own)]), nan=-1.0)
            up = in_domain(preset, t) & (et > ce)
            cur = {k: np.where(up.reshape(-1, *[1] * (v.ndim - 1)), t[k], v) for k, v in cur.items()}
            ce = np.where(up, et, ce)
        for j, name in enumerate(NAMES):
            sw = float(np.nanmax(errs[name]))
            wk = float(np.max(ce[own == j]))
            res[name]["sweep_worst"] = max(res[name]["sweep_worst"], sw)
            res[name]["worst"] = max(res[name]["worst"], sw, wk)
            print(f"{precision} {preset} {name}: sweep {sw:.3g}, walks {wk:.3g}", flush=True)
    return {"precision": precision, "samples_per_preset": n, "presets": list(PRESETS), "walks": walks,
            "walk_steps": steps, "seed": seed, "law_singular": singular, "outputs": res}


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="random samples per preset and precision (default 1e5)")
    ap.add_argument("--out", type=Path, default=RESULT, help="JSON output (default tests/core_accuracy.json)")
    args = ap.parse_args(argv)
    res = {prec: measure(prec, args.n) for prec in ("f64", "f32")}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
