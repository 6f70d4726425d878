"""The online reference generator c_runtime/vsa2_plan.{h,c} through cffi, both precisions.

Expectations are independent of the planner: the jerk-limited (3rd-order) time-optimal
rest-to-rest duration in closed form (every case: v_max and a_max reached or not), the
4th-order duration with every limit reached in closed form, the limits themselves at every step,
the largest change one dt allows, exact equality with the goal. The command schedules and the
per-step evaluation run in C (tests/c/plan_drive.c) so that sweeps over thousands of random
sequences and 10^7 float steps stay fast; the draws are seeded, the bounds hold for any seed.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import compiled
from vsa2gen.paths import c_runtime_dir

RT = c_runtime_dir()
TC = Path(__file__).parent / "c"
OK, E_NONFINITE, E_RANGE = 0, -1, -2
NEVER = 2**64 - 1
# Measured bound of the nested construction (docs/runtime.md, "Commands"): rest to rest it takes
# at most T3 + 27/16 j_max/s_max, T3 the 3rd-order optimum; so 1.25 T3 whenever T3 >= 6.75 j/s.
EXTRA = 27.0 / 16.0
LIMITS = dict(v_max=2.0, a_max=10.0, j_max=200.0, s_max=2e4, sigma_rate_max=1e4, sigma_acc_max=1e5,
              q_range=(-2.0, 2.0), sigma_range=(300.0, 12000.0), t_watchdog=0.0, dt=1e-3)


def _build(precision: str):
    base = compiled.vsa2_spec(extra_sources=[RT / "vsa2_plan.c", TC / "plan_drive.c"],
                              extra_headers=[RT / "vsa2_plan.h", TC / "plan_drive.h"], include_dirs=[RT, TC])
    spec = compiled.BuildSpec("vsa2plan", base.headers, base.sources, base.include_dirs, base.cflags)
    return compiled.build(spec, precision)


class Gen:
    """One vsa2_plan and its limits; run() gives the references of a command schedule."""

    def __init__(self, lib: tuple, precision: str, q0: float = 0.0, sigma0: float = 3000.0, **changes: float):
        self.ffi, self.lib = lib
        self.precision = precision
        self.real = "double" if precision == "f64" else "float"
        self.np = np.float64 if precision == "f64" else np.float32
        self.eps = float(np.finfo(self.np).eps)
        lim = dict(LIMITS, **changes)
        self.lim = lim
        self.p = self.ffi.new("vsa2_plan *")
        self.c = self.ffi.new("vsa2_plan_limits *")
        for name in ("v_max", "a_max", "j_max", "s_max", "sigma_rate_max", "sigma_acc_max", "t_watchdog", "dt"):
            setattr(self.c, name, lim[name])
        self.c.q_range[0], self.c.q_range[1] = lim["q_range"]
        self.c.sigma_range[0], self.c.sigma_range[1] = lim["sigma_range"]
        self.rc = self.lib.vsa2_plan_init(self.p, self.c, 0, q0, sigma0)
        self._last = self.ffi.new(f"{self.real}[8]")

    @property
    def qlim(self) -> np.ndarray:
        """v_max, a_max, j_max, s_max in the working precision."""
        return np.array([self.lim[n] for n in ("v_max", "a_max", "j_max", "s_max")], dtype=self.np).astype(float)

    @property
    def slim(self) -> np.ndarray:
        return np.array([self.lim["sigma_rate_max"], self.lim["sigma_acc_max"]], dtype=self.np).astype(float)

    def duration(self) -> float:
        """Length of the position plan [s] (its end, m[n] dt - o[n])."""
        return self.p.m[self.p.n] * self.lim["dt"] - float(self.p.o[self.p.n])

    def sigma_duration(self) -> float:
        return self.p.ms[self.p.ns] * self.lim["dt"] - float(self.p.os[self.p.ns])

    def command(self, k: int, q: float, dq: float = 0.0, sigma: float = 3000.0) -> int:
        return int(self.lib.vsa2_plan_command(self.p, k, q, dq, sigma))

    def run(self, k0: int, n: int, cmds=(), keep: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Steps k0 .. k0+n-1 with cmds = [(k, q, dq, sigma), ...] (sorted by k); returns the
        references (n, 8) as float (or the last step's only, keep=False) and the commands' codes."""
        cmds = sorted(cmds, key=lambda c: c[0])
        m = len(cmds)
        ck = self.ffi.new("uint64_t[]", [int(c[0]) for c in cmds] or [0])
        cq, cdq, cs = (self.ffi.new("double[]", [float(c[i]) for c in cmds] or [0.0]) for i in (1, 2, 3))
        rc = self.ffi.new("int[]", max(m, 1))
        out = np.zeros((n, 8) if keep else (1, 8), dtype=self.np)
        optr = self.ffi.cast(f"{self.real} *", out.ctypes.data) if keep else self.ffi.NULL
        self.lib.plan_drive(self.p, k0, n, m, ck, cq, cdq, cs, rc, optr, self._last)
        ref = out.astype(float) if keep else np.array(list(self._last), dtype=float)[None, :]
        return ref, np.array([rc[i] for i in range(m)], dtype=int)


