"""Error codes and zeroed outputs of every public function, in both precisions.

Calls go through cffi directly (not compiled.Library), with every output buffer pre-filled
with a sentinel, so "zeroed on error" and "written on success" are both observable.
Documented codes (vsa2.h): VSA2_E_NONFINITE -1 for any NaN/inf input, VSA2_E_RANGE -2 for
invalid params, deflections |theta_i - q| >= phi_max, null pointers, overflow;
VSA2_E_SINGULAR -3 from the control laws only. Params are checked first (-1 if non-finite,
else -2 if out of range), then the other inputs' finiteness, then ranges.
The hypothesis tests feed arbitrary floats (huge, tiny, subnormal, +-0, inf, nan) into
every input and check against that oracle: never a NaN/inf output, only documented codes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import independent_plant as cp
from vsa2gen import gains, params
from vsa2gen.params import ALL_PARAMS

SENTINEL = 777.0
PARAM_NAMES = tuple(s.name for s in ALL_PARAMS)
REF_NAMES = ("q_init", "q_amp", "a", "t_mid", "sigma_init", "sigma_drop")


@dataclass(frozen=True)
class Api:
    """A C function: inputs (name, kind) with kind 'params', 'refparams', 'scalar' or a
    length; outputs (name, length); the return codes it may produce on finite, valid input."""

    name: str
    ins: tuple
    outs: tuple
    law: bool = False
    domain: bool = False  # evaluates the springs at the state's deflections (range check)

    @property
    def reals(self) -> tuple:
        """The real-valued inputs (an 'int' input, the side of vsa2_spring, is never NaN or NULL)."""
        return tuple((n, k) for n, k in self.ins if k != "int")


_LAW_OUTS = (("tau", 2),)
APIS = {a.name: a for a in (
    Api("params_check", (("p", "params"),), ()),
    Api("phi_max", (("p", "params"),), (("phi_max", 1),)),
    Api("spring", (("p", "params"), ("side", "int"), ("phi", "scalar")), (("s", 5),), domain=True),
    Api("outputs", (("p", "params"), ("x", 6)), (("y", 6), ("b", 2), ("A", 4)), domain=True),
    Api("track", (("p", "params"), ("kq", 4), ("ks", 2), ("x", 6), ("qd", 5), ("sd", 3)), _LAW_OUTS,
        law=True, domain=True),
    Api("track_aux", (("p", "params"), ("kq", 4), ("ks", 2), ("x", 6), ("qd", 5), ("sd", 3)),
        _LAW_OUTS + (("aux", 5),), law=True, domain=True),
    Api("react", (("p", "params"), ("kr", 3), ("kR", "scalar"), ("ks", 2), ("x", 6), ("r", "scalar"),
                  ("sd", 3)), _LAW_OUTS, law=True, domain=True),
    Api("react_aux", (("p", "params"), ("kr", 3), ("kR", "scalar"), ("ks", 2), ("x", 6), ("r", "scalar"),
                      ("sd", 3)), _LAW_OUTS + (("aux", 5),), law=True, domain=True),
    Api("reference", (("rp", "refparams"), ("t", "scalar")), (("qd", 5), ("sd", 3))),
)}

P = params.PAPER
X0 = np.array([0.75, -0.3, 0.2, 0.1, -0.2, 0.3])  # phi = (0.55, -0.5): antagonistic
KQ, KS = gains.tracking_gains((-20, -20, -30, -30), (-30, -30))
VALID = {
    "p": np.array(P.as_tuple()), "x": X0, "phi": np.array([0.55]), "side": np.array([2]),
    "kq": np.array(KQ), "ks": np.array(KS), "kr": np.array(gains.reaction_gains((-110, -87, -23))),
    "kR": np.array([2e5]), "r": np.array([3.0]),
    "qd": np.array([0.25, 0.1, 0.0, 0.0, 0.0]),
    "sd": np.array([float(cp.Plant.from_values(P.as_tuple()).stiffness(X0)), 0.0, 0.0]),
    "rp": np.array([0.0, math.pi / 2, 4.0, 2.5, 3000.0, 1000.0]), "t": np.array([1.0]),
}
INVALID_PARAMS = [("r_over_l", v) for v in (1.0, 0.999, 0.0, -1.75)] + \
    [(n, v) for n in ("k1", "k2", "B", "M") for v in (0.0, -0.0, -1e-300, -5.0)] + \
    [(n, v) for n in ("D", "Dq") for v in (-1e-30, -1.0)]  # -1e-30: still < 0 in float


def cast(lib, a) -> np.ndarray:
    """The values the C code sees: rounded to the library's precision (overflow -> inf)."""
    with np.errstate(over="ignore", under="ignore"):
        return np.asarray(a, dtype=np.float64).astype(lib.dtype).reshape(-1)


