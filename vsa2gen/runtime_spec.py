"""The runtime configuration `vsa2_runtime_config` as one table, RUNTIME_CONFIG: one ConfigField per
field (name, C kind and shape, unit, default, VSA2_CFG_* id, law, range rule, doc line).

Everything else about the configuration is made from it (docs/runtime.md, "Configuration"):
- C, by `make generate` into generated/vsa2_runtime_config.h: the struct and its documentation,
  the VSA2_CFG_* and VSA2_LAW_* enums, the X-macro element list the runtime copies, zeroes and
  checks for finiteness with (and firmware/replay.c reads in), the defaults of
  vsa2_runtime_config_default, and the table of range rules vsa2_runtime_config_check runs;
- Python: vsa2gen.runtime's RuntimeConfig (fields, defaults, kind checks), CONFIG_FIELDS, LAWS,
  the cffi marshalling (RuntimeLib.config) and the replay file's order (firmware/fwtools.py).

Adding a field: append one ConfigField with the next free id (ids are ABI: never renumber) and its
Rule (a simple one below, or a Predicate naming a hand-written C function of c_runtime/vsa2_runtime.c),
then `make generate`. The hand-written runtime reads it where its logic needs it.
"""
from __future__ import annotations

import math
import textwrap
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Sequence

from . import command_limits, gains
from .params import PAPER, Reference
from .spec import ParamSpec

KINDS = ("params", "ref", "real", "int", "enum")


def c_real(v: float) -> str:
    """A C literal of v, exact in double (the nearest float in single precision)."""
    if not math.isfinite(v):
        raise ValueError(f"runtime config default {v!r} is not finite")
    text = repr(float(v))
    return f"(-VSA2_R({text[1:]}))" if text.startswith("-") else f"VSA2_R({text})"


def _num(v: float) -> str:
    return f"{v:g}"


class Rule:
    """A range rule. `c_code(name)` is a C expression whose value is VSA2_OK or the error code,
    with `c` (const vsa2_runtime_config *) and `d` (rt_derived *, vsa2_runtime.c) in scope; `text()`
    is the valid range as Python's errors show it; `reads` the other fields it uses (checked first)."""

    reads: tuple[str, ...] = ()

    def c_code(self, name: str) -> str:
        """The C expression checking field `name` (VSA2_OK or the error code)."""
        raise NotImplementedError

    def text(self) -> str:
        """The valid range, as the errors show it."""
        raise NotImplementedError


def _range_code(cond: str) -> str:
    return f"(({cond}) ? VSA2_OK : VSA2_E_RANGE)"


