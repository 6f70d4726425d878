"""Parameter specifications, validation and the named presets of the 1-dof VSA-II arm.

Units are the caller's, but must be consistent. The paper's preset uses torque in N mm,
inertia in kg m mm (= N mm s^2/rad), damping in N mm s/rad, stiffness in N mm/rad, time in s.
"""
from __future__ import annotations

import inspect
import math
import numbers
import os
from dataclasses import dataclass, field, fields, make_dataclass, replace
from typing import TYPE_CHECKING, Mapping

from .geometry import ACTIVE
from .spec import ParamSpec


# Model (6) parameters after the geometry's own ones. Order is the C struct's order.
MODEL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("k1", "spring stiffness of side 1", "torque/rad", lower=0.0, strict=True, default=500.0),
    ParamSpec("k2", "spring stiffness of side 2", "torque/rad", lower=0.0, strict=True, default=500.0),
    ParamSpec("B", "motor inertia (each motor)", "inertia", lower=0.0, strict=True, default=7.3),
    ParamSpec("D", "motor viscous friction", "torque s/rad", lower=0.0, strict=False, default=0.0),
    ParamSpec("M", "link inertia", "inertia", lower=0.0, strict=True, default=0.1),
    ParamSpec("Dq", "link viscous friction", "torque s/rad", lower=0.0, strict=False, default=100.0),
    ParamSpec("mgd", "gravity torque amplitude m*g*d", "torque", lower=None, default=0.0),
)


ALL_PARAMS: tuple[ParamSpec, ...] = ACTIVE.params + MODEL_PARAMS
DEFAULT_UNITS = "N mm, kg m mm, s"


class _ParamsMethods:
    """The methods of Params (its fields come from ALL_PARAMS, see _params_class)."""

    def __post_init__(self) -> None:
        for s in ALL_PARAMS:
            s.check(getattr(self, s.name))

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(float(getattr(self, s.name)) for s in ALL_PARAMS)

    def as_dict(self) -> dict[str, float | str]:
        d: dict[str, float | str] = {s.name: float(getattr(self, s.name)) for s in ALL_PARAMS}
        d["units"] = self.units  # type: ignore[attr-defined]
        return d

    def replace(self, **changes: float) -> "Params":
        """A copy with changes; k=v sets both springs k1 = k2 = v."""
        if "k" in changes:
            if "k1" in changes or "k2" in changes:
                raise TypeError("Params.replace: k sets k1 and k2; give either k or k1/k2, not both")
            k = changes.pop("k")
            changes["k1"] = changes["k2"] = k
        return replace(self, **changes)  # type: ignore[type-var]

    @property
    def phi_max(self) -> float:
        """Deflection limit of the geometry (2 asin(L/R) for the four-bar) in rad: the model holds
        for |theta_i - q| < phi_max."""
        return float(ACTIVE.phi_max({s.name: getattr(self, s.name) for s in ACTIVE.params}))


def _params_class(specs: tuple[ParamSpec, ...]) -> type:
    """The frozen dataclass Params: one float field per spec (its default), in the C struct's order,
    plus `units` (a label, not compared); __post_init__ checks every range."""
    doc = ("Parameters of the 1-dof VSA-II arm, in the order of the C struct `vsa2_params` (built from\n"
           "the parameter specs ALL_PARAMS).\n\n"
           + "\n".join(f"{s.name}: {s.doc} [{s.unit}], {s.range_text()}; default {s.default:g}." for s in specs)
           + "\nk: keyword only, sets k1 = k2 = k (the paper's even springs)."
           + "\nunits: the unit set, a label (default " + repr(DEFAULT_UNITS) + ").\n")
    cls = make_dataclass("Params", [(s.name, float, field(default=s.default)) for s in specs]
                         + [("units", str, field(default=DEFAULT_UNITS, compare=False))],
                         bases=(_ParamsMethods,), frozen=True, namespace={"__doc__": doc})
    cls.__module__ = __name__
    init = cls.__init__

    def __init__(self, *args, k: float | None = None, **kwargs) -> None:
        # k sets both springs (the even-spring form of the paper); with k1 or k2 it is ambiguous.
        if k is not None:
            both = [n for n in ("k1", "k2") if n in kwargs]
            if both:
                raise TypeError(f"Params: k sets k1 and k2; give either k or {' and '.join(both)}, not both")
            kwargs["k1"] = kwargs["k2"] = k
        init(self, *args, **kwargs)

    __init__.__doc__ = init.__doc__
    __init__.__signature__ = inspect.signature(init)  # type: ignore[attr-defined]
    cls.__init__ = __init__
    return cls


