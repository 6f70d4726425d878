"""The random plants of a campaign, each a pure function of (seed, index).

Draw I of seed S takes its numbers from numpy's `default_rng(SeedSequence(S, spawn_key=(I,)))`,
which is the I-th child of `SeedSequence(S).spawn(...)`: every draw has its own independent
stream, so a draw does not depend on which other draws run, in which batch, on which worker.
The factors are drawn in the order of FACTORS, one uniform each.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import PAPER, Params
from ..sim.plant import Obstacle, Plant


@dataclass(frozen=True)
class Factor:
    """One multiplicative perturbation of the plant: value = nominal x U(low, high)."""

    name: str
    low: float
    high: float
    meaning: str


FACTORS: tuple[Factor, ...] = (
    Factor("B", 0.7, 1.3, "motor inertia (both motors)"),
    Factor("M", 0.7, 1.3, "link inertia"),
    Factor("Dq", 0.7, 1.3, "link viscous friction"),
    Factor("D", 0.7, 1.3, "motor viscous friction (0 in the paper preset: this factor changes nothing there)"),
    Factor("k1", 0.9, 1.1, "spring stiffness of side 1 (the plant's k1)"),
    Factor("k2", 0.9, 1.1, "spring stiffness of side 2 (the plant's k2)"),
    Factor("mgd", 0.8, 1.2, "gravity torque amplitude m g d"),
)
FACTOR_NAMES = tuple(f.name for f in FACTORS)
NOMINAL_PRESET = "paper"
NOMINAL: Params = PAPER


def _check_int(name: str, v: object) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < 0:
        raise ValueError(f"{name} {v!r} is invalid: must be an integer >= 0")
    return int(v)


@dataclass(frozen=True)
class Draw:
    """Draw `index` of campaign `seed`: the factor of each plant parameter (FACTORS order)."""

    seed: int
    index: int
    factors: tuple[float, ...]

    def factor(self, name: str) -> float:
        """The factor of one parameter (a FACTORS name)."""
        return self.factors[FACTOR_NAMES.index(name)]

    def as_dict(self) -> dict[str, float]:
        """Every factor by name, in FACTORS order."""
        return dict(zip(FACTOR_NAMES, self.factors))

    def params(self, nominal: Params = NOMINAL) -> Params:
        """The plant's model parameters: nominal x factors, the spring factors on k1 and k2."""
        f = self.as_dict()
        return nominal.replace(k1=nominal.k1 * f["k1"], k2=nominal.k2 * f["k2"], B=nominal.B * f["B"],
                               M=nominal.M * f["M"], Dq=nominal.Dq * f["Dq"], D=nominal.D * f["D"],
                               mgd=nominal.mgd * f["mgd"])

    def plant(self, obstacle: Obstacle, nominal: Params = NOMINAL) -> Plant:
        """The simulated arm of this draw against `obstacle`."""
        return Plant(self.params(nominal), obstacle=obstacle)

    def parameters(self, nominal: Params = NOMINAL) -> dict[str, object]:
        """The plant's values (preset units) and factors, for the JSON."""
        p = self.params(nominal)
        return {"k1": p.k1, "k2": p.k2, "B": p.B, "M": p.M, "Dq": p.Dq, "D": p.D, "mgd": p.mgd,
                "factors": self.as_dict()}


def rng(seed: int, index: int) -> np.random.Generator:
    """The generator of draw `index` of campaign `seed` (module docstring)."""
    return np.random.default_rng(np.random.SeedSequence(_check_int("seed", seed), spawn_key=(_check_int("index", index),)))


def draw(seed: int, index: int) -> Draw:
    """Draw `index` (>= 0) of campaign `seed` (>= 0); ValueError naming a bad argument."""
    g = rng(seed, index)
    vals = tuple(float(g.uniform(f.low, f.high)) for f in FACTORS)
    return Draw(int(seed), int(index), vals)


def factors_json() -> dict[str, dict[str, object]]:
    """The distribution of each factor, for the JSON."""
    nom = NOMINAL.as_dict()
    return {f.name: {"low": f.low, "high": f.high, "meaning": f.meaning,
                     "nominal": nom[f.name]} for f in FACTORS}
