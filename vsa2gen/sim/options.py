"""The options every scenario run takes, in one place: `Options`.

Each field is one option. Its metadata carries the `vsa2gen simulate` flag (the CLI builds its
arguments from these fields) and, for options that configure the firmware runtime, the
`RuntimeConfig` field it sets (`runtime_changes`). A new option is one new field here (plus its
validation in `__post_init__`); a scenario lists the options it takes in its `OPTIONS`
(`out_dir` and `progress` apply to every scenario).
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Iterable

from .. import checks, compiled, params as params_mod

ALWAYS = ("out_dir", "progress")  # options that apply to every scenario


def _flag(flag: str, help: str, runtime: str | None = None, **argparse_kw: Any) -> dict:
    return {"flag": flag, "help": help, "runtime": runtime, "argparse": argparse_kw}


@dataclass(frozen=True)
class Options:
    """Where and how to run one scenario.

    out_dir: output folder. rate_hz: control rate [Hz], None = the scenario's default.
    precision: the generated controller's ("f64" or "f32"; the plant is always double).
    preset: parameter preset name, None = the scenario's default. params_file: a parameter file
    (`vsa2gen identify`'s TOML, vsa2gen.params.load) used in place of a preset, for the scenarios that
    take a preset. law: the control law ("paper" or "robust", RuntimeConfig.law). arm_file, urdf_file,
    vsa_file, engine: the arm and the plant of arm-collision. progress: progress display on stderr.
    """

    out_dir: Path = field(default=Path("results"), metadata=_flag(
        "--out", "output folder (default: results)", type=Path, metavar="OUT"))
    rate_hz: float | None = field(default=None, metadata=_flag(
        "--rate", "control rate [Hz], 100 to 1e6 (default: the scenario's, 1000 Hz)", type=float, metavar="HZ"))
    precision: str = field(default="f64", metadata=_flag(
        "--precision", "precision of the generated controller, f64 or f32 (default f64; the plant is always double)",
        choices=list(compiled.PRECISIONS)))
    preset: str | None = field(default=None, metadata=_flag(
        "--preset", f"parameter preset, one of {', '.join(sorted(params_mod.PRESETS))} (default: the scenario's; "
        "perturbed defaults to the second preset)",
        choices=sorted(params_mod.PRESETS)))
    params_file: Path | None = field(default=None, metadata=_flag(
        "--params", "parameter file (TOML [params], e.g. from vsa2gen identify) in place of --preset", type=Path,
        metavar="FILE.toml"))
    law: str = field(default="paper", metadata=_flag(
        "--law", "control law in the loop, paper or robust (default paper): paper = (12)+(13) with reaction (17), "
        "robust = the motor-position cascade (docs/robust.md)", runtime="law", choices=["paper", "robust"]))
    arm_file: Path | None = field(default=None, metadata=_flag(
        "--arm", "arm description (TOML, docs/arm.md) for arm-collision (default arms/arm2.toml)", type=Path,
        metavar="FILE.toml"))
    urdf_file: Path | None = field(default=None, metadata=_flag(
        "--urdf", "URDF of the arm for arm-collision, in place of --arm", type=Path, metavar="FILE.urdf"))
    vsa_file: Path | None = field(default=None, metadata=_flag(
        "--vsa", "VSA table (TOML) of the --urdf arm (docs/arm.md, URDF input)", type=Path, metavar="FILE.toml"))
    engine: str = field(default="mujoco", metadata=_flag(
        "--engine", "plant of arm-collision: mujoco (MuJoCo, its own contact model) or builtin (the closed-form "
        "planar 2-link plant) (default mujoco)", choices=["mujoco", "builtin"]))
    progress: bool = field(default=True, metadata=_flag(
        "--quiet", "no progress display (it is shown only on a terminal anyway)", action="store_false"))

    def __post_init__(self) -> None:
        if self.rate_hz is not None:
            object.__setattr__(self, "rate_hz", checks.real_scalar(self.rate_hz, "rate_hz", "control rate [Hz]"))
        if self.precision not in compiled.PRECISIONS:
            raise ValueError(f"precision {self.precision!r} is invalid: must be one of {', '.join(compiled.PRECISIONS)}")
        if self.rate_hz is not None and not (math.isfinite(self.rate_hz) and 100.0 <= self.rate_hz <= 1e6):
            raise ValueError(f"rate {self.rate_hz!r} Hz is invalid: must be in [100, 1e6] Hz")
        if self.preset is not None:
            params_mod.preset(self.preset)  # KeyError listing the valid names
        if self.preset is not None and self.params_file is not None:
            raise ValueError("--preset and --params exclude each other: give one")
        if self.arm_file is not None and self.urdf_file is not None:
            raise ValueError("--arm and --urdf exclude each other: give one")
        if self.vsa_file is not None and self.urdf_file is None:
            raise ValueError("--vsa applies with --urdf only")
        if self.engine not in ("mujoco", "builtin"):
            raise ValueError(f"engine {self.engine!r} is invalid: must be one of 'mujoco', 'builtin'")
        if self.law not in ("paper", "robust"):
            raise ValueError(f"law {self.law!r} is invalid: must be one of 'paper', 'robust'")

    @property
    def rate(self) -> float:
        """The control rate [Hz]: the given one, else the design's."""
        from .design import DESIGN  # the simulation stack loads only when a scenario runs

        return self.rate_hz if self.rate_hz is not None else DESIGN.rate_hz

    def params(self, default: str = "paper") -> tuple[str, params_mod.Params]:
        """(preset name, Params): the parameter file (named by its path), the given preset, else `default`."""
        if self.params_file is not None:
            return str(self.params_file), params_mod.load(self.params_file)
        name = self.preset or default
        return name, params_mod.preset(name)

    def runtime_changes(self) -> dict[str, Any]:
        """The RuntimeConfig fields these options set (for `Design.config(..., **changes)`)."""
        return {f.metadata["runtime"]: getattr(self, f.name) for f in fields(self) if f.metadata.get("runtime")}

    def inapplicable(self, applies: Iterable[str]) -> list[str]:
        """Flags of the options given (not at their default) that a scenario taking `applies` ignores."""
        ok = set(applies) | set(ALWAYS) | ({"params_file"} if "preset" in applies else set())
        return [f.metadata["flag"] for f in fields(self) if f.name not in ok and getattr(self, f.name) != f.default]


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """One command-line flag per field of Options (dest = the field name)."""
    for f in fields(Options):
        m = f.metadata
        kw = dict(m["argparse"])
        if kw.get("action") is None:
            kw["default"] = f.default
        ap.add_argument(m["flag"], dest=f.name, help=m["help"], **kw)


def from_arguments(args: argparse.Namespace) -> Options:
    """The Options of parsed command-line arguments (add_arguments)."""
    return Options(**{f.name: getattr(args, f.name) for f in fields(Options)})
