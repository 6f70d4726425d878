"""Verdicts of the report's claims: measured numbers against stated tolerances.

A claim's verdict is decided by checks, each a measured number against a limit stated where
the scenario defines it (a module constant next to the paper's sentence), and it carries those
numbers: "reproduced: bounce-back = 8.3 deg, paper 8 +- 2" or "NOT reproduced: max |r - tau_K| /
peak tau_K = 0.674 > 0.2". A check whose number the run did not produce (it stopped) makes
the verdict "NOT reproduced: ... not measured". Nothing here looks at a simulation: the tests
feed synthetic numbers (tests/test_verdicts.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Check:
    """One number against its tolerance.

    what: the quantity, with its unit ("bounce-back [deg]"). measured: the number (None: not
    measured). limit: the largest |measured - target| when target is given, else the largest
    measured value (at_least=True: the smallest). yes_no: a condition (Check.condition)."""

    what: str
    measured: float | None
    limit: float
    target: float | None = None
    at_least: bool = False
    yes_no: bool = False

    @staticmethod
    def condition(what: str, ok: bool | None) -> "Check":
        """A yes/no condition ("no false alarm"): passes when ok is True (None: not measured)."""
        return Check(what, None if ok is None else float(bool(ok)), 1.0, at_least=True, yes_no=True)

    def passed(self) -> bool:
        """Inside the tolerance; a number not measured (None, NaN, inf) never passes."""
        m = self.measured
        if m is None or not math.isfinite(m):
            return False
        if self.target is not None:
            return abs(m - self.target) <= self.limit
        return m >= self.limit if self.at_least else m <= self.limit

    def text(self) -> str:
        """The check with its numbers: "what = 3.1, outside 8 +- 2", "what = 0.67 > 0.2"."""
        m = self.measured
        if m is None or not math.isfinite(m):
            return f"{self.what} not measured"
        if self.yes_no:
            return f"{self.what}: {'yes' if m else 'no'}"
        ok = self.passed()
        if self.target is not None:
            return f"{self.what} = {m:.3g}, {'within' if ok else 'outside'} {self.target:g} +- {self.limit:g}"
        rel = (">=" if ok else "<") if self.at_least else ("<=" if ok else ">")
        return f"{self.what} = {m:.3g} {rel} {self.limit:g}"


def judge(*checks: Check, note: str = "") -> str:
    """'reproduced: ...' when every check passes, else 'NOT reproduced: ...' listing the failed
    checks first; `note` (why it may fail: data the paper does not print) follows a failure."""
    if not checks:
        raise ValueError("judge needs at least one check")
    failed = [c for c in checks if not c.passed()]
    if not failed:
        return "reproduced: " + "; ".join(c.text() for c in checks)
    rest = [c for c in checks if c.passed()]
    return ("NOT reproduced: " + "; ".join(c.text() for c in failed + rest)
            + (f" ({note})" if note else ""))