@dataclass(frozen=True)
class Interval(Rule):
    """lo < v (or <=, lo_open=False) and v < hi (or <=); None leaves that side open."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = True
    hi_open: bool = True

    def c_code(self, name: str) -> str:
        """VSA2_E_RANGE unless lo < c->name < hi (or <=)."""
        parts = []
        if self.lo is not None:
            parts.append(f"c->{name} {'>' if self.lo_open else '>='} {c_real(self.lo)}")
        if self.hi is not None:
            parts.append(f"c->{name} {'<' if self.hi_open else '<='} {c_real(self.hi)}")
        return _range_code(" && ".join(parts) or "1")

    def text(self) -> str:
        """"> lo", ">= lo", "< hi", "<= hi" or "in (lo, hi]" and so on."""
        if self.lo is not None and self.hi is not None:
            return f"in {'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}{')' if self.hi_open else ']'}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {_num(self.lo)}"
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {_num(self.hi)}"
        return "any finite value"


def gt(lo: float) -> Interval:
    """The rule v > lo."""
    return Interval(lo=lo)


def ge(lo: float) -> Interval:
    """The rule v >= lo."""
    return Interval(lo=lo, lo_open=False)


@dataclass(frozen=True)
class ZeroOrAtLeast(Rule):
    """0 (off, or a step) or >= another real field (e.g. a duration of at least one period dt)."""

    other: str

    @property
    def reads(self) -> tuple[str, ...]:  # type: ignore[override]
        """The other field: its rule runs first."""
        return (self.other,)

    def c_code(self, name: str) -> str:
        """VSA2_E_RANGE unless c->name is 0 or >= c->other."""
        return _range_code(f"c->{name} == VSA2_R(0.0) || c->{name} >= c->{self.other}")

    def text(self) -> str:
        """"0 or >= other"."""
        return f"0 or >= {self.other}"


@dataclass(frozen=True)
class OneOf(Rule):
    """An int field taking one of the int `values` (RuntimeConfig checks them too: it must fit a
    C int), or an enum field one of its value names (C: its VSA2_<FIELD>_<VALUE> constants)."""

    values: tuple[int | str, ...]

    def c_code(self, name: str) -> str:
        """VSA2_E_RANGE unless c->name is one of the values."""
        return _range_code(" || ".join(f"c->{name} == {enum_c_name(name, v) if isinstance(v, str) else v}"
                                       for v in self.values))

    def text(self) -> str:
        """"a, b or c"."""
        vals = [repr(v) if isinstance(v, str) else str(v) for v in self.values]
        return ", ".join(vals[:-1]) + " or " + vals[-1] if len(vals) > 1 else vals[0]

    def accepts(self, value: Any) -> bool:
        """Whether value is one of the values (RuntimeConfig's check)."""
        return value in self.values


def enum_c_name(field: str, value: str) -> str:
    """The C constant of an enum field's value: VSA2_<FIELD>_<VALUE>."""
    return f"VSA2_{field.upper()}_{value.upper()}"


@dataclass(frozen=True)
class Predicate(Rule):
    """A rule that is logic, not a table entry: `call` is a C expression (a hand-written function
    of c_runtime/vsa2_runtime.c taking c, d) giving VSA2_OK or the error code; `range` its text;
    `reads` the fields it uses besides its own, which the check validates before it."""

    call: str
    range: str
    reads: tuple[str, ...] = ()

    def c_code(self, name: str) -> str:
        """The call, as given."""
        return self.call

    def text(self) -> str:
        """The range, as given."""
        return self.range


@dataclass(frozen=True)
class ConfigField:
    """One field of vsa2_runtime_config.

    kind: "params" (vsa2_params), "ref" (vsa2_refparams), "real" (vsa2_real, an array of `size`
    when size > 0), "int" (int) or "enum" (int holding VSA2_<enum_prefix or NAME>_<VALUE>, Python
    the value's name in lower case, `values` in order 0, 1, ...). id: VSA2_CFG_<c_id or NAME>, ABI
    (never renumbered; a new field takes the next free id). law: the value of the enum field `gate`
    (default the law) under which the field is read and checked (e.g. law="robust": only when
    cfg.law selects the robust law; gate="reference", law="command": only for commanded motion),
    None for always. doc: its meaning (one sentence,
    no unit); unit: e.g. "s", "torque/rad", "" for none. default: RuntimeConfig's and
    vsa2_runtime_config_default's (Python values: a tuple for arrays, a name for an enum).
    """

    name: str
    kind: str
    id: int
    doc: str
    rule: Rule
    default: Any
    unit: str = ""
    size: int = 0
    law: str | None = None
    values: tuple[str, ...] = ()
    c_id: str = ""
    gate: str = "law"
    enum_prefix: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"config field {self.name}: kind {self.kind!r} is invalid: must be one of {KINDS}")
        if self.size and self.kind != "real":
            raise ValueError(f"config field {self.name}: only real fields are arrays")
        if (self.kind == "enum") != bool(self.values):
            raise ValueError(f"config field {self.name}: an enum (and only an enum) lists values")

    @property
    def id_suffix(self) -> str:
        """The id's name after VSA2_CFG_ (c_id, else the upper-case name)."""
        return self.c_id or self.name.upper()

    @property
    def id_name(self) -> str:
        """VSA2_CFG_<id_suffix>."""
        return "VSA2_CFG_" + self.id_suffix

    @property
    def law_token(self) -> str:
        """ANY, or the upper-case name of the gate's value (VSA2_CFG_FOR_<token>(c) tests it)."""
        return self.law.upper() if self.law else "ANY"

    @property
    def gate_text(self) -> str:
        """"robust law: ", "command reference: " (the documentation's prefix), "" when ungated."""
        return f"{self.law} {self.gate}: " if self.law else ""

    @property
    def range_text(self) -> str:
        """The valid range (its rule's text)."""
        return self.rule.text()

    @property
    def ctype(self) -> str:
        """The C type of the member."""
        return {"params": "vsa2_params", "ref": "vsa2_refparams", "real": "vsa2_real"}.get(self.kind, "int")

    @property
    def declarator(self) -> str:
        """The C declarator: name, or name[size] for an array."""
        return f"{self.name}[{self.size}]" if self.size else self.name

    def enum_name(self, value: str) -> str:
        """The C name of an enum value: VSA2_<enum_prefix or NAME>_<VALUE>."""
        return enum_c_name(self.enum_prefix or self.name, value)


