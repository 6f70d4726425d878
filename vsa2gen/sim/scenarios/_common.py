"""What the scenarios share: the JSON skeleton, claims, and the metrics more than one uses.

A scenario's JSON holds "scenario", "params", "gains", "rate_hz", "precision", "metrics" (names
are a contract: scripts and tests read them), "claims" (the paper's statement next to the
measured number, for the report) and everything needed to rerun: runtime configuration, plant
(obstacle, perturbation), initial state, sensor, step (`base`, `run_json`).
"""
from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ...params import Params
from ...runtime import RuntimeConfig
from .. import api
from ..design import DESIGN, Design
from ..loop import Progress, Sensor, Trace, substeps
from ..options import Options
from ..plant import Plant

DEG = math.pi / 180


def jsonable(v: Any) -> Any:
    """`v` with numpy values made plain Python (NaN and inf as None, paths as strings), for JSON."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, Path):
        return str(v)
    return v


def config(ctx: Options, p: Params, rate: float | None = None, q_poles: tuple[float, ...] | None = None,
           s_poles: tuple[float, ...] | None = None, design: Design = DESIGN, **changes: Any) -> RuntimeConfig:
    """`design.config` for this run: at ctx's rate unless `rate` is given, with the runtime options of
    ctx (Options.runtime_changes), then `changes`."""
    return design.config(p, rate or ctx.rate, q_poles, s_poles, **{**ctx.runtime_changes(), **changes})


def params_json(name: str, p: Params) -> dict:
    """The JSON `params`: the preset name and its values."""
    return {"preset": name, **p.as_dict()}


def config_json(cfg: RuntimeConfig) -> dict:
    """The JSON of a runtime configuration (reaction_enabled a bool)."""
    d = cfg.as_dict()
    d["reaction_enabled"] = bool(cfg.reaction_enabled)
    return d


def claim(figure: str, paper: str, measured: str, verdict: str) -> dict:
    """One row of the report's claims table: the paper's statement next to the measured one."""
    return {"figure": figure, "paper": paper, "measured": measured, "verdict": verdict}


def stem(ctx: Options, name: str) -> str:
    """The file name of scenario `name` run with ctx's law: NAME for the paper's law (the
    default), NAME-robust for the robust law, so the two laws' files never overwrite each other."""
    return name if ctx.law == "paper" else f"{name}-{ctx.law}"


def png(ctx: Options, name: str, suffix: str = "") -> Path:
    """OUT/STEM[SUFFIX].png of scenario `name` (stem)."""
    return ctx.out_dir / f"{stem(ctx, name)}{suffix}.png"


def law_title(ctx: Options, text: str) -> str:
    """A figure title that says which law ran: `text`, law LAW."""
    return f"{text}, law {ctx.law}"


def write(ctx: Options, name: str, result: dict) -> dict:
    """Write OUT/STEM.json (stem: the name and the law; made JSON-safe) and return the dict written."""
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    result = jsonable(result)
    (ctx.out_dir / f"{stem(ctx, name)}.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def base(name: str, ctx: Options, pname: str, p: Params, gains_d: dict, rate: float | None, **extra: Any) -> dict:
    """The JSON skeleton every scenario shares (scenario, params, gains, rate_hz, precision, units)."""
    return {"scenario": name, "params": params_json(pname, p), "gains": gains_d, "rate_hz": rate,
            "precision": ctx.precision, "law": ctx.law,
            "units": {"torque": "N mm", "inertia": "kg m mm", "stiffness": "N mm/rad", "damping": "N mm s/rad",
                      "angle": "rad (unless _deg)", "time": "s", "preset_units": p.units},
            **extra}


def run_json(tr: Trace, plant: Plant, cfg: RuntimeConfig, x0: np.ndarray, sensor: Sensor = Sensor()) -> dict:
    """What is needed to rerun the scenario's main closed-loop run (and what it cost). Its trace
    is also the time series of vsa2gen.sim.run's result (api.record)."""
    api.record(api.trace_series(tr))
    return {"runtime_config": config_json(cfg), "plant": plant.as_dict(), "x0": x0, "sensor": sensor.as_dict(),
            "h_max_s": DESIGN.h_max, "rk4_substeps": substeps(cfg.dt, DESIGN.h_max),
            "steps": len(tr.t) - 1, "wall_s": tr.wall_s, "stopped": tr.stopped, "fault_rc": tr.fault_rc,
            "faults": int(tr.faults.max()) if len(tr.faults) else 0}


def progress(ctx: Options, label: str, total: int) -> Progress:
    """The sweep progress display of ctx (silent unless ctx.progress and stderr is a terminal)."""
    return Progress(label, total, stream=None if ctx.progress else io.StringIO())


def f3(v: float | None) -> str:
    """A number with 3 significant digits, 'none' for None."""
    return "none" if v is None else f"{v:.3g}"