def call(lib, api: Api, values: dict, null: str | None = None) -> tuple[int, dict]:
    """Call vsa2_<api.name> with `values` (missing inputs: VALID); outputs start as SENTINEL.
    `null` names one argument to pass as NULL."""
    ffi, keep, args = lib.ffi, [], []
    for name, kind in api.ins:
        v = cast(lib, values.get(name, VALID[name]))
        if name == null:
            args.append(ffi.NULL)
        elif kind in ("params", "refparams"):
            s = ffi.new("vsa2_params *" if kind == "params" else "vsa2_refparams *")
            for field, fv in zip(PARAM_NAMES if kind == "params" else REF_NAMES, v):
                setattr(s, field, float(fv))
            args.append(s)
        elif kind == "scalar":
            args.append(float(v[0]))
        elif kind == "int":
            args.append(int(v[0]))
        else:
            keep.append(v)
            args.append(ffi.from_buffer(f"{lib.real}[]", v))
    outs = {}
    for name, n in api.outs:
        outs[name] = np.full(n, SENTINEL, dtype=lib.dtype)
        args.append(ffi.NULL if name == null else ffi.from_buffer(f"{lib.real}[]", outs[name],
                                                                    require_writable=True))
    rc = int(getattr(lib.lib, f"vsa2_{api.name}")(*args))
    return rc, outs


def _assert_zeroed(rc: int, outs: dict, what) -> None:
    for name, o in outs.items():
        assert np.all(o == 0), (what, rc, name, o)


def _assert_written(outs: dict, what) -> None:
    for name, o in outs.items():
        assert np.all(np.isfinite(o)) and not np.any(o == SENTINEL), (what, name, o)


# ---- enumerated cases

@pytest.mark.parametrize("api", list(APIS.values()), ids=list(APIS))
def test_valid_inputs_succeed(lib, api: Api) -> None:
    rc, outs = call(lib, api, {})
    assert rc == 0
    _assert_written(outs, api.name)


@pytest.mark.parametrize("api", list(APIS.values()), ids=list(APIS))
def test_nonfinite_in_every_input(lib, api: Api) -> None:
    """NaN, +inf and -inf in each element of each input -> -1 and all outputs zero."""
    for name, kind in api.reals:
        base = VALID[name]
        for i in range(base.size):
            for bad in (math.nan, math.inf, -math.inf):
                v = base.copy()
                v[i] = bad
                rc, outs = call(lib, api, {name: v})
                assert rc == -1, (api.name, name, i, bad, rc)
                _assert_zeroed(rc, outs, (name, i, bad))


@pytest.mark.parametrize("api", [a for a in APIS.values() if a.ins[0][1] == "params"],
                         ids=[a.name for a in APIS.values() if a.ins[0][1] == "params"])
def test_invalid_params(lib, api: Api) -> None:
    """r_over_l <= 1, k1/k2/B/M <= 0, D/Dq < 0 -> -2, outputs zero; D = Dq = 0 and any mgd are valid."""
    for field, bad in INVALID_PARAMS:
        p = VALID["p"].copy()
        p[PARAM_NAMES.index(field)] = bad
        rc, outs = call(lib, api, {"p": p})
        assert rc == -2, (api.name, field, bad, rc)
        _assert_zeroed(rc, outs, (field, bad))
    for field, ok in (("D", 0.0), ("Dq", 0.0), ("mgd", -1e4), ("mgd", 0.0)):
        p = VALID["p"].copy()
        p[PARAM_NAMES.index(field)] = ok
        assert call(lib, api, {"p": p})[0] == 0, (api.name, field, ok)


