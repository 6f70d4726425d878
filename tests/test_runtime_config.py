"""vsa2_runtime_init / vsa2_runtime_config_check validation, its Python wrapper, and sizes."""
from __future__ import annotations

import math

import numpy as np
import pytest
from test_runtime_plant import Plant, rest_state, scenario_config

from vsa2gen import runtime

OK, E_NONFINITE, E_RANGE, E_SINGULAR = 0, -1, -2, -3
PLANT = Plant()
SIGMA_MIN = 4 * PLANT.spring(0.0)[2]  # lowest device stiffness, 281.25 N mm/rad (docs/errata.md)
ID = {name: i for i, (name, _) in runtime.CONFIG_FIELDS.items()}


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


def _set(path: str, value):
    def apply(c):
        obj, *rest = path.split(".")
        if rest:
            setattr(getattr(c, obj), rest[0], value)
        elif "[" in obj:
            name, idx = obj[:-1].split("[")
            getattr(c, name)[int(idx)] = value
        else:
            setattr(c, obj, value)
    return apply


def _sigma_hi(g: float) -> float:
    return 4 * PLANT.spring(g)[2]


CASES = [
    ("params.k2", -1.0, E_RANGE, "params"), ("params.M", math.nan, E_NONFINITE, "params"),
    ("params.r_over_l", 1.0, E_RANGE, "params"),
    ("dt", 0.0, E_RANGE, "dt"), ("dt", math.nan, E_NONFINITE, "dt"), ("dt", -1e-4, E_RANGE, "dt"),
    ("kq[0]", -1.0, E_RANGE, "kq"), ("kq[2]", math.inf, E_NONFINITE, "kq"),
    ("ks[1]", -60.0, E_RANGE, "ks"), ("ks[0]", 0.0, E_RANGE, "ks"),
    ("kr[0]", 1e9, E_RANGE, "kr"), ("kr[1]", math.nan, E_NONFINITE, "kr"),
    ("kR", -1.0, E_RANGE, "kR"), ("kR", math.inf, E_NONFINITE, "kR"),
    ("kI", 0.0, E_RANGE, "kI"), ("kI", math.nan, E_NONFINITE, "kI"),
    ("r_coll", -1e-9, E_RANGE, "r_coll"), ("r_filter_hz", -1.0, E_RANGE, "r_filter_hz"),
    ("t_drop", -0.01, E_RANGE, "t_drop"), ("tau_max", 0.0, E_RANGE, "tau_max"),
    ("tau_max", math.inf, E_NONFINITE, "tau_max"),
    ("phi_guard", 0.0, E_RANGE, "phi_guard"), ("phi_guard", 2 * math.asin(1 / 1.75) * 1.001, E_RANGE, "phi_guard"),
    ("guard_omega", 0.0, E_RANGE, "guard_omega"), ("guard_omega", 0.51 / 2e-4, E_RANGE, "guard_omega"),
    ("reaction_enabled", 2, E_RANGE, "reaction_enabled"), ("reaction_enabled", -1, E_RANGE, "reaction_enabled"),
    ("sigma_react", SIGMA_MIN * 0.999, E_RANGE, "sigma_react"),
    ("sigma_react", _sigma_hi(1.1) * 1.001, E_RANGE, "sigma_react"),
    ("sigma_react", math.nan, E_NONFINITE, "sigma_react"),
    ("ref.sigma_drop", 3000.0 - SIGMA_MIN * 0.999, E_RANGE, "ref"),   # sigma_d dips below sigma_min
    ("ref.sigma_init", _sigma_hi(1.1) * 1.001, E_RANGE, "ref"),      # above what the guard allows
    ("ref.a", math.nan, E_NONFINITE, "ref"),
]


@pytest.mark.parametrize("path, value, rc, name", CASES)
def test_each_invalid_field_is_rejected_and_named(rl, path, value, rc, name) -> None:
    cfg = scenario_config(runtime)
    c = rl.config(cfg)
    fid = rl.ffi.new("int *")
    assert rl.lib.vsa2_runtime_config_check(c, fid) == OK and fid[0] == 0
    _set(path, value)(c)
    assert rl.lib.vsa2_runtime_config_check(c, fid) == rc and fid[0] == ID[name]
    # init refuses it too and leaves the runtime zeroed (not ready: step refuses, torques zero).
    rt = rl.ffi.new("vsa2_runtime *")
    rt.ready, rt.cfg.dt, rt.steps = 123, 1.0, 9
    x = rl.ffi.new(f"{rl.real}[6]", rest_state(PLANT))
    assert rl.lib.vsa2_runtime_init(rt, c, x) == rc
    assert rt.ready == 0 and rt.cfg.dt == 0 and rt.steps == 0 and rt.obs.ready == 0
    tau = rl.ffi.new(f"{rl.real}[2]", [1.0, 1.0])
    assert rl.lib.vsa2_step(rt, x, tau) == E_RANGE and list(tau) == [0.0, 0.0]


@pytest.mark.parametrize("path, value", [
    ("sigma_react", SIGMA_MIN * 1.001), ("sigma_react", _sigma_hi(1.1) * 0.999), ("guard_omega", 0.5 / 2e-4),
    ("phi_guard", 1.2), ("r_coll", 0.0), ("t_drop", 0.0), ("kR", 0.0), ("ref.sigma_drop", -500.0),
])
def test_boundary_values_inside_the_ranges_are_accepted(rl, path, value) -> None:
    c = rl.config(scenario_config(runtime))
    _set(path, value)(c)
    assert rl.lib.vsa2_runtime_config_check(c, rl.ffi.NULL) == OK


