"""Compile an arm's generated C with cffi (with the 1-dof vsa2.c it shares a header with) and
call it with numpy arrays, like vsa2gen.compiled does for the 1-dof code.

    >>> from vsa2gen.arm import library
    >>> lib = library.load("arm2", "f64")        # generated/vsa2_arm2.{h,c}
    >>> y, b, A, det = lib.outputs(lib.default_params(), x)

Arrays are in the conventions of the header (blocks of N). Parameters are given as a sequence
of the packed values (description.param_values order), as an Arm, or as the cffi struct.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import compiled
from ..paths import generated_dir
from .render import arm_file
from .description import Arm, param_fields, param_values
from .description import load as load_arm


def spec(prefix: str, folder: Path | None = None, opt: str = "-O2") -> compiled.BuildSpec:
    """Build spec of <folder>/<prefix>.{h,c} together with generated/vsa2.{h,c}, strict flags
    and optimisation `opt` (-O0 compiles large arms several times faster, for tests)."""
    g = generated_dir()
    folder = folder or g
    return compiled.BuildSpec(prefix, (g / "vsa2.h", folder / f"{prefix}.h"),
                              (g / "vsa2.c", folder / f"{prefix}.c"), (folder, g), compiled.STRICT_CFLAGS + (opt,))


class ArmLibrary(compiled.Library):
    """numpy wrappers of one arm's C API (and, inherited, of the 1-dof API it is linked with).

    n: joints; fields: the params struct layout (from the Arm given, which must be the one the
    C was generated from). Methods raise compiled.Vsa2Error on errors unless check=False, which
    returns (rc, outputs) with the zeroed outputs the C code wrote.
    """

    def __init__(self, ffi: Any, lib: Any, precision: str, arm: Arm):
        super().__init__(ffi, lib, precision)
        self.arm, self.n, self.prefix = arm, arm.n, arm.prefix
        self.fields = param_fields(arm)
        self.np = sum(f.size for f in self.fields)

    def _fn(self, name: str) -> Any:
        return getattr(self.lib, f"{self.prefix}_{name}")

    def arm_params(self, p: Arm | Sequence[float] | Any) -> Any:
        """The cffi params struct from an Arm, packed values, or a struct (returned as is)."""
        if isinstance(p, self.ffi.CData):
            return p
        vals = param_values(p) if isinstance(p, Arm) else [float(v) for v in p]
        if len(vals) != self.np:
            raise ValueError(f"params must have {self.np} values, got {len(vals)}")
        s = self.ffi.new(f"{self.prefix}_params *")
        i = 0
        for f in self.fields:
            arr = getattr(s, f.name)
            for k in range(f.size):
                arr[k] = vals[i]
                i += 1
        return s

    def default_params(self) -> Any:
        s = self.ffi.new(f"{self.prefix}_params *")
        rc = self._fn("default_params")(s)
        if rc != 0:
            raise compiled.Vsa2Error(f"{self.prefix}_default_params", rc)
        return s

    def pack(self, s: Any) -> np.ndarray:
        """Packed values (param_values order) of a params struct."""
        return np.array([getattr(s, f.name)[k] for f in self.fields for k in range(f.size)], dtype=float)

    def arm_params_check(self, p: Any) -> int:
        return int(self._fn("params_check")(self.arm_params(p)))

    def arm_phi_max(self, p: Any, check: bool = True) -> Any:
        c, out = self._out(self.n)
        rc = self._fn("phi_max")(self.arm_params(p), c)
        return self._ret(f"{self.prefix}_phi_max", rc, out, check)

    def rigid(self, p: Any, x: Any, check: bool = True) -> Any:
        n = self.n
        cx, _ = self._in(x, 6 * n, "x")
        (cM, M), (cC, C), (cg, g) = self._out(n * n), self._out(n * n), self._out(n)
        rc = self._fn("rigid")(self.arm_params(p), cx, cM, cC, cg)
        return self._ret(f"{self.prefix}_rigid", rc, (M.reshape(n, n), C.reshape(n, n), g), check)

    def inverse_dynamics(self, p: Any, q: Any, dq: Any, ddq: Any, check: bool = True) -> Any:
        """M(q) ddq + C(q, dq) dq + g(q) (N) by the generated recursive Newton-Euler."""
        n = self.n
        ins = [self._in(a, n, k)[0] for a, k in ((q, "q"), (dq, "dq"), (ddq, "ddq"))]
        ct, tau = self._out(n)
        rc = self._fn("inverse_dynamics")(self.arm_params(p), *ins, ct)
        return self._ret(f"{self.prefix}_inverse_dynamics", rc, tau, check)

    def arm_outputs(self, p: Any, x: Any, check: bool = True) -> Any:
        n = self.n
        cx, _ = self._in(x, 6 * n, "x")
        (cy, y), (cb, b), (cA, A) = self._out(6 * n), self._out(2 * n), self._out(4 * n * n)
        det = self.ffi.new(f"{self.real} *")
        rc = self._fn("outputs")(self.arm_params(p), cx, cy, cb, cA, det)
        return self._ret(f"{self.prefix}_outputs", rc, (y, b, A.reshape(2 * n, 2 * n), float(det[0])), check)

    def arm_track(self, p: Any, kq: Any, ks: Any, x: Any, qd: Any, sd: Any, check: bool = True) -> Any:
        n = self.n
        ins = [self._in(a, m, k)[0] for a, m, k in ((kq, 4 * n, "kq"), (ks, 2 * n, "ks"), (x, 6 * n, "x"),
                                             (qd, 5 * n, "qd"), (sd, 3 * n, "sd"))]
        ct, tau = self._out(2 * n)
        rc = self._fn("track")(self.arm_params(p), *ins, ct)
        return self._ret(f"{self.prefix}_track", rc, tau, check)

    def arm_react(self, p: Any, kr: Any, kR: Any, ks: Any, x: Any, r: Any, sd: Any, check: bool = True) -> Any:
        n = self.n
        ins = [self._in(a, m, k)[0] for a, m, k in ((kr, 3 * n, "kr"), (kR, n, "kR"), (ks, 2 * n, "ks"), (x, 6 * n, "x"),
                                             (r, n, "r"), (sd, 3 * n, "sd"))]
        ct, tau = self._out(2 * n)
        rc = self._fn("react")(self.arm_params(p), *ins, ct)
        return self._ret(f"{self.prefix}_react", rc, tau, check)

    def arm_robust_aux(self, p: Any, km: Any, lim: Any, x: Any, qd: Any, sd: Any, tj: Any, phi0: Any,
                       check: bool = True) -> Any:
        """Robust law: (tau[2N], phi[2N], ff[3N], limited bit mask); km = (k_p[N], k_d[N]) or (k_p, k_d)
        for every joint, lim = (phi_lo[N], phi_hi[N]) or (phi_lo, phi_hi), tj 3N or 0."""
        n = self.n
        km, lim = (np.repeat(np.asarray(v, float), n) if np.size(v) == 2 and n > 1 else v for v in (km, lim))
        tj = np.zeros(3 * n) if np.isscalar(tj) and tj == 0 else tj
        ins = [self._in(a, m, k)[0] for a, m, k in ((km, 2 * n, "km"), (lim, 2 * n, "lim"), (x, 6 * n, "x"),
                                             (qd, 5 * n, "qd"), (sd, 3 * n, "sd"), (tj, 3 * n, "tj"),
                                             (phi0, 2 * n, "phi0"))]
        (ct, tau), (cp, phi), (cf, ff) = self._out(2 * n), self._out(2 * n), self._out(3 * n)
        limited = self.ffi.new("unsigned int *")
        rc = self._fn("robust_aux")(self.arm_params(p), *ins, ct, cp, cf, limited)
        return self._ret(f"{self.prefix}_robust_aux", rc, (tau, phi, ff, int(limited[0])), check)

    def arm_robust(self, p: Any, km: Any, lim: Any, x: Any, qd: Any, sd: Any, tj: Any, phi0: Any,
                   check: bool = True) -> Any:
        """Robust law through {prefix}_robust: (tau[2N], phi[2N]); arguments as arm_robust_aux."""
        n = self.n
        km, lim = (np.repeat(np.asarray(v, float), n) if np.size(v) == 2 and n > 1 else v for v in (km, lim))
        tj = np.zeros(3 * n) if np.isscalar(tj) and tj == 0 else tj
        ins = [self._in(a, m, k)[0] for a, m, k in ((km, 2 * n, "km"), (lim, 2 * n, "lim"), (x, 6 * n, "x"),
                                             (qd, 5 * n, "qd"), (sd, 3 * n, "sd"), (tj, 3 * n, "tj"),
                                             (phi0, 2 * n, "phi0"))]
        (ct, tau), (cp, phi) = self._out(2 * n), self._out(2 * n)
        rc = self._fn("robust")(self.arm_params(p), *ins, ct, cp)
        return self._ret(f"{self.prefix}_robust", rc, (tau, phi), check)

    def arm_observer(self, p: Any, kI: Any, dt: float, x0: Any) -> "ArmObserver":
        return ArmObserver(self, p, kI, dt, x0)


class ArmObserver:
    """The C vector residual (21); step(x, tau) returns r (N)."""

    def __init__(self, lib: ArmLibrary, p: Any, kI: Any, dt: float, x0: Any):
        self._lib = lib
        n = lib.n
        self.c = lib.ffi.new(f"{lib.prefix}_observer *")
        ckI, _ = lib._in(kI if np.ndim(kI) else [lib._scalar(kI, "kI")] * n, n, "kI")
        cx, _ = lib._in(x0, 6 * n, "x0")
        rc = lib._fn("observer_init")(self.c, lib.arm_params(p), ckI, lib._scalar(dt, "dt"), cx)
        if rc != 0:
            raise compiled.Vsa2Error(f"{lib.prefix}_observer_init", rc)

    def step(self, x: Any, tau: Any, check: bool = True) -> Any:
        lib, n = self._lib, self._lib.n
        cx, _ = lib._in(x, 6 * n, "x")
        ct, _ = lib._in(tau, 2 * n, "tau")
        cr, r = lib._out(n)
        rc = lib._fn("observer_step")(self.c, cx, ct, cr)
        return compiled.Library._ret(f"{lib.prefix}_observer_step", rc, r, check)


_CACHE: dict[tuple[str, str, str], ArmLibrary] = {}


def load(arm: Arm | str = "arm2", precision: str = "f64", folder: Path | None = None,
         opt: str = "-O2") -> ArmLibrary:
    """The compiled library of `arm` (an Arm, or the name of a shipped arm under arms/) from
    `folder` (default generated/), compiled on first use and cached by source hash."""
    if isinstance(arm, str):
        arm = load_arm(arm_file(arm))
    key = (arm.prefix, precision, str(folder), opt)
    if key not in _CACHE or _CACHE[key].arm != arm:
        ffi, lib = compiled.build(spec(arm.prefix, folder, opt), precision)
        _CACHE[key] = ArmLibrary(ffi, lib, precision, arm)
    return _CACHE[key]
