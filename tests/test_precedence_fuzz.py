"""The one error precedence (NONFINITE > RANGE > SINGULAR; a finite input never reported as
NONFINITE, an overflow of finite inputs is RANGE) under hypothesis-generated inputs, for the
functions test_core_errors.py does not fuzz: the 1-dof observer, the N-dof arm and the runtime,
both precisions. Rule checked: with valid pointers (and an initialised observer / a runtime not
in mode FAULT), the code is VSA2_E_NONFINITE exactly when some input, as the C code sees it
(rounded to the precision), is NaN or inf."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from test_core_errors import HYP_P, X0, _inputs, cast
from test_runtime_plant import Plant, rest_state, scenario_config

from vsa2gen import runtime
from vsa2gen.arm import description, library
from vsa2gen.arm.render import arm_file

NONFINITE = -1
SETTINGS = settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _finite(lib, *arrays) -> bool:
    return all(np.all(np.isfinite(cast(lib, a))) for a in arrays)


def _params(lib, v):
    s = lib.ffi.new("vsa2_params *")
    for name, fv in zip(("r_over_l", "k1", "k2", "B", "D", "M", "Dq", "mgd"), cast(lib, v)):
        setattr(s, name, float(fv))
    return s


def _arr(lib, v):
    return lib.ffi.new(f"{lib.real}[]", [float(e) for e in cast(lib, v)])


# ---- 1-dof observer

def test_observer_precedence(lib) -> None:
    base = {"p": HYP_P, "kI": np.array([100.0]), "dt": np.array([1e-3]), "x0": X0}
    step = {"x": X0, "tau": np.array([10.0, -10.0]), "ph": np.array([1.0, 0.5])}

    @SETTINGS
    @given(init=_inputs(base, {"p": 0.1}), s=_inputs(step, {"x": 1e3, "tau": 1e3}))
    def check(init, s) -> None:
        o = lib.ffi.new("vsa2_observer *")
        kI, dt = (float(cast(lib, init[k])[0]) for k in ("kI", "dt"))
        rc = lib.lib.vsa2_observer_init(o, _params(lib, init["p"]), kI, dt, _arr(lib, init["x0"]))
        assert (rc == NONFINITE) == (not _finite(lib, init["p"], init["kI"], init["dt"], init["x0"])), (rc, init)
        if rc != 0:
            return
        r = lib.ffi.new(f"{lib.real} *")
        o2 = lib.ffi.new("vsa2_observer *")
        lib.ffi.memmove(o2, o, lib.ffi.sizeof("vsa2_observer"))
        rc = lib.lib.vsa2_observer_step(o, _arr(lib, s["x"]), _arr(lib, s["tau"]), r)
        assert rc in (0, -1, -2) and (rc == NONFINITE) == (not _finite(lib, s["x"], s["tau"])), (rc, s)
        rc = lib.lib.vsa2_observer_update(o2, _arr(lib, s["ph"]), _arr(lib, s["tau"]), r)
        assert rc in (0, -1, -2) and (rc == NONFINITE) == (not _finite(lib, s["ph"], s["tau"])), (rc, s)

    check()


def test_observer_step_overflow_of_finite_inputs_is_range(lib) -> None:
    """dtheta1 = dtheta2 = huge (finite) overflows the momentum: RANGE, as observer_update says."""
    huge = 1e308 if lib.precision == "f64" else 3e38
    o = lib.ffi.new("vsa2_observer *")
    assert lib.lib.vsa2_observer_init(o, _params(lib, HYP_P), 100.0, 1e-3, _arr(lib, X0)) == 0
    r = lib.ffi.new(f"{lib.real} *")
    x = X0.copy()
    x[3] = x[4] = huge
    assert lib.lib.vsa2_observer_step(o, _arr(lib, x), _arr(lib, [0.0, 0.0]), r) == -2
    assert lib.lib.vsa2_observer_update(o, _arr(lib, [huge, huge]), _arr(lib, [-huge, -huge]), r) == -2
    bad = HYP_P.copy()
    bad[0] = 0.5  # r_over_l out of range, and a NaN elsewhere: NONFINITE wins
    x0 = X0.copy()
    x0[5] = math.nan
    assert lib.lib.vsa2_observer_init(o, _params(lib, bad), 100.0, 1e-3, _arr(lib, x0)) == NONFINITE
    assert lib.lib.vsa2_observer_init(o, _params(lib, bad), math.nan, 1e-3, _arr(lib, X0)) == NONFINITE
    assert lib.lib.vsa2_observer_init(o, _params(lib, bad), 100.0, 1e-3, _arr(lib, X0)) == -2


# ---- N-dof arm

@pytest.fixture(scope="module", params=["f64", "f32"])
def alib(request):
    return library.load(description.load(arm_file("arm2")), request.param)


def test_arm_precedence(alib) -> None:
    n = alib.n
    pm = np.array([link.vsa.phi_max for link in alib.arm.links])
    x = np.concatenate([[0.3, -0.5] + 0.4 * pm, [0.3, -0.5] - 0.35 * pm, [0.3, -0.5], [0.5, -0.4, 0.2, 0.1, 0.3, -0.2]])
    base = {"p": alib.pack(alib.default_params()), "x": x, "kq": np.tile([3.6e5, 6e4, 3.7e3, 100.0], (n, 1)).T.ravel(),
            "ks": np.tile([900.0, 60.0], (n, 1)).T.ravel(), "kr": np.tile([2.2e5, 1.4e4, 220.0], (n, 1)).T.ravel(),
            "kR": np.full(n, 2e5), "r": np.array([3.0, -1.0]), "qd": np.zeros(5 * n),
            "sd": np.array([2000.0, 2500.0, 0, 0, 0, 0]), "kI": np.array([100.0, 50.0]), "tau": np.ones(2 * n)}
    ffi, lib = alib.ffi, alib.lib

    def params(v):
        s = ffi.new("vsa2_arm2_params *")
        buf = ffi.cast(f"{alib.real} *", s)
        for i, e in enumerate(cast(alib, v)):
            buf[i] = float(e)
        return s

    def out(m):
        return ffi.new(f"{alib.real}[{m}]")

    @SETTINGS
    @given(v=_inputs(base, {"p": 0.1}))
    def check(v) -> None:
        a = {k: _arr(alib, e) for k, e in v.items() if k != "p"}
        p = params(v["p"])
        fin = {k: _finite(alib, e) for k, e in v.items()}
        codes = {
            "params_check": (lib.vsa2_arm2_params_check(p), ("p",)),
            "phi_max": (lib.vsa2_arm2_phi_max(p, out(n)), ("p",)),
            "rigid": (lib.vsa2_arm2_rigid(p, a["x"], out(n * n), out(n * n), out(n)), ("p", "x")),
            "outputs": (lib.vsa2_arm2_outputs(p, a["x"], out(6 * n), out(2 * n), out(4 * n * n), out(1)), ("p", "x")),
            "track": (lib.vsa2_arm2_track(p, a["kq"], a["ks"], a["x"], a["qd"], a["sd"], out(2 * n)),
                      ("p", "kq", "ks", "x", "qd", "sd")),
            "react": (lib.vsa2_arm2_react(p, a["kr"], a["kR"], a["ks"], a["x"], a["r"], a["sd"], out(2 * n)),
                      ("p", "kr", "kR", "ks", "x", "r", "sd")),
        }
        o = ffi.new("vsa2_arm2_observer *")
        dt = 1e-3
        codes["observer_init"] = (lib.vsa2_arm2_observer_init(o, p, a["kI"], dt, a["x"]), ("p", "kI", "x"))
        if codes["observer_init"][0] == 0:
            codes["observer_step"] = (lib.vsa2_arm2_observer_step(o, a["x"], a["tau"], out(n)), ("x", "tau"))
        for name, (rc, ins) in codes.items():
            assert rc in (0, -1, -2, -3), (name, rc)
            assert (rc == NONFINITE) == (not all(fin[i] for i in ins)), (name, rc, v)

    check()


# ---- runtime

PLANT = Plant()
CFG_REALS = ("dt", "kR", "kI", "r_coll", "r_filter_hz", "sigma_react", "t_drop", "tau_max", "phi_guard",
             "guard_omega", "safe_damping", "safe_rate")


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


def test_runtime_precedence(rl) -> None:
    cfg = scenario_config(runtime)
    c0 = rl.config(cfg)
    x0 = np.array(rest_state(PLANT))
    base = {"params": np.array(cfg.params.as_tuple()), "ref": np.array([getattr(cfg.ref, k) for k in
            ("q_init", "q_amp", "a", "t_mid", "sigma_init", "sigma_drop")]),
            "kq": np.array(cfg.kq), "ks": np.array(cfg.ks), "kr": np.array(cfg.kr),
            "reals": np.array([getattr(cfg, k) for k in CFG_REALS]), "x0": x0, "x": x0 + 1e-3}

    @SETTINGS
    @given(v=_inputs(base, {"params": 0.05, "reals": 0.05, "x0": 1e-2, "x": 1e-2}))
    def check(v) -> None:
        c = rl.ffi.new("vsa2_runtime_config *", c0[0])
        for name, e in zip(("r_over_l", "k1", "k2", "B", "D", "M", "Dq", "mgd"), cast(rl, v["params"])):
            setattr(c.params, name, float(e))
        for name, e in zip(("q_init", "q_amp", "a", "t_mid", "sigma_init", "sigma_drop"), cast(rl, v["ref"])):
            setattr(c.ref, name, float(e))
        for name in ("kq", "ks", "kr"):
            for i, e in enumerate(cast(rl, v[name])):
                getattr(c, name)[i] = float(e)
        for name, e in zip(CFG_REALS, cast(rl, v["reals"])):
            setattr(c, name, float(e))
        cfg_fin = _finite(rl, v["params"], v["ref"], v["kq"], v["ks"], v["kr"], v["reals"])
        fid = rl.ffi.new("int *")
        rc = rl.lib.vsa2_runtime_config_check(c, fid)
        assert (rc == NONFINITE) == (not cfg_fin), (rc, fid[0], v)
        rt = rl.ffi.new("vsa2_runtime *")
        rc = rl.lib.vsa2_runtime_init(rt, c, _arr(rl, v["x0"]))
        assert (rc == NONFINITE) == (not (cfg_fin and _finite(rl, v["x0"]))), (rc, v)
        if rc != 0:
            return
        tau = rl.ffi.new(f"{rl.real}[2]")
        rc = rl.lib.vsa2_step(rt, _arr(rl, v["x"]), tau)
        assert (rc == NONFINITE) == (not _finite(rl, v["x"])), (rc, v["x"])
        assert all(math.isfinite(t) and abs(t) <= c.tau_max for t in tau)

    check()
