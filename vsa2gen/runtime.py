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
FAULT_BITS = {1: "nonfinite", 2: "range", 4: "singular", 8: "saturated", 16: "guard", 32: "limited", 64: "stale"}
E_MODE = -4  # VSA2_E_MODE: vsa2_runtime_command refused (profile reference, reaction or fault mode)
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
           + "\n".join(f"{f.name}: {'(' + f.gate_text[:-2] + ') ' if f.law else ''}{f.doc}"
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
        `vsa2_runtime_config *` if already built). RuntimeConfig holds finite values only, so a
        field C sees as non-finite is one beyond the precision's range (1e39 in float): VSA2_E_RANGE."""
        c = self.config(cfg) if c is None else c
        fid = self.ffi.new("int *")
        rc = self.lib.vsa2_runtime_config_check(c, fid)
        if rc != 0:
            raise _config_error(int(fid[0]), E_RANGE if rc == E_NONFINITE else rc, cfg,
                                beyond=self.precision if rc == E_NONFINITE else None)

    def runtime(self, cfg: RuntimeConfig | None = None, x0: ArrayLike | None = None) -> "Runtime":
        """A new Runtime initialised with cfg (default RuntimeConfig()) at the initial state x0,
        shape (6,) (theta1, theta2, q [rad], rates [rad/s]). ValueError naming the first field
        the C check rejects, or x0."""
        rt = Runtime(self)
        rt.init(cfg or RuntimeConfig(), x0)
        return rt


def _config_error(fid: int, rc: int, cfg: RuntimeConfig, value: Any = None, beyond: str | None = None) -> ValueError:
    name, rng = CONFIG_FIELDS.get(fid, ("config", "valid"))
    value = getattr(cfg, name, None) if value is None else value
    shown = f"={value!r}" if value is not None else ""
    rng = f"within the range of the {beyond} runtime's real type and {rng}" if beyond else rng
    return ValueError(f"runtime config field {name}{shown} is invalid ({compiled.ERROR_NAMES.get(rc, rc)}): "
                      f"must be {rng}")


E_NONFINITE, E_RANGE = -1, -2  # VSA2_E_NONFINITE, VSA2_E_RANGE
RT_READY = 0x56534152  # vsa2_runtime.ready of a runtime accepted by vsa2_runtime_init
_F32_MAX = float(np.finfo(np.float32).max)
_F32_MAX_SQ = _F32_MAX * _F32_MAX  # finite in double
class CommandRefused(RuntimeError):
    """vsa2_runtime_command returned VSA2_E_MODE (attribute `code`): no commands with a profile
    reference, nor in mode 'react' or 'fault'."""

    def __init__(self, code: int, message: str):
        self.code = code
        super().__init__(message)


class InvalidCommand(ValueError):
    """vsa2_runtime_command refused a value (attribute `code`: VSA2_E_NONFINITE or VSA2_E_RANGE);
    the message names the field and its range."""

    def __init__(self, code: int, message: str):
        self.code = code
        super().__init__(message)


