"""Float accuracy of the robust kernel (vsa2_robust in float against the CasADi kernel in double
plus the template's band and PD in numpy, at the float-rounded inputs) over the law's domain.

`python tests/robust_accuracy.py` (about 2 min for both precisions) measures it on a dense random sweep of the domain
below plus an adversarial search (random walks from the worst samples that keep any step that raises
the error), and writes tests/robust_accuracy.json; tests/test_robust_law.py bounds the error of its
own samples, for any seed, by the measured worst case times a stated margin, and docs/robust.md quotes
the numbers. Re-run it after a change of the kernel.

The error is per motor, relative to the size of what its torque sums up:
|tau_C,i - tau_ref,i| / S_i with S_i = |comp_i| + B (|a| + |ddphi_i| + k_d (|v| + |dphi_i| + |dtheta_i|)
+ k_p (|q| + |phi_i| + |theta_i|)) (the terms of step 5 of docs/robust.md). Rounding errors scale with
S_i, not with tau_i: the motor torques are sums of terms of thousands of N mm that may nearly cancel,
and a plain relative error is unbounded there (the review's seeds: 3.2e-4 at a torque of a few
hundred N mm, against 1.9e-5 measured on one seed)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from vsa2gen import compiled, derive, gains, params

P = params.PAPER
KM = gains.motor_gains(gains.ROBUST_MOTOR_POLES)
LIM = (0.05, 1.05)
RESULT = Path(__file__).resolve().with_suffix(".json")  # tests/robust_accuracy.json, next to its producer


def sample(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """One state of the domain: |q| <= 1.5, deflections 0.2..1.05 rad on their sides, rates within
    2 rad/s, the reference within 0.1 rad of q (rates, accelerations and jerks within 2), sigma_d
    800..4000 N mm/rad (rates within 500), a joint-torque offset within 20 N mm, the Newton start
    within 0.02 rad of the measured deflections."""
    q = rng.uniform(-1.5, 1.5)
    ph1, ph2 = rng.uniform(0.2, 1.05), -rng.uniform(0.2, 1.05)
    x = np.array([q + ph1, q + ph2, q, *rng.uniform(-2, 2, 3)])
    qd = np.array([q + rng.uniform(-0.1, 0.1), *rng.uniform(-2, 2, 4)])
    sd = np.array([rng.uniform(800, 4000), *rng.uniform(-500, 500, 2)])
    tj = rng.uniform(-20, 20, 3)
    phi0 = np.array([ph1, ph2]) + rng.uniform(-0.02, 0.02, 2)
    return x, qd, sd, tj, phi0


def in_domain(s: tuple[np.ndarray, ...]) -> bool:
    """Whether a (perturbed) state still lies in sample's domain."""
    x, qd, sd, tj, phi0 = s
    ph = x[:2] - x[2]
    return bool(abs(x[2]) <= 1.5 and 0.2 <= ph[0] <= 1.05 and 0.2 <= -ph[1] <= 1.05 and np.all(np.abs(x[3:]) <= 2)
                and abs(qd[0] - x[2]) <= 0.1 and np.all(np.abs(qd[1:]) <= 2) and 800 <= sd[0] <= 4000
                and np.all(np.abs(sd[1:]) <= 500) and np.all(np.abs(tj) <= 20) and np.all(np.abs(phi0 - ph) <= 0.02))


