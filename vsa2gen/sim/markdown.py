"""Markdown pieces of results/report.md: number formatting, table cells, tables."""
from __future__ import annotations

import math
from typing import Any, Sequence


def fmt(v: Any, spec: str = ".4g") -> str:
    """A value for the report: n/a for None, yes/no for bools, `spec` for finite floats."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return format(v, spec) if math.isfinite(v) else str(v)
    return str(v)


def cell(s: str) -> str:
    """s safe inside one table cell."""
    return s.replace("|", "\\|").replace("\n", " ")


def table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    """A markdown table, one line per row, each value through fmt."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(fmt(v)) for v in r) + " |" for r in rows]
    return out