if TYPE_CHECKING:
    @dataclass(frozen=True)
    class Params(_ParamsMethods):
        """What type checkers see of Params: the fields _params_class builds at run time from
        ALL_PARAMS (the four-bar's and MODEL_PARAMS), in order, with the specs' defaults. Declared,
        not built from this: a geometry or a parameter stays one spec entry for the code, and
        tests/test_core_params.py checks that this declaration matches ALL_PARAMS exactly."""

        r_over_l: float = 1.75
        k1: float = 500.0
        k2: float = 500.0
        B: float = 7.3
        D: float = 0.0
        M: float = 0.1
        Dq: float = 100.0
        mgd: float = 0.0
        units: str = field(default=DEFAULT_UNITS, compare=False)

        def __init__(self, r_over_l: float = 1.75, k1: float = 500.0, k2: float = 500.0, B: float = 7.3,
                     D: float = 0.0, M: float = 0.1, Dq: float = 100.0, mgd: float = 0.0,
                     units: str = DEFAULT_UNITS, *, k: float | None = None) -> None: ...
else:
    Params = _params_class(ALL_PARAMS)

# The paper's identified data (Sect. V). Gravity is not given there: m*g*d = 14.715 N mm is a
# uniform rod of l = 0.1 m and m = 0.03 kg, the one consistent with the printed M = m l^2/3
# = 0.1 kg m mm (docs/errata.md); d = l/2, g = 9.81 m/s^2.
PAPER = Params(k1=500.0, k2=500.0, B=7.3, D=0.0, M=0.1, Dq=100.0, mgd=14.715)

# Second preset (docs/findings.md, contact): the printed data with one parameter changed, the link inertia
# M = 0.1 -> 1 kg m mm (x10). With the printed M (and Dq = 100) the +30 % inertia / +-5 % spring
# perturbation of Figs. 15-17 makes the tracking diverge before the collision (singular decoupling
# matrix at t = 0.13 s), and the tracking law is unstable against a compliant obstacle. With M = 1
# the perturbed arm stays in contact at rest with r = tau_K (Figs. 15-17). The M scan of the
# `perturbed` scenario finds the smallest working value between 0.5 (fails) and 0.7 (works); M = 1
# is the smallest one-decade change. mgd stays 14.715 N mm (gravity is not printed either).
# Numbers: results/report.md (`perturbed`, `contact-stability`).
PAPER_M1 = PAPER.replace(M=1.0)

PRESETS: Mapping[str, Params] = {"paper": PAPER, "paper-m1": PAPER_M1}


def load(path: "str | os.PathLike[str]") -> Params:
    """The Params of a parameter file (TOML; `vsa2gen identify` writes one): its `[params]` table, one
    key per parameter of ALL_PARAMS (`k` sets k1 = k2), every one required; other tables (`[stddev]`,
    `[residuals]`, ...) are ignored. ValueError naming the file and the key for a missing, unknown or
    out-of-range value or invalid TOML; FileNotFoundError for a missing file."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    table = data.get("params")
    if not isinstance(table, dict):
        raise ValueError(f"{path}: [params] = <missing> is invalid: must be a table with "
                         f"{', '.join(s.name for s in ALL_PARAMS)}")
    names = [s.name for s in ALL_PARAMS]
    values = dict(table)
    if "k" in values:
        if "k1" in values or "k2" in values:
            raise ValueError(f"{path}: params.k is invalid: must be absent when k1 or k2 are given (k sets both)")
        values["k1"] = values["k2"] = values.pop("k")
    units = values.pop("units", DEFAULT_UNITS)
    for key in values:
        if key not in names:
            raise ValueError(f"{path}: params.{key} is invalid: must be absent: the keys are {', '.join(names)}")
    for n in names:
        v = values.get(n)
        if v is None:
            raise ValueError(f"{path}: params.{n} = <missing> is invalid: must be given")
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise ValueError(f"{path}: params.{n} = {v!r} is invalid: must be a number")
    try:
        return Params(**{n: float(values[n]) for n in names}, units=str(units))
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def preset(name: str) -> Params:
    """Return a named parameter preset; raises KeyError listing the valid names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise KeyError(f"unknown preset {name!r}; valid: {', '.join(sorted(PRESETS))}") from None


@dataclass(frozen=True)
class Reference:
    """Free-motion reference (18), errata resolved (vsa2.h): q_d = q_init + q_amp s(t) with
    s = 1/(1 + exp(a (t_mid - t))), sigma_d = sigma_init - sigma_drop 4 s (1 - s).

    q_init, q_amp [rad]; a [1/s]; t_mid [s]; sigma_init, sigma_drop [torque/rad]. The paper's
    motion is q_amp = pi/2, a = 4, t_mid = 2.5; sigma_init and sigma_drop are not given there
    (3000 and 1000 are example values)."""

    q_init: float = 0.0
    q_amp: float = math.pi / 2
    a: float = 4.0
    t_mid: float = 2.5
    sigma_init: float = 3000.0
    sigma_drop: float = 1000.0

    def __post_init__(self) -> None:
        for f in fields(self):  # real numbers (TypeError naming the field), stored as floats
            raw = getattr(self, f.name)
            if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
                raise TypeError(f"reference field {f.name} = {raw!r} is invalid: must be a real number")
            object.__setattr__(self, f.name, float(raw))


# The fields of vsa2_refparams, in struct order (the generated code and the marshalling use them).
REFERENCE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Reference))