def reference_law(kern, p: params.Params, km, lim, x, qd, sd, tj, phi0, kf=(1.0, 1.0), tau_cmax=0.0, scale=False):
    """numpy twin of vsa2_rt_robust's hand-written part, on the CasADi kernel's outputs."""
    r = kern(p.as_tuple(), x, qd, sd, tj, phi0, kf)
    ph, dph, ddph, comp, J = (np.array(r[i]).ravel() for i in range(5))
    tref = float(r[kern.index_out("tref")])
    Jm = J.reshape(2, 2)
    dv = np.linalg.solve(Jm, [1.0, 0.0])  # the direction that changes tau_J at constant sigma
    c0 = 1.5 * sd[0] * (qd[0] - x[2])  # VSA2_CONTACT_GAIN
    lo, hi = -1e30, 1e30
    for i, (a, b) in enumerate(((lim[0], lim[1]), (-lim[1], -lim[0]))):
        u, v = (a - ph[i]) / dv[i], (b - ph[i]) / dv[i]
        lo, hi = max(lo, min(u, v)), min(hi, max(u, v))
    c = c0
    if tau_cmax > 0:
        c = min(max(c, min(-tau_cmax - tref, 0.0)), max(tau_cmax - tref, 0.0))
    c = 0.5 * (lo + hi) if lo > hi else min(max(c, lo), hi)
    limited = c != c0 or lo > hi
    v, a = (x[5], 0.0) if limited else (qd[1], qd[2])
    phi = ph + c * dv
    tau = comp + p.B * (a + ddph + km[1] * (v + dph - x[3:5]) + km[0] * (x[2] + phi - x[0:2]))
    phi = np.array([min(max(phi[0], lim[0]), lim[1]), min(max(phi[1], -lim[1]), -lim[0])])
    if scale:
        # The size of what the sum adds up, per motor (rounding errors scale with it, not with tau).
        terms = np.abs(comp) + p.B * (abs(a) + np.abs(ddph) + km[1] * (abs(v) + np.abs(dph) + np.abs(x[3:5]))
                                      + km[0] * (abs(x[2]) + np.abs(phi) + np.abs(x[0:2])))
        return tau, phi, limited, terms
    return tau, phi, limited


def error(lib: compiled.Library, kern, s: tuple[np.ndarray, ...]) -> float:
    """The error measure at state s, its inputs (and the parameters) rounded to the library's
    precision first; nan where float and double take different branches of the band (a contact
    torque within rounding of the band's edge: the torques differ by the edge's jump there)."""
    dt = np.float32 if lib.precision == "f32" else np.float64
    ins = [np.asarray(v, float).astype(dt).astype(float) for v in s]
    p = P if lib.precision == "f64" else params.Params(*[float(np.float32(v)) for v in P.as_tuple()])
    tau_c, _, _, lim_c = lib.robust_aux(p, KM, LIM, *ins)
    tau_r, _, lim_r, terms = reference_law(kern, p, KM, LIM, *ins, scale=True)
    return float(np.max(np.abs(tau_c - tau_r) / terms)) if lim_c == lim_r else float("nan")


def measure(precision: str = "f32", n: int = 100_000, walks: int = 50, steps: int = 400, seed: int = 1) -> dict:
    """Worst error over n random states, then over random walks from the `walks` worst ones."""
    lib, rng = compiled.load(precision), np.random.default_rng(seed)
    kern = {k.name: k.function for k in derive.kernels()}["robust"]
    found = []
    for _ in range(n):
        s = sample(rng)
        found.append((error(lib, kern, s), s))
    branch = sum(e != e for e, _ in found)  # nan: the band's branch differs
    found = sorted((f for f in found if f[0] == f[0]), key=lambda f: -f[0])
    sweep = found[0][0]
    worst = sweep
    for e, s in found[:walks]:
        scale = 1e-3
        for _ in range(steps):
            t = tuple(v + scale * np.abs(v + 1.0) * rng.standard_normal(v.shape) for v in s)
            if not in_domain(t):
                continue
            et = error(lib, kern, t)
            if et > e:
                e, s = et, t
        worst = max(worst, e)
    return {"precision": precision, "samples": n, "walks": walks, "walk_steps": steps, "seed": seed,
            "branch_differs": branch, "sweep_worst": sweep, "worst": worst}


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="random states per precision (default 1e5)")
    ap.add_argument("--out", type=Path, default=RESULT, help="JSON output (default tests/robust_accuracy.json)")
    args = ap.parse_args(argv)
    res = {prec: measure(prec, args.n) for prec in ("f64", "f32")}
    print(json.dumps(res, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
