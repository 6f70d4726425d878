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

from ..geometry import VSA2_FOUR_BAR
from ..params import MODEL_PARAMS
from ..spec import ParamSpec

KINDS = ("planar", "dh")

# Per-joint VSA-II parameters: the 1-dof specs (vsa2gen.params) of the geometry and the motors,
# and the link-side viscous friction Dq; M and mgd come from the link's own inertia and mass.
VSA_SPECS: tuple[ParamSpec, ...] = VSA2_FOUR_BAR.params + tuple(
    s for s in MODEL_PARAMS if s.name in ("k1", "k2", "B", "D", "Dq"))
_VSA_DEFAULT = {s.name: s.default for s in VSA_SPECS}


def even_springs(table: Mapping[str, Any], where: str, path: str) -> dict[str, Any]:
    """A VSA table with the shorthand `k` (both sides' spring constant, the paper's even springs)
    written out as k1 = k2 = k; k together with k1 or k2 is ambiguous (ValueError)."""
    if "k" not in table:
        return dict(table)
    both = [n for n in ("k1", "k2") if n in table]
    if both:
        raise _bad(where, f"{path}.k", table["k"], f"absent when {' and '.join(both)} are given (k sets both)")
    _check(next(s for s in VSA_SPECS if s.name == "k1"), table["k"], where, f"{path}.k")
    out = {n: v for n, v in table.items() if n != "k"}
    out["k1"] = out["k2"] = table["k"]
    return out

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
    """The VSA-II of one joint (same meaning, units and defaults as vsa2gen.params.Params: VSA_SPECS)."""

    r_over_l: float = _VSA_DEFAULT["r_over_l"]
    k1: float = _VSA_DEFAULT["k1"]
    k2: float = _VSA_DEFAULT["k2"]
    B: float = _VSA_DEFAULT["B"]
    D: float = _VSA_DEFAULT["D"]
    Dq: float = _VSA_DEFAULT["Dq"]

    @property
    def phi_max(self) -> float:
        """Deflection limit of the geometry (2 asin(L/R)) [rad]."""
        return float(VSA2_FOUR_BAR.phi_max({"r_over_l": self.r_over_l}))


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
    """A serial arm with a VSA-II at every joint. name gives the C prefix vsa2_<name>; source
    names where the description came from (a file) in error messages. ValueError (layout of
    validate) if any field is invalid."""

    name: str
    kind: str
    links: tuple[Link, ...]
    gravity: tuple[float, ...]
    units: str = "mass g, length m, time s: torque N mm, inertia kg m mm"
    source: str = field(default="arm", compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "gravity", tuple(self.gravity))
        validate(self, self.source)

    @property
    def n(self) -> int:
        """Number of joints (links)."""
        return len(self.links)

    @property
    def prefix(self) -> str:
        """The C prefix vsa2_<name> of the generated files and functions."""
        return f"vsa2_{self.name}"

    def replace(self, **changes: Any) -> "Arm":
        """A copy with `changes` applied (validated again)."""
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


def _bad(where: str, path: str, value: Any, must: str) -> ValueError:
    """The one error layout of descriptions: `WHERE: path.to.field = value is invalid: must be ...`."""
    return ValueError(f"{where}: {path} = {value!r} is invalid: must be {must}")