@dataclass(frozen=True)
class ConfigId:
    """A VSA2_CFG_* id that names an input other than a field (x0 of vsa2_runtime_init)."""

    name: str
    id: int
    c_id: str
    range_text: str

    @property
    def id_name(self) -> str:
        """VSA2_CFG_<c_id>."""
        return "VSA2_CFG_" + self.c_id


_STIFFNESS = ("params", "phi_guard", "phi_lim")
_CMD = command_limits.DEFAULTS  # the device's stiffness range depends on these
_TRACK, _STIFF = gains.FIRMWARE_TRACKING.gains()

# In declaration order (the struct's, the replay file's). Defaults: the paper's preset, gains and
# collision reaction (kI = 1e3, kR = 2e5, reaction poles gains.PAPER_REACTION) with the faster
# tracking poles gains.FIRMWARE_TRACKING at 10 kHz (docs/findings.md: the paper's slower poles track
# poorly when sampled); r_coll, t_drop, tau_max, phi_guard and guard_omega are this project's
# choices (docs/runtime.md); the robust law's meet its acceptance at dt = 1e-3 and 1e-4 s with the
# paper preset (tests/test_sim_robust.py).
# RT_BIG of vsa2_runtime.c: the largest magnitude the check lets through where values multiply per
# step (the square root of the precision's largest value).
BIG_TEXT = "1.8e19 (f32) / 1.3e154 (f64)"

