"""The campaign section of results/report.md, from the campaign-LAW.json files present in the folder.

`simulate all` writes it into the report it builds; `vsa2gen campaign` refreshes it in an existing
report.md (between BEGIN and END), so the report shows the campaigns whichever ran last.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..sim.markdown import table
from .evaluate import LAWS

BEGIN, END = "<!-- vsa2gen:campaign-begin -->", "<!-- vsa2gen:campaign-end -->"


def results(out_dir: Path) -> list[dict]:
    """The campaign JSONs of out_dir, in LAWS order."""
    return [json.loads(p.read_text()) for law in LAWS if (p := out_dir / f"campaign-{law}.json").is_file()]


def section(out_dir: Path) -> list[str]:
    """Markdown lines of the campaign section ([] when no campaign JSON is there)."""
    found = results(out_dir)
    if not found:
        return []
    crit = list(found[0]["criterion_fractions"])
    rows = [(r["law"], r["draws"], r["seed"], r["rate_hz"], r["precision"], r["pass_fraction"],
             *(r["criterion_fractions"][c] for c in crit), len(r["failures"]),
             ", ".join(d["factor"] for d in r["influence"][:3]), format(r["wall_s"], ".0f"), r["workers"])
            for r in found]
    r0 = found[0]
    lines = [BEGIN, "", "## Robustness campaigns (`vsa2gen campaign`, `make campaign`)", "",
             f"Each draw is the `perturbed` setup (obstacle, {r0['setup']['t_end_s']:g} s, reaction off, r low-passed "
             f"at {r0['setup']['r_filter_hz']:g} Hz) with a random plant around the `{r0['nominal']['preset']}` preset "
             "(B, M, Dq, D x U(0.7, 1.3), each spring side x U(0.9, 1.1), mgd x U(0.8, 1.2); D = 0 there, so its factor "
             "changes nothing); the controller keeps the nominal model. A draw passes with no fault, in contact and at "
             "rest at 5 s, and |r - tau_K| <= 5 % of |tau_K|. Data: "
             + ", ".join(f"[campaign-{r['law']}.json](campaign-{r['law']}.json)" for r in found) + "; see docs/campaign.md.",
             ""]
    lines += table(["law", "draws", "seed", "rate [Hz]", "precision", "pass fraction", *crit, "failures",
                    "most influential", "wall [s]", "workers"], rows)
    lines += [""] + [f"![](campaign-{r['law']}.png)" for r in found] + ["", END]
    return lines


def update(out_dir: Path) -> Path | None:
    """Refresh the campaign section of out_dir/report.md if that report exists; its path, else None."""
    path = out_dir / "report.md"
    if not path.is_file():
        return None
    text = path.read_text()
    new = "\n".join(section(out_dir))
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + new + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + new + "\n"
    path.write_text(text)
    return path
