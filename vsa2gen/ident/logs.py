"""Logs of a device for `vsa2gen identify`: reading and checking.

A log is a CSV file with the header t,theta1,theta2,q,tau1,tau2 (more columns are ignored, the
order is free) or a .npz file with those keys: t [s], motor and link angles [rad], the motor
torques applied over [t_k, t_k + dt) [the preset's torque unit]. Every problem is a LogError
(a ValueError) with one line naming the file and what is wrong.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

COLUMNS = ("t", "theta1", "theta2", "q", "tau1", "tau2")
MIN_SAMPLES = 200          # below this no filter of the equations fits in a log
UNIFORM_TOL = 0.01         # largest deviation of a time step from the median step, relative


class LogError(ValueError):
    """A log that cannot be used, with a one-line message naming the file."""


@dataclass(frozen=True)
class Log:
    """One run: uniformly sampled t [s] and the columns of COLUMNS (float arrays of one length)."""

    name: str
    t: np.ndarray
    theta1: np.ndarray
    theta2: np.ndarray
    q: np.ndarray
    tau1: np.ndarray
    tau2: np.ndarray

    @property
    def dt(self) -> float:
        """The (median) sample period [s]."""
        return float(np.median(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    def column(self, name: str) -> np.ndarray:
        """The column `name` of COLUMNS."""
        return getattr(self, name)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise LogError(f"{path}: empty file: the header must name {', '.join(COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise LogError(f"{path}: missing column{'s' * (len(missing) > 1)} {', '.join(missing)}: the header must name "
                       f"{', '.join(COLUMNS)}")
    idx = {c: header.index(c) for c in COLUMNS}
    out = {c: np.empty(len(rows) - 1) for c in COLUMNS}
    for i, row in enumerate(rows[1:]):
        for c, j in idx.items():
            try:
                out[c][i] = float(row[j])
            except (IndexError, ValueError):
                value = row[j] if j < len(row) else "<missing>"
                raise LogError(f"{path}: line {i + 2}: {c} = {value!r} is not a number") from None
    return out


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as e:
        raise LogError(f"{path}: not a readable .npz file ({e})") from None
    missing = [c for c in COLUMNS if c not in data.files]
    if missing:
        raise LogError(f"{path}: missing key{'s' * (len(missing) > 1)} {', '.join(missing)}: the file must hold "
                       f"{', '.join(COLUMNS)}")
    out = {c: np.asarray(data[c], float).ravel() for c in COLUMNS}
    n = {len(v) for v in out.values()}
    if len(n) != 1:
        raise LogError(f"{path}: the keys have different lengths ({', '.join(f'{c} {len(out[c])}' for c in COLUMNS)})")
    return out


def read(path: Path | str, phi_limit: float = math.pi) -> Log:
    """Read and check one log. phi_limit [rad]: deflections |theta_i - q| must stay below it (the
    model's domain; beyond it the angles are not in rad)."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"{path}: no such file")
    if path.suffix == ".csv":
        cols = _read_csv(path)
    elif path.suffix == ".npz":
        cols = _read_npz(path)
    else:
        raise LogError(f"{path}: unknown log format {path.suffix!r}: must be .csv or .npz")
    n = len(cols["t"])
    line = (lambda i: f"line {i + 2}") if path.suffix == ".csv" else (lambda i: f"sample {i}")  # noqa: E731
    for c in COLUMNS:
        bad = np.flatnonzero(~np.isfinite(cols[c]))
        if bad.size:
            raise LogError(f"{path}: {line(bad[0])}: {c} = {cols[c][bad[0]]} is not finite "
                           f"({bad.size} such row{'s' * (bad.size > 1)})")
    if n < MIN_SAMPLES:
        raise LogError(f"{path}: {n} sample{'s' * (n != 1)}: a log needs at least {MIN_SAMPLES} "
                       "(about 20 s at 1 kHz for a fit)")
    steps = np.diff(cols["t"])
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = bad[0] + 1
        raise LogError(f"{path}: t is not increasing at {line(i)} (t = {cols['t'][i]!r} after {cols['t'][i - 1]!r})")
    med = float(np.median(steps))
    bad = np.flatnonzero(np.abs(steps - med) > UNIFORM_TOL * med)
    if bad.size:
        i = bad[0] + 1
        raise LogError(f"{path}: t is not uniformly sampled: step {steps[bad[0]]:.6g} s at {line(i)} against the "
                       f"median {med:.6g} s (more than {UNIFORM_TOL:.0%} off)")
    for side in (1, 2):
        phi = np.abs(cols[f"theta{side}"] - cols["q"])
        i = int(np.argmax(phi))
        if phi[i] >= phi_limit:
            raise LogError(f"{path}: {line(i)}: |theta{side} - q| = {phi[i]:.6g} rad, beyond the model's deflection "
                           f"limit {phi_limit:.4f} rad: angles must be in rad")
    return Log(str(path), *(cols[c] for c in COLUMNS))


def write_csv(path: Path | str, log: Log) -> None:
    """Write a log as CSV (full float precision), the format `read` takes."""
    data = np.column_stack([log.column(c) for c in COLUMNS])
    with Path(path).open("w", newline="") as fh:
        fh.write(",".join(COLUMNS) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.17g")
