"""The firmware runtime `c_runtime/vsa2_runtime.c` (the firmware's supervisor, docs/runtime.md) from Python.

    >>> from vsa2gen import runtime
    >>> rl = runtime.load_runtime("f64")                # or "f32"
    >>> rt = rl.runtime(runtime.RuntimeConfig(), x0)    # validates, then vsa2_runtime_init
    >>> tau = rt.step(x)                                # one control period (vsa2_step)
    >>> rt.telemetry()["mode_name"]
    'track'

The C code is the one implementation of the supervisor (simulation and firmware share it);
this module only marshals values. Validation rules live in C (`vsa2_runtime_config_check`);
errors are re-raised here naming the field and its valid range. Units are those of the
parameter preset (paper: torque N mm, inertia kg m mm, stiffness N mm/rad, time s).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import asdict, field, make_dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import checks, compiled
from .params import ALL_PARAMS, Params, Reference
from .paths import c_runtime_dir, generated_dir
from .runtime_spec import OTHER_IDS, RUNTIME_CONFIG, ConfigField, OneOf, laws

MODES = {0: "track", 1: "react", 2: "fault"}
STATE = "theta1, theta2, q [rad], dtheta1, dtheta2, dq [rad/s]"
FAULT_BITS = {1: "nonfinite", 2: "range", 4: "singular", 8: "saturated", 16: "guard", 32: "limited"}
LAWS = laws()  # {"paper": VSA2_LAW_PAPER, "robust": VSA2_LAW_ROBUST}


def fault_names(bits: int) -> list[str]:
    """The names of the VSA2_FAULT_* bits set in `bits` (vsa2_runtime.h), lowest bit first."""
    return [n for b, n in FAULT_BITS.items() if bits & b]

# VSA2_CFG_* id -> (field name, valid range), from the spec table (vsa2gen/runtime_spec.py).
CONFIG_FIELDS: dict[int, tuple[str, str]] = dict(sorted(
    [(f.id, (f.name, f.range_text)) for f in RUNTIME_CONFIG] + [(o.id, (o.name, o.range_text)) for o in OTHER_IDS]))


class _RuntimeConfigMethods:
    """The methods of RuntimeConfig (its fields come from RUNTIME_CONFIG, see _config_class)."""

    def __post_init__(self) -> None:
        # Kinds, shapes and finiteness here (TypeError/ValueError naming the field, values stored
        # as floats); the ranges are the C check's (one set of rules), but for an int field's
        # values, which must fit a C int.
        for f in RUNTIME_CONFIG:
            value = _checked(f, getattr(self, f.name))
            object.__setattr__(self, f.name, value)

    def replace(self, **changes: Any) -> "RuntimeConfig":
        """A copy with `changes` (field=value) applied and validated again; TypeError for a name
        that is not a field."""
        return replace(self, **changes)  # type: ignore[type-var]

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain Python values (params and ref as dicts), e.g. for JSON."""
        d = asdict(self)  # type: ignore[call-overload]
        d["params"] = self.params.as_dict()  # type: ignore[attr-defined]
        return d


_KIND_TYPES = {"params": Params, "ref": Reference, "real": float, "int": int, "enum": str}


def _checked(f: ConfigField, raw: Any) -> Any:
    """raw as the value of field f: its kind checked (TypeError/ValueError naming the field)."""
    name = f"runtime config field {f.name}"
    if f.kind in ("params", "ref"):
        if not isinstance(raw, _KIND_TYPES[f.kind]):
            raise checks.invalid(name, raw, f"a vsa2gen.params.{_KIND_TYPES[f.kind].__name__}", TypeError)
        return raw
    if f.kind == "enum":
        if not isinstance(raw, str) or raw not in f.values:
            raise ValueError(f"{name}={raw!r} is invalid: must be one of {', '.join(repr(k) for k in f.values)}")
        return raw
    if f.kind == "int":  # an integer that fits a C int, and one of its values if the rule lists them
        ok = isinstance(raw, (numbers.Integral, np.integer, np.bool_)) and -2**31 <= raw < 2**31
        if not ok or (isinstance(f.rule, OneOf) and not f.rule.accepts(raw)):
            raise ValueError(f"{name}={raw!r} is invalid: must be {f.range_text}")
        return raw
    if f.size:
        v = checks.real_array(raw, f.size, name)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name}={raw!r} is invalid: must be {f.size} finite values")
        return tuple(float(e) for e in v)
    if isinstance(raw, (bool, np.bool_)):
        raise checks.invalid(name, raw, "a real number, not a bool", TypeError)
    v = checks.real_scalar(raw, name)
    if not math.isfinite(v):
        raise ValueError(f"{name}={raw!r} is invalid: must be finite")
    return v


def _annotation(f: ConfigField) -> Any:
    return tuple[float, ...] if f.size else _KIND_TYPES[f.kind]


