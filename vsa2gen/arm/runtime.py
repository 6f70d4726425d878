"""The arm runtime (`vsa2_<arm>_runtime_init` / `_step` / `_telemetry`, generated into the arm's
vsa2_<arm>.{h,c} with the robust law; docs/arm.md, "Runtime") from Python, like vsa2gen.runtime
for 1 dof.

    >>> from vsa2gen.arm import runtime
    >>> rl = runtime.load_runtime("arm2", "f64")          # or an Arm; "f32" for float
    >>> cfg = rl.default_config(1e-3).replace(q_move=(0.5, 0.3), move_duration=1.5)
    >>> rt = rl.runtime(cfg, x0)                          # x0: (6N,), the arm's x layout
    >>> tau = rt.step(x)                                  # (2N,) {tau1[N], tau2[N]}
    >>> rt.telemetry()["mode_name"]
    'track'

The C code is the one implementation (simulation and firmware share it); this module marshals
values and turns the C check's field ids into messages naming the field and its range. Units are
the arm description's (shipped arms: torque N mm, stiffness N mm/rad, time s).
"""
from __future__ import annotations

import math
import os
from dataclasses import field, make_dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .. import checks, compiled
from ..paths import generated_dir
from . import description, library, render
from .description import Arm
from .runtime_fields import FIELDS, X0_ID, ArmField

MODES = {0: "track", 1: "react", 2: "fault"}
FAULT_BITS = {1: "nonfinite", 2: "range", 4: "singular", 8: "saturated", 16: "guard", 32: "limited"}
E_NONFINITE, E_RANGE, E_MODE = -1, -2, -4
RT_READY = 0x56534152  # the ready mark of a runtime accepted by init


def fault_names(bits: int) -> list[str]:
    """The names of the fault bits set in `bits`, lowest bit first."""
    return [n for b, n in FAULT_BITS.items() if bits & b]


def _joints(mask: int, n: int) -> list[int]:
    return [j for j in range(n) if mask >> j & 1]


class _ConfigMethods:
    """Methods of ArmRuntimeConfig (fields from runtime_fields.FIELDS)."""

    def __post_init__(self) -> None:
        # Kinds, sizes and finiteness here (the ranges are the C check's: one set of rules).
        for f in FIELDS:
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name)))

    def replace(self, **changes: Any) -> ArmRuntimeConfig:
        """A copy with `changes` applied, checked again (TypeError for an unknown name)."""
        return replace(self, **changes)  # type: ignore[type-var]

    def as_dict(self) -> dict[str, Any]:
        """Every field as plain Python values (for JSON)."""
        return {f.name: (list(getattr(self, f.name)) if f.size != "1" else getattr(self, f.name)) for f in FIELDS}


def _checked(f: ArmField, raw: Any) -> Any:
    name = f"arm runtime config field {f.name}"
    if f.kind == "int":
        if isinstance(raw, (bool, np.bool_)):
            raw = int(raw)
        if not isinstance(raw, (int, np.integer)) or raw not in (0, 1):
            raise ValueError(f"{name}={raw!r} is invalid: must be {f.range_text}")
        return int(raw)
    if f.size == "1":
        if isinstance(raw, (bool, np.bool_)):
            raise checks.invalid(name, raw, "a real number, not a bool", TypeError)
        v = checks.real_scalar(raw, name)
        if not math.isfinite(v):
            raise ValueError(f"{name}={raw!r} is invalid: must be finite")
        return v
    v = np.asarray(raw, dtype=float).ravel() if not isinstance(raw, str) else None
    if v is None or v.size == 0:
        raise checks.invalid(name, raw, "a sequence of real numbers", TypeError)
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}={raw!r} is invalid: must be finite values")
    return tuple(float(e) for e in v)


ArmRuntimeConfig = make_dataclass(
    "ArmRuntimeConfig", [(f.name, tuple if f.size != "1" else (int if f.kind == "int" else float), field())
                         for f in FIELDS], bases=(_ConfigMethods,), frozen=True,
    namespace={"__doc__": "Configuration of an arm runtime (vsa2_<arm>_runtime_config), the arm's units; make it "
                          "with ArmRuntimeLib.default_config(dt) and .replace(...). Ranges are checked by C.\n\n"
                          + "\n".join(f"{f.name} ({f.size}): {f.doc}{' [' + f.unit + ']' if f.unit else ''}; "
                                      f"{f.range_text}." for f in FIELDS)})
ArmRuntimeConfig.__module__ = __name__