@pytest.mark.parametrize("api", [a for a in APIS.values() if a.domain], ids=[a.name for a in APIS.values() if a.domain])
def test_deflection_out_of_range(lib, api: Api) -> None:
    """|theta_i - q| >= phi_max -> -2, outputs zero, for either side and sign."""
    pm = float(cast(lib, [lib.phi_max(P)])[0])
    for phi in (pm, -pm, np.nextafter(pm, 2.0), 1.3, 3.2, -7.0, 1e30):
        if api.name == "spring":
            rc, outs = call(lib, api, {"phi": [phi]})
            assert rc == -2, (phi, rc)
            _assert_zeroed(rc, outs, phi)
            continue
        for side in (0, 1):
            x = X0.copy()
            x[side] = x[2] + phi
            rc, outs = call(lib, api, {"x": x})
            assert rc == -2, (api.name, phi, side, rc)
            _assert_zeroed(rc, outs, (phi, side))


@pytest.mark.parametrize("api", [a for a in APIS.values() if a.domain], ids=[a.name for a in APIS.values() if a.domain])
def test_near_phi_max_never_nan(lib, api: Api) -> None:
    """Approaching phi_max (and with large velocities) the derivatives of beta blow up: the
    result is finite or -2 with zeros, never NaN; far enough inside it is finite. The laws may
    also return -3: near phi_max sigma(phi1) and sigma'(phi1) dominate both rows of A, which
    becomes numerically singular after row scaling."""
    pm = P.phi_max
    codes = set()
    allowed = (0, -2, -3) if api.law else (0, -2)
    huge = 1e200 if lib.precision == "f64" else 1e30  # squared, overflows the precision
    for k in range(1, 17):
        for vel in (0.3, 1e3, huge):
            phi = pm * (1 - 10.0 ** -k)
            x = np.array([X0[2] + phi, X0[1], X0[2], vel, -vel, -vel])
            rc, outs = call(lib, api, {"x": x, "phi": [phi]})
            codes.add(rc)
            assert rc in allowed, (api.name, k, vel, rc)
            if rc == 0:
                _assert_written(outs, (k, vel))
            else:
                _assert_zeroed(rc, outs, (k, vel))
            if k <= 2 and vel == 0.3:
                assert rc == 0, (api.name, k)
    if api.name != "spring":
        assert -2 in codes  # overflow is reported, not hidden


@pytest.mark.parametrize("name", ["track", "track_aux", "react", "react_aux", "outputs"])
def test_theta1_equal_theta2_is_singular_for_laws_only(lib, name: str) -> None:
    api = APIS[name]
    for x in ([0.3, 0.3, 0.2, 0.1, -0.2, 0.3], [0.2, 0.2, 0.2, 0, 0, 0], [-1.0, -1.0, -0.1, 1.0, 2.0, 3.0]):
        rc, outs = call(lib, api, {"x": np.array(x)})
        if api.law:
            assert rc == -3, (name, x, rc)
            _assert_zeroed(rc, outs, x)
        else:
            assert rc == 0
            _assert_written(outs, x)
            assert abs(np.linalg.det(outs["A"].reshape(2, 2).astype(float))) <= 1e-6 * np.max(np.abs(outs["A"])) ** 2


@pytest.mark.parametrize("api", list(APIS.values()), ids=list(APIS))
def test_null_pointers(lib, api: Api) -> None:
    """A NULL argument -> -2; the non-NULL outputs are zeroed."""
    for name, _ in (*api.reals, *api.outs):
        if (name, "scalar") in api.ins:
            continue
        rc, outs = call(lib, api, {}, null=name)
        assert rc == -2, (api.name, name, rc)
        _assert_zeroed(rc, {k: v for k, v in outs.items() if k != name}, name)


# ---- observer