def _config_class() -> type:
    """The frozen dataclass RuntimeConfig: one field per spec entry (its default), in the C
    struct's order; __post_init__ checks kinds and finiteness."""
    doc = ("Configuration of the runtime (vsa2_runtime_config), in the preset's units, made from the\n"
           "spec table vsa2gen.runtime_spec.RUNTIME_CONFIG (docs/runtime.md). Ranges are checked by C\n"
           "(RuntimeLib.check, Runtime.init). Fields of a law are read and checked only under it.\n\n"
           + "\n".join(f"{f.name}: {'(' + f.law + ' law) ' if f.law else ''}{f.doc}"
                       f"{' [' + f.unit + ']' if f.unit else ''}; {f.range_text}." for f in RUNTIME_CONFIG)
           + "\n\nDefaults (vsa2_runtime_config_default in C, the same table): the paper's preset, gains and\n"
           "collision reaction (kI = 1e3, kR = 2e5, reaction poles gains.PAPER_REACTION) with the faster\n"
           "tracking poles gains.FIRMWARE_TRACKING at 10 kHz (docs/findings.md); r_coll, t_drop, tau_max,\n"
           "phi_guard and guard_omega are this project's choices (docs/runtime.md); the robust law's meet\n"
           "its acceptance at dt = 1e-3 and 1e-4 s with the paper preset (tests/test_sim_robust.py).\n")
    cls = make_dataclass("RuntimeConfig", [(f.name, _annotation(f), field(default=f.default)) for f in RUNTIME_CONFIG],
                         bases=(_RuntimeConfigMethods,), frozen=True, namespace={"__doc__": doc})
    cls.__module__ = __name__
    return cls


RuntimeConfig = _config_class()


class RuntimeLib:
    """The runtime compiled with the generated C in one precision ("f64"/"f32"; `dtype` the
    matching numpy type); `ffi`, `lib` give raw cffi access. Make one with load_runtime()."""

    def __init__(self, ffi: Any, lib: Any, precision: str):
        self.ffi, self.lib, self.precision = ffi, lib, precision
        self.real, _, self.dtype = compiled.PRECISIONS[precision]

    def config(self, cfg: RuntimeConfig | None = None, **changes: Any) -> Any:
        """A `vsa2_runtime_config *` filled from cfg (default RuntimeConfig()) with `changes` applied."""
        cfg = (cfg or RuntimeConfig()).replace(**changes)
        c = self.ffi.new("vsa2_runtime_config *")
        for f in RUNTIME_CONFIG:
            v = getattr(cfg, f.name)
            if f.kind == "params":
                for spec, pv in zip(ALL_PARAMS, v.as_tuple()):
                    setattr(c.params, spec.name, pv)
            elif f.kind == "ref":
                for name, rv in asdict(v).items():
                    setattr(c.ref, name, float(rv))
            elif f.kind == "enum":
                setattr(c, f.name, f.values.index(v))
            elif f.kind == "int":
                setattr(c, f.name, int(v))
            elif f.size:
                arr = getattr(c, f.name)
                for i, e in enumerate(v):
                    arr[i] = float(e)
            else:
                setattr(c, f.name, float(v))
        return c

    def check(self, cfg: RuntimeConfig, c: Any = None) -> None:
        """Raise ValueError naming the first field vsa2_runtime_config_check rejects (c: cfg's
        `vsa2_runtime_config *` if already built)."""
        c = self.config(cfg) if c is None else c
        fid = self.ffi.new("int *")
        rc = self.lib.vsa2_runtime_config_check(c, fid)
        if rc != 0:
            raise _config_error(int(fid[0]), rc, cfg)

    def runtime(self, cfg: RuntimeConfig | None = None, x0: ArrayLike | None = None) -> "Runtime":
        """A new Runtime initialised with cfg (default RuntimeConfig()) at the initial state x0,
        shape (6,) (theta1, theta2, q [rad], rates [rad/s]). ValueError naming the first field
        the C check rejects, or x0."""
        rt = Runtime(self)
        rt.init(cfg or RuntimeConfig(), x0)
        return rt


def _config_error(fid: int, rc: int, cfg: RuntimeConfig, value: Any = None) -> ValueError:
    name, rng = CONFIG_FIELDS.get(fid, ("config", "valid"))
    value = getattr(cfg, name, None) if value is None else value
    shown = f"={value!r}" if value is not None else ""
    return ValueError(f"runtime config field {name}{shown} is invalid ({compiled.ERROR_NAMES.get(rc, rc)}): "
                      f"must be {rng}")