def _check(spec: ParamSpec, value: Any, where: str, path: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _bad(where, path, value, f"a number ({spec.doc} [{spec.unit}])")
    try:
        spec.check(float(value))
    except ValueError:
        raise _bad(where, path, value, spec.range_text()) from None


_INERTIA_NAMES = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")


def _toml_path(kind: str, name: str) -> str:
    """The TOML path of run-time link parameter `name` within its link table."""
    if name in ("cx", "cy", "cz"):
        return f"com[{'xyz'.index(name[1])}]"
    if name.startswith("I"):
        return "inertia" if kind == "planar" else f"inertia[{_INERTIA_NAMES.index(name)}]"
    return {"a": "length", "m": "mass"}.get(name, name)


def validate(arm: Arm, where: str = "arm") -> None:
    """Raise ValueError naming the first invalid field and its valid range, in the layout
    `WHERE: path.to.field = value is invalid: must be ...` (paths as in the TOML layout)."""
    if not isinstance(arm.name, str) or not _NAME.match(arm.name):
        raise _bad(where, "name", arm.name, "[a-z][a-z0-9_]* of at most 31 characters (the C prefix vsa2_<name>)")
    if arm.kind not in KINDS:
        raise _bad(where, "kind", arm.kind, f"one of {', '.join(map(repr, KINDS))}")
    if not 1 <= arm.n <= 6:
        raise _bad(where, "link", f"{arm.n} links", "1 to 6 links ([[link]] tables)")
    if len(arm.gravity) != GRAVITY_SIZE[arm.kind]:
        raise _bad(where, "gravity", list(arm.gravity), f"{GRAVITY_SIZE[arm.kind]} numbers for a {arm.kind} arm")
    for i, g in enumerate(arm.gravity):
        _check(GRAVITY_SPEC, g, where, f"gravity[{i}]")
    ncom, nin = (2, 1) if arm.kind == "planar" else (3, 6)
    for j, link in enumerate(arm.links):
        w = f"link[{j}]"
        for s in VSA_SPECS:
            _check(s, getattr(link.vsa, s.name), where, f"{w}.vsa.{s.name}")
        if len(link.com) != ncom:
            raise _bad(where, f"{w}.com", list(link.com), f"{ncom} numbers for a {arm.kind} link")
        if len(link.inertia) != nin:
            raise _bad(where, f"{w}.inertia", list(link.inertia) if nin == 6 else link.inertia,
                       "a number Izz" if nin == 1 else "6 numbers Ixx, Iyy, Izz, Ixy, Ixz, Iyz")
        for name in LINK_FIELDS[arm.kind]:
            _check(_LINK_SPECS[name], link.value(name), where, f"{w}.{_toml_path(arm.kind, name)}")
        if arm.kind == "planar":
            for name in ("d", "alpha", "theta_offset"):
                if getattr(link, name) != 0.0:
                    raise _bad(where, f"{w}.{name}", getattr(link, name), '0 for a planar arm (use kind = "dh")')
        for name in ("alpha", "theta_offset"):
            v = getattr(link, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise _bad(where, f"{w}.{name}", v, "a finite angle [rad]")
        if nin == 6:
            _check_inertia_tensor(link, where, w)


def _check_inertia_tensor(link: Link, where: str, w: str) -> None:
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in link.inertia)
    minors = (ixx, ixx * iyy - ixy * ixy,
              ixx * (iyy * izz - iyz * iyz) - ixy * (ixy * izz - iyz * ixz) + ixz * (ixy * iyz - iyy * ixz))
    if not all(m > 0 for m in minors):
        raise _bad(where, f"{w}.inertia", list(link.inertia), "a positive definite tensor")


# ---- TOML ----

# Every field is required except these, whose documented defaults are reported (load(notes=...))
# and printed by `vsa2gen generate`.
UNITS_DEFAULT = Arm.units
LINK_DEFAULTS = {"d": 0.0, "alpha": 0.0, "theta_offset": 0.0}   # dh links only

_TOP_KEYS = ("name", "kind", "units", "gravity", "vsa", "link")
_LINK_KEYS = {"planar": ("length", "mass", "com", "inertia", "vsa"),
              "dh": ("length", "d", "alpha", "theta_offset", "mass", "com", "inertia", "vsa")}
_VSA_KEYS = tuple(s.name for s in VSA_SPECS) + ("k",)   # k: both springs (even_springs)


def _unknown(table: Mapping[str, Any], allowed: Sequence[str], where: str, path: str) -> None:
    for k in table:
        if k not in allowed:
            raise _bad(where, f"{path}{k}", table[k], f"absent: the keys {'of ' + path[:-1] if path else 'at the top'} "
                       f"are {', '.join(allowed)}")


def _table(value: Any, where: str, path: str, what: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _bad(where, path, value, f"a table ({what})")
    return value


def _missing(where: str, path: str, what: str) -> ValueError:
    return ValueError(f"{where}: {path} = <missing> is invalid: must be given ({what})")


def _number(value: Any, where: str, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _bad(where, path, value, "a number" + (" (not a list)" if isinstance(value, list) else ""))
    return float(value)


def _numbers(value: Any, n: int, where: str, path: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise _bad(where, path, value, f"a list of {n} numbers")
    return tuple(_number(v, where, f"{path}[{i}]") for i, v in enumerate(value))


def _vsa(table: Mapping[str, Any], base: Vsa | None, where: str, path: str) -> Vsa:
    """[vsa] (base None: every field required, k1 and k2 or k) or a per-link override of `base`."""
    _unknown(table, _VSA_KEYS, where, f"{path}.")
    table = even_springs(table, where, path)
    for s in VSA_SPECS:
        if s.name in table:
            _check(s, table[s.name], where, f"{path}.{s.name}")
        elif base is None:
            raise _missing(where, f"{path}.{s.name}", f"{s.doc} [{s.unit}], {s.range_text()}")
    vals = {k: float(v) for k, v in table.items()}
    return replace(base, **vals) if base is not None else Vsa(**vals)


def from_dict(data: Mapping[str, Any], where: str = "arm", notes: list[str] | None = None) -> Arm:
    """Build an Arm from the TOML layout (docs/arm.md).

    Every field is required except `units` and, for dh links, `d`, `alpha`, `theta_offset`
    (UNITS_DEFAULT, LINK_DEFAULTS); each default used is appended to `notes` as
    "WHERE: path = value (default)". Unknown keys, missing fields, a list where a number
    belongs (or the reverse), wrong lengths and out-of-range values raise ValueError in the
    layout `WHERE: path.to.field = value is invalid: must be ...`.
    """
    notes = [] if notes is None else notes
    _table(data, where, "(file)", "the arm description")
    _unknown(data, _TOP_KEYS, where, "")
    for key in ("name", "kind", "gravity", "vsa", "link"):
        if key not in data:
            raise _missing(where, key, {"name": "the C prefix vsa2_<name>", "kind": "'planar' or 'dh'",
                                        "gravity": "the gravity vector in the base frame",
                                        "vsa": "a [vsa] table with " + ", ".join(_VSA_KEYS),
                                        "link": "[[link]] tables, 1 to 6"}[key])
    kind = data["kind"]
    if kind not in KINDS:
        raise _bad(where, "kind", kind, f"one of {', '.join(map(repr, KINDS))}")
    if "units" in data:
        if not isinstance(data["units"], str):
            raise _bad(where, "units", data["units"], "a string (free text, copied into the header)")
        units = data["units"]
    else:
        units = UNITS_DEFAULT
        notes.append(f"{where}: units = {units!r} (default)")
    base = _vsa(_table(data["vsa"], where, "vsa", ", ".join(_VSA_KEYS)), None, where, "vsa")
    raw_links = data["link"]
    if not isinstance(raw_links, list) or not raw_links:
        raise _bad(where, "link", raw_links, "an array of tables ([[link]]) with 1 to 6 links")
    ncom, nin = (2, 1) if kind == "planar" else (3, 6)
    links = []
    for j, t in enumerate(raw_links):
        w = f"link[{j}]"
        _unknown(_table(t, where, w, "one [[link]]"), _LINK_KEYS[kind], where, f"{w}.")
        for key, what in (("length", "DH a [length], >= 0"), ("mass", "[mass], >= 0"),
                          ("com", f"centre of mass, {ncom} numbers [length]"),
                          ("inertia", "Izz [inertia]" if nin == 1 else "Ixx, Iyy, Izz, Ixy, Ixz, Iyz [inertia]")):
            if key not in t:
                raise _missing(where, f"{w}.{key}", what)
        extra = {}
        if kind == "dh":
            for key, default in LINK_DEFAULTS.items():
                if key in t:
                    extra[key] = _number(t[key], where, f"{w}.{key}")
                else:
                    extra[key] = default
                    notes.append(f"{where}: {w}.{key} = {default!r} (default)")
        vsa = _vsa(_table(t["vsa"], where, f"{w}.vsa", "overrides of [vsa]"), base, where, f"{w}.vsa") \
            if "vsa" in t else base
        links.append(Link(
            a=_number(t["length"], where, f"{w}.length"),
            m=_number(t["mass"], where, f"{w}.mass"),
            com=_numbers(t["com"], ncom, where, f"{w}.com"),
            inertia=(_number(t["inertia"], where, f"{w}.inertia"),) if nin == 1 else
            _numbers(t["inertia"], nin, where, f"{w}.inertia"),
            vsa=vsa, **extra))
    name = data["name"]
    if not isinstance(name, str) or not _NAME.match(name):
        raise _bad(where, "name", name, "[a-z][a-z0-9_]* of at most 31 characters (the C prefix vsa2_<name>)")
    gravity = _numbers(data["gravity"], GRAVITY_SIZE[kind], where, "gravity")
    return Arm(name=name, kind=kind, links=tuple(links), gravity=gravity, units=units, source=where)


def load(path: Path | str, notes: list[str] | None = None) -> Arm:
    """Read an arm description from a TOML file (Python 3.11+: tomllib); defaults used are
    appended to `notes` (see from_dict). ValueError (layout of from_dict) for invalid TOML or
    an invalid description, FileNotFoundError for a missing file."""
    import tomllib

    path = Path(path)
    with path.open("rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{path}: not valid TOML: {e}") from None
    return from_dict(data, where=str(path), notes=notes)