@pytest.fixture(scope="module", params=["f64", "f32"])
def lib(request):
    return request.param, _build(request.param)


def gen(lib, **kw) -> Gen:
    precision, built = lib
    g = Gen(built, precision, **kw)
    assert g.rc == OK
    return g


def t3_optimal(h: float, v: float, a: float, j: float) -> float:
    """Time-optimal rest-to-rest duration over distance h > 0 under |dq| <= v, |ddq| <= a,
    |d3q| <= j (the double-S profile; Biagiotti & Melchiorri, Trajectory Planning, 3.4)."""
    ta = a / j + v / a if v * j >= a * a else 2.0 * math.sqrt(v / j)  # time to reach v from rest
    if h >= v * ta:  # v reached: cruise
        return h / v + ta
    if h >= 2.0 * a**3 / j**2:  # a reached, v not: peak velocity vp with h = vp (a/j + vp/a)
        vp = 0.5 * a * (-a / j + math.sqrt((a / j) ** 2 + 4.0 * h / a))
        return 2.0 * (a / j + vp / a)
    return 4.0 * (h / (2.0 * j)) ** (1.0 / 3.0)  # jerk pulses only


def check_limits(g: Gen, ref: np.ndarray) -> np.ndarray:
    """Largest |d^i q_d| / limit (i = 1..4) and |dsigma|, |ddsigma| / limit over the run."""
    r = np.r_[np.abs(ref[:, 1:5]).max(0) / g.qlim, np.abs(ref[:, 6:8]).max(0) / g.slim]
    assert np.all(r <= 1.0 + 1e-9), r
    return r


def check_jumps(g: Gen, ref: np.ndarray) -> None:
    """No change from one step to the next beyond what the limits allow in one dt (plus the
    rounding of the values themselves: a few ulps of their magnitude)."""
    dt = g.lim["dt"]
    cols = [0, 1, 2, 3, 5, 6]
    bound = np.r_[g.qlim, g.slim] * dt
    d = np.abs(np.diff(ref[:, cols], axis=0)).max(0)
    slack = 4.0 * g.eps * np.abs(ref[:, cols]).max(0)
    assert np.all(d <= bound * (1 + 1e-9) + slack), (d, bound, slack)


# ---- rest to rest


def test_all_limits_reached_takes_the_closed_form_time(lib) -> None:
    g = gen(lib)
    assert g.command(0, 1.0) == OK
    V, A, J, S = 2.0, 10.0, 200.0, 2e4
    T = 1.0 / V + V / A + A / J + J / S  # 0.76 s: each level adds its ratio
    assert g.duration() == pytest.approx(T, rel=100 * g.eps)  # the limits less 32 ulps, rounding
    n = int(math.ceil(T / g.lim["dt"]))
    ref, _ = g.run(0, n + 50)
    check_limits(g, ref)
    check_jumps(g, ref)
    # Every limit reached; exactly at rest at the goal from the first step after the end.
    assert np.abs(ref[:, 1:5]).max(0) == pytest.approx(g.qlim, rel=1e-3)
    assert np.all(ref[n + 1:, 0] == g.np(1.0)) and np.all(ref[n + 1:, 1:5] == 0.0)
    assert np.all(ref[:, 5] == g.np(3000.0)) and np.all(ref[:, 6:] == 0.0)
    assert np.all(np.diff(ref[:, 0]) >= 0.0)  # no overshoot, no reversal


