"""Compile the generated C with cffi (double or float) and call it with numpy arrays.

    >>> from vsa2gen import compiled
    >>> lib = compiled.load("f64")            # or "f32"
    >>> y, b, A = lib.outputs(params, x)

Builds are cached under `build/cffi/` of the checkout (or $VSA2GEN_BUILD_DIR, else
~/.cache/vsa2gen), keyed by a hash of every source, header and flag: editing generated/ or
c_runtime/ triggers a rebuild, nothing else does. Builds land atomically, so concurrent
test processes never import a half-written module.
"""
from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .params import ALL_PARAMS, Params
from .paths import generated_dir, repo_root

PRECISIONS: Mapping[str, tuple[str, tuple[str, ...], type]] = {
    "f64": ("double", (), np.float64),
    "f32": ("float", ("-DVSA2_SINGLE_PRECISION",), np.float32),
}

# The strict flag set of the core issue; builds for tests use it too, so a warning fails them.
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wshadow", "-Wmissing-prototypes",
                 "-Wdouble-promotion", "-Wfloat-conversion")

ERROR_NAMES = {0: "VSA2_OK", -1: "VSA2_E_NONFINITE", -2: "VSA2_E_RANGE", -3: "VSA2_E_SINGULAR"}

_API = re.compile(r"/\* vsa2gen:api-begin[^\n]*\n(.*?)/\* vsa2gen:api-end \*/", re.S)


class Vsa2Error(RuntimeError):
    """A generated C function returned an error code (attribute `code`)."""

    def __init__(self, function: str, code: int):
        self.code = code
        super().__init__(f"{function} returned {ERROR_NAMES.get(code, code)} ({code})")


def build_dir() -> Path:
    env = os.environ.get("VSA2GEN_BUILD_DIR")
    if env:
        return Path(env)
    root = repo_root()
    return root / "build" if root else Path.home() / ".cache" / "vsa2gen"


def cdef_from_header(text: str, real: str, real_name: str = "vsa2_real") -> str:
    """The cffi declarations: the header's api block, with the real type fixed."""
    m = _API.search(text)
    if not m:
        raise ValueError("header has no /* vsa2gen:api-begin */ ... /* vsa2gen:api-end */ block")
    return f"typedef {real} {real_name};\n{m.group(1)}"


@dataclass(frozen=True)
class BuildSpec:
    """What to compile: headers whose api blocks form the cdef (in order) and the C sources."""

    name: str
    headers: tuple[Path, ...]
    sources: tuple[Path, ...]
    include_dirs: tuple[Path, ...] = ()
    cflags: tuple[str, ...] = field(default=STRICT_CFLAGS + ("-O2",))


def vsa2_spec(extra_sources: Sequence[Path] = (), extra_headers: Sequence[Path] = (),
              include_dirs: Sequence[Path] = ()) -> BuildSpec:
    g = generated_dir()
    return BuildSpec("vsa2", (g / "vsa2.h", *extra_headers), (g / "vsa2.c", *extra_sources),
                     (g, *include_dirs))


def _digest(spec: BuildSpec, flags: Sequence[str]) -> str:
    h = hashlib.sha256()
    for p in (*spec.headers, *spec.sources):
        h.update(str(p.name).encode())
        h.update(p.read_bytes())
    for d in spec.include_dirs:  # headers that sources include but the cdef does not list
        for hdr in sorted(Path(d).glob("*.h")):
            h.update(hdr.read_bytes())
    h.update(" ".join(flags).encode())
    return h.hexdigest()[:16]


