"""arm2-collision (Sect. VI): the 2-link arm of arms/arm2.toml meets a post (vsa2gen.arm.scenario)."""
from __future__ import annotations

from ..markdown import table
from ..options import Options

NAME = "arm2-collision"
TITLE = "Sect. VI: 2-link arm collision (N-dof)"
ORDER = 90
OPTIONS = ("rate_hz", "precision")
METRICS = ()  # the arm's own contract: docs/arm.md

def run(ctx: Options) -> dict:
    """Run arm2-collision (vsa2gen.arm.scenario.run) at ctx's rate and precision; returns its JSON dict."""
    try:
        from ...arm import scenario as arm_scenario
    except ImportError as e:  # the N-dof area is optional for the 1-dof scenarios
        raise FileNotFoundError(f"arm2-collision needs vsa2gen.arm.scenario, which is not importable: {e}") from e
    return arm_scenario.run(ctx.out_dir, ctx.rate_hz, ctx.precision)


def details(res: dict) -> list[str]:
    """The report's text beyond the claims table."""
    m = res["metrics"]
    out: list[str] = []
    out += [""] + table(["metric", "value"], [(k, v) for k, v in m.items() if not isinstance(v, (dict, list))])
    return out
