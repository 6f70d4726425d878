"""The parameter file of `vsa2gen identify`: TOML with [params] (vsa2gen.params.load reads it),
[stddev] (one standard deviation per parameter, same units), [residuals] (the fit's residual rms
per equation and its settings) and [correlation] (the parameters' correlation matrix, rows in
[params] order)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import __version__
from .fit import EQUATIONS, NAMES, Fit


def _num(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else ('nan' if math.isnan(v) else ('inf' if v > 0 else '-inf'))


def to_toml(res: Fit, sources: list[str]) -> str:
    """The parameter file's text for the fit `res` of the logs `sources`."""
    sd = res.stddev
    d = np.sqrt(np.maximum(np.diag(res.cov), 1e-300))
    corr = res.cov / np.outer(d, d)
    lines = [f"# vsa2gen {__version__} identify: {len(sources)} log(s), {res.rows} filtered samples per equation",
             *(f"#   {s}" for s in sources),
             "# [stddev]: one standard deviation of each value (block-robust covariance, docs/identify.md).", "",
             "[params]", *(f"{n} = {_num(getattr(res.params, n))}" for n in NAMES),
             f'units = "{res.params.units}"', "", "[stddev]", *(f"{n} = {_num(sd[n])}" for n in NAMES), "",
             "[residuals]  # rms of each filtered equation's residual [torque]",
             *(f"{e}_rms = {_num(res.residual_rms[e])}" for e in EQUATIONS),
             f"samples = {res.rows}", f"blocks = {res.blocks}",
             f"sigma_motor_s = {_num(res.options.sigma_motor)}", f"sigma_link_s = {_num(res.options.sigma_link)}", "",
             "[correlation]", f"order = [{', '.join(repr(n) for n in NAMES)}]",
             "matrix = [", *(f"  [{', '.join(f'{v:.6f}' for v in row)}]," for row in corr), "]", ""]
    return "\n".join(lines)


def write(path: Path | str, res: Fit, sources: list[str]) -> Path:
    """Write the parameter file (module docstring); returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_toml(res, sources))
    return path