class MoveRefused(RuntimeError):
    """vsa2_<arm>_runtime_target returned VSA2_E_MODE (attribute `code`): a move is under way, or
    the mode is not 'track'."""

    def __init__(self, code: int, message: str):
        self.code = code
        super().__init__(message)


class ArmRuntimeLib:
    """An arm's compiled C (kernels and runtime) in one precision; `lib` the ArmLibrary (its
    kernels' numpy wrappers), `ffi`/`c` raw cffi access. Make one with load_runtime()."""

    def __init__(self, lib: library.ArmLibrary):
        self.lib, self.ffi, self.c = lib, lib.ffi, lib.lib
        self.arm, self.n, self.prefix, self.precision = lib.arm, lib.n, lib.prefix, lib.precision
        self.dtype = lib.dtype
        self._fn = lambda name: getattr(self.c, f"{self.prefix}_{name}")

    def size(self, f: ArmField) -> int:
        return len(self.lib.fields) if f.size == "params" else f.length(self.n)

    def config_struct(self, cfg: ArmRuntimeConfig) -> Any:
        """A `vsa2_<arm>_runtime_config *` filled from cfg; ValueError for a per-joint field of the
        wrong length (naming it)."""
        c = self.ffi.new(f"{self.prefix}_runtime_config *")
        for f in FIELDS:
            v = getattr(cfg, f.name)
            if f.size == "params":
                ps = self.lib.arm_params(v)
                self.ffi.memmove(self.ffi.addressof(c, "params"), ps, self.ffi.sizeof(ps[0]))
            elif f.size == "1":
                setattr(c, f.name, v)
            else:
                m = f.length(self.n)
                if len(v) != m:
                    raise ValueError(f"arm runtime config field {f.name}={v!r} is invalid: must be {m} values "
                                     f"({f.size} for N = {self.n})")
                arr = getattr(c, f.name)
                for i, e in enumerate(v):
                    arr[i] = e
        return c

    def default_config(self, dt: float = 1e-3, **changes: Any) -> ArmRuntimeConfig:
        """The C defaults (vsa2_<arm>_runtime_config_default) at period dt [s], with `changes`
        applied; ValueError if the defaults do not hold at this dt."""
        c = self.ffi.new(f"{self.prefix}_runtime_config *")
        rc = self._fn("runtime_config_default")(c, checks.real_scalar(dt, "dt"))
        if rc != 0:
            raise ValueError(f"dt={dt!r} is invalid ({compiled.ERROR_NAMES.get(rc, rc)}): the arm runtime's "
                             "defaults need dt > 0 with guard_omega dt <= 0.5")
        vals: dict[str, Any] = {}
        for f in FIELDS:
            if f.size == "params":
                vals[f.name] = tuple(self.lib.pack(c.params))
            elif f.size == "1":
                vals[f.name] = int(getattr(c, f.name)) if f.kind == "int" else float(getattr(c, f.name))
            else:
                vals[f.name] = tuple(float(e) for e in getattr(c, f.name))
        return ArmRuntimeConfig(**vals).replace(**changes)

    def check(self, cfg: ArmRuntimeConfig, c: Any = None) -> None:
        """ValueError naming the first field vsa2_<arm>_runtime_config_check rejects."""
        c = self.config_struct(cfg) if c is None else c
        fid = self.ffi.new("int *")
        rc = self._fn("runtime_config_check")(c, fid)
        if rc != 0:
            raise _config_error(int(fid[0]), rc, cfg, self.precision)

    def runtime(self, cfg: ArmRuntimeConfig | None = None, x0: ArrayLike | None = None) -> ArmRuntime:
        """A new ArmRuntime initialised with cfg (default: default_config()) at x0 (6N,)."""
        rt = ArmRuntime(self)
        rt.init(cfg if cfg is not None else self.default_config(), x0)
        return rt


def _config_error(fid: int, rc: int, cfg: Any, precision: str, value: Any = None) -> ValueError:
    if fid == X0_ID:
        name, rng = "x0", ("finite, every deflection |theta_i,j - q_j| < phi_guard_j, theta1_j > theta2_j "
                           "(the antagonistic side)")
    elif 1 <= fid <= len(FIELDS):
        f = FIELDS[fid - 1]
        name, rng = f.name, f.range_text
    else:
        name, rng = "config", "valid"
    value = getattr(cfg, name, None) if value is None else value
    beyond = f" within the {precision} real type's range and" if rc == E_NONFINITE and fid != X0_ID else ""
    return ValueError(f"arm runtime config field {name}={value!r} is invalid ({compiled.ERROR_NAMES.get(rc, rc)}): "
                      f"must be{beyond} {rng}")