def _observer(lib, p=None, kI=100.0, dt=1e-3, x0=None):
    o = lib.ffi.new("vsa2_observer *")
    pv, x = cast(lib, VALID["p"] if p is None else p), cast(lib, X0 if x0 is None else x0)
    ps = lib.ffi.new("vsa2_params *")
    for field, fv in zip(PARAM_NAMES, pv):
        setattr(ps, field, float(fv))
    kI, dt = (float(cast(lib, [v])[0]) for v in (kI, dt))
    rc = lib.lib.vsa2_observer_init(o, ps, kI, dt, lib.ffi.from_buffer(f"{lib.real}[]", x))
    return rc, o


def _state(lib, o) -> bytes:
    return bytes(lib.ffi.buffer(o))


def _step(lib, o, x, tau, update: bool = False) -> tuple[int, float]:
    r = lib.ffi.new(f"{lib.real} *", SENTINEL)
    xv, tv = cast(lib, x), cast(lib, tau)
    fn = lib.lib.vsa2_observer_update if update else lib.lib.vsa2_observer_step
    rc = fn(o, lib.ffi.from_buffer(f"{lib.real}[]", xv), lib.ffi.from_buffer(f"{lib.real}[]", tv), r)
    return int(rc), float(r[0])


def test_observer_init_errors(lib) -> None:
    assert _observer(lib)[0] == 0
    cases = [({"kI": kI}, -1) for kI in (math.nan, math.inf, -math.inf)] + \
        [({"dt": dt}, -1) for dt in (math.nan, math.inf)] + \
        [({"kI": kI}, -2) for kI in (0.0, -1.0)] + [({"dt": dt}, -2) for dt in (0.0, -1e-3)]
    for i in range(6):
        x = X0.copy()
        x[i] = math.nan
        cases.append(({"x0": x}, -1))
    for field, bad in INVALID_PARAMS:
        p = VALID["p"].copy()
        p[PARAM_NAMES.index(field)] = bad
        cases.append(({"p": p}, -2))
    for kwargs, code in cases:
        rc, o = _observer(lib, **kwargs)
        assert rc == code, (kwargs, rc)
        assert not any(_state(lib, o)), kwargs  # a failed init leaves a zeroed, unusable observer
        assert _step(lib, o, X0, [1.0, 2.0]) == (-2, 0.0)  # stepping it is refused


@pytest.mark.parametrize("update", [False, True], ids=["step", "update"])
def test_observer_step_errors_leave_state(lib, update: bool) -> None:
    """Non-finite x/ph or tau -> -1, *r = 0 and the observer state unchanged."""
    _, o = _observer(lib)
    good = np.array([1.0, 0.5]) if update else X0 + 0.01
    assert _step(lib, o, good, [1.0, 2.0], update)[0] == 0
    before = _state(lib, o)
    for i in range(good.size + 2):
        for bad in (math.nan, math.inf, -math.inf):
            v, tau = good.copy(), np.array([1.0, 2.0])
            (v if i < good.size else tau)[i % good.size if i < good.size else i - good.size] = bad
            assert _step(lib, o, v, tau, update) == (-1, 0.0), (i, bad)
            assert _state(lib, o) == before
    assert lib.lib.vsa2_observer_step(lib.ffi.NULL, lib.ffi.from_buffer(f"{lib.real}[]", cast(lib, X0)),
                                      lib.ffi.from_buffer(f"{lib.real}[]", cast(lib, [0, 0])),
                                      lib.ffi.new(f"{lib.real} *")) == -2


# ---- hypothesis: arbitrary floats everywhere

SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 1e-310, 1e-45, 1.4e-45, 1e-38, 1.0, -1.0, 3.4e38, -3.4e38,
           3.5e38, 1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308,
           math.inf, -math.inf, math.nan]
ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True), st.sampled_from(SPECIAL))


