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
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import checks, compiled, gains
from .params import ALL_PARAMS, PAPER, Params, Reference
from .paths import c_runtime_dir

MODES = {0: "track", 1: "react", 2: "fault"}
STATE = "theta1, theta2, q [rad], dtheta1, dtheta2, dq [rad/s]"
FAULT_BITS = {1: "nonfinite", 2: "range", 4: "singular", 8: "saturated", 16: "guard", 32: "limited"}
LAWS = {"paper": 0, "robust": 1}  # VSA2_LAW_PAPER, VSA2_LAW_ROBUST


def fault_names(bits: int) -> list[str]:
    """The names of the VSA2_FAULT_* bits set in `bits` (vsa2_runtime.h), lowest bit first."""
    return [n for b, n in FAULT_BITS.items() if bits & b]

# VSA2_CFG_* ids of vsa2_runtime.h -> (field name, valid range as documented there).
CONFIG_FIELDS = {
    1: ("params", "see vsa2_params_check"),
    2: ("ref", "finite, with sigma_d between sigma_min = 4 sigma(0) and 4 sigma(phi_guard)"),
    3: ("dt", "> 0"),
    4: ("kq", "s^4 + kq3 s^3 + kq2 s^2 + kq1 s + kq0 Hurwitz"),
    5: ("ks", "s^2 + ks1 s + ks0 Hurwitz"),
    6: ("kr", "s^3 + kr2 s^2 + kr1 s + kr0 Hurwitz"),
    7: ("kR", ">= 0"),
    8: ("kI", "> 0"),
    9: ("r_coll", ">= 0"),
    10: ("r_filter_hz", ">= 0"),
    11: ("sigma_react", "sigma_min = 4 sigma(0) < sigma_react < 4 sigma(phi_guard)"),
    12: ("t_drop", "0 (a step) or >= dt"),
    13: ("tau_max", "> 0"),
    14: ("phi_guard", "0 < phi_guard < phi_max"),
    15: ("guard_omega", "0 < guard_omega * dt <= 0.5"),
    16: ("reaction_enabled", "0 or 1"),
    17: ("x0", "finite with |theta_i - q| < phi_max and theta1 > theta2 (antagonistic preload)"),
    18: ("law", "'paper' or 'robust'"),
    19: ("km", "k_p > 0 and k_d > 0 (s^2 + k_d s + k_p Hurwitz)"),
    20: ("phi_lim", "0 <= phi_lo < phi_hi < phi_guard"),
    21: ("retract", ">= 0"),
    22: ("t_retract", ">= 0"),
    23: ("t_start", ">= 0"),
    24: ("safe_damping", ">= 0 with safe_damping * dt <= B"),
    25: ("safe_rate", "> 0"),
    26: ("tau_contact_max", ">= 0"),
    27: ("ki_link", ">= 0 with ki_link * dt <= 0.1"),
    28: ("t_spring", "0 (off) or >= dt"),
    29: ("spring_range", "in [0, 0.5]"),
}


