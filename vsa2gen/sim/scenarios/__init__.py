"""The scenarios of `vsa2gen simulate`, one module each: the paper's Figs. 4-17 and the studies around them.

Every module here whose name does not start with an underscore is a scenario (`initial_error.py` is
`initial-error`). It exports:

- NAME: the scenario name (the module name with '-' for '_'), TITLE: its report heading;
- ORDER: its place in `simulate all` and in the report (ascending);
- OPTIONS: the fields of `vsa2gen.sim.options.Options` it takes besides out_dir and progress;
- METRICS: the metric names of its JSON that are a contract (scripts and tests read them);
- run(options, **short) -> dict: runs it, writes OUT/NAME.json and OUT/NAME.png (NAME-robust.* with the
  robust law: _common.stem), returns the JSON dict
  (keyword arguments shorten a run for the tests);
- details(result) -> list[str] (optional): report lines beyond the claims table;
- COMPARE (optional, scenarios that take `law`): (label, metric path) rows of the report's table that
  puts the paper's law and the robust law side by side.

`names()` lists them without importing them (the CLI's help stays fast); `registry()` imports them.
A new scenario is one new module here and its test in tests/test_sim_scenarios.py.
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from types import ModuleType
from typing import Callable


@dataclass(frozen=True)
class Scenario:
    """One registered scenario (see the package docstring for the fields)."""

    name: str
    title: str
    order: int
    options: tuple[str, ...]
    metrics: tuple[str, ...]
    run: Callable[..., dict]
    details: Callable[[dict], list[str]]
    compare: tuple[tuple[str, str], ...]
    module: ModuleType


def _module_names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def names() -> tuple[str, ...]:
    """Every scenario name, alphabetical, without importing the scenarios."""
    return tuple(m.replace("_", "-") for m in _module_names())


def _load(module: str) -> Scenario:
    mod = importlib.import_module(f"{__name__}.{module}")
    name = module.replace("_", "-")
    if mod.NAME != name:
        raise RuntimeError(f"scenario module {mod.__name__} has NAME {mod.NAME!r}, must be {name!r}")
    return Scenario(name=name, title=mod.TITLE, order=mod.ORDER, options=tuple(mod.OPTIONS),
                    metrics=tuple(mod.METRICS), run=mod.run, details=getattr(mod, "details", lambda res: []),
                    compare=tuple(getattr(mod, "COMPARE", ())), module=mod)


def registry() -> dict[str, Scenario]:
    """Every scenario by name, in ORDER."""
    found = sorted((_load(m) for m in _module_names()), key=lambda s: s.order)
    return {s.name: s for s in found}


def get(name: str) -> Scenario:
    """One scenario; raises KeyError listing the valid names."""
    if name not in names():
        raise KeyError(f"unknown scenario {name!r}; valid: {', '.join(names())}")
    return _load(name.replace("-", "_"))