RUNTIME_CONFIG: tuple[ConfigField, ...] = (
    ConfigField("params", "params", 1, "model parameters (vsa2_params_check)",
                Predicate("rt_rule_params(c, d)", "see vsa2_params_check"), PAPER),
    ConfigField("ref", "ref", 2, "free-motion reference (18), see vsa2.h",
                Predicate("rt_rule_ref(c, d)", "finite, |q_init| + |q_amp|, |q_amp| a^4, a^2 and |sigma_drop| a^2 at most " + BIG_TEXT +
                          ", with sigma_d between sigma_min = S(0) and "
                          "S(phi_guard), S(a) = 2 (sigma_1(a) + sigma_2(a)) (robust law: S(phi_lo) and S(phi_hi))", _STIFFNESS), Reference()),
    ConfigField("dt", "real", 3, "control period", gt(0.0), 1e-4, "s"),
    ConfigField("kq", "real", 4, "tracking gains (13) of q, lowest order first",
                Predicate("rt_rule_hurwitz(c->kq, VSA2_NKQ)", "s^4 + kq3 s^3 + kq2 s^2 + kq1 s + kq0 Hurwitz"),
                _TRACK, size=4),
    ConfigField("ks", "real", 5, "tracking gains (13) of sigma, lowest order first",
                Predicate("rt_rule_hurwitz(c->ks, VSA2_NKS)", "s^2 + ks1 s + ks0 Hurwitz"), _STIFF, size=2),
    ConfigField("kr", "real", 6, "reaction gains (17) {k_q1, k_q2, k_q3}",
                Predicate("rt_rule_hurwitz(c->kr, VSA2_NKR)", "s^3 + kr2 s^2 + kr1 s + kr0 Hurwitz"),
                gains.reaction_gains(gains.PAPER_REACTION), size=3),
    ConfigField("kR", "real", 7, "reaction gain (17) on the residual", ge(0.0), 2e5, c_id="KR_GAIN"),
    ConfigField("kI", "real", 8, "observer gain", Predicate("rt_rule_ki(c)", "> 0", ("dt",)), 1e3, "1/s"),
    ConfigField("r_coll", "real", 9, "detection threshold on |r_filtered|", ge(0.0), 5.0, "torque"),
    ConfigField("r_filter_hz", "real", 10, "first-order low-pass of the residual for detection and telemetry, "
                "0 = off (the reaction law always uses the unfiltered r)", ge(0.0), 0.0, "Hz"),
    ConfigField("sigma_react", "real", 11, "stiffness target after detection",
                Predicate("rt_rule_sigma_react(c, d)", "sigma_min = S(0) < sigma_react < S(phi_guard) "
                          "(robust law: S(phi_lo) < sigma_react < S(phi_hi))",
                          _STIFFNESS), 2000.0, "torque/rad"),
    ConfigField("t_drop", "real", 12, "duration of the smooth (C2, monotone) stiffness drop from the reference "
                "at detection to sigma_react, 0 = a step (a drop shorter than one period would skip samples "
                "of its own derivatives)", ZeroOrAtLeast("dt"), 0.05, "s"),
    ConfigField("tau_max", "real", 13, "motor torque saturation |tau_i| <= tau_max", gt(0.0), 2000.0, "torque"),
    ConfigField("phi_guard", "real", 14, "deflection guard |phi_i| <= phi_guard",
                Predicate("rt_rule_phi_guard(c, d)", "0 < phi_guard < phi_max", ("params",)), 1.1, "rad"),
    ConfigField("guard_omega", "real", 15, "bandwidth of the deflection guard",
                Predicate("rt_rule_guard_omega(c)", "0 < guard_omega * dt <= 0.5 and B guard_omega^2 phi_guard at most "
                          + BIG_TEXT, ("params", "dt", "phi_guard")), 200.0, "1/s"),
    ConfigField("reaction_enabled", "int", 16, "1: switch to the reaction on detection, 0: detect only "
                "(perturbed scenario)", OneOf((0, 1)), True),
    ConfigField("law", "enum", 18, "control law: paper (12)+(13) with reaction (17), or robust (vsa2_robust, reaction = "
                "retract + stiffness drop, docs/robust.md)",
                Predicate("rt_rule_law(c)", "'paper' or 'robust' (VSA2_LAW_PAPER, VSA2_LAW_ROBUST), a law built in "
                          "(not left out by -DVSA2_RUNTIME_NO_PAPER_LAW or -DVSA2_RUNTIME_NO_ROBUST_LAW)"), "paper", values=("paper", "robust")),
    # Next to the other ints (law, reaction_enabled): no padding in the double struct.
    ConfigField("reference", "enum", 26, "free-motion reference: profile (18) of ref, fixed at init, or "
                "command (the online generator: hold the state measured at init until vsa2_runtime_command)",
                Predicate("rt_rule_reference(c)", "'profile' or 'command' (VSA2_REF_PROFILE, VSA2_REF_COMMAND)"),
                "profile", values=("profile", "command"), enum_prefix="REF"),
    ConfigField("km", "real", 19, "motor loop gains {k_p [1/s^2], k_d [1/s]} (gains.motor_gains)",
                Predicate("rt_rule_hurwitz(c->km, VSA2_NKM)", "k_p > 0 and k_d > 0 (s^2 + k_d s + k_p Hurwitz)"),
                gains.motor_gains(gains.ROBUST_MOTOR_POLES), size=2, law="robust"),
    ConfigField("phi_lim", "real", 20, "deflection band {phi_lo, phi_hi}", Predicate("rt_rule_phi_lim(c, d)", "0 <= phi_lo < phi_hi < phi_guard",
                                                              ("params", "phi_guard")),
                (0.05, 1.05), "rad", size=2, law="robust"),
    ConfigField("retract", "real", 21, "reaction: distance the link path moves away from the contact "
                "(in the direction of r at detection)", Predicate("rt_rule_retract(c)", ">= 0 and at most " + BIG_TEXT),
                0.2, "rad", law="robust"),
    ConfigField("t_retract", "real", 22, "reaction: duration of that move (C4 smoothstep), 0 = a step",
                ge(0.0), 0.2, "s", law="robust"),
    ConfigField("t_start", "real", 23, "bumpless start: the mismatch of q, tau_J and sigma with the reference at "
                "step 0 fades out over t_start, 0 = off", ge(0.0), 0.5, "s", law="robust"),
    ConfigField("safe_damping", "real", 24, "safe output after a fatal fault: damping injection "
                "tau_i = -safe_damping dtheta_i (saturated) on the motor rates, 0 = zero torque at once",
                Predicate("rt_rule_safe_damping(c)", ">= 0 with safe_damping * dt <= B", ("params", "dt")),
                200.0, "torque s/rad"),
    ConfigField("safe_rate", "real", 25, "motor rate below which the damping stops", gt(0.0), 0.5, "rad/s"),
    # Commanded motion (docs/runtime.md, "Commands"): the limits of the generated reference. Their
    # defaults follow the detection design rule of vsa2gen/command_limits.py.
    ConfigField("v_max", "real", 27, "|dq_d| bound", gt(0.0), _CMD.v_max, "rad/s", law="command", gate="reference"),
    ConfigField("a_max", "real", 28, "|ddq_d| bound (vsa2gen/command_limits.py: uncertainty (M + 2 B) "
                "(a_max + 0.08 s j_max) <= margin r_coll for no false detection under an inertia error)", gt(0.0), _CMD.a_max,
                "rad/s^2", law="command", gate="reference"),
    ConfigField("j_max", "real", 29, "|d3q_d| bound", gt(0.0), _CMD.j_max, "rad/s^3", law="command", gate="reference"),
    ConfigField("s_max", "real", 30, "|d4q_d| bound (q_d is C3)", gt(0.0), _CMD.s_max, "rad/s^4", law="command",
                gate="reference"),
    ConfigField("sigma_rate_max", "real", 31, "|dsigma_d| bound", gt(0.0), _CMD.sigma_rate_max, "torque/(rad s)",
                law="command", gate="reference"),
    ConfigField("sigma_acc_max", "real", 32, "|ddsigma_d| bound (sigma_d is C1)", gt(0.0), _CMD.sigma_acc_max,
                "torque/(rad s^2)", law="command", gate="reference"),
    ConfigField("q_range", "real", 33, "commanded link positions {q_min, q_max}",
                Predicate("rt_rule_q_range(c)", "q_min < q_max"), (-1.5, 1.5), "rad", size=2, law="command",
                gate="reference"),
    ConfigField("t_watchdog", "real", 34, "with no command for this long the reference comes to rest where it is "
                "(fault bit VSA2_FAULT_STALE until the next command), 0 = off (a streaming host sets it; a host that "
                "sends goals and waits leaves it off or re-sends the goal within it)", ge(0.0), 0.0, "s", law="command",
                gate="reference"),
    ConfigField("tau_contact_max", "real", 35, "bound on |tau_J| in contact, 0 = the largest joint torque the "
                "band allows at sigma_d", ge(0.0), 0.0, "torque", law="robust"),
    ConfigField("ki_link", "real", 36, "link integrator rate w: in free motion the joint-torque offset grows as "
                "w sigma_d (q_d - q), 0 = off", Predicate("rt_rule_ki_link(c)", ">= 0 with ki_link * dt <= 0.1",
                                                           ("dt",)), 10.0, "1/s", law="robust"),
    ConfigField("t_spring", "real", 37, "time constant of the online spring estimate, 0 = off",
                ZeroOrAtLeast("dt"), 0.1, "s", law="robust"),
    ConfigField("spring_range", "real", 38, "bound on the estimated spring factors, |kf_i - 1| <= spring_range",
                Interval(0.0, 0.5, lo_open=False, hi_open=False), 0.2, law="robust"),
)

