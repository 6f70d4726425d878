"""PNG panels of the scenarios (matplotlib, Agg backend: no display needed).

A figure is a list of `Panel`s stacked vertically (or in a grid), each a list of `Series`;
scenarios build them from their traces, so this module knows nothing about VSAs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


MAX_POINTS = 20000  # per plotted series


@dataclass
class Series:
    """One plotted line: x, y arrays, legend label, matplotlib style and line width."""
    x: np.ndarray
    y: np.ndarray
    label: str = ""
    style: str = "-"
    width: float = 1.2


@dataclass
class Panel:
    """One axes: title, y label, its series, and optional reference lines, log scales, limits."""
    title: str
    ylabel: str
    series: list[Series]
    xlabel: str = "t [s]"
    hlines: list[tuple[float, str]] = field(default_factory=list)   # (y, label)
    vlines: list[tuple[float, str]] = field(default_factory=list)   # (x, label)
    logx: bool = False
    logy: bool = False
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None


def figure(path: Path, panels: Sequence[Panel], title: str, ncols: int = 1, shared_legend: bool = False) -> Path:
    """Write the panels to `path` (PNG, 110 dpi). shared_legend: one legend under the panels
    (for panels that plot the same cases) instead of one inside each, where it would cover data."""
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.4 * ncols, 2.6 * nrows + 0.6), squeeze=False)
    legend: dict[str, Any] = {}
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    for ax, p in zip(axes.ravel(), panels):
        for s in p.series:
            # Long runs (e.g. 20 kHz): every k-th sample keeps the picture and the file small.
            k = max(1, len(s.x) // MAX_POINTS)
            ax.plot(s.x[::k], s.y[::k], s.style, lw=s.width, label=s.label or None)
        for y, lab in p.hlines:
            ax.axhline(y, color="0.45", ls=":", lw=1, label=lab or None)
        colors = ("tab:red", "tab:purple", "tab:brown", "tab:olive")
        for i, (x, lab) in enumerate(p.vlines):
            ax.axvline(x, color=colors[i % len(colors)], ls="--", lw=0.9, label=lab or None)
        if p.logx:
            ax.set_xscale("log")
        if p.logy:
            ax.set_yscale("log")
        if p.xlim:
            ax.set_xlim(*p.xlim)
        if p.ylim:
            ax.set_ylim(*p.ylim)
        ax.set_title(p.title, fontsize=9)
        ax.set_xlabel(p.xlabel, fontsize=8)
        ax.set_ylabel(p.ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
        if shared_legend:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                legend.setdefault(label, handle)
        elif any(s.label for s in p.series) or p.hlines or p.vlines:
            ax.legend(fontsize=6.5, loc="best")
    fig.suptitle(title, fontsize=10)
    if legend:
        rows = math.ceil(len(legend) / min(len(legend), 4))
        fig.legend(list(legend.values()), list(legend), loc="lower center", ncol=min(len(legend), 4), fontsize=8,
                   frameon=False)
        fig.tight_layout(rect=(0, (0.19 * rows + 0.05) / fig.get_figheight(), 1, 1))  # legend rows ~0.19 in
    else:
        fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _power_of_ten(Z: np.ndarray) -> int:
    """The exponent that brings max |Z| into [1, 1000) (0 when it already is, or Z is all zero)."""
    top = float(np.max(np.abs(Z[np.isfinite(Z)]))) if np.any(np.isfinite(Z)) else 0.0
    if top == 0.0 or 1e-2 <= top < 1e4:
        return 0
    return 3 * int(math.floor(math.log10(top) / 3))


def surface_and_side(path: Path, X: np.ndarray, Y: np.ndarray, Z: np.ndarray, title: str, xlabel: str,
                     ylabel: str, zlabel: str, line: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Path:
    """Fig. 4 style: a 3D surface (left) and its side view along the first axis (right);
    `line` (x, y, z) is drawn on both (e.g. the singular line). Large or small Z are scaled by a
    power of ten named in the axis label (matplotlib's offset text would sit on the 3D z label)."""
    e = _power_of_ten(Z)
    scale = 10.0 ** -e
    if e:
        name, _, unit = zlabel.partition(" [")
        unit = unit[1:] if unit.startswith("1/") else " " + unit     # 1e6/(N mm s^6), 1e6 N mm
        zlabel = f"{name} [1e{e}{unit}" if unit.strip() else f"{zlabel} [1e{e}]"
    fig = plt.figure(figsize=(11.5, 4.8))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot_surface(X, Y, Z * scale, cmap="viridis", linewidth=0, antialiased=True, alpha=0.85)
    if line is not None:
        ax.plot(line[0], line[1], line[2] * scale, "r-", lw=2.5, label="singular line theta1 = theta2", zorder=10)
        ax.legend(fontsize=7, loc="upper left")
    ticks = np.linspace(float(X.min()), float(X.max()), 5)
    ax.set_xticks(ticks)
    ax.set_yticks(np.linspace(float(Y.min()), float(Y.max()), 5))
    ax.set_xlabel(xlabel, fontsize=8, labelpad=6)
    ax.set_ylabel(ylabel, fontsize=8, labelpad=6)
    ax.set_zlabel(zlabel, fontsize=8, labelpad=8)
    ax.tick_params(labelsize=6)
    ax2 = fig.add_subplot(1, 2, 2)
    for j in range(0, Z.shape[1], max(1, Z.shape[1] // 40)):
        ax2.plot(X[:, j], Z[:, j] * scale, color="tab:blue", lw=0.6, alpha=0.6)
    if line is not None:
        ax2.plot(line[0], line[2] * scale, "r-", lw=2, label=f"theta1 = theta2 ({zlabel.partition(' [')[0]} = 0)")
        ax2.legend(fontsize=7)
    ax2.set_xlabel(xlabel, fontsize=8)
    ax2.set_ylabel(zlabel, fontsize=8)
    ax2.set_title(f"side view: one curve per value of {ylabel.split(' =')[0]}", fontsize=9)
    ax2.grid(True, alpha=0.3)
    ax2.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def heatmap(path: Path, x: np.ndarray, y: np.ndarray, Z: np.ndarray, title: str, xlabel: str, ylabel: str,
            zlabel: str, marks: Sequence[tuple[float, float, str]] = (), ncols_extra: Sequence[Panel] = ()) -> Path:
    """Z[i, j] over log-spaced x[j], y[i] (NaN = no value, shown grey), with a zero contour,
    marked points (x, y, label), and optional extra line panels to the right."""
    n = 1 + len(ncols_extra)
    fig, axes = plt.subplots(1, n, figsize=(6.2 * n, 4.6), squeeze=False)
    ax = axes[0, 0]
    finite = Z[np.isfinite(Z)]
    lim = float(np.max(np.abs(finite))) if finite.size else 1.0
    cmap = matplotlib.colormaps["coolwarm"].with_extremes(bad="0.8")
    m = ax.pcolormesh(x, y, np.ma.masked_invalid(Z), cmap=cmap, shading="nearest",
                      norm=matplotlib.colors.SymLogNorm(linthresh=1.0, vmin=-lim, vmax=lim))
    if finite.size and np.nanmin(Z) < 0 < np.nanmax(Z):
        ax.contour(x, y, np.ma.masked_invalid(Z), levels=[0.0], colors="k", linewidths=1.2)
    for mx, my, lab in marks:
        ax.plot(mx, my, "k*", ms=9)
        ax.annotate(lab, (mx, my), textcoords="offset points", xytext=(5, 5), fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title("black line: max Re = 0; grey: no contact equilibrium", fontsize=9)
    fig.colorbar(m, ax=ax, label=zlabel)
    for axp, p in zip(axes.ravel()[1:], ncols_extra):
        for s in p.series:
            axp.plot(s.x, s.y, s.style, lw=s.width, label=s.label or None)
        for yv, lab in p.hlines:
            axp.axhline(yv, color="0.45", ls=":", lw=1, label=lab or None)
        if p.logx:
            axp.set_xscale("log")
        axp.set_title(p.title, fontsize=9)
        axp.set_xlabel(p.xlabel, fontsize=8)
        axp.set_ylabel(p.ylabel, fontsize=8)
        axp.grid(True, alpha=0.3)
        axp.legend(fontsize=6.5)
    fig.suptitle(title, fontsize=10)  # over both panels: a long title no longer runs off the first
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
