"""`vsa2gen.sim.run(scenario, **options)`: one scenario from Python, as a result object.

    >>> from vsa2gen import sim
    >>> res = sim.run("collision", rate_hz=2000.0, t_end=3.0)   # writes no file
    >>> res.metrics["t_detect_s"]
    >>> plt.plot(res.t, res.x[:, 2], res.t, res.q_d)               # numpy time series
    >>> res.save("results")                                        # SCENARIO.json and the PNGs

Options are the fields of vsa2gen.sim.options.Options the scenario takes (its OPTIONS: e.g.
rate_hz, precision, preset), plus the keyword arguments of the scenario's own `run` (e.g.
t_end [s] to shorten a run). Without out_dir nothing is written where you would see it: the
scenario runs in a temporary folder whose figures are kept in memory (`figures`) and which is
removed afterwards; with out_dir the files stay there, as `vsa2gen simulate` writes them.
"""
from __future__ import annotations

import inspect
import tempfile
from contextvars import ContextVar
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import options as options_mod

# The main closed-loop run of the scenario being run by `run` (None: no run() is active).
_MAIN: ContextVar[list[dict[str, np.ndarray]] | None] = ContextVar("vsa2gen_sim_main_run", default=None)

SERIES = ("t", "x", "tau", "r", "q_d", "sigma", "sigma_d", "mode")


def record(series: dict[str, np.ndarray]) -> None:
    """Hand the scenario's main run (the SERIES arrays) to an active `run`; a no-op otherwise.
    The first call of a scenario wins (a scenario's other runs are studies around it)."""
    sink = _MAIN.get()
    if sink is not None and not sink:
        sink.append(series)


def trace_series(tr: Any) -> dict[str, np.ndarray]:
    """The SERIES of a 1-dof vsa2gen.sim.loop.Trace."""
    return {"t": tr.t, "x": tr.x, "tau": tr.tau, "r": tr.r, "q_d": tr.qd, "sigma": tr.sigma,
            "sigma_d": tr.sigma_d, "mode": tr.mode}


@dataclass
class Result:
    """One scenario run.

    json: the dict that SCENARIO.json holds (metrics, claims, parameters, everything to rerun);
    metrics: json["metrics"]. Time series of the scenario's main closed-loop run, numpy arrays
    over the samples t_k = k dt [s] (None for the scenarios without one: det, rate-study,
    robustness, contact-stability and contact-sweep are sweeps):
      x      (n, 6) 1-dof: theta1, theta2, q [rad], dtheta1, dtheta2, dq [rad/s];
             (n, 6N) N-dof arm: the same blocks of N
      tau    (n, 2) / (n, 2N) motor torques held over [t_k, t_k + dt) [torque]
      r      (n,) / (n, N) momentum residual [torque]
      q_d    (n,) / (n, N) position reference [rad]
      sigma, sigma_d  (n,) / (n, N) device stiffness and its reference [torque/rad]
      mode   (n,) 0 track, 1 react, 2 fault
    figures: the PNG files the scenario drew, {file name: bytes}.
    """

    scenario: str
    json: dict[str, Any]
    figures: dict[str, bytes] = field(default_factory=dict, repr=False)
    t: np.ndarray | None = field(default=None, repr=False)
    x: np.ndarray | None = field(default=None, repr=False)
    tau: np.ndarray | None = field(default=None, repr=False)
    r: np.ndarray | None = field(default=None, repr=False)
    q_d: np.ndarray | None = field(default=None, repr=False)
    sigma: np.ndarray | None = field(default=None, repr=False)
    sigma_d: np.ndarray | None = field(default=None, repr=False)
    mode: np.ndarray | None = field(default=None, repr=False)

    @property
    def metrics(self) -> dict[str, Any]:
        """The scenario's metrics (json["metrics"]; names are a contract, docs/simulation.md)."""
        return self.json["metrics"]

    def save(self, out_dir: Path | str) -> list[Path]:
        """Write SCENARIO.json and the figures into out_dir (created if needed); returns the paths."""
        import json

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = [out / f"{self.scenario}.json"]
        paths[0].write_text(json.dumps(self.json, indent=1) + "\n")
        for name, data in self.figures.items():
            (out / name).write_bytes(data)
            paths.append(out / name)
        return paths


def check_options(scenario: str, given: Any, taken: tuple[str, ...], extra: tuple[str, ...] = ()) -> None:
    """Raise for options `given` (names) that are not options at all (TypeError) or that the
    scenario does not take (ValueError naming the option and the scenario's options)."""
    known = {f.name for f in fields(options_mod.Options)}
    for name in given:
        if name not in known and name not in extra:
            raise TypeError(f"option {name!r} is invalid: must be one of {', '.join(sorted(known | set(extra)))}")
        if name in known and name not in taken and name not in options_mod.ALWAYS:
            ok = ", ".join((*taken, *options_mod.ALWAYS, *extra))
            raise ValueError(f"option {name!r} does not apply to scenario {scenario!r}: it takes {ok}")


def run(scenario: str, **options: Any) -> Result:
    """Run `scenario` (a name of vsa2gen.sim.scenarios.names()) with `options`; see the module
    docstring. KeyError for an unknown scenario (listing the valid ones); TypeError for an
    option that does not exist, ValueError for one that does not apply to this scenario or has
    an invalid value (the message names it and its valid range)."""
    from . import scenarios

    sc = scenarios.get(scenario)
    shorten = tuple(n for n in list(inspect.signature(sc.run).parameters)[1:])
    check_options(scenario, options, sc.options, shorten)
    opt_kw = {k: v for k, v in options.items() if k not in shorten}
    run_kw = {k: v for k, v in options.items() if k in shorten}
    opt_kw.setdefault("progress", True)  # shown only on a terminal (loop.Progress)
    keep = opt_kw.get("out_dir")
    sink: list[dict[str, np.ndarray]] = []
    token = _MAIN.set(sink)
    try:
        with tempfile.TemporaryDirectory(prefix="vsa2gen-sim-") as tmp:
            out = Path(keep) if keep is not None else Path(tmp)
            opts = options_mod.Options(**{**opt_kw, "out_dir": out})
            result = sc.run(opts, **run_kw)
            figures = {p.name: p.read_bytes() for p in sorted(out.glob(f"{scenario}*.png"))}
    finally:
        _MAIN.reset(token)
    series = sink[0] if sink else {}
    return Result(scenario=scenario, json=result, figures=figures,
                  **{k: np.asarray(series[k]) for k in SERIES if k in series})