# Ids that name an input other than a field.
OTHER_IDS: tuple[ConfigId, ...] = (
    ConfigId("x0", 17, "X0", "finite with |theta_i - q| < phi_max and theta1 > theta2 (antagonistic preload)"),
)


def by_name(name: str, table: Sequence[ConfigField] = RUNTIME_CONFIG) -> ConfigField:
    """The field called `name`; KeyError if there is none."""
    for f in table:
        if f.name == name:
            return f
    raise KeyError(f"no runtime config field {name!r}")


def validate(table: Sequence[ConfigField] = RUNTIME_CONFIG, other: Sequence[ConfigId] = OTHER_IDS) -> None:
    """ValueError unless names and ids are unique, ids positive, a rule reads only declared fields,
    the gated fields name a value of their gate's enum, and the enums' values are unique."""
    names = [f.name for f in table]
    ids = [f.id for f in table] + [o.id for o in other]
    if len(set(names)) != len(names) or len(set(ids)) != len(ids) or min(ids) < 1:
        raise ValueError(f"runtime config: names and ids must be unique and ids >= 1 (ids {sorted(ids)})")
    for f in table:
        unknown = set(f.rule.reads) - set(names)
        if unknown:
            raise ValueError(f"config field {f.name}: its rule reads unknown fields {sorted(unknown)}")
        if f.law is not None and f.law not in by_name(f.gate, table).values:
            raise ValueError(f"config field {f.name}: law {f.law!r} is not a value of the {f.gate} enum")
    values = [v for f in table if f.kind == "enum" for v in f.values]
    if len(set(values)) != len(values):
        raise ValueError(f"runtime config: enum values must be unique across enums (VSA2_CFG_FOR_*): {values}")


