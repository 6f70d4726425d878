"""The campaign's PNG: pass fractions per criterion, and pass/fail over the most influential factors."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

BINS = 10
PASS, FAIL = "tab:green", "tab:red"


def figure(path: Path, res: dict) -> Path:
    """Write the PNG of a campaign JSON `res` (summary.summarise) to `path`."""
    s = res["samples"]
    ok = np.array(s["passed"], bool)
    ranked = [d["factor"] for d in res["influence"]]
    fac = res["factors"]
    # A fixed plant (the commanded campaign's nominal or perturbed one) has no factors to show: the
    # criteria and the severity of the draws instead.
    fig, axes = plt.subplots(2, 3, figsize=(15, 8)) if ranked else plt.subplots(1, 2, figsize=(11, 4), squeeze=False)
    ax = axes[0, 0]
    names = ["all (pass)", *res["criterion_fractions"]]
    vals = [res["pass_fraction"], *res["criterion_fractions"].values()]
    ax.barh(names[::-1], vals[::-1], color=[PASS if v >= 0.99 else FAIL for v in vals[::-1]])
    for y, v in enumerate(vals[::-1]):
        ax.text(min(v, 0.8) + 0.01, y, f"{v:.3f}", va="center", fontsize=8)
    ax.set_xlim(0, 1)
    ax.axvline(0.99, color="0.4", ls=":", lw=1)
    ax.set_title(f"fraction of {res['draws']} draws meeting each criterion", fontsize=9)
    ax.tick_params(labelsize=7)
    if not ranked:
        ax = axes[0, 1]
        sev = np.array(s["severity"])
        ax.hist([sev[ok], sev[~ok]], bins=20, stacked=True, color=[PASS, FAIL], label=["pass", "fail"])
        ax.set_xlabel("severity (max |r_filtered| / r_coll; 10 for a fault)", fontsize=8)
        ax.set_title("draws per severity", fontsize=9)
        ax.legend(fontsize=7)
        return _save(fig, path, res, f"{res['draws']} draws on the {res.get('plant', 'fixed')} plant")
    a, b = ranked[0], ranked[1]
    ax = axes[0, 1]
    x, y = np.array(s[a]), np.array(s[b])
    ax.scatter(x[ok], y[ok], s=8, c=PASS, label=f"pass ({ok.sum()})")
    ax.scatter(x[~ok], y[~ok], s=14, c=FAIL, marker="x", label=f"fail ({(~ok).sum()})")
    ax.set_xlabel(f"{a} factor ({fac[a]['meaning']})"[:70], fontsize=8)
    ax.set_ylabel(f"{b} factor"[:70], fontsize=8)
    ax.set_title("pass/fail over the two most influential factors", fontsize=9)
    ax.legend(fontsize=7)
    for ax, name in zip((axes[0, 2], *axes[1]), ranked[:4]):
        v = np.array(s[name])
        edges = np.linspace(fac[name]["low"], fac[name]["high"], BINS + 1)
        ax.hist([v[ok], v[~ok]], bins=edges, stacked=True, color=[PASS, FAIL], label=["pass", "fail"])
        rho = next(d["spearman_vs_severity"] for d in res["influence"] if d["factor"] == name)
        ax.set_title(f"{name}: draws per bin (Spearman vs severity {'n/a' if rho is None else format(rho, '+.2f')})",
                     fontsize=9)
        ax.set_xlabel(f"{name} factor ({fac[name]['meaning']})"[:80], fontsize=8)
        ax.legend(fontsize=7)
    return _save(fig, path, res, f"{res['draws']} random plants around the {res['nominal']['preset']} preset")


def _save(fig: plt.Figure, path: Path, res: dict, what: str) -> Path:
    for ax in fig.axes:
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"campaign: law {res['law']}, {what}, seed {res['seed']}, {res['rate_hz']:g} Hz, {res['precision']}: "
                 f"pass fraction {res['pass_fraction']:.3f}", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