@pytest.mark.parametrize("x0, rc", [
    ([math.nan, -0.9, 0, 0, 0, 0], E_NONFINITE), ([0.9, -0.9, 0, 0, math.inf, 0], E_NONFINITE),
    ([1.22, -0.9, 0, 0, 0, 0], E_RANGE), ([0.5, 0.5, 0, 0, 0, 0], E_SINGULAR), ([-0.5, 0.5, 0, 0, 0, 0], E_SINGULAR),
])
def test_init_checks_the_initial_state(rl, x0, rc) -> None:
    c = rl.config(scenario_config(runtime))
    rt = rl.ffi.new("vsa2_runtime *")
    assert rl.lib.vsa2_runtime_init(rt, c, rl.ffi.new(f"{rl.real}[6]", x0)) == rc and rt.ready == 0
    with pytest.raises(ValueError, match="x0"):
        rl.runtime(scenario_config(runtime), x0)


def test_init_null_pointers(rl) -> None:
    ffi, lib = rl.ffi, rl.lib
    c = rl.config(scenario_config(runtime))
    x = ffi.new(f"{rl.real}[6]", rest_state(PLANT))
    rt = ffi.new("vsa2_runtime *")
    assert lib.vsa2_runtime_init(ffi.NULL, c, x) == E_RANGE
    assert lib.vsa2_runtime_init(rt, ffi.NULL, x) == E_RANGE and rt.ready == 0
    assert lib.vsa2_runtime_init(rt, c, ffi.NULL) == E_RANGE and rt.ready == 0
    assert lib.vsa2_runtime_config_check(ffi.NULL, ffi.NULL) == E_RANGE


def test_gain_checks_agree_with_polynomial_roots(rl, rng) -> None:
    """Routh-Hurwitz in C against numpy's roots, for random quartics, cubics and quadratics."""
    c = rl.config(scenario_config(runtime))
    seen = {True: 0, False: 0}
    for name, n in (("kq", 4), ("kr", 3), ("ks", 2)):
        for _ in range(150):
            coef = 10 ** rng.uniform(-1, 4, n) * np.where(rng.random(n) < 0.1, -1, 1)
            if name == "kq":
                coef[0] *= 10 ** rng.uniform(-3, 3)  # mix stable and unstable quartics
            stable = bool(np.all(np.roots([1.0, *coef[::-1]]).real < 0))
            arr = getattr(c, name)
            saved = list(arr)
            for i, v in enumerate(coef):
                arr[i] = float(v)
            rc = rl.lib.vsa2_runtime_config_check(c, rl.ffi.NULL)
            for i, v in enumerate(saved):
                arr[i] = v
            assert (rc == OK) == stable, (name, coef)
            seen[stable] += 1
    assert min(seen.values()) > 50


def test_python_config_names_the_field() -> None:
    rl = runtime.load_runtime("f64")
    for changes, name in (({"dt": -1.0}, "dt"), ({"sigma_react": 100.0}, "sigma_react"),
                          ({"phi_guard": 1.3}, "phi_guard"), ({"ks": (900.0, -60.0)}, "ks"),
                          ({"reaction_enabled": 3}, "reaction_enabled")):
        with pytest.raises(ValueError, match=f"field {name}="):
            rl.check(scenario_config(runtime, **changes))
    with pytest.raises(ValueError, match="field kq"):
        runtime.RuntimeConfig(kq=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="field tau_max"):
        runtime.RuntimeConfig(tau_max=math.nan)


def test_config_round_trips_every_field(rl) -> None:
    cfg = scenario_config(runtime, kR=1.5e5, r_filter_hz=50.0, reaction_enabled=False, t_drop=0.02)
    c = rl.config(cfg)
    assert rl.lib.vsa2_runtime_init(rt := rl.ffi.new("vsa2_runtime *"), c,
                                    rl.ffi.new(f"{rl.real}[6]", rest_state(PLANT))) == OK
    tol = 1e-7 if rl.precision == "f32" else 0
    for name in ("dt", "kR", "kI", "r_coll", "r_filter_hz", "sigma_react", "t_drop", "tau_max", "phi_guard",
                 "guard_omega"):
        assert getattr(rt.cfg, name) == pytest.approx(getattr(cfg, name), rel=tol)
    for name in ("kq", "ks", "kr"):
        assert list(getattr(rt.cfg, name)) == pytest.approx(list(getattr(cfg, name)), rel=tol)
    assert rt.cfg.reaction_enabled == 0 and rt.cfg.params.Dq == pytest.approx(cfg.params.Dq)
    assert rt.cfg.ref.t_mid == pytest.approx(cfg.ref.t_mid)
    # The derived constant the step uses, against its closed form exp(-2 pi f dt).
    assert rt.lp_alpha == pytest.approx(math.exp(-2 * math.pi * 50.0 * cfg.dt), rel=max(tol, 1e-15))
    assert rt.detected == 0 and rt.k_detect == 0 and rt.steps == 0


def test_runtime_struct_fits_the_footprint(rl) -> None:
    # Most of it is the commanded motion's plan (16 segments of 5 reals, their step indices and
    # offsets): 656 B in float, 1160 B in double; the robust law's integrator and spring estimate
    # add 13 reals, its scratch off the deepest stack path (the reference with the start offsets,
    # the torque offset, the laws' aux) and the estimate's constants 23, the guard 6. Measured
    # 1,288 B / 2,368 B.
    size = rl.ffi.sizeof("vsa2_runtime")
    assert rl.ffi.sizeof("vsa2_plan") < 0.6 * size
    assert size <= (1288 if rl.precision == "f32" else 2368)
