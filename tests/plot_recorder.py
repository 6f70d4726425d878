"""Record every figure the scenarios draw (path, title, panels) while still drawing it, so a test
can check titles, file names and legends without reading PNGs."""
from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import pytest

from vsa2gen.sim import plots

DRAWERS = ("figure", "heatmap", "surface_and_side")


def record(mp: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """Patch the drawers of vsa2gen.sim.plots; returns the list the calls are appended to."""
    calls: list[dict[str, Any]] = []
    for name in DRAWERS:
        real = getattr(plots, name)

        def wrapper(*args: Any, _real=real, **kw: Any) -> Any:
            bound = inspect.signature(_real).bind(*args, **kw).arguments
            calls.append({"path": Path(bound["path"]), "title": bound["title"], "panels": bound.get("panels", [])})
            return _real(*args, **kw)
        mp.setattr(plots, name, wrapper)
    return calls


def labels(call: dict[str, Any]) -> set[str]:
    """The legend labels of a figure call's panels."""
    return {s.label for p in call["panels"] for s in p.series}