def compile_object(src: Path, obj: Path, flags: Sequence[str], include_dirs: Sequence[Path]) -> Path:
    """Compile one C source to a position-independent object; raises with the compiler's message."""
    cmd = [os.environ.get("CC", "cc"), "-c", "-fPIC", *flags, *(f"-I{d}" for d in include_dirs), str(src), "-o", str(obj)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling {src} failed:\n{' '.join(cmd)}\n{res.stderr}")
    return obj


def build(spec: BuildSpec, precision: str = "f64") -> tuple[Any, Any]:
    """Compile (or reuse) `spec` in `precision`; returns cffi's (ffi, lib)."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r} is invalid: must be one of {', '.join(PRECISIONS)}")
    import cffi

    real, defines, _ = PRECISIONS[precision]
    flags = (*spec.cflags, *defines)
    modname = f"_{spec.name}_{precision}_{_digest(spec, flags)}"
    outdir = build_dir() / "cffi"
    so = next(iter(sorted(outdir.glob(f"{modname}.*.so"))), None) if outdir.is_dir() else None
    if so is None:
        ffi = cffi.FFI()
        ffi.cdef("\n".join(cdef_from_header(h.read_text(), real) if i == 0 else
                           _API.search(h.read_text()).group(1)  # type: ignore[union-attr]
                           for i, h in enumerate(spec.headers)))
        includes = "".join(f'#include "{h.name}"\n' for h in spec.headers)
        outdir.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f"{modname}.", dir=outdir))
        try:
            # Our sources get the strict flags; cffi's own glue is compiled with its defaults.
            objects = [compile_object(src, tmp / f"{src.stem}.o", flags, spec.include_dirs) for src in spec.sources]
            ffi.set_source(modname, includes, include_dirs=[str(d) for d in spec.include_dirs],
                           extra_compile_args=list(defines), extra_objects=[str(o) for o in objects],
                           libraries=["m"])
            built = Path(ffi.compile(tmpdir=str(tmp), verbose=False))
            so = outdir / built.name
            os.replace(built, so)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    loader = importlib.machinery.ExtensionFileLoader(modname, str(so))
    mod_spec = importlib.util.spec_from_file_location(modname, str(so), loader=loader)
    module = importlib.util.module_from_spec(mod_spec)  # type: ignore[arg-type]
    loader.exec_module(module)
    return module.ffi, module.lib


def _params_values(p: Params | Mapping[str, float] | Sequence[float]) -> list[float]:
    if isinstance(p, Params):
        return list(p.as_tuple())
    if isinstance(p, Mapping):
        return [float(p[s.name]) for s in ALL_PARAMS]
    vals = [float(v) for v in p]
    if len(vals) != len(ALL_PARAMS):
        raise ValueError(f"params must have {len(ALL_PARAMS)} values ({', '.join(s.name for s in ALL_PARAMS)})")
    return vals


class Library:
    """numpy-friendly wrappers of the generated C API in one precision.

    Methods raise Vsa2Error on a non-zero return code; pass check=False to get (rc, outputs)
    instead (outputs are then the zeroed arrays the C code wrote). Arrays are returned in the
    library's precision (`dtype`). `ffi` and `lib` give raw access.
    """

    def __init__(self, ffi: Any, lib: Any, precision: str):
        self.ffi, self.lib, self.precision = ffi, lib, precision
        self.dtype = PRECISIONS[precision][2]
        self.real = PRECISIONS[precision][0]

    # -- marshalling
    def params(self, p: Params | Mapping[str, float] | Sequence[float]) -> Any:
        s = self.ffi.new("vsa2_params *")
        for spec, v in zip(ALL_PARAMS, _params_values(p)):
            setattr(s, spec.name, v)
        return s

    def _in(self, a: Any, n: int) -> tuple[Any, np.ndarray]:
        arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64).astype(self.dtype).reshape(-1))
        if arr.size != n:
            raise ValueError(f"expected {n} values, got {arr.size}")
        return self.ffi.from_buffer(f"{self.real}[]", arr), arr

    def _out(self, n: int) -> tuple[Any, np.ndarray]:
        arr = np.zeros(n, dtype=self.dtype)
        return self.ffi.from_buffer(f"{self.real}[]", arr, require_writable=True), arr

    @staticmethod
    def _ret(name: str, rc: int, outs: Any, check: bool) -> Any:
        if check:
            if rc != 0:
                raise Vsa2Error(name, rc)
            return outs
        return rc, outs

    # -- API
    def params_check(self, p: Any) -> int:
        return int(self.lib.vsa2_params_check(self.params(p)))

    def phi_max(self, p: Any, check: bool = True) -> Any:
        out = self.ffi.new(f"{self.real} *")
        rc = self.lib.vsa2_phi_max(self.params(p), out)
        return self._ret("vsa2_phi_max", rc, float(out[0]), check)

    def spring(self, p: Any, phi: float, check: bool = True) -> Any:
        cs, s = self._out(5)
        rc = self.lib.vsa2_spring(self.params(p), float(phi), cs)
        return self._ret("vsa2_spring", rc, s, check)

    def outputs(self, p: Any, x: Any, check: bool = True) -> Any:
        cx, _ = self._in(x, 6)
        (cy, y), (cb, b), (cA, A) = self._out(6), self._out(2), self._out(4)
        rc = self.lib.vsa2_outputs(self.params(p), cx, cy, cb, cA)
        return self._ret("vsa2_outputs", rc, (y, b, A.reshape(2, 2)), check)

    def track(self, p: Any, kq: Any, ks: Any, x: Any, qd: Any, sd: Any, check: bool = True) -> Any:
        ins = [self._in(a, n)[0] for a, n in ((kq, 4), (ks, 2), (x, 6), (qd, 5), (sd, 3))]
        ct, tau = self._out(2)
        rc = self.lib.vsa2_track(self.params(p), *ins, ct)
        return self._ret("vsa2_track", rc, tau, check)

    def track_aux(self, p: Any, kq: Any, ks: Any, x: Any, qd: Any, sd: Any, check: bool = True) -> Any:
        """(tau, aux) with aux = (p_sum, h, tau_J1, tau_J2, ddq) at x."""
        ins = [self._in(a, n)[0] for a, n in ((kq, 4), (ks, 2), (x, 6), (qd, 5), (sd, 3))]
        (ct, tau), (ca_, aux) = self._out(2), self._out(5)
        rc = self.lib.vsa2_track_aux(self.params(p), *ins, ct, ca_)
        return self._ret("vsa2_track_aux", rc, (tau, aux), check)

    def react(self, p: Any, kr: Any, kR: float, ks: Any, x: Any, r: float, sd: Any, check: bool = True) -> Any:
        ckr, cks, cx, csd = (self._in(a, n)[0] for a, n in ((kr, 3), (ks, 2), (x, 6), (sd, 3)))
        ct, tau = self._out(2)
        rc = self.lib.vsa2_react(self.params(p), ckr, float(kR), cks, cx, float(r), csd, ct)
        return self._ret("vsa2_react", rc, tau, check)

    def react_aux(self, p: Any, kr: Any, kR: float, ks: Any, x: Any, r: float, sd: Any,
                  check: bool = True) -> Any:
        """(tau, aux) with aux = (p_sum, h, tau_J1, tau_J2, ddq) at x."""
        ckr, cks, cx, csd = (self._in(a, n)[0] for a, n in ((kr, 3), (ks, 2), (x, 6), (sd, 3)))
        (ct, tau), (ca_, aux) = self._out(2), self._out(5)
        rc = self.lib.vsa2_react_aux(self.params(p), ckr, float(kR), cks, cx, float(r), csd, ct, ca_)
        return self._ret("vsa2_react_aux", rc, (tau, aux), check)

    def refparams(self, rp: Mapping[str, float] | Sequence[float]) -> Any:
        names = ("q_init", "q_amp", "a", "t_mid", "sigma_init", "sigma_drop")
        vals = [float(rp[n]) for n in names] if isinstance(rp, Mapping) else [float(v) for v in rp]
        s = self.ffi.new("vsa2_refparams *")
        for n, v in zip(names, vals):
            setattr(s, n, v)
        return s

    def reference(self, rp: Any, t: float, check: bool = True) -> Any:
        (cq, qd), (cs, sd) = self._out(5), self._out(3)
        rc = self.lib.vsa2_reference(self.refparams(rp), float(t), cq, cs)
        return self._ret("vsa2_reference", rc, (qd, sd), check)

    def observer(self, p: Any, kI: float, dt: float, x0: Any) -> "Observer":
        return Observer(self, p, kI, dt, x0)


class Observer:
    """The C momentum observer (15); `step(x, tau)` returns the residual r."""

    def __init__(self, lib: Library, p: Any, kI: float, dt: float, x0: Any):
        self._lib = lib
        self.c = lib.ffi.new("vsa2_observer *")
        cx, _ = lib._in(x0, 6)
        rc = lib.lib.vsa2_observer_init(self.c, lib.params(p), float(kI), float(dt), cx)
        if rc != 0:
            raise Vsa2Error("vsa2_observer_init", rc)

    def step(self, x: Any, tau: Any, check: bool = True) -> Any:
        cx, _ = self._lib._in(x, 6)
        ct, _ = self._lib._in(tau, 2)
        r = self._lib.ffi.new(f"{self._lib.real} *")
        rc = self._lib.lib.vsa2_observer_step(self.c, cx, ct, r)
        return Library._ret("vsa2_observer_step", rc, float(r[0]), check)

    def update(self, ph: Any, tau: Any, check: bool = True) -> Any:
        """Observer step from precomputed ph = (p_sum, h) at the new sample (aux[:2] of the laws)."""
        cph, _ = self._lib._in(ph, 2)
        ct, _ = self._lib._in(tau, 2)
        r = self._lib.ffi.new(f"{self._lib.real} *")
        rc = self._lib.lib.vsa2_observer_update(self.c, cph, ct, r)
        return Library._ret("vsa2_observer_update", rc, float(r[0]), check)


_CACHE: dict[str, Library] = {}


def load(precision: str = "f64") -> Library:
    """The generated 1-dof library in `precision` ("f64" or "f32"), compiled on first use."""
    if precision not in _CACHE:
        ffi, lib = build(vsa2_spec(), precision)
        _CACHE[precision] = Library(ffi, lib, precision)
    return _CACHE[precision]