@dataclass(frozen=True)
class RuntimeConfig:
    """Configuration of the runtime (vsa2_runtime_config), in the preset's units.

    params: model parameters. ref: free-motion reference. dt: control period [s].
    kq = (kq0..kq3), ks = (ks0, ks1): tracking gains (13), lowest order first (vsa2gen.gains).
    kr = (k_q1, k_q2, k_q3), kR: reaction law (17). kI: observer gain [1/s].
    r_coll: detection threshold on |r_filtered| [torque]. r_filter_hz: first-order low-pass of the
    residual for detection and telemetry [Hz], 0 = off. sigma_react: stiffness after detection
    [torque/rad], reached by a C2 monotone ramp of t_drop [s] (0 = step). tau_max: motor torque
    limit [torque]. phi_guard: deflection bound [rad] held by a barrier of bandwidth guard_omega
    [1/s]. reaction_enabled: switch to the reaction on detection (False = detect only).
    law: "paper" ((12)+(13), reaction (17)) or "robust" (vsa2_robust, docs/robust.md). For the robust
    law only: km = (k_p [1/s^2], k_d [1/s]) of the motor loops (gains.motor_gains); phi_lim =
    (phi_lo, phi_hi) [rad], its deflection band; retract [rad] and t_retract [s], the reaction's move
    away from the contact; t_start [s], the bumpless start. Their defaults meet the robust law's
    acceptance at dt = 1e-3 and 1e-4 s with the paper preset (tests/test_sim_robust.py).
    safe_damping [torque s/rad], safe_rate [rad/s]: the safe output after a fatal fault, damping
    injection tau_i = -safe_damping dtheta_i (saturated) until both motor rates are below
    safe_rate, then zero torque (safe_damping = 0: zero torque at once).
    Robust law, contact and model error (docs/robust.md): tau_contact_max [torque], a bound on
    |tau_J| in contact (0 = the largest joint torque the band allows at sigma_d); ki_link [1/s], the
    link integrator's rate (0 = off); t_spring [s], the time constant of the online spring estimate
    (0 = off); spring_range, the bound |kf_i - 1| <= spring_range on its factors.

    Defaults: the paper's preset, gains and collision reaction (kI = 1e3, kR = 2e5, reaction
    poles gains.PAPER_REACTION) with the faster tracking poles gains.FIRMWARE_TRACKING at
    10 kHz (docs/findings.md: the paper's slower poles track poorly when sampled); r_coll, t_drop,
    tau_max, phi_guard and guard_omega are this project's choices (docs/runtime.md).
    """

    params: Params = PAPER
    ref: Reference = field(default_factory=Reference)
    dt: float = 1e-4
    kq: tuple[float, ...] = gains.FIRMWARE_TRACKING.gains()[0]
    ks: tuple[float, ...] = gains.FIRMWARE_TRACKING.gains()[1]
    kr: tuple[float, ...] = gains.reaction_gains(gains.PAPER_REACTION)
    kR: float = 2e5
    kI: float = 1e3
    r_coll: float = 5.0
    r_filter_hz: float = 0.0
    sigma_react: float = 2000.0
    t_drop: float = 0.05
    tau_max: float = 2000.0
    phi_guard: float = 1.1
    guard_omega: float = 200.0
    reaction_enabled: bool = True
    law: str = "paper"
    km: tuple[float, ...] = gains.motor_gains(gains.ROBUST_MOTOR_POLES)
    phi_lim: tuple[float, ...] = (0.05, 1.05)
    retract: float = 0.2
    t_retract: float = 0.2
    t_start: float = 0.5
    safe_damping: float = 200.0
    safe_rate: float = 0.5
    tau_contact_max: float = 0.0
    ki_link: float = 10.0
    t_spring: float = 0.1
    spring_range: float = 0.2

    def __post_init__(self) -> None:
        # Kinds, shapes and finiteness here (TypeError/ValueError naming the field, values stored
        # as floats); the ranges are the C check's (one set of rules).
        if not isinstance(self.params, Params):
            raise checks.invalid("runtime config field params", self.params, "a vsa2gen.params.Params", TypeError)
        if not isinstance(self.ref, Reference):
            raise checks.invalid("runtime config field ref", self.ref, "a vsa2gen.params.Reference", TypeError)
        if not isinstance(self.law, str) or self.law not in LAWS:
            raise ValueError(f"runtime config field law={self.law!r} is invalid: must be one of "
                             f"{', '.join(repr(k) for k in LAWS)}")
        for name, n in (("kq", 4), ("ks", 2), ("kr", 3), ("km", 2), ("phi_lim", 2)):
            v = checks.real_array(getattr(self, name), n, f"runtime config field {name}")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"runtime config field {name}={getattr(self, name)!r} is invalid: "
                                 f"must be {n} finite values")
            object.__setattr__(self, name, tuple(float(e) for e in v))
        if isinstance(self.reaction_enabled, (float, np.floating)) or self.reaction_enabled not in (0, 1):
            raise ValueError(f"runtime config field reaction_enabled={self.reaction_enabled!r} is invalid: "
                             "must be 0 or 1 (False or True)")
        for f in fields(self):
            if f.name in ("params", "ref", "kq", "ks", "kr", "km", "phi_lim", "reaction_enabled", "law"):
                continue
            raw = getattr(self, f.name)
            if isinstance(raw, (bool, np.bool_)):
                raise checks.invalid(f"runtime config field {f.name}", raw, "a real number, not a bool", TypeError)
            v = checks.real_scalar(raw, f"runtime config field {f.name}")
            if not math.isfinite(v):
                raise ValueError(f"runtime config field {f.name}={raw!r} is invalid: must be finite")
            object.__setattr__(self, f.name, v)

    def replace(self, **changes: Any) -> "RuntimeConfig":
        """A copy with `changes` (field=value) applied and validated again; TypeError for a name
        that is not a field."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain Python values (params and ref as dicts), e.g. for JSON."""
        d = asdict(self)
        d["params"] = self.params.as_dict()
        return d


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
        for spec, v in zip(ALL_PARAMS, cfg.params.as_tuple()):
            setattr(c.params, spec.name, v)
        for name, v in asdict(cfg.ref).items():
            setattr(c.ref, name, float(v))
        for name in ("kq", "ks", "kr", "km", "phi_lim"):
            arr = getattr(c, name)
            for i, v in enumerate(getattr(cfg, name)):
                arr[i] = float(v)
        for name in ("dt", "kR", "kI", "r_coll", "r_filter_hz", "sigma_react", "t_drop", "tau_max",
                     "phi_guard", "guard_omega", "retract", "t_retract", "t_start", "safe_damping", "safe_rate",
                     "tau_contact_max", "ki_link", "t_spring", "spring_range"):
            setattr(c, name, float(getattr(cfg, name)))
        c.reaction_enabled = 1 if cfg.reaction_enabled else 0
        c.law = LAWS[cfg.law]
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
    return compiled.vsa2_spec(extra_sources=[c / "vsa2_runtime.c"], extra_headers=[c / "vsa2_runtime.h"],
                              include_dirs=[c])


_CACHE: dict[str, RuntimeLib] = {}


def load_runtime(precision: str = "f64") -> RuntimeLib:
    """The runtime plus generated library in `precision` ("f64" or "f32"), compiled on first use
    (cached per process and on disk). ValueError for another precision."""
    if precision not in _CACHE:
        ffi, lib = compiled.build(runtime_spec(), precision)
        _CACHE[precision] = RuntimeLib(ffi, lib, precision)
    return _CACHE[precision]
