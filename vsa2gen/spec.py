"""Specification of one scalar parameter: name, meaning, unit and valid range."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One scalar parameter: C field name, meaning, unit, valid range lower bound.

    lower=None means any finite value; strict=True means value > lower, else >= lower.
    """

    name: str
    doc: str
    unit: str
    lower: float | None = None
    strict: bool = True
    default: float = 0.0

    def range_text(self) -> str:
        if self.lower is None:
            return "any finite value"
        return f"{'>' if self.strict else '>='} {self.lower:g}"

    def check(self, value: float) -> None:
        """Raise ValueError naming the parameter and its valid range if value is invalid."""
        v = float(value)
        ok = math.isfinite(v)
        if ok and self.lower is not None:
            ok = v > self.lower if self.strict else v >= self.lower
        if not ok:
            raise ValueError(f"parameter {self.name}={value!r} is invalid: must be {self.range_text()}")
