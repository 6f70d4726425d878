"""Description of a serial arm with a VSA-II at every joint: dataclasses and TOML loading.

An arm is a chain of N revolute joints. Joint j (1-based in docs, 0-based in code) is driven by
one VSA-II (two motors, the 1-dof model (6) of the paper per joint); link j is the body it moves.

Kinematics (standard Denavit-Hartenberg, revolute joints): the body frame of link j is
T_{j-1} Rz(q_j + theta_offset_j) Tz(d_j), i.e. its origin is on joint axis j and its x axis
points along the link; the next joint frame is T_j = body_j Tx(a_j) Rx(alpha_j). Centre of
mass c_j and inertia tensor I_j (about the centre of mass) are given in body frame j.
The last link's a and alpha only place the tool; they do not enter the dynamics.

Two kinds:
  planar  all joint axes parallel (alpha = d = theta_offset = 0): per link length a, mass m,
          centre of mass (cx, cy), inertia Izz; gravity (gx, gy) in the base plane.
  dh      general: per link a, alpha, d, theta_offset, m, (cx, cy, cz), (Ixx, Iyy, Izz, Ixy,
          Ixz, Iyz); gravity (gx, gy, gz).
alpha and theta_offset are structure (fixed at generation time, multiples of pi/2 are exact);
every other number is a run-time parameter of the generated C (its `params` struct) and the
description's value is that struct's default.

Units are the caller's but must be consistent: inertia = mass length^2 and torque = mass
(length/s^2) length. The paper's set (torque N mm, inertia kg m mm, time s) results from mass
in g, length in m, gravity in m/s^2: g m^2 = kg m mm and g m^2/s^2 = mN m = N mm.
Gravity convention of the shipped arms: +x points down, so q = 0 hangs down like the 1-dof arm
(gravity torque m g d sin q).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..spec import ParamSpec

KINDS = ("planar", "dh")

# Per-joint VSA-II parameters, as in the 1-dof vsa2_params (Dq is the link-side viscous friction).
VSA_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("r_over_l", "R/L of the four-bar linkage", "1", lower=1.0, strict=True, default=1.75),
    ParamSpec("k", "spring stiffness", "torque/rad", lower=0.0, strict=True, default=500.0),
    ParamSpec("B", "motor inertia (each motor)", "inertia", lower=0.0, strict=True, default=7.3),
    ParamSpec("D", "motor viscous friction", "torque s/rad", lower=0.0, strict=False, default=0.0),
    ParamSpec("Dq", "link viscous friction", "torque s/rad", lower=0.0, strict=False, default=0.0),
)

_LINK_SPECS: dict[str, ParamSpec] = {s.name: s for s in (
    ParamSpec("a", "link length (DH a)", "length", lower=0.0, strict=False),
    ParamSpec("d", "joint offset (DH d)", "length", lower=None),
    ParamSpec("m", "link mass", "mass", lower=0.0, strict=False),
    ParamSpec("cx", "centre of mass, x in the link frame", "length", lower=None),
    ParamSpec("cy", "centre of mass, y in the link frame", "length", lower=None),
    ParamSpec("cz", "centre of mass, z in the link frame", "length", lower=None),
    ParamSpec("Ixx", "inertia about the centre of mass, xx", "inertia", lower=0.0, strict=True),
    ParamSpec("Iyy", "inertia about the centre of mass, yy", "inertia", lower=0.0, strict=True),
    ParamSpec("Izz", "inertia about the centre of mass, zz", "inertia", lower=0.0, strict=True),
    ParamSpec("Ixy", "inertia about the centre of mass, xy", "inertia", lower=None),
    ParamSpec("Ixz", "inertia about the centre of mass, xz", "inertia", lower=None),
    ParamSpec("Iyz", "inertia about the centre of mass, yz", "inertia", lower=None),
)}

# Run-time link parameters of each kind, in C struct order (after the VSA parameters).
LINK_FIELDS: Mapping[str, tuple[str, ...]] = {
    "planar": ("a", "m", "cx", "cy", "Izz"),
    "dh": ("a", "d", "m", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"),
}
GRAVITY_SIZE = {"planar": 2, "dh": 3}
GRAVITY_SPEC = ParamSpec("gravity", "gravity acceleration vector in the base frame", "length/s^2", lower=None)

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,30}$")


@dataclass(frozen=True)
class Vsa:
    """The VSA-II of one joint (same meaning and units as vsa2gen.params.Params)."""

    r_over_l: float = 1.75
    k: float = 500.0
    B: float = 7.3
    D: float = 0.0
    Dq: float = 0.0

    def check(self, where: str) -> None:
        for s in VSA_SPECS:
            _check(s, getattr(self, s.name), f"{where}.{s.name}")

    @property
    def phi_max(self) -> float:
        """Deflection limit 2 asin(L/R) [rad]."""
        return 2.0 * math.asin(1.0 / self.r_over_l)


@dataclass(frozen=True)
class Link:
    """One link and its joint. com and inertia are in the link's body frame (module doc).

    planar links use com = (cx, cy) and inertia = Izz; dh links com = (cx, cy, cz) and
    inertia = (Ixx, Iyy, Izz, Ixy, Ixz, Iyz). alpha, theta_offset in rad, fixed at generation.
    """

    a: float
    m: float
    com: tuple[float, ...]
    inertia: tuple[float, ...]
    vsa: Vsa = field(default_factory=Vsa)
    d: float = 0.0
    alpha: float = 0.0
    theta_offset: float = 0.0

    def value(self, name: str) -> float:
        """The run-time parameter `name` (one of LINK_FIELDS) of this link."""
        if name in ("a", "d", "m"):
            return float(getattr(self, name))
        if name in ("cx", "cy", "cz"):
            i = "xyz".index(name[1])
            return float(self.com[i]) if i < len(self.com) else 0.0
        if len(self.inertia) == 1:
            return float(self.inertia[0]) if name == "Izz" else 0.0
        return float(self.inertia[("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz").index(name)])


@dataclass(frozen=True)
class Arm:
    """A serial arm with a VSA-II at every joint. name gives the C prefix vsa2_<name>."""

    name: str
    kind: str
    links: tuple[Link, ...]
    gravity: tuple[float, ...]
    units: str = "mass g, length m, time s: torque N mm, inertia kg m mm"

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "gravity", tuple(float(g) for g in self.gravity))
        validate(self)

    @property
    def n(self) -> int:
        return len(self.links)

    @property
    def prefix(self) -> str:
        return f"vsa2_{self.name}"

    def replace(self, **changes: Any) -> "Arm":
        return replace(self, **changes)


@dataclass(frozen=True)
class ParamField:
    """One field of the generated params struct: `size` reals (N per-joint, or the gravity vector)."""

    name: str
    spec: ParamSpec
    size: int
    per_joint: bool


def param_fields(arm: Arm) -> tuple[ParamField, ...]:
    """The C params struct of `arm`, in order: VSA per joint, link per joint, gravity."""
    out = [ParamField(s.name, s, arm.n, True) for s in VSA_SPECS]
    out += [ParamField(n, _LINK_SPECS[n], arm.n, True) for n in LINK_FIELDS[arm.kind]]
    out.append(ParamField("gravity", GRAVITY_SPEC, GRAVITY_SIZE[arm.kind], False))
    return tuple(out)


def param_values(arm: Arm) -> list[float]:
    """The description's values packed in param_fields order (the kernels' p vector)."""
    vals: list[float] = []
    for f in param_fields(arm):
        if f.name == "gravity":
            vals += list(arm.gravity)
        elif f.name in {s.name for s in VSA_SPECS}:
            vals += [float(getattr(l.vsa, f.name)) for l in arm.links]
        else:
            vals += [l.value(f.name) for l in arm.links]
    return vals


def _check(spec: ParamSpec, value: Any, where: str) -> None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where} = {value!r} is invalid: must be a number") from None
    try:
        spec.check(v)
    except ValueError:
        raise ValueError(f"{where} = {value!r} is invalid: must be {spec.range_text()}") from None


def _toml_name(kind: str, name: str) -> str:
    """The TOML spelling of run-time link parameter `name` (the C field name in parentheses)."""
    if name in ("cx", "cy", "cz"):
        return f"com[{'xyz'.index(name[1])}] ({name})"
    if name.startswith("I"):
        return f"inertia ({name})" if kind == "planar" else \
            f"inertia[{('Ixx', 'Iyy', 'Izz', 'Ixy', 'Ixz', 'Iyz').index(name)}] ({name})"
    return {"a": "length (a)", "m": "mass (m)"}.get(name, name)


def validate(arm: Arm) -> None:
    """Raise ValueError naming the first invalid field and its valid range."""
    if not isinstance(arm.name, str) or not _NAME.match(arm.name):
        raise ValueError(f"name = {arm.name!r} is invalid: must match [a-z][a-z0-9_]* (at most 31 chars)")
    if arm.kind not in KINDS:
        raise ValueError(f"kind = {arm.kind!r} is invalid: must be one of {', '.join(KINDS)}")
    if not 1 <= arm.n <= 6:
        raise ValueError(f"link: {arm.n} links given, must be 1 to 6")
    if len(arm.gravity) != GRAVITY_SIZE[arm.kind]:
        raise ValueError(f"gravity = {list(arm.gravity)} is invalid: a {arm.kind} arm needs "
                         f"{GRAVITY_SIZE[arm.kind]} components")
    for i, g in enumerate(arm.gravity):
        _check(GRAVITY_SPEC, g, f"gravity[{i}]")
    ncom, nin = (2, 1) if arm.kind == "planar" else (3, 6)
    for j, link in enumerate(arm.links):
        w = f"link[{j}]"
        link.vsa.check(f"{w}.vsa")
        if len(link.com) != ncom:
            raise ValueError(f"{w}.com = {list(link.com)} is invalid: a {arm.kind} link needs {ncom} components")
        if len(link.inertia) != nin:
            raise ValueError(f"{w}.inertia = {list(link.inertia)} is invalid: a {arm.kind} link needs "
                             f"{'a number Izz' if nin == 1 else 'Ixx, Iyy, Izz, Ixy, Ixz, Iyz'}")
        for name in LINK_FIELDS[arm.kind]:
            _check(_LINK_SPECS[name], link.value(name), f"{w}.{_toml_name(arm.kind, name)}")
        if arm.kind == "planar" and (link.d, link.alpha, link.theta_offset) != (0.0, 0.0, 0.0):
            raise ValueError(f"{w}: d, alpha, theta_offset must be 0 for a planar arm (use kind = \"dh\")")
        for name in ("alpha", "theta_offset"):
            v = getattr(link, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"{w}.{name} = {v!r} is invalid: must be a finite angle in rad")
        if nin == 6:
            _check_inertia_tensor(link, w)


def _check_inertia_tensor(link: Link, where: str) -> None:
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in link.inertia)
    minors = (ixx, ixx * iyy - ixy * ixy,
              ixx * (iyy * izz - iyz * iyz) - ixy * (ixy * izz - iyz * ixz) + ixz * (ixy * iyz - iyy * ixz))
    if not all(m > 0 for m in minors):
        raise ValueError(f"{where}.inertia = {list(link.inertia)} is invalid: must be positive definite")


# ---- TOML ----

_TOP_KEYS = {"name", "kind", "units", "gravity", "vsa", "link"}
_LINK_KEYS = {"planar": {"length", "mass", "com", "inertia", "vsa"},
              "dh": {"length", "mass", "com", "inertia", "vsa", "d", "alpha", "theta_offset"}}


def _unknown(keys: Sequence[str], allowed: set[str], where: str) -> None:
    extra = sorted(set(keys) - allowed)
    if extra:
        raise ValueError(f"{where}: unknown key(s) {', '.join(extra)}; valid: {', '.join(sorted(allowed))}")


def _vsa(table: Mapping[str, Any], base: Vsa, where: str) -> Vsa:
    if not isinstance(table, Mapping):
        raise ValueError(f"{where} must be a table of {', '.join(s.name for s in VSA_SPECS)}")
    _unknown(list(table), {s.name for s in VSA_SPECS}, where)
    for k, v in table.items():
        _check(next(s for s in VSA_SPECS if s.name == k), v, f"{where}.{k}")
    return replace(base, **{k: float(v) for k, v in table.items()})


def _vector(value: Any, where: str) -> tuple[float, ...]:
    vals = value if isinstance(value, (list, tuple)) else [value]
    out = []
    for i, v in enumerate(vals):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{where}[{i}] = {v!r} is invalid: must be a number")
        out.append(float(v))
    return tuple(out)


def _required(table: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in table:
        raise ValueError(f"{where}.{key} is missing")
    return table[key]


def from_dict(data: Mapping[str, Any], where: str = "arm") -> Arm:
    """Build an Arm from the TOML layout (see docs/arm.md); errors name the offending field."""
    _unknown(list(data), _TOP_KEYS, where)
    kind = data.get("kind", "planar")
    if kind not in KINDS:
        raise ValueError(f"{where}.kind = {kind!r} is invalid: must be one of {', '.join(KINDS)}")
    base = _vsa(data.get("vsa", {}), Vsa(), f"{where}.vsa")
    raw_links = data.get("link", [])
    if not isinstance(raw_links, list) or not raw_links:
        raise ValueError(f"{where}.link must be an array of tables ([[link]]) with at least one link")
    links = []
    for j, t in enumerate(raw_links):
        w = f"{where}.link[{j}]"
        if not isinstance(t, Mapping):
            raise ValueError(f"{w} must be a table")
        _unknown(list(t), _LINK_KEYS[kind], w)
        extra = {k: _vector(t[k], f"{w}.{k}")[0] for k in ("d", "alpha", "theta_offset") if k in t}
        links.append(Link(
            a=_vector(_required(t, "length", w), f"{w}.length")[0],
            m=_vector(_required(t, "mass", w), f"{w}.mass")[0],
            com=_vector(_required(t, "com", w), f"{w}.com"),
            inertia=_vector(_required(t, "inertia", w), f"{w}.inertia"),
            vsa=_vsa(t.get("vsa", {}), base, f"{w}.vsa"),
            **extra,
        ))
    try:
        return Arm(name=_required(data, "name", where), kind=kind, links=tuple(links),
                   gravity=_vector(_required(data, "gravity", where), f"{where}.gravity"),
                   **({"units": str(data["units"])} if "units" in data else {}))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def load(path: Path | str) -> Arm:
    """Read an arm description from a TOML file (Python 3.11+: tomllib)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        raise RuntimeError("reading TOML arm files needs Python 3.11 or newer (tomllib)") from None
    path = Path(path)
    with path.open("rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: not valid TOML: {e}") from None
    return from_dict(data, where=str(path))