class Runtime:
    """One caller-owned `vsa2_runtime` with pre-allocated buffers.

    `step(x)` runs vsa2_step and returns the torques (a new 2-array in the library's dtype);
    fault codes do not raise: they are the runtime's documented behaviour (zero torques, mode
    'fault'); the last return code is `rc`.
    """

    def __init__(self, rl: RuntimeLib):
        self.rl = rl
        ffi = rl.ffi
        self.c = ffi.new("vsa2_runtime *")
        self._x = ffi.new(f"{rl.real}[6]")
        self._tau = ffi.new(f"{rl.real}[2]")
        self._tel = ffi.new("vsa2_telemetry *")
        self._xa = np.frombuffer(ffi.buffer(self._x), dtype=rl.dtype)
        self._taua = np.frombuffer(ffi.buffer(self._tau), dtype=rl.dtype)
        self._step = rl.lib.vsa2_step
        self.rc = 0
        self.cfg: RuntimeConfig | None = None

    def init(self, cfg: RuntimeConfig, x0: ArrayLike) -> None:
        """Validate cfg and x0 (ValueError naming the field) and reset the runtime (vsa2_runtime_init)."""
        if not isinstance(cfg, RuntimeConfig):
            raise checks.invalid("cfg", cfg, "a vsa2gen.runtime.RuntimeConfig", TypeError)
        c = self.rl.config(cfg)
        self.rl.check(cfg, c)
        x = checks.real_array(x0, 6, "x0", STATE)
        self._xa[:] = x
        rc = self.rl.lib.vsa2_runtime_init(self.c, c, self._x)
        if rc != 0:
            raise _config_error(17, rc, cfg, x.tolist())
        self.cfg = cfg
        self.rc = 0

    def step(self, x: ArrayLike) -> np.ndarray:
        """One control period (vsa2_step): the state x measured now, shape (6,) (theta1, theta2,
        q [rad], dtheta1, dtheta2, dq [rad/s]) -> motor torques, shape (2,) [torque], to hold
        until the next call. Never raises for a bad measurement value (NaN, out of range): the
        runtime latches a fault (mode 'fault', the safe output, `rc` the code), as the firmware
        does; a wrong shape or kind of x raises, naming x."""
        if not (type(x) is np.ndarray and x.shape == (6,) and x.dtype.kind == "f"):  # fast path: as checked
            x = checks.real_array(x, 6, "x", STATE)
        self._xa[:] = x
        self.rc = self._step(self.c, self._x, self._tau)
        return self._taua.copy()

    def step_applied(self, tau_applied: Any) -> int:
        """Report the torques really applied over the last period (vsa2_step_applied): the next
        step's observer uses them. Returns the C code (0, or -1 for a non-finite torque)."""
        self._taua[:] = checks.real_array(tau_applied, 2, "tau_applied", "tau1, tau2 [torque]")
        return int(self.rl.lib.vsa2_step_applied(self.c, self._tau))

    def spring_reset(self) -> int:
        """Restart the robust law's spring estimate at the model's springs (vsa2_runtime_spring_reset)."""
        return int(self.rl.lib.vsa2_runtime_spring_reset(self.c))

    @property
    def mode(self) -> str:
        """The current mode: 'track' (free motion), 'react' (after detection) or 'fault' (latched)."""
        return MODES.get(int(self.c.mode), str(int(self.c.mode)))

    def telemetry(self) -> dict[str, Any]:
        """The last step's telemetry (vsa2_runtime_telemetry) as plain Python values."""
        t = self._tel
        self.rl.lib.vsa2_runtime_telemetry(self.c, t)
        faults = int(t.faults)
        return {
            "t": float(t.t), "r": float(t.r), "r_filtered": float(t.r_filtered),
            "t_detect": float(t.t_detect) if t.detected else None, "sigma_ref": float(t.sigma_ref),
            "qd": np.array(list(t.qd)), "sd": np.array(list(t.sd)), "tau_J": float(t.tau_J),
            "tau": np.array(list(t.tau)), "tau_law": np.array(list(t.tau_law)),
            "tau_link": float(t.tau_link), "kf": np.array(list(t.kf)),
            "mode": int(t.mode), "mode_name": MODES.get(int(t.mode), "?"), "faults": faults,
            "fault_names": fault_names(faults), "detected": bool(t.detected),
            "fault_rc": int(t.fault_rc), "steps": int(t.steps),
            "k_detect": int(t.k_detect) if t.detected else None,
        }


def runtime_spec() -> compiled.BuildSpec:
    """The build of c_runtime/vsa2_runtime.c with generated/vsa2.c (compiled.build's input)."""
    c = c_runtime_dir()
    return compiled.vsa2_spec(extra_sources=[c / "vsa2_runtime.c"],
                              extra_headers=[generated_dir() / "vsa2_runtime_config.h", c / "vsa2_runtime.h"],
                              include_dirs=[c])


_CACHE: dict[str, RuntimeLib] = {}


def load_runtime(precision: str = "f64") -> RuntimeLib:
    """The runtime plus generated library in `precision` ("f64" or "f32"), compiled on first use
    (cached per process and on disk). ValueError for another precision."""
    if precision not in _CACHE:
        ffi, lib = compiled.build(runtime_spec(), precision)
        _CACHE[precision] = RuntimeLib(ffi, lib, precision)
    return _CACHE[precision]