class ArmRuntime:
    """One caller-owned `vsa2_<arm>_runtime` with pre-allocated buffers.

    step(x) runs vsa2_<arm>_step and returns the torques (2N) in the library's dtype; fault codes
    do not raise (the runtime's documented behaviour: safe output, mode 'fault'); the last code is
    `rc`. Uninitialised (before a successful init, or after a failed one): mode 'uninit', step
    returns zero torques with rc VSA2_E_RANGE, telemetry() raises RuntimeError.
    """

    def __init__(self, rl: ArmRuntimeLib):
        self.rl, self.n = rl, rl.n
        ffi, n, real = rl.ffi, rl.n, rl.lib.real
        self.c = ffi.new(f"{rl.prefix}_runtime *")
        self._tel = ffi.new(f"{rl.prefix}_telemetry *")
        self._x = ffi.new(f"{real}[{6 * n}]")
        self._tau = ffi.new(f"{real}[{2 * n}]")
        self._q = ffi.new(f"{real}[{n}]")
        self._s = ffi.new(f"{real}[{n}]")
        self._xa = np.frombuffer(ffi.buffer(self._x), dtype=rl.dtype)
        self._taua = np.frombuffer(ffi.buffer(self._tau), dtype=rl.dtype)
        self._step = rl._fn("step")
        self.rc = E_RANGE
        self.cfg: Any = None
        self._state = f"theta1[{n}], theta2[{n}], q[{n}] [rad], dtheta1[{n}], dtheta2[{n}], dq[{n}] [rad/s]"

    def init(self, cfg: ArmRuntimeConfig, x0: ArrayLike) -> None:
        """Validate cfg and x0 (ValueError/TypeError naming the field) and reset the runtime
        (vsa2_<arm>_runtime_init: clock, observer, detection, faults)."""
        rc = E_RANGE
        try:
            if not isinstance(cfg, ArmRuntimeConfig):
                raise checks.invalid("cfg", cfg, "a vsa2gen.arm.runtime.ArmRuntimeConfig", TypeError)
            c = self.rl.config_struct(cfg)
            self.rl.check(cfg, c)
            x = checks.real_array(x0, 6 * self.n, "x0", self._state)
            self._xa[:] = x
            rc = self.rl._fn("runtime_init")(self.c, c, self._x)
            if rc != 0:
                raise _config_error(X0_ID, rc, cfg, self.rl.precision, x.tolist())
        except (TypeError, ValueError):
            self.rl._fn("runtime_init")(self.c, self.rl.ffi.NULL, self.rl.ffi.NULL)  # zeroed, not ready
            self.cfg, self.rc = None, rc
            raise
        self.cfg, self.rc = cfg, 0

    @property
    def ready(self) -> bool:
        return int(self.c.ready) == RT_READY

    @property
    def mode(self) -> str:
        """'track' (free motion), 'react' (after detection), 'fault' (latched), 'uninit'."""
        return MODES.get(int(self.c.mode), "?") if self.ready else "uninit"

    def step(self, x: ArrayLike) -> np.ndarray:
        """One control period: x measured now (6N,) -> motor torques (2N,) to hold until the next call."""
        if not (type(x) is np.ndarray and x.shape == (6 * self.n,) and x.dtype.kind == "f"):
            x = checks.real_array(x, 6 * self.n, "x", self._state)
        self._xa[:] = x
        self.rc = int(self._step(self.c, self._x, self._tau))
        return self._taua.copy()

    def step_applied(self, tau_applied: ArrayLike) -> int:
        """The torques really applied over the last period (2N,): the next step's residual uses
        them. Returns the C code (0, VSA2_E_NONFINITE, VSA2_E_RANGE uninitialised)."""
        self._taua[:] = checks.real_array(tau_applied, 2 * self.n, "tau_applied", "tau1[N], tau2[N] [torque]")
        return int(self.rl._fn("step_applied")(self.c, self._tau))

    def target(self, q_goal: ArrayLike, duration: float, sigma: ArrayLike | None = None) -> None:
        """A new move (vsa2_<arm>_runtime_target): the link reference goes from where it is at rest to
        q_goal (N,) [rad] over `duration` [s] (C4 smoothstep), the stiffness reference to sigma (N,)
        [torque/rad] (None: unchanged), starting at the next step. MoveRefused while a move is under
        way or outside mode 'track'; ValueError for a non-finite goal, duration <= 0 or a stiffness
        outside the band's range."""
        n = self.n
        qg = checks.real_array(q_goal, n, "q_goal", "link positions [rad]")
        for i in range(n):
            self._q[i] = qg[i]
        s = self.rl.ffi.NULL
        if sigma is not None:
            sv = checks.real_array(sigma, n, "sigma", "stiffness per joint [torque/rad]")
            for i in range(n):
                self._s[i] = sv[i]
            s = self._s
        d = checks.real_scalar(duration, "duration")
        rc = int(self.rl._fn("runtime_target")(self.c, self._q, s, d))
        if rc == E_MODE:
            raise MoveRefused(rc, f"move refused (VSA2_E_MODE): a move is under way or the mode is {self.mode!r}")
        if rc != 0:
            raise ValueError(f"move q_goal={qg.tolist()!r}, duration={d!r}, sigma={sigma!r} is invalid "
                             f"({compiled.ERROR_NAMES.get(rc, rc)}): must be finite, duration > 0, each sigma "
                             "inside the band's stiffness range S(phi_lo) .. S(phi_hi)")

    def telemetry(self) -> dict[str, Any]:
        """The last step's telemetry (vsa2_<arm>_runtime_telemetry) as plain Python values and
        numpy arrays (keys in docs/arm_runtime_api.md and docs/arm.md)."""
        t, n = self._tel, self.n
        rc = self.rl._fn("runtime_telemetry")(self.c, t)
        if rc != 0:
            raise RuntimeError(f"telemetry of an uninitialised arm runtime ({compiled.ERROR_NAMES.get(rc, rc)}): "
                               "init it first")
        arr = lambda v: np.array(list(v), dtype=float)
        faults, detected = int(t.faults), bool(t.detected)
        sd = arr(t.sd)
        return {
            "t": float(t.t), "steps": int(t.steps), "mode": int(t.mode), "mode_name": MODES.get(int(t.mode), "?"),
            "faults": faults, "fault_names": fault_names(faults), "fault_rc": int(t.fault_rc),
            "detected": detected, "k_detect": int(t.k_detect) if detected else None,
            "t_detect": float(t.t_detect) if detected else None,
            "detect_joints": _joints(int(t.detect_mask), n),
            "r": arr(t.r), "r_filtered": arr(t.r_filtered), "qd": arr(t.qd), "sd": sd, "sigma_ref": sd[:n].copy(),
            "tau": arr(t.tau), "tau_law": arr(t.tau_law), "tau_J": arr(t.tau_J), "phi_star": arr(t.phi_star),
            "limited": int(t.limited),
        }