def _inputs(bases: dict[str, np.ndarray], spreads: dict[str, float] | None = None) -> st.SearchStrategy:
    """Near-valid inputs (to reach deep code paths) with up to 4 elements replaced by arbitrary
    floats: each base plus relative noise of a drawn size (noise from a drawn seed; few draws
    per example keep hypothesis fast)."""
    names = list(bases)
    where = [(k, i) for k in names for i in range(bases[k].size)]
    spreads = spreads or {}

    def build(args) -> dict[str, np.ndarray]:
        seed, size, overrides = args
        rng = np.random.default_rng(seed)
        out = {k: b + size * spreads.get(k, 1.0) * (1 + np.abs(b)) * rng.uniform(-1, 1, b.size)
               for k, b in bases.items()}
        for j, x in overrides:
            k, i = where[j]
            out[k][i] = x
        return out

    return st.tuples(st.integers(0, 2**32 - 1), st.sampled_from([0.0, 1e-3, 0.3, 3.0]),
                     st.lists(st.tuples(st.integers(0, len(where) - 1), ANY), max_size=4)).map(build)


# Hypothesis bases: params with D > 0 so that small noise keeps most parameter sets valid.
HYP_P = np.array(P.replace(D=0.5).as_tuple())


def _api_inputs(api: Api) -> st.SearchStrategy:
    return _inputs({name: HYP_P if name == "p" else VALID[name] for name, _ in api.reals}, {"p": 0.1, "t": 10.0})


def _oracle(lib, api: Api, v: dict) -> set[int]:
    """The codes vsa2.h allows for these (cast) inputs, from the documented precedence:
    any non-finite input gives -1, before parameter ranges and deflections give -2."""
    c = {k: cast(lib, a).astype(float) for k, a in v.items()}
    if not all(np.all(np.isfinite(c[n])) for n, _ in api.reals):
        return {-1}
    if api.ins[0][0] == "p":
        p = dict(zip(PARAM_NAMES, c["p"]))
        if not (p["r_over_l"] > 1 and p["k1"] > 0 and p["k2"] > 0 and p["B"] > 0 and p["M"] > 0 and p["D"] >= 0
                and p["Dq"] >= 0):
            return {-2}
    if api.name == "params_check":
        return {0}
    allowed = {0, -2}
    if api.domain:
        pm = cp.phi_max(c["p"][0])
        phis = c["phi"] if api.name == "spring" else c["x"][:2] - c["x"][2]
        if np.any(np.abs(phis) >= pm * (1 + 1e-5)):
            return {-2}
    if api.law:
        allowed.add(-3)
    return allowed


def _hyp_settings(n: int):
    return settings(max_examples=n, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("api", list(APIS.values()), ids=list(APIS))
def test_arbitrary_floats(lib, api: Api) -> None:
    @_hyp_settings(300)
    @given(_api_inputs(api))
    def check(values: dict) -> None:
        rc, outs = call(lib, api, values)
        assert rc in _oracle(lib, api, values), (rc, values)
        if rc == 0:
            _assert_written(outs, values)
        else:
            _assert_zeroed(rc, outs, values)

    check()


def test_arbitrary_floats_observer(lib) -> None:
    step = {"x": X0, "tau": np.array([10.0, -10.0])}

    @_hyp_settings(300)
    @given(init=_inputs({"p": HYP_P, "kI": np.array([100.0]), "dt": np.array([1e-3]), "x0": X0},
                        {"p": 0.1}),
           steps=st.lists(_inputs(step), max_size=3))
    def check(init, steps) -> None:
        rc, o = _observer(lib, init["p"], init["kI"][0], init["dt"][0], init["x0"])
        assert rc in (0, -1, -2)
        if rc != 0:
            assert not any(_state(lib, o))
        for s in steps:
            before = _state(lib, o)
            rc_s, r = _step(lib, o, s["x"], s["tau"])
            assert rc_s in (0, -1, -2) and math.isfinite(r)
            if rc != 0:
                assert rc_s == -2
            elif not (np.all(np.isfinite(cast(lib, s["x"]))) and np.all(np.isfinite(cast(lib, s["tau"])))):
                assert rc_s == -1
            if rc_s != 0:
                assert r == 0.0 and _state(lib, o) == before

    check()