def test_duration_is_within_the_bound_of_the_third_order_optimum(lib) -> None:
    """Over a sweep of distances and limits: T3 <= T <= T3 + 27/16 j/s (a 4th-order profile is
    also 3rd-order feasible, so the closed form is a lower bound), hence T <= 1.25 T3 whenever
    T3 >= 6.75 j/s; the reference lands exactly on the goal."""
    rng = np.random.default_rng(11)
    precision, _ = lib
    ratios = []
    for _ in range(400 if precision == "f64" else 150):
        V, A, J, S = 10 ** rng.uniform(-1, 1), 10 ** rng.uniform(0, 2), 10 ** rng.uniform(1, 3.5), 10 ** rng.uniform(2, 6)
        h = 10 ** rng.uniform(-4, 0.5)
        g = gen(lib, v_max=V, a_max=A, j_max=J, s_max=S, q_range=(-4.0, 4.0))
        assert g.command(0, h) == OK
        T, T3 = g.duration(), t3_optimal(h, V, A, J)
        tol = 1e-9 if precision == "f64" else 1e-5
        assert T3 * (1 - tol) <= T <= (T3 + EXTRA * J / S) * (1 + tol), (h, V, A, J, S)
        if T3 >= 6.75 * J / S:
            ratios.append(T / T3)
            assert T <= 1.25 * T3 * (1 + tol)
        n = int(math.ceil(T / g.lim["dt"]))
        ref, _ = g.run(n + 1, 1)
        assert ref[0, 0] == g.np(h) and np.all(ref[0, 1:5] == 0.0)
    assert len(ratios) > 50 and max(ratios) > 1.1  # the sweep reaches the interesting region


def test_runtime_default_like_goals_meet_the_ratio_at_both_rates(lib) -> None:
    """Goals of 0.05 .. 2 rad with the limits above at dt 1e-3 and 1e-4: within 1.25 T3."""
    for dt in (1e-3, 1e-4):
        for h in (0.05, 0.2, 0.5, 1.0, 2.0):
            g = gen(lib, dt=dt, q_range=(-3.0, 3.0))
            assert g.command(0, h) == OK
            assert g.duration() <= 1.25 * t3_optimal(h, 2.0, 10.0, 200.0)


# ---- re-targeting


def random_sequence(rng: np.random.Generator, V: float, dt: float, qr: tuple[float, float], n_cmd: int):
    cmds, k = [], 0
    for _ in range(n_cmd):
        q = rng.uniform(*qr)
        u = rng.random()
        dq = 0.0 if u < 0.5 else (rng.uniform(-V, V) if u < 0.9 else V * rng.choice([-1.0, 1.0]))
        cmds.append((k, q, dq, rng.uniform(500.0, 11000.0)))
        k += int(rng.integers(1, int(0.6 / dt)))
    return cmds, k


def test_random_retargeting_keeps_every_limit_and_continuity(lib) -> None:
    """Random goals and streamed setpoints (reversals, |dq| up to v_max) given mid-motion over
    random limits: every derivative within its limit at every step, no jump beyond one dt's
    worth, the reference inside q_range, and at the end exactly at rest on the last goal."""
    rng = np.random.default_rng(5)
    precision, _ = lib
    worst = np.zeros(6)
    for _ in range(1000):
        V, A, J, S = 10 ** rng.uniform(-1, 1), 10 ** rng.uniform(0, 2), 10 ** rng.uniform(1, 3.5), 10 ** rng.uniform(2, 5.5)
        dt = float(rng.choice([1e-3, 1e-4]))
        g = gen(lib, v_max=V, a_max=A, j_max=J, s_max=S, dt=dt, sigma_rate_max=10 ** rng.uniform(2, 4),
                sigma_acc_max=10 ** rng.uniform(3, 5))
        cmds, k_end = random_sequence(rng, V, dt, (-2.0, 2.0), int(rng.integers(2, 8)))
        goal = rng.uniform(-2.0, 2.0)
        cmds.append((k_end, goal, 0.0, 2500.0))
        ref, rc = g.run(0, k_end + 1, cmds)
        assert np.all(rc == OK)
        worst = np.maximum(worst, check_limits(g, ref))
        check_jumps(g, ref)
        assert np.all(np.abs(ref[:, 0]) <= 2.0 * (1 + 4 * g.eps))
        assert np.all((ref[:, 5] > 300.0) & (ref[:, 5] < 12000.0))
        T = max(g.duration(), g.sigma_duration())
        last, _ = g.run(k_end + int(math.ceil(T / dt)) + 1, 1)
        assert last[0, 0] == g.np(goal) and np.all(last[0, 1:5] == 0.0)
        assert last[0, 5] == g.np(2500.0) and np.all(last[0, 6:] == 0.0)
    assert np.all(worst > 0.999)  # the draws do drive every derivative to its limit