_CACHE: dict[tuple[str, str, str, str], ArmRuntimeLib] = {}


def _write_atomic(files: dict[str, str], folder: Path) -> None:
    """Write the rendered files that differ, each by a rename: parallel workers (a campaign) that
    render the same arm never compile a half-written file."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        path = folder / name
        if not path.is_file() or path.read_text() != text:
            tmp = folder / f".{name}.{os.getpid()}.tmp"
            tmp.write_text(text)
            os.replace(tmp, path)


def load_runtime(arm: Arm | str = "arm2", precision: str = "f64", folder: Path | None = None,
                 opt: str = "-O2") -> ArmRuntimeLib:
    """The runtime of `arm` (an Arm, or a shipped arm's name) compiled from `folder` in `precision`,
    cached like library.load. folder=None: generated/ if it holds the arm's files, else the arm is
    rendered (robust law) into the build cache first (a URDF arm: `load_runtime(urdf.load(path))`)."""
    if folder is None:
        a = arm if isinstance(arm, Arm) else description.load(render.arm_file(arm))
        if not (generated_dir() / f"{a.prefix}.h").is_file():
            folder = compiled.build_dir() / "arm-src" / a.prefix
            _write_atomic(render.render(a, laws=("robust",)), folder)
        arm = a
    lib = library.load(arm, precision, folder, opt)
    key = (lib.prefix, precision, str(folder), opt)
    if key not in _CACHE or _CACHE[key].lib is not lib:
        if not hasattr(lib.lib, f"{lib.prefix}_step"):
            raise ValueError(f"{lib.prefix} has no runtime: it was generated without the robust law "
                             "(--laws robust or robust,paper)")
        _CACHE[key] = ArmRuntimeLib(lib)
    return _CACHE[key]
