"""The benchmark problem: parameters, gains, observer settings and a set of realistic states.

Cases come from the operating region of the paper's motion (eq. 18 with the errata of
docs/errata.md) as a tracking controller sees it: at times t spread over the 5 s rest-to-rest
motion, the device is preloaded antagonistically to the desired stiffness (symmetric preload p
with 4 sigma(p) = sigma_d, phi1 = p + delta > 0 > phi2 = -p + delta), the common offset delta
carries the link torque the motion needs (2(T(phi1) + T(phi2)) = Dq dq + mgd sin q + M ddq_d),
and the deflection rates give the reference's d3q_d and dsigma_d (model (6), solved per case).
On top come small tracking errors (0.005 rad, 0.01 rad/s) and sensor noise (1e-4 rad,
1e-3 rad/s). Each case carries the reference qd, sd at its time. Cases are independent
states, not consecutive samples, so the residual r is the observer's arithmetic on them, not
a collision estimate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import gains
from ..params import PAPER, Params

CASE_LEN = 14  # x[6], qd[5], sd[3]; bench/bench.h BENCH_CASE_LEN


@dataclass(frozen=True)
class BenchConfig:
    """What `vsa2gen bench` measures and how often.

    params: model parameters (paper preset); poles_q/poles_s: closed-loop poles of the position
    (4) and stiffness (2) chains of (13) [1/s]; kI: observer gain [1/s]; dt: sample period [s]
    (10 kHz); reference: (q_init [rad], q_amp [rad], a [1/s], t_mid [s], sigma_init, sigma_drop
    [torque/rad]); n_cases: host case set; n_cases_arm: cases on Cortex-M (evenly spaced subset);
    rounds: timing rounds; target_us: minimum duration of one timing measurement [us];
    generate_repeats: fresh-process runs of each generator; seed: of the case perturbations;
    callgrind_passes: passes over the cases under callgrind; variants: ids to run (None: all,
    see variants.all_variants).
    """

    params: Params = PAPER
    poles_q: tuple[float, ...] = gains.FIRMWARE_TRACKING.q
    poles_s: tuple[float, ...] = gains.FIRMWARE_TRACKING.s
    kI: float = 1000.0
    dt: float = 1e-4
    reference: tuple[float, ...] = (0.0, math.pi / 2, 4.0, 2.5, 2000.0, 1000.0)
    n_cases: int = 256
    n_cases_arm: int = 16
    rounds: int = 21
    target_us: float = 10000.0
    generate_repeats: int = 3
    seed: int = 20091011
    callgrind_passes: int = 1
    variants: tuple[str, ...] | None = field(default=None)

    def __post_init__(self) -> None:
        for name, lo in (("n_cases", 1), ("n_cases_arm", 1), ("rounds", 1), ("generate_repeats", 1),
                         ("callgrind_passes", 1)):
            if int(getattr(self, name)) < lo:
                raise ValueError(f"{name}={getattr(self, name)!r} is invalid: must be >= {lo}")
        if not self.n_cases_arm <= self.n_cases:
            raise ValueError(f"n_cases_arm={self.n_cases_arm} is invalid: must be <= n_cases={self.n_cases}")
        if not (self.kI > 0 and self.dt > 0 and self.target_us > 0):
            raise ValueError("kI, dt and target_us must be > 0")
        _ = self.kq, self.ks  # the gains check the poles (ValueError naming poles_q or poles_s)

    @property
    def kq(self) -> tuple[float, ...]:
        """(k_q0, ..., k_q3): s^4 + k_q3 s^3 + ... + k_q0 has the roots poles_q."""
        return gains.hurwitz_coefficients(self.poles_q, "poles_q", 4)

    @property
    def ks(self) -> tuple[float, ...]:
        """(k_s0, k_s1): s^2 + k_s1 s + k_s0 has the roots poles_s."""
        return gains.hurwitz_coefficients(self.poles_s, "poles_s", 2)


@dataclass(frozen=True)
class Problem:
    """The numbers the harness runs on: cases is (n, CASE_LEN) in double."""

    config: BenchConfig
    cases: np.ndarray

    def subset(self, n: int) -> "Problem":
        """n cases evenly spaced through the set (the motion's whole time span)."""
        idx = np.linspace(0, len(self.cases) - 1, n).round().astype(int)
        return Problem(self.config, self.cases[idx])


def _preload(lib, p: Params, sigma_device: float) -> float:
    """Symmetric preload p > 0 with device stiffness 2 (sigma_1(p) + sigma_2(-p)) = sigma_device (bisection)."""
    lo, hi = 1e-6, 0.97 * p.phi_max

    def stiffness(a: float) -> float:
        return 2 * (lib.spring(p, 1, a)[2] + lib.spring(p, 2, -a)[2])

    if not stiffness(lo) < sigma_device < stiffness(hi):
        raise ValueError(f"sigma_d={sigma_device:g} is not reachable by a symmetric preload")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stiffness(mid) < sigma_device else (lo, mid)
    return 0.5 * (lo + hi)


def _offset(lib, p: Params, pre: float, torque: float) -> float:
    """delta with 2(T_1(pre + delta) + T_2(-pre + delta)) = torque (Newton; the map is increasing)."""
    delta = 0.0
    for _ in range(20):
        s1, s2 = lib.spring(p, 1, pre + delta), lib.spring(p, 2, -pre + delta)
        delta -= (2 * (s1[1] + s2[1]) - torque) / (2 * (s1[2] + s2[2]))
    return delta


def make_problem(config: BenchConfig) -> Problem:
    """Builds the case set; every case is checked to be a regular point of vsa2gen's law."""
    from .. import compiled

    lib = compiled.load("f64")
    p = config.params
    rng = np.random.default_rng(config.seed)
    times = np.sort(rng.uniform(0.0, 5.0, config.n_cases))
    rows = []
    for t in times:
        qd, sd = lib.reference(config.reference, float(t))
        pre = _preload(lib, p, float(sd[0]))
        q = qd[0] + rng.normal(0.0, 0.005)
        dq = qd[1] + rng.normal(0.0, 0.01)
        delta = _offset(lib, p, pre, p.Dq * dq + p.mgd * math.sin(q) + p.M * qd[2])
        phi = np.array([pre + delta, -pre + delta])
        s = [lib.spring(p, side, ph) for side, ph in ((1, phi[0]), (2, phi[1]))]
        # d/dt of the link torque and of the device stiffness along the reference, model (6).
        rates = np.linalg.solve(2 * np.array([[s[0][2], s[1][2]], [s[0][3], s[1][3]]]),
                                [p.M * qd[3] + p.Dq * qd[2] + p.mgd * math.cos(q) * dq, sd[1]])
        th = q + phi + rng.normal(0.0, 1e-4, 2)
        dth = dq + rates + rng.normal(0.0, 1e-3, 2)
        x = np.array([th[0], th[1], q, dth[0], dth[1], dq])
        lib.track(p, config.kq, config.ks, x, qd, sd)  # raises on a singular or out-of-domain case
        rows.append(np.concatenate([x, qd, sd]))
    return Problem(config, np.array(rows))


def _c_array(values: Sequence[float]) -> str:
    items = [repr(float(v)) for v in values]
    lines = [", ".join(items[i:i + 4]) for i in range(0, len(items), 4)]
    return "{\n    " + ",\n    ".join(lines) + "\n}"


def write_cases_c(problem: Problem, path: Path) -> Path:
    """The case set as C (bench_problem_data of bench/bench.h); literals round-trip exactly."""
    c = problem.config
    text = (
        "/* Written by vsa2gen/bench/problem.py: the benchmark's case set. Do not edit. */\n"
        '#include "bench.h"\n\n'
        f"static const double bench_cases[{problem.cases.size}] = {_c_array(problem.cases.ravel())};\n\n"
        "const bench_problem bench_problem_data = {\n"
        f"    {_c_array(c.params.as_tuple())},\n"
        f"    {_c_array(c.kq)},\n"
        f"    {_c_array(c.ks)},\n"
        f"    {c.kI!r}, {c.dt!r}, {len(problem.cases)}, bench_cases,\n"
        "};\n"
    )
    path.write_text(text)
    return path
