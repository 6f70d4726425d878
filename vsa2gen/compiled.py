"""Compile the generated C with cffi (double or float) and call it with numpy arrays.

    >>> from vsa2gen import compiled
    >>> lib = compiled.load("f64")            # or "f32"
    >>> y, b, A = lib.outputs(params, x)

Builds are cached under `build/cffi/` of the checkout (or $VSA2GEN_BUILD_DIR, else
~/.cache/vsa2gen), keyed by a hash of every source, header and flag: editing generated/ or
c_runtime/ triggers a rebuild, nothing else does. Builds land atomically, so concurrent
processes (parallel tests, campaign workers) never import a half-written module, and a lock
file per build makes them compile it once: the others wait and reuse it.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike

from . import checks
from .params import ALL_PARAMS, REFERENCE_FIELDS, Params
from .paths import generated_dir, repo_root

PRECISIONS: Mapping[str, tuple[str, tuple[str, ...], type]] = {
    "f64": ("double", (), np.float64),
    "f32": ("float", ("-DVSA2_SINGLE_PRECISION",), np.float32),
}

# The strict flag set of the core issue; builds for tests use it too, so a warning fails them.
STRICT_CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wshadow", "-Wmissing-prototypes",
                 "-Wdouble-promotion", "-Wfloat-conversion")

ERROR_NAMES = {0: "VSA2_OK", -1: "VSA2_E_NONFINITE", -2: "VSA2_E_RANGE", -3: "VSA2_E_SINGULAR",
               -4: "VSA2_E_MODE"}  # the last: vsa2_runtime_command only (vsa2_runtime.h)

_API = re.compile(r"/\* vsa2gen:api-begin[^\n]*\n(.*?)/\* vsa2gen:api-end \*/", re.S)


class Vsa2Error(RuntimeError):
    """A generated C function returned an error code (attribute `code`)."""

    def __init__(self, function: str, code: int):
        self.code = code
        super().__init__(f"{function} returned {ERROR_NAMES.get(code, code)} ({code})")


def build_dir() -> Path:
    """Cache folder of the cffi builds: $VSA2GEN_BUILD_DIR, else build/ of the checkout, else
    ~/.cache/vsa2gen (an installed package)."""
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
    link_args: tuple[str, ...] = ()   # extra linker arguments (a shared library the sources call)


def vsa2_spec(extra_sources: Sequence[Path] = (), extra_headers: Sequence[Path] = (),
              include_dirs: Sequence[Path] = ()) -> BuildSpec:
    """The build of generated/vsa2.{h,c}, plus extra sources/headers (whose api blocks join the
    cdef) and include folders (e.g. the firmware runtime)."""
    g = generated_dir()
    return BuildSpec("vsa2", (g / "vsa2.h", *extra_headers), (g / "vsa2.c", *extra_sources),
                     (g, *include_dirs))


def _digest(spec: BuildSpec, flags: Sequence[str]) -> str:
    h = hashlib.sha256()
    for p in (*spec.headers, *spec.sources):
        h.update(str(p.name).encode())
        h.update(p.read_bytes())
    for d in spec.include_dirs:  # headers (and parts, like c_runtime/vsa2_plan.c) that sources include
        for hdr in sorted([*Path(d).glob("*.h"), *Path(d).glob("*.c")]):
            h.update(hdr.read_bytes())
    h.update(" ".join((*flags, *spec.link_args)).encode())
    return h.hexdigest()[:16]


def compile_object(src: Path, obj: Path, flags: Sequence[str], include_dirs: Sequence[Path]) -> Path:
    """Compile one C source to a position-independent object; raises with the compiler's message."""
    cmd = [os.environ.get("CC", "cc"), "-c", "-fPIC", *flags, *(f"-I{d}" for d in include_dirs), str(src), "-o", str(obj)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling {src} failed:\n{' '.join(cmd)}\n{res.stderr}")
    return obj


def build(spec: BuildSpec, precision: str = "f64") -> tuple[Any, Any]:
    """Compile (or reuse from the cache) `spec` in `precision` ("f64" or "f32"); returns cffi's
    (ffi, lib). ValueError for an unknown precision, RuntimeError with the compiler's message
    if compiling fails."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r} is invalid: must be one of {', '.join(PRECISIONS)}")
    real, defines, _ = PRECISIONS[precision]
    flags = (*spec.cflags, *defines)
    modname = f"_{spec.name}_{precision}_{_digest(spec, flags)}"
    outdir = build_dir() / "cffi"
    so = _built(outdir, modname)
    if so is None:
        outdir.mkdir(parents=True, exist_ok=True)
        with _lock(outdir / f"{modname}.lock"):
            so = _built(outdir, modname) or _compile_module(spec, modname, real, defines, flags, outdir)
    loader = importlib.machinery.ExtensionFileLoader(modname, str(so))
    mod_spec = importlib.util.spec_from_file_location(modname, str(so), loader=loader)
    module = importlib.util.module_from_spec(mod_spec)  # type: ignore[arg-type]
    loader.exec_module(module)
    return module.ffi, module.lib


def _built(outdir: Path, modname: str) -> Path | None:
    """The cached extension module of `modname`, if built."""
    return next(iter(sorted(outdir.glob(f"{modname}.*.so"))), None) if outdir.is_dir() else None


@contextlib.contextmanager
def _lock(path: Path) -> Iterator[None]:
    """An exclusive lock on `path` (POSIX flock; held until the block ends), so that concurrent
    processes (campaign workers, parallel tests) compile one build once and the others reuse it.
    Without fcntl it is a no-op: the atomic rename alone keeps the cache consistent."""
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _compile_module(spec: BuildSpec, modname: str, real: str, defines: Sequence[str], flags: Sequence[str],
                    outdir: Path) -> Path:
    """Compile `spec` into outdir/modname.*.so: built in a private temporary folder, then moved in
    with an atomic rename, so no process ever imports a half-written module."""
    import cffi

    ffi = cffi.FFI()
    ffi.cdef("\n".join(cdef_from_header(h.read_text(), real) if i == 0 else
                       _API.search(h.read_text()).group(1)  # type: ignore[union-attr]
                       for i, h in enumerate(spec.headers)))
    includes = "".join(f'#include "{h.name}"\n' for h in spec.headers)
    tmp = Path(tempfile.mkdtemp(prefix=f"{modname}.", dir=outdir))
    try:
        # Our sources get the strict flags; cffi's own glue is compiled with its defaults.
        objects = [compile_object(src, tmp / f"{src.stem}.o", flags, spec.include_dirs) for src in spec.sources]
        ffi.set_source(modname, includes, include_dirs=[str(d) for d in spec.include_dirs],
                       extra_compile_args=list(defines), extra_objects=[str(o) for o in objects],
                       extra_link_args=list(spec.link_args), libraries=["m"])
        built = Path(ffi.compile(tmpdir=str(tmp), verbose=False))
        so = outdir / built.name
        os.replace(built, so)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return so


ParamsLike = Union[Params, Mapping[str, float], Sequence[float]]
"""Model parameters: a Params, a mapping with exactly the fields of vsa2_params (r_over_l, k, B,
D, M, Dq, mgd; a "units" entry as in Params.as_dict() is allowed), or 7 numbers in that order."""

RefParamsLike = Union[Mapping[str, float], Sequence[float], Any]
"""Reference (18) parameters: a mapping with exactly REFERENCE_FIELDS, 6 numbers in that order, or a
dataclass with those fields (vsa2gen.runtime.Reference)."""

# Argument meanings for error messages (the header's conventions).
_MEANING = {
    "x": "theta1, theta2, q [rad], dtheta1, dtheta2, dq [rad/s]",
    "x0": "theta1, theta2, q [rad], dtheta1, dtheta2, dq [rad/s]",
    "kq": "k_q0, k_q1, k_q2, k_q3",
    "ks": "k_s0, k_s1",
    "kr": "k_q1, k_q2, k_q3",
    "qd": "q_d and its 4 derivatives",
    "sd": "sigma_d and its 2 derivatives",
    "tau": "tau1, tau2 [torque]",
    "ph": "p_sum, h",
}


def _params_values(p: ParamsLike, name: str = "p") -> list[float]:
    names = [s.name for s in ALL_PARAMS]
    if isinstance(p, Params):
        return list(p.as_tuple())
    if isinstance(p, Mapping):
        return checks.named_values({k: v for k, v in p.items() if k != "units"}, names, name)
    return checks.named_values(p, names, name)


def _ref_values(rp: RefParamsLike, name: str = "rp") -> list[float]:
    if is_dataclass(rp) and not isinstance(rp, type):
        rp = asdict(rp)
    return checks.named_values(rp, REFERENCE_FIELDS, name)


class Library:
    """numpy-friendly wrappers of the generated C API (generated/vsa2.h) in one precision.

    Units are those of the parameters (the paper's preset: torque N mm, inertia kg m mm,
    stiffness N mm/rad, angles rad, time s). Array arguments must have exactly the shape given
    in each method (a list or any array-like of real numbers); NaN and inf are passed to the C
    code, which answers them with VSA2_E_NONFINITE. Wrong shapes, strings, complex values,
    scalars for vectors, and mapping keys that are not fields raise ValueError/TypeError
    naming the argument (vsa2gen.checks) before any C call.

    Methods raise Vsa2Error on a non-zero return code; with check=False they return
    (rc, outputs) instead (the outputs then are the zeroed arrays the C code wrote). Returned
    arrays are new, in the library's precision (`dtype`: float64 or float32). `ffi` and `lib`
    give raw cffi access.
    """

    def __init__(self, ffi: Any, lib: Any, precision: str):
        self.ffi, self.lib, self.precision = ffi, lib, precision
        self.dtype = PRECISIONS[precision][2]
        self.real = PRECISIONS[precision][0]

    # -- marshalling
    def params(self, p: ParamsLike) -> Any:
        """A new `vsa2_params *` (cffi) filled from p (see ParamsLike). Values are not range
        checked here: that is vsa2_params_check's job (every API function calls it)."""
        s = self.ffi.new("vsa2_params *")
        for spec, v in zip(ALL_PARAMS, _params_values(p)):
            setattr(s, spec.name, v)
        return s

    def _in(self, a: Any, n: int, name: str = "array") -> tuple[Any, np.ndarray]:
        arr = checks.real_array(a, n, name, _MEANING.get(name, "")).astype(self.dtype)
        return self.ffi.from_buffer(f"{self.real}[]", arr), arr

    def _scalar(self, v: Any, name: str) -> float:
        return checks.real_scalar(v, name)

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

    def _laws_in(self, **arrays: Any) -> list[Any]:
        sizes = {"kq": 4, "ks": 2, "kr": 3, "x": 6, "qd": 5, "sd": 3, "km": 2, "lim": 2, "tj": 3, "phi0": 2}
        return [self._in(a, sizes[k], k)[0] for k, a in arrays.items()]

    # -- API
    def params_check(self, p: ParamsLike) -> int:
        """vsa2_params_check: 0 (VSA2_OK) if every parameter is finite and in range, else
        VSA2_E_NONFINITE (-1) or VSA2_E_RANGE (-2). Never raises for a bad value (only for a
        malformed p)."""
        return int(self.lib.vsa2_params_check(self.params(p)))

    def phi_max(self, p: ParamsLike, check: bool = True) -> float | tuple[int, float]:
        """Deflection limit phi_max = 2 asin(L/R) [rad] of the geometry (vsa2_phi_max)."""
        out = self.ffi.new(f"{self.real} *")
        rc = self.lib.vsa2_phi_max(self.params(p), out)
        return self._ret("vsa2_phi_max", rc, float(out[0]), check)

    def spring(self, p: ParamsLike, side: int, phi: float, check: bool = True) -> np.ndarray | tuple[int, np.ndarray]:
        """Side `side` (1 or 2: spring constant k1 or k2) of the transmission at deflection phi [rad]:
        shape (5,) array (beta [rad], T = k beta beta' [torque], sigma = T' [torque/rad],
        sigma' [torque/rad^2], sigma'' [torque/rad^3]). Vsa2Error (VSA2_E_RANGE) for |phi| >= phi_max
        or a side other than 1, 2; TypeError if side is not an int."""
        if isinstance(side, bool) or not isinstance(side, (int, np.integer)):
            raise TypeError(f"side = {side!r} is invalid: must be the int 1 or 2")
        cs, s = self._out(5)
        rc = self.lib.vsa2_spring(self.params(p), int(side), self._scalar(phi, "phi"), cs)
        return self._ret("vsa2_spring", rc, s, check)

    def outputs(self, p: ParamsLike, x: ArrayLike, check: bool = True
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(y, b, A) at state x, shape (6,): y = (q, dq, ddq, d3q, sigma, dsigma) shape (6,),
        and (d4q, ddsigma) = b + A tau with b shape (2,), A shape (2, 2) (vsa2_outputs)."""
        cx = self._in(x, 6, "x")[0]
        (cy, y), (cb, b), (cA, A) = self._out(6), self._out(2), self._out(4)
        rc = self.lib.vsa2_outputs(self.params(p), cx, cy, cb, cA)
        return self._ret("vsa2_outputs", rc, (y, b, A.reshape(2, 2)), check)

    def track(self, p: ParamsLike, kq: ArrayLike, ks: ArrayLike, x: ArrayLike, qd: ArrayLike, sd: ArrayLike, check: bool = True
              ) -> np.ndarray | tuple[int, np.ndarray]:
        """Tracking law (12)+(13): motor torques tau, shape (2,) [torque].

        kq shape (4,) (k_q0..k_q3 of s^4 + k_q3 s^3 + ... + k_q0), ks shape (2,), x shape (6,),
        qd shape (5,) (q_d [rad] and 4 derivatives), sd shape (3,) (sigma_d [torque/rad] and 2
        derivatives). Vsa2Error: VSA2_E_NONFINITE, VSA2_E_RANGE (parameters, deflection
        >= phi_max), VSA2_E_SINGULAR (decoupling matrix singular, theta1 = theta2)."""
        ins = self._laws_in(kq=kq, ks=ks, x=x, qd=qd, sd=sd)
        ct, tau = self._out(2)
        rc = self.lib.vsa2_track(self.params(p), *ins, ct)
        return self._ret("vsa2_track", rc, tau, check)

    def track_aux(self, p: ParamsLike, kq: ArrayLike, ks: ArrayLike, x: ArrayLike, qd: ArrayLike, sd: ArrayLike, check: bool = True
                  ) -> tuple[np.ndarray, np.ndarray] | tuple[int, tuple[np.ndarray, np.ndarray]]:
        """(tau, aux) of `track`, with aux shape (5,) = (p_sum, h, tau_J1, tau_J2, ddq) at x:
        momentum sum (14), h = Dq dq + D (dtheta1 + dtheta2) + mgd sin q [torque], the per-side
        deflection torques [torque] and the link acceleration [rad/s^2]."""
        ins = self._laws_in(kq=kq, ks=ks, x=x, qd=qd, sd=sd)
        (ct, tau), (ca_, aux) = self._out(2), self._out(5)
        rc = self.lib.vsa2_track_aux(self.params(p), *ins, ct, ca_)
        return self._ret("vsa2_track_aux", rc, (tau, aux), check)

    def react(self, p: ParamsLike, kr: ArrayLike, kR: float, ks: ArrayLike, x: ArrayLike, r: float, sd: ArrayLike, check: bool = True
              ) -> np.ndarray | tuple[int, np.ndarray]:
        """Reaction law (17): motor torques tau, shape (2,) [torque].

        kr shape (3,) (k_q1, k_q2, k_q3 of s^3 + k_q3 s^2 + k_q2 s + k_q1), kR: reaction gain
        (scalar), ks shape (2,), x shape (6,), r: residual [torque] (scalar), sd shape (3,).
        Errors as `track`."""
        ckr, cks, cx, csd = self._laws_in(kr=kr, ks=ks, x=x, sd=sd)
        ct, tau = self._out(2)
        rc = self.lib.vsa2_react(self.params(p), ckr, self._scalar(kR, "kR"), cks, cx, self._scalar(r, "r"), csd, ct)
        return self._ret("vsa2_react", rc, tau, check)

    def react_aux(self, p: ParamsLike, kr: ArrayLike, kR: float, ks: ArrayLike, x: ArrayLike, r: float, sd: ArrayLike,
                  check: bool = True) -> tuple[np.ndarray, np.ndarray] | tuple[int, tuple[np.ndarray, np.ndarray]]:
        """(tau, aux) of `react`, aux shape (5,) as in `track_aux`."""
        ckr, cks, cx, csd = self._laws_in(kr=kr, ks=ks, x=x, sd=sd)
        (ct, tau), (ca_, aux) = self._out(2), self._out(5)
        rc = self.lib.vsa2_react_aux(self.params(p), ckr, self._scalar(kR, "kR"), cks, cx, self._scalar(r, "r"),
                                     csd, ct, ca_)
        return self._ret("vsa2_react_aux", rc, (tau, aux), check)

    def robust(self, p: ParamsLike, km: Any, lim: Any, x: Any, qd: Any, sd: Any, tj: Any, phi0: Any, check: bool = True
               ) -> tuple[np.ndarray, np.ndarray] | tuple[int, tuple[np.ndarray, np.ndarray]]:
        """Robust law (docs/robust.md): (tau, phi), shapes (2,) [torque] and (2,) [rad].

        km shape (2,) = (k_p [1/s^2], k_d [1/s]) of the motor loops; lim shape (2,) = (phi_lo,
        phi_hi) [rad], the deflection band; x (6,); qd (5,) link path; sd (3,); tj (3,) joint-torque
        offset and its two derivatives [torque, /s, /s^2] (zeros for none); phi0 (2,) the Newton
        start (phi of the previous call). phi = phi* clamped to the band. Errors as `track`."""
        ins = self._laws_in(km=km, lim=lim, x=x, qd=qd, sd=sd, tj=tj, phi0=phi0)
        (ct, tau), (cp, phi) = self._out(2), self._out(2)
        rc = self.lib.vsa2_robust(self.params(p), *ins, ct, cp)
        return self._ret("vsa2_robust", rc, (tau, phi), check)

    def robust_aux(self, p: ParamsLike, km: Any, lim: Any, x: Any, qd: Any, sd: Any, tj: Any, phi0: Any,
                   check: bool = True
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool] | tuple[int, tuple]:
        """(tau, phi, aux, limited) of `robust`: aux shape (5,) as in `track_aux`, limited = the
        deflection band limited the link offset (the joint torque)."""
        ins = self._laws_in(km=km, lim=lim, x=x, qd=qd, sd=sd, tj=tj, phi0=phi0)
        (ct, tau), (cp, phi), (ca_, aux) = self._out(2), self._out(2), self._out(5)
        lim_flag = self.ffi.new("int *")
        rc = self.lib.vsa2_robust_aux(self.params(p), *ins, ct, cp, ca_, lim_flag)
        return self._ret("vsa2_robust_aux", rc, (tau, phi, aux, bool(lim_flag[0])), check)

    def refparams(self, rp: RefParamsLike) -> Any:
        """A new `vsa2_refparams *` from rp (see RefParamsLike; exactly 6 values: q_init, q_amp
        [rad], a [1/s], t_mid [s], sigma_init, sigma_drop [torque/rad])."""
        s = self.ffi.new("vsa2_refparams *")
        for n, v in zip(REFERENCE_FIELDS, _ref_values(rp)):
            setattr(s, n, v)
        return s

    def reference(self, rp: RefParamsLike, t: float, check: bool = True
                  ) -> tuple[np.ndarray, np.ndarray] | tuple[int, tuple[np.ndarray, np.ndarray]]:
        """Reference (18) at time t [s] (vsa2_reference): (qd shape (5,): q_d [rad] and 4
        derivatives [rad/s^k]; sd shape (3,): sigma_d [torque/rad] and 2 derivatives)."""
        (cq, qd), (cs, sd) = self._out(5), self._out(3)
        rc = self.lib.vsa2_reference(self.refparams(rp), self._scalar(t, "t"), cq, cs)
        return self._ret("vsa2_reference", rc, (qd, sd), check)

    def observer(self, p: ParamsLike, kI: float, dt: float, x0: ArrayLike) -> "Observer":
        """A new momentum observer (15) with gain kI [1/s] > 0 and period dt [s] > 0, started
        at state x0 shape (6,) with r = 0. Vsa2Error if vsa2_observer_init rejects them."""
        return Observer(self, p, kI, dt, x0)


class Observer:
    """The C momentum observer (15) (`vsa2_observer`); `step(x, tau)` returns the residual r
    [torque], an estimate of the external torque tau_K."""

    def __init__(self, lib: Library, p: ParamsLike, kI: float, dt: float, x0: ArrayLike):
        self._lib = lib
        self.c = lib.ffi.new("vsa2_observer *")
        cx = lib._in(x0, 6, "x0")[0]
        rc = lib.lib.vsa2_observer_init(self.c, lib.params(p), lib._scalar(kI, "kI"), lib._scalar(dt, "dt"), cx)
        if rc != 0:
            raise Vsa2Error("vsa2_observer_init", rc)

    def step(self, x: ArrayLike, tau: ArrayLike, check: bool = True) -> float | tuple[int, float]:
        """One sample: x shape (6,) measured at the end of the sample, tau shape (2,) applied
        during it [torque]; returns r [torque]. On error r = 0 and the state is unchanged."""
        cx = self._lib._in(x, 6, "x")[0]
        ct = self._lib._in(tau, 2, "tau")[0]
        r = self._lib.ffi.new(f"{self._lib.real} *")
        rc = self._lib.lib.vsa2_observer_step(self.c, cx, ct, r)
        return Library._ret("vsa2_observer_step", rc, float(r[0]), check)

    def update(self, ph: ArrayLike, tau: ArrayLike, check: bool = True) -> float | tuple[int, float]:
        """Observer step from precomputed ph = (p_sum, h) shape (2,) at the new sample (aux[:2]
        of the *_aux laws) and tau shape (2,); returns r [torque]."""
        cph = self._lib._in(ph, 2, "ph")[0]
        ct = self._lib._in(tau, 2, "tau")[0]
        r = self._lib.ffi.new(f"{self._lib.real} *")
        rc = self._lib.lib.vsa2_observer_update(self.c, cph, ct, r)
        return Library._ret("vsa2_observer_update", rc, float(r[0]), check)


_CACHE: dict[str, Library] = {}


def load(precision: str = "f64") -> Library:
    """The generated 1-dof library in `precision` ("f64" or "f32"), compiled on first use
    (cached per process and on disk, see build_dir). ValueError for another precision."""
    if precision not in _CACHE:
        ffi, lib = build(vsa2_spec(), precision)
        _CACHE[precision] = Library(ffi, lib, precision)
    return _CACHE[precision]
