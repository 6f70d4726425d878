"""Overlap of outputs and inputs: every public function of generated/ (1-dof and the 2-link arm)
and c_runtime/ gives the same return code and bit-identical outputs when an output array is the
same as, or partly overlaps, an input array (parameter structs included) as with separate
buffers. Every (input, output) pair of every function, at every relative offset where they
overlap, in both precisions."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pytest
from test_core_errors import VALID
from test_runtime_plant import Plant, rest_state, scenario_config

from vsa2gen import gains, runtime
from vsa2gen.arm import description, library
from vsa2gen.arm.render import arm_file

SENTINEL = 777.0


@dataclass(frozen=True)
class Arg:
    """kind: 'in' (real array), 'struct' (pointer to a struct of n reals, ctype), 'out' (real
    array), 'scalar' (a real by value), 'int' (an int by value), 'obj' (a fresh object from make(lib) for every call)."""

    kind: str
    name: str
    n: int = 1
    ctype: str = ""
    make: Callable[[Any], Any] | None = None


def _call(lib, fname: str, args: tuple[Arg, ...], values: dict, alias: tuple[str, str, int] | None = None):
    """Call fname with `values`; alias = (input, output, d): the output starts d reals after the
    input, inside one buffer. Returns (rc, {output: values})."""
    ffi, real = lib.ffi, lib.real
    keep, cargs, outs = [], [], {}
    buf = pos_in = pos_out = None
    if alias:
        a_in, a_out, d = alias
        n_in = next(a.n for a in args if a.name == a_in)
        n_out = next(a.n for a in args if a.name == a_out)
        buf = ffi.new(f"{real}[{n_in + 2 * n_out}]", [SENTINEL] * (n_in + 2 * n_out))
        pos_in, pos_out = n_out, n_out + d
        for i, v in enumerate(values[a_in]):
            buf[pos_in + i] = float(v)
    for a in args:
        if a.kind in ("in", "struct"):
            if alias and a.name == alias[0]:
                ptr = buf + pos_in
            else:
                ptr = ffi.new(f"{real}[{a.n}]", [float(v) for v in values[a.name]])
                keep.append(ptr)
            cargs.append(ffi.cast(a.ctype + " *", ptr) if a.kind == "struct" else ptr)
        elif a.kind == "out":
            if alias and a.name == alias[1]:
                ptr = buf + pos_out
            else:
                ptr = ffi.new(f"{real}[{a.n}]", [SENTINEL] * a.n)
                keep.append(ptr)
            outs[a.name] = (ptr, a.n)
            cargs.append(ptr)
        elif a.kind == "scalar":
            cargs.append(float(values[a.name][0]))
        elif a.kind == "int":
            cargs.append(int(values[a.name][0]))
        else:
            obj = a.make(lib)
            keep.append(obj)
            cargs.append(obj)
    rc = int(getattr(lib.lib, fname)(*cargs))
    return rc, {k: [float(p[i]) for i in range(n)] for k, (p, n) in outs.items()}


def _check_all_pairs(lib, fname: str, args: tuple[Arg, ...], values: dict, expect_rc: int = 0) -> int:
    rc0, out0 = _call(lib, fname, args, values)
    assert rc0 == expect_rc, (fname, rc0)
    assert all(v != SENTINEL for o in out0.values() for v in o)
    n = 0
    for a_in in (a for a in args if a.kind in ("in", "struct")):
        for a_out in (a for a in args if a.kind == "out"):
            for d in range(-(a_out.n - 1), a_in.n):
                rc, out = _call(lib, fname, args, values, (a_in.name, a_out.name, d))
                assert rc == rc0 and out == out0, (fname, a_in.name, a_out.name, d, rc, out, out0)
                n += 1
    return n


# ---- 1-dof

P = Arg("struct", "p", 8, "vsa2_params")
RP = Arg("struct", "rp", 6, "vsa2_refparams")


def _observer(lib) -> Any:
    o = lib.ffi.new("vsa2_observer *")
    pv = lib.ffi.new("vsa2_params *")
    for name, v in zip(("r_over_l", "k1", "k2", "B", "D", "M", "Dq", "mgd"), VALID["p"]):
        setattr(pv, name, float(v))
    assert lib.lib.vsa2_observer_init(o, pv, 100.0, 1e-3, lib.ffi.new(f"{lib.real}[6]", list(VALID["x"]))) == 0
    return o


OBS = Arg("obj", "o", make=_observer)
ONE_DOF = {
    "vsa2_phi_max": (P, Arg("out", "phi_max")),
    "vsa2_spring": (P, Arg("int", "side"), Arg("scalar", "phi"), Arg("out", "s", 5)),
    "vsa2_outputs": (P, Arg("in", "x", 6), Arg("out", "y", 6), Arg("out", "b", 2), Arg("out", "A", 4)),
    "vsa2_track": (P, Arg("in", "kq", 4), Arg("in", "ks", 2), Arg("in", "x", 6), Arg("in", "qd", 5),
                   Arg("in", "sd", 3), Arg("out", "tau", 2)),
    "vsa2_track_aux": (P, Arg("in", "kq", 4), Arg("in", "ks", 2), Arg("in", "x", 6), Arg("in", "qd", 5),
                       Arg("in", "sd", 3), Arg("out", "tau", 2), Arg("out", "aux", 5)),
    "vsa2_react": (P, Arg("in", "kr", 3), Arg("scalar", "kR"), Arg("in", "ks", 2), Arg("in", "x", 6),
                   Arg("scalar", "r"), Arg("in", "sd", 3), Arg("out", "tau", 2)),
    "vsa2_react_aux": (P, Arg("in", "kr", 3), Arg("scalar", "kR"), Arg("in", "ks", 2), Arg("in", "x", 6),
                       Arg("scalar", "r"), Arg("in", "sd", 3), Arg("out", "tau", 2), Arg("out", "aux", 5)),
    "vsa2_reference": (RP, Arg("scalar", "t"), Arg("out", "qd", 5), Arg("out", "sd", 3)),
    "vsa2_robust": (P, Arg("in", "km", 2), Arg("in", "lim", 2), Arg("in", "x", 6), Arg("in", "qd", 5),
                    Arg("in", "sd", 3), Arg("in", "tj", 3), Arg("in", "phi0", 2), Arg("out", "tau", 2),
                    Arg("out", "phi", 2)),
    "vsa2_robust_aux": (P, Arg("in", "km", 2), Arg("in", "lim", 2), Arg("in", "x", 6), Arg("in", "qd", 5),
                        Arg("in", "sd", 3), Arg("in", "tj", 3), Arg("in", "phi0", 2), Arg("out", "tau", 2),
                        Arg("out", "phi", 2), Arg("out", "aux", 5), Arg("obj", "limited", make=lambda lib: lib.ffi.new("int *"))),
    "vsa2_observer_step": (OBS, Arg("in", "xs", 6), Arg("in", "tau_in", 2), Arg("out", "r_out")),
    "vsa2_observer_update": (OBS, Arg("in", "ph", 2), Arg("in", "tau_in", 2), Arg("out", "r_out")),
}
VALUES = {**VALID, "xs": VALID["x"] + 0.01, "tau_in": np.array([10.0, -4.0]), "ph": np.array([1.0, 0.5]),
          "km": np.array(gains.motor_gains(gains.ROBUST_MOTOR_POLES)), "lim": np.array([0.05, 1.05]),
          "tj": np.array([3.0, -2.0, 1.0]), "phi0": VALID["x"][:2] - VALID["x"][2] + 0.01}


@pytest.mark.parametrize("fname", list(ONE_DOF))
def test_one_dof_overlaps(lib, fname: str) -> None:
    assert _check_all_pairs(lib, fname, ONE_DOF[fname], VALUES) > 0


def test_one_dof_overlap_on_the_error_path(lib) -> None:
    """The lazy classification reads the inputs after the kernel: still the same code and zeros."""
    bad = dict(VALUES, x=np.array([0.75, -0.3, 0.2, 0.1, -0.2, np.nan]))
    for fname in ("vsa2_outputs", "vsa2_track_aux", "vsa2_react_aux"):
        _check_all_pairs(lib, fname, ONE_DOF[fname], bad, expect_rc=-1)
    far = dict(VALUES, x=np.array([2.0, -0.3, 0.2, 0.1, -0.2, 0.3]))  # phi1 = 1.8 > phi_max
    _check_all_pairs(lib, "vsa2_track", ONE_DOF["vsa2_track"], far, expect_rc=-2)


def test_documented_aliasing_example(lib) -> None:
    """vsa2_outputs(&P, x, x, b, A): y written over x gave wrong y[2..5] with VSA2_OK."""
    ffi = lib.ffi
    x = [0.9, -0.7, 0.1, 0.3, -0.2, 0.5]
    sep = lib.outputs(VALID["p"], x)[0]
    buf = ffi.new(f"{lib.real}[6]", x)
    b, A = ffi.new(f"{lib.real}[2]"), ffi.new(f"{lib.real}[4]")
    pv = ffi.new("vsa2_params *")
    for name, v in zip(("r_over_l", "k1", "k2", "B", "D", "M", "Dq", "mgd"), VALID["p"]):
        setattr(pv, name, float(v))
    assert lib.lib.vsa2_outputs(pv, buf, buf, b, A) == 0
    assert list(buf) == list(sep)


# ---- N-dof arm

@pytest.fixture(scope="module", params=["f64", "f32"])
def arm_lib(request):
    return library.load(description.load(arm_file("arm2")), request.param)


def _arm_values(alib) -> dict:
    arm, n = alib.arm, alib.n
    pm = np.array([link.vsa.phi_max for link in arm.links])
    x = np.concatenate([[0.3, -0.5] + 0.4 * pm, [0.3, -0.5] - 0.35 * pm, [0.3, -0.5], [0.5, -0.4, 0.2, 0.1, 0.3, -0.2]])
    return {"p": alib.pack(alib.default_params()), "x": x, "kq": np.tile([3.6e5, 6e4, 3.7e3, 100.0], (n, 1)).T.ravel(),
            "ks": np.tile([900.0, 60.0], (n, 1)).T.ravel(), "kr": np.tile([2.2e5, 1.4e4, 220.0], (n, 1)).T.ravel(),
            "kR": np.full(n, 2e5), "r": np.array([3.0, -1.0]), "qd": np.array([0.3, -0.5, 0.2, 0.1, 0, 0, 0, 0, 0, 0]),
            "sd": np.array([2000.0, 2500.0, 0, 0, 0, 0]), "xs": x + 0.01, "tau_in": np.array([10.0, -4.0, 3.0, 1.0])}


def _arm_observer(alib) -> Any:
    v = _arm_values(alib)
    o = alib.ffi.new("vsa2_arm2_observer *")
    ffi = alib.ffi
    assert alib.lib.vsa2_arm2_observer_init(o, alib.arm_params(v["p"]), ffi.new(f"{alib.real}[2]", [100.0, 50.0]),
                                            1e-3, ffi.new(f"{alib.real}[12]", list(v["x"]))) == 0
    return o


def _arm_functions(alib) -> dict:
    n, np_ = alib.n, alib.np
    AP = Arg("struct", "p", np_, "vsa2_arm2_params")
    return {
        "vsa2_arm2_phi_max": (AP, Arg("out", "phi_max", n)),
        "vsa2_arm2_rigid": (AP, Arg("in", "x", 6 * n), Arg("out", "M", n * n), Arg("out", "C", n * n), Arg("out", "g", n)),
        "vsa2_arm2_outputs": (AP, Arg("in", "x", 6 * n), Arg("out", "y", 6 * n), Arg("out", "b", 2 * n),
                              Arg("out", "A", 4 * n * n), Arg("out", "det")),
        "vsa2_arm2_track": (AP, Arg("in", "kq", 4 * n), Arg("in", "ks", 2 * n), Arg("in", "x", 6 * n),
                            Arg("in", "qd", 5 * n), Arg("in", "sd", 3 * n), Arg("out", "tau", 2 * n)),
        "vsa2_arm2_react": (AP, Arg("in", "kr", 3 * n), Arg("in", "kR", n), Arg("in", "ks", 2 * n), Arg("in", "x", 6 * n),
                            Arg("in", "r", n), Arg("in", "sd", 3 * n), Arg("out", "tau", 2 * n)),
        "vsa2_arm2_observer_step": (Arg("obj", "o", make=_arm_observer), Arg("in", "xs", 6 * n),
                                    Arg("in", "tau_in", 2 * n), Arg("out", "r_out", n)),
    }


@pytest.mark.parametrize("fname", ["vsa2_arm2_phi_max", "vsa2_arm2_rigid", "vsa2_arm2_outputs", "vsa2_arm2_track",
                                   "vsa2_arm2_react", "vsa2_arm2_observer_step"])
def test_arm_overlaps(arm_lib, fname: str) -> None:
    assert _check_all_pairs(arm_lib, fname, _arm_functions(arm_lib)[fname], _arm_values(arm_lib)) > 0


def test_arm_observer_init_from_its_own_fields(arm_lib) -> None:
    ffi, lib = arm_lib.ffi, arm_lib.lib
    v = _arm_values(arm_lib)
    o, ref = _arm_observer(arm_lib), _arm_observer(arm_lib)
    x0 = ffi.new(f"{arm_lib.real}[12]", list(v["x"]))
    assert lib.vsa2_arm2_observer_init(o, arm_lib.arm_params(v["p"]), o.kI, o.dt, x0) == 0
    assert bytes(ffi.buffer(o)) == bytes(ffi.buffer(ref))


# ---- runtime

PLANT = Plant()


def _runtime(rl) -> Any:
    x = rest_state(PLANT)
    rt = rl.runtime(scenario_config(runtime), x)
    for _ in range(20):
        rt.step(x)
    return rt.c


@pytest.fixture(scope="module", params=["f64", "f32"])
def rl(request):
    return runtime.load_runtime(request.param)


def test_runtime_step_overlaps(rl) -> None:
    x = np.array(rest_state(PLANT)) + np.array([0.001, -0.002, 0.0005, 0.3, -0.2, 0.1])
    args = (Arg("obj", "rt", make=_runtime), Arg("in", "x", 6), Arg("out", "tau", 2))
    assert _check_all_pairs(rl, "vsa2_step", args, {"x": x}) == 7  # offsets -1..5
    rc, out = _call(rl, "vsa2_step", args, {"x": x})
    assert rc == 0 and max(abs(v) for v in out["tau"]) > 1.0  # torques that matter
    # The example of the finding: tau over the rates, and tau over theta1, theta2.
    for d in (4, 0):
        assert _call(rl, "vsa2_step", args, {"x": x}, ("x", "tau", d)) == (rc, out)