class Runtime:
    """One caller-owned `vsa2_runtime` with pre-allocated buffers.

    `step(x)` runs vsa2_step and returns the torques (a new 2-array in the library's dtype);
    fault codes do not raise: they are the runtime's documented behaviour (zero torques, mode
    'fault'); the last return code is `rc`.

    Uninitialised (made without init, or after an init that raised): the C runtime is zeroed and
    not ready (vsa2_step refuses it: VSA2_E_RANGE, zero torques), `cfg` is None, `mode` is
    'uninit', `rc` the code of the failure (VSA2_E_RANGE for a wrong kind or shape) and
    telemetry() raises RuntimeError. A failed init never leaves the previous configuration running.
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
        self._f32 = rl.precision == "f32"
        self.rc = E_RANGE
        self._cmd: Any = None
        self.cfg: RuntimeConfig | None = None

    def init(self, cfg: RuntimeConfig, x0: ArrayLike) -> None:
        """Validate cfg and x0 (TypeError/ValueError naming the field) and reset the runtime
        (vsa2_runtime_init). On failure the runtime is uninitialised (see the class), whatever
        ran before."""
        rc = E_RANGE
        try:
            if not isinstance(cfg, RuntimeConfig):
                raise checks.invalid("cfg", cfg, "a vsa2gen.runtime.RuntimeConfig", TypeError)
            c = self.rl.config(cfg)
            self.rl.check(cfg, c)  # VSA2_E_RANGE: a RuntimeConfig holds finite values only
            x = self._fit(checks.real_array(x0, 6, "x0", STATE))
            self._xa[:] = x
            rc = self.rl.lib.vsa2_runtime_init(self.c, c, self._x)
            if rc != 0:
                raise _config_error(17, rc, cfg, x.tolist())
        except (TypeError, ValueError):
            self.rl.lib.vsa2_runtime_init(self.c, self.rl.ffi.NULL, self.rl.ffi.NULL)  # zeroed, not ready
            self.cfg, self.rc = None, rc
            raise
        self.cfg = cfg
        self.rc = 0

    def _fit(self, x: np.ndarray) -> np.ndarray:
        """x for the library's real type: in float, finite values beyond its range are clamped to
        +-FLT_MAX, so that the runtime sees them as the finite out-of-range values they are
        (VSA2_E_RANGE) instead of the inf a cast makes of them (VSA2_E_NONFINITE)."""
        # x.x <= FLT_MAX^2 (one BLAS call, 0.8 us against 2-4 us for an elementwise test) holds for
        # every x without such values (and fails for NaN/inf, which the slow path passes on as they are).
        if self._f32 and not x.dot(x) <= _F32_MAX_SQ:
            x = np.where(np.isfinite(x), np.clip(x, -_F32_MAX, _F32_MAX), x)
        return x

    @property
    def ready(self) -> bool:
        """True once init succeeded (the C runtime's ready mark)."""
        return int(self.c.ready) == RT_READY

    def step(self, x: ArrayLike) -> np.ndarray:
        """One control period (vsa2_step): the state x measured now, shape (6,) (theta1, theta2,
        q [rad], dtheta1, dtheta2, dq [rad/s]) -> motor torques, shape (2,) [torque], to hold
        until the next call. Never raises for a bad measurement value (NaN, out of range): the
        runtime latches a fault (mode 'fault', the safe output, `rc` the code), as the firmware
        does; a wrong shape or kind of x raises, naming x."""
        if not (type(x) is np.ndarray and x.shape == (6,) and x.dtype.kind == "f"):  # fast path: as checked
            x = checks.real_array(x, 6, "x", STATE)
        self._xa[:] = self._fit(x) if self._f32 else x
        self.rc = self._step(self.c, self._x, self._tau)
        return self._taua.copy()

    def step_applied(self, tau_applied: Any) -> int:
        """Report the torques really applied over the last period (vsa2_step_applied): the next
        step's observer uses them. Returns the C code (0, or -1 for a non-finite torque)."""
        self._taua[:] = self._fit(checks.real_array(tau_applied, 2, "tau_applied", "tau1, tau2 [torque]"))
        return int(self.rl.lib.vsa2_step_applied(self.c, self._tau))

    def command(self, q: float, sigma: float, dq: float = 0.0) -> None:
        """A new target for commanded motion (vsa2_runtime_command; RuntimeConfig(reference="command")):
        link position q [rad], stiffness sigma [torque/rad], arrival velocity dq [rad/s] (0: a goal
        at rest; else a streamed setpoint). The next step re-plans from the reference's own state.
        InvalidCommand (a ValueError) naming the field and its range for a refused value (the runtime
        unchanged);
        CommandRefused (code VSA2_E_MODE) for a profile reference or mode 'react' or 'fault'."""
        values = {"q": checks.real_scalar(q, "command q"), "dq": checks.real_scalar(dq, "command dq"),
                  "sigma": checks.real_scalar(sigma, "command sigma")}
        if self._cmd is None:
            self._cmd = self.rl.ffi.new("vsa2_command *")
        self._cmd.q, self._cmd.dq, self._cmd.sigma = values["q"], values["dq"], values["sigma"]
        rc = int(self.rl.lib.vsa2_runtime_command(self.c, self._cmd))
        if rc == E_MODE:
            raise CommandRefused(rc, f"command refused (VSA2_E_MODE): the runtime takes no commands with reference "
                                     f"{self.cfg.reference if self.cfg else None!r} in mode {self.mode!r} "
                                     "(re-init from the measured state to resume commanded motion)")
        if rc != 0:
            raise self._command_error(rc, values)

    def _command_error(self, rc: int, v: dict[str, float]) -> InvalidCommand:
        """The first field the C check refused, with its range (the limits the runtime holds)."""
        lim = self.c.plan.lim
        ranges = {"q": (f"in [q_min, q_max] = [{lim.q_range[0]:g}, {lim.q_range[1]:g}] rad",
                        lambda x: lim.q_range[0] <= x <= lim.q_range[1]),
                  "dq": (f"|dq| <= v_max = {lim.v_max:g} rad/s", lambda x: abs(x) <= lim.v_max),
                  "sigma": (f"in ({lim.sigma_range[0]:g}, {lim.sigma_range[1]:g}) torque/rad, the stiffness the "
                            f"{self.cfg.law if self.cfg else ''} law can give", lambda x: lim.sigma_range[0] < x < lim.sigma_range[1])}
        for name, (text, ok) in ranges.items():
            if not (math.isfinite(v[name]) and ok(v[name])):
                return InvalidCommand(rc, f"command {name}={v[name]!r} is invalid ({compiled.ERROR_NAMES.get(rc, rc)}): "
                                          f"must be finite and {text}")
        return InvalidCommand(rc, f"command {v!r} is invalid ({compiled.ERROR_NAMES.get(rc, rc)})")
    def spring_reset(self) -> int:
        """Restart the robust law's spring estimate at the model's springs (vsa2_runtime_spring_reset)."""
        return int(self.rl.lib.vsa2_runtime_spring_reset(self.c))

    @property
    def mode(self) -> str:
        """The current mode: 'track' (free motion), 'react' (after detection), 'fault' (latched), or
        'uninit' before a successful init."""
        if not self.ready:
            return "uninit"
        return MODES.get(int(self.c.mode), str(int(self.c.mode)))

    def telemetry(self) -> dict[str, Any]:
        """The last step's telemetry (vsa2_runtime_telemetry) as plain Python values; RuntimeError
        for an uninitialised runtime (the C call's VSA2_E_RANGE: it has no telemetry)."""
        t = self._tel
        rc = self.rl.lib.vsa2_runtime_telemetry(self.c, t)
        if rc != 0:
            raise RuntimeError(f"telemetry of an uninitialised runtime (vsa2_runtime_telemetry: "
                               f"{compiled.ERROR_NAMES.get(rc, rc)}): init it first")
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
    return compiled.vsa2_spec(extra_sources=[c / "vsa2_runtime.c"],  # includes vsa2_plan.c, rt_*.c
                              extra_headers=[generated_dir() / "vsa2_runtime_config.h", c / "vsa2_plan.h",
                                             c / "vsa2_runtime.h"],
                              include_dirs=[c])


_CACHE: dict[str, RuntimeLib] = {}


def load_runtime(precision: str = "f64") -> RuntimeLib:
    """The runtime plus generated library in `precision` ("f64" or "f32"), compiled on first use
    (cached per process and on disk). ValueError for another precision."""
    if precision not in _CACHE:
        ffi, lib = compiled.build(runtime_spec(), precision)
        _CACHE[precision] = RuntimeLib(ffi, lib, precision)
    return _CACHE[precision]
