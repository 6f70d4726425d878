"""The arm's generated C called at the control rate without per-call conversions: every argument is a
preallocated numpy array whose cffi pointer is made once, so one call costs the C and one cffi crossing
(library.ArmLibrary checks and copies every argument, which costs more than the 1 kHz step of a 6-joint
arm itself). The caller writes the inputs in place (`k.x[:] = ...`) and reads the outputs' arrays.

    >>> k = KernelLoop(lib, p)                   # lib: vsa2gen.arm.library.ArmLibrary (double, paper law)
    >>> k.x[:] = x; k.qd[:] = qd; k.sd[:] = sd
    >>> rc = k.track()                           # k.tau

The robust law runs through the arm runtime instead (vsa2gen.arm.runtime), which holds its own buffers.
"""
from __future__ import annotations

from typing import Any

import numpy as np


class KernelLoop:
    """Buffers and bound calls of one arm's paper-law `_track`, `_react` and its observer; sizes as the
    header's (blocks of N)."""

    def __init__(self, lib: Any, p: Any):
        if lib.precision != "f64":
            raise ValueError(f"KernelLoop needs the double build, got {lib.precision!r}")
        n = lib.n
        self.n, self._lib, self._ffi, self._p = n, lib, lib.ffi, lib.arm_params(p)
        self._ptr: dict[str, Any] = {}
        for name, size in (("x", 6 * n), ("qd", 5 * n), ("sd", 3 * n), ("tau", 2 * n), ("kq", 4 * n), ("ks", 2 * n),
                           ("kr", 3 * n), ("kR", n), ("r", n)):
            arr = np.zeros(size)
            setattr(self, name, arr)
            self._ptr[name] = self._ffi.cast("double *", arr.ctypes.data)
        self._obs = None
        self._fn = {name: getattr(lib.lib, f"{lib.prefix}_{name}", None)
                    for name in ("track", "react", "observer_init", "observer_step")}

    def track(self) -> int:
        """tau = the paper's tracking law (12)+(13) at (x, qd[5N], sd) with kq, ks."""
        P = self._ptr
        return int(self._fn["track"](self._p, P["kq"], P["ks"], P["x"], P["qd"], P["sd"], P["tau"]))

    def react(self) -> int:
        """tau = the paper's reaction (17) at (x, r, sd) with kr, kR, ks."""
        P = self._ptr
        return int(self._fn["react"](self._p, P["kr"], P["kR"], P["ks"], P["x"], P["r"], P["sd"], P["tau"]))

    def observer_init(self, kI: np.ndarray, dt: float) -> int:
        """Residual (21) from the state in x, gains kI (N) [1/s], sample period dt [s]."""
        self._obs = self._ffi.new(f"{self._lib.prefix}_observer *")
        kI = np.ascontiguousarray(kI, dtype=float)
        self._kI = kI
        return int(self._fn["observer_init"](self._obs, self._p, self._ffi.cast("double *", kI.ctypes.data), dt,
                                             self._ptr["x"]))

    def observer_step(self) -> int:
        """r = residual step at (x, tau): tau must be the torque applied over the last period."""
        P = self._ptr
        return int(self._fn["observer_step"](self._obs, P["x"], P["tau"], P["r"]))