def test_reversal_mid_motion_is_continuous_and_reaches_the_new_goal(lib) -> None:
    g = gen(lib)
    k1 = 300  # at full speed towards +1.5 (v_max reached at 0.26 s)
    ref, rc = g.run(0, 2000, [(0, 1.5, 0.0, 3000.0), (k1, -1.0, 0.0, 3000.0)])
    assert np.all(rc == OK)
    assert ref[k1 - 1, 1] == pytest.approx(2.0, rel=1e-5)  # the planner's bound: 32 ulps inside
    check_limits(g, ref)
    check_jumps(g, ref)
    assert ref[-1, 0] == g.np(-1.0) and np.all(ref[-1, 1:5] == 0.0)


# ---- streamed setpoints


def test_streamed_ramp_is_followed_exactly_between_commands(lib) -> None:
    """A 100 Hz stream of (q_s, dq_s) on a ramp at 0.5 rad/s, with +-2 ms jitter and 5 % drops:
    the reference catches the moving target and then stays on it (each re-plan starts on the
    path), within the limits."""
    rng = np.random.default_rng(3)
    g = gen(lib, dt=1e-3)
    w, q0, n = 0.5, -1.0, 4000
    cmds = []
    for i in range(n // 10):
        if rng.random() < 0.05:
            continue
        k = 10 * i + int(rng.integers(-2, 3)) if i else 0
        cmds.append((k, q0 + w * k * 1e-3, w, 3000.0))
    ref, rc = g.run(0, n, cmds)
    assert np.all(rc == OK)
    check_limits(g, ref)
    check_jumps(g, ref)
    t = np.arange(n) * 1e-3
    err = np.abs(ref[:, 0] - (q0 + w * t))
    tol = 1e-12 if g.precision == "f64" else 2e-6
    assert err[1000:].max() <= tol and np.abs(ref[1000:, 1] - w).max() <= tol


def test_setpoint_at_v_max_ahead_only_matches_the_velocity(lib) -> None:
    """|dq_s| = v_max with the target ahead: the frame's bound leaves no velocity towards it, so
    the reference matches dq_s at a constant offset behind (documented)."""
    g = gen(lib, q_range=(-10.0, 10.0))
    assert g.command(0, 0.5, 2.0) == OK
    ref, _ = g.run(0, 2000)
    check_limits(g, ref)
    tail = ref[1000:]
    assert np.all(tail[:, 1] == tail[0, 1]) and tail[0, 1] == pytest.approx(2.0, rel=1e-5)
    offset = (0.5 + tail[0, 1] * np.arange(1000, 2000) * 1e-3) - tail[:, 0]
    assert offset.min() > 0.4 and np.ptp(offset) < 1e-9 + 1e3 * g.eps


def test_streamed_extrapolation_stops_inside_q_range(lib) -> None:
    """Watchdog off, last setpoint moving towards q_max: the reference stops inside q_range."""
    g = gen(lib, q_range=(-1.0, 3.0))
    assert g.command(0, 0.0, 1.5) == OK
    ref, _ = g.run(0, 3000)
    check_limits(g, ref)
    check_jumps(g, ref)
    assert ref[:, 0].max() <= 3.0 and ref[:, 0].max() > 3.0 - 1.5 * 1e-3
    assert ref[-1, 0] == ref[-2, 0] and np.all(ref[-1, 1:5] == 0.0)
    # Too close to the edge to catch up and still stop inside: a goal at rest at q instead.
    g = gen(lib, q_range=(-1.0, 1.0))
    assert g.command(0, 0.9, 1.0) == OK
    ref, _ = g.run(0, 2000)
    assert ref[:, 0].max() <= 0.9 and ref[-1, 0] == g.np(0.9)
    # At |dq| = v_max (velocity matched behind the target) the stop comes at the edge as well.
    g = gen(lib, q_range=(-1.0, 1.0))
    assert g.command(0, 0.5, 2.0) == OK
    ref, _ = g.run(0, 2000)
    assert 0.99 < ref[:, 0].max() <= 1.0 and np.all(ref[-1, 1:5] == 0.0)


# ---- watchdog


def test_watchdog_stops_within_the_bound_and_sets_stale(lib) -> None:
    V, A, J, S = 2.0, 10.0, 200.0, 2e4
    g = gen(lib, t_watchdog=0.1)
    assert g.command(0, 1.9) == OK
    ref, _ = g.run(0, 100)
    assert g.p.stale == 0
    ref2, _ = g.run(100, 2000)
    assert g.p.stale == 1
    ref = np.vstack([ref, ref2])
    check_limits(g, ref)
    check_jumps(g, ref)
    at_rest = np.flatnonzero(np.all(ref[:, 1:5] == 0.0, axis=1) & (np.arange(len(ref)) > 100))
    t_rest = at_rest[0] * 1e-3
    assert t_rest - 0.1 <= V / A + A / J + J / S
    assert ref[-1, 0] < 1.9 and np.all(ref[at_rest[0]:, 0] == ref[-1, 0])
    assert np.all(ref[:, 5] == g.np(3000.0))  # the stiffness is held
    assert g.command(2100, 0.0) == OK and g.p.stale == 0


def test_watchdog_keeps_the_stiffness_plan(lib) -> None:
    g = gen(lib, t_watchdog=0.01, sigma_rate_max=2e3, sigma_acc_max=2e4)
    assert g.command(0, 0.2, 0.0, 8000.0) == OK
    ref, _ = g.run(0, 4000)
    assert g.p.stale == 1
    assert ref[-1, 5] == g.np(8000.0) and np.all(ref[-1, 6:] == 0.0)
    check_limits(g, ref)
    check_jumps(g, ref)


# ---- stiffness


def test_stiffness_change_closed_form(lib) -> None:
    """3000 -> 8000 with |dsigma| <= 2e3, |ddsigma| <= 2e4: trapezoid of 5000/2e3 + 2e3/2e4 = 2.6 s."""
    g = gen(lib, sigma_rate_max=2e3, sigma_acc_max=2e4)
    assert g.command(0, 0.0, 0.0, 8000.0) == OK
    ts = g.sigma_duration()
    assert ts == pytest.approx(2.6, rel=100 * g.eps)
    ref, _ = g.run(0, 2700)
    check_limits(g, ref)
    check_jumps(g, ref)
    assert np.all(ref[2601:, 5] == g.np(8000.0)) and np.all(ref[2601:, 6:] == 0.0)
    assert np.all(ref[:, :5] == 0.0)  # the position holds


# ---- bad commands and limits


@pytest.mark.parametrize("bad, code", [
    ((math.nan, 0.0, 3000.0), E_NONFINITE), ((0.0, math.inf, 3000.0), E_NONFINITE),
    ((0.0, 0.0, -math.inf), E_NONFINITE), ((2.5, 0.0, 3000.0), E_RANGE), ((0.0, 2.01, 3000.0), E_RANGE),
    ((0.0, -2.01, 3000.0), E_RANGE), ((0.0, 0.0, 300.0), E_RANGE), ((0.0, 0.0, 12000.0), E_RANGE),
])
def test_refused_command_changes_nothing(lib, bad, code) -> None:
    cmds = [(0, 1.0, 0.0, 3000.0), (400, -0.5, 0.0, 5000.0)]
    a = gen(lib)
    ref_a, _ = a.run(0, 1500, cmds)
    b = gen(lib)
    ref_b, rc = b.run(0, 1500, cmds + [(200, *bad)])
    assert list(rc) == [OK, code, OK]
    assert np.array_equal(ref_a, ref_b)


def test_misuse_and_limits(lib) -> None:
    precision, (ffi, clib) = lib
    g = gen(lib)
    qd, sd = ffi.new("vsa2_real[5]"), ffi.new("vsa2_real[3]")
    assert clib.vsa2_plan_eval(ffi.NULL, 0, qd, sd) == E_RANGE
    assert clib.vsa2_plan_command(ffi.NULL, 0, 0.0, 0.0, 3000.0) == E_RANGE
    fresh = ffi.new("vsa2_plan *")
    qd[0] = 7.0
    assert clib.vsa2_plan_eval(fresh, 0, qd, sd) == E_RANGE and qd[0] == 0.0
    assert clib.vsa2_plan_command(fresh, 0, 0.0, 0.0, 3000.0) == E_RANGE
    for name, value, code in [("v_max", 0.0, E_RANGE), ("a_max", -1.0, E_RANGE), ("j_max", math.nan, E_NONFINITE),
                              ("s_max", math.inf, E_NONFINITE), ("sigma_rate_max", 0.0, E_RANGE),
                              ("sigma_acc_max", 0.0, E_RANGE), ("t_watchdog", -1e-3, E_RANGE), ("dt", 0.0, E_RANGE),
                              ("q_range", (1.0, 1.0), E_RANGE), ("sigma_range", (5.0, 1.0), E_RANGE)]:
        bad = Gen(lib[1], precision, **{name: value})
        assert bad.rc == code, name
        assert bad.p.ready == 0
    assert Gen(lib[1], precision, q0=math.nan).rc == E_NONFINITE
    assert g.command(0, 1.0) == OK


# ---- long runs in float


def test_long_hold_and_long_streamed_ramp_do_not_drift(lib) -> None:
    """10^7 steps: a goal held (bit-exact every step after arrival), and a 100 Hz stream along a
    ramp at 1e-3 rad/s for 1000 s at 10 kHz, then a stop on the ramp's end: the reference stays
    on the path and ends exactly at rest on the goal."""
    precision, _ = lib
    n = 10**7
    g = gen(lib, dt=1e-4)
    assert g.command(0, 0.7) == OK
    last, _ = g.run(0, n, keep=False)
    assert last[0, 0] == g.np(0.7) and np.all(last[0, 1:5] == 0.0)

    w, q0, dt = 1e-3, -0.5, 1e-4
    g = gen(lib, dt=dt, q0=q0)
    cmds = [(k, q0 + w * k * dt, w, 3000.0) for k in range(0, n, 100)]
    goal = q0 + w * n * dt
    cmds.append((n, goal, 0.0, 3000.0))
    worst = 0.0
    chunk = 10**6
    for k0 in range(0, n, chunk):
        ref, rc = g.run(k0, chunk, [c for c in cmds if k0 <= c[0] < k0 + chunk])
        assert np.all(rc == OK)
        t = (k0 + np.arange(chunk)) * dt
        on = t >= 0.1  # after catching the moving target from rest
        worst = max(worst, float(np.abs(ref[on, 0] - (q0 + w * t[on])).max()))
        check_limits(g, ref)
    assert worst <= (1e-12 if precision == "f64" else 4 * g.eps)
    ref, rc = g.run(n, 20000, [cmds[-1]])
    assert ref[-1, 0] == g.np(goal) and np.all(ref[-1, 1:5] == 0.0)


def test_acceleration_limit_far_above_what_the_jerk_reaches_changes_nothing(lib) -> None:
    """a_max = 1e30 next to j_max = 2.65 (a fuzzer's find): the peak acceleration's root search once
    ran out of iterations on the bracket [0, a_max] and the plan ended 13 rad/s off its velocity (a
    jump in one step, then the reference left q_range). No plan can reach 4 sqrt(v_max j_max) (a
    velocity change between admissible velocities is at most 2 v_max), so the references must be
    bit-identical to those with a_max at that value, move only as their own acceleration integrates,
    and stay inside q_range."""
    base = dict(v_max=13.3721, j_max=2.64968, s_max=1317.92, q_range=(-2.2164679844134878, 0.16461905473249053))
    cmds = [(12, -1.5321711461549183, 0.0, 2881.49), (13, -0.67917991371377773, -12.639187287246854, 5793.76),
            (15, 0.10997413359301467, 12.698360467643372, 537.91)]
    g = gen(lib, a_max=1e30, **base)
    ref, rc = g.run(0, 8000, cmds)
    assert np.all(rc == OK)
    cap = 4.0 * math.sqrt(base["v_max"] * base["j_max"])
    ref_cap, rc_cap = gen(lib, a_max=cap * 1.001, **base).run(0, 8000, cmds)
    np.testing.assert_array_equal(ref, ref_cap)
    q_lo, q_hi = base["q_range"]
    assert np.all((ref[:, 0] >= g.np(q_lo)) & (ref[:, 0] <= g.np(q_hi)))
    check_limits(g, ref)
    # The velocity changes by its acceleration's integral over a step (which moves by at most
    # j_max dt within it), nothing more.
    dt = g.lim["dt"]
    ddq = np.abs(ref[:, 2])
    dv = np.abs(np.diff(ref[:, 1]))
    assert np.all(dv <= (np.maximum(ddq[:-1], ddq[1:]) + base["j_max"] * dt) * dt + 8 * g.eps * np.abs(ref[:, 1]).max())
    # The last setpoint's path cannot be caught inside q_range: a goal at rest at its q, reached exactly.
    assert ref[-1, 0] == g.np(0.10997413359301467) and np.all(ref[-1, 1:5] == 0.0)