def check_order(table: Sequence[ConfigField] = RUNTIME_CONFIG) -> list[ConfigField]:
    """The order vsa2_runtime_config_check runs the range rules in: declaration order, except that a
    rule runs only after the rules of the fields it reads (the first declared ready rule runs next),
    so that the first field reported is the first invalid one whose inputs are valid."""
    pending, done, order = list(table), set(), []
    while pending:
        ready = next((f for f in pending if set(f.rule.reads) <= done), None)
        if ready is None:
            raise ValueError(f"runtime config rules read each other in a cycle: {[f.name for f in pending]}")
        pending.remove(ready)
        done.add(ready.name)
        order.append(ready)
    return order


validate()


def elements(table: Sequence[ConfigField], param_names: Sequence[str],
             ref_names: Sequence[str]) -> list[tuple[str, str, ConfigField]]:
    """Every scalar of the struct in declaration order, arrays and the params/ref structs expanded:
    (C member path, "real" or "int", field). The replay file's order (firmware/replay.h)."""
    out: list[tuple[str, str, ConfigField]] = []
    for f in table:
        if f.kind == "params":
            out += [(f"{f.name}.{n}", "real", f) for n in param_names]
        elif f.kind == "ref":
            out += [(f"{f.name}.{n}", "real", f) for n in ref_names]
        elif f.kind == "real":
            out += [(f"{f.name}[{i}]", "real", f) for i in range(f.size)] if f.size else [(f.name, "real", f)]
        else:
            out.append((f.name, "int", f))
    return out


# The field vsa2_runtime_config_default takes from its argument: its default (RuntimeConfig's) is
# left out of VSA2_RUNTIME_CONFIG_DEFAULTS.
DEFAULT_ARGUMENT = "dt"


def default_elements(table: Sequence[ConfigField], param_specs: Sequence[ParamSpec],
                     ref_names: Sequence[str]) -> list[tuple[str, str]]:
    """(C member path, C literal) of every element's default but DEFAULT_ARGUMENT's, in declaration
    order. A parameter the default Params lacks (another geometry's) takes its ParamSpec default."""
    out = []
    for f in table:
        if f.name == DEFAULT_ARGUMENT:
            continue
        if f.kind == "params":
            out += [(f"{f.name}.{p.name}", c_real(getattr(f.default, p.name, p.default))) for p in param_specs]
        elif f.kind == "ref":
            vals = asdict(f.default)
            out += [(f"{f.name}.{n}", c_real(vals[n])) for n in ref_names]
        elif f.kind == "real":
            vals = tuple(f.default) if f.size else (f.default,)
            paths = [f"{f.name}[{i}]" for i in range(f.size)] if f.size else [f.name]
            out += list(zip(paths, map(c_real, vals)))
        elif f.kind == "enum":
            out.append((f.name, f.enum_name(f.default)))
        else:
            out.append((f.name, str(int(f.default))))
    return out


def laws(table: Sequence[ConfigField] = RUNTIME_CONFIG) -> dict[str, int]:
    """{law name: VSA2_LAW_* value}."""
    return {v: i for i, v in enumerate(by_name("law", table).values)}


def comment_lines(f: ConfigField, width: int = 74) -> list[str]:
    """The struct member's comment, wrapped: doc [unit], range; (law) for a law's field."""
    unit = f" [{f.unit}]" if f.unit else ""
    return textwrap.wrap(f"{f.gate_text}{f.doc}{unit}; {f.range_text}", width)


def c_context(param_specs: Iterable[ParamSpec], ref_names: Iterable[str],
              table: Sequence[ConfigField] = RUNTIME_CONFIG) -> dict[str, Any]:
    """What templates/vsa2_runtime_config.h.jinja renders, for the parameters `param_specs` (the
    geometry's and the model's, in struct order) and the reference fields `ref_names`."""
    validate(table)
    ps, rn = list(param_specs), list(ref_names)
    pn = [p.name for p in ps]
    ids = sorted([(f.id, f.id_name) for f in table] + [(o.id, o.id_name) for o in OTHER_IDS])
    law = by_name("law", table)
    return {
        "fields": table,
        "ids": ids,
        "law_field": law,
        "enums": [(f, [(f.enum_name(v), i) for i, v in enumerate(f.values)]) for f in table if f.kind == "enum"],
        "gates": [(f.name, v.upper(), f.enum_name(v)) for f in table if f.kind == "enum" for v in f.values],
        "elements": elements(table, pn, rn),
        "defaults": default_elements(table, ps, rn),
        "rules": [(f, f.rule.c_code(f.name)) for f in check_order(table)],
        "comment_lines": comment_lines,
    }
