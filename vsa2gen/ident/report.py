"""`vsa2gen identify --report DIR`: a short markdown report with three plots of the fit."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .fit import EQUATIONS, NAMES, Fit


def write(out: Path, res: Fit, sources: list[str], params_file: Path) -> Path:
    """Write out/identify.md and its plots springs.png, link.png, residuals.png; returns the markdown's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    prob = res.detail["problem"]
    rho, k1, k2, B, D, M, Dq, mgd = res.theta
    springs = prob.springs(rho)
    ks = (k1, k2)
    # 1. Spring torques per side over the deflection: what the motor equation leaves for the spring,
    # (h * tau - B h'' * theta - D h' * theta) / 2, against k_i h * f(phi_i).
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for i, ax in enumerate(axes):
        for r, sides in zip(prob.rows, springs):
            phi = prob.km.apply(r.phi[i], "h", prob.stride)
            meas = 0.5 * (r.U[i] - B * r.A[i] - D * r.V[i])
            ax.plot(phi, meas, ".", ms=1, alpha=0.3, color="tab:blue")
            order = np.argsort(phi)
            ax.plot(phi[order], ks[i] * sides[i][0][order], "-", color="tab:red", lw=1)
        ax.set_xlabel(f"phi{i + 1} = theta{i + 1} - q [rad] (filtered)")
        ax.set_title(f"side {i + 1}: measured (dots) and fitted T{i + 1} (line)")
    axes[0].set_ylabel("spring torque T [torque]")
    fig.tight_layout()
    fig.savefig(out / "springs.png", dpi=110)
    plt.close(fig)
    # 2. Link dynamics: the springs' torque on the link against M ddq + Dq dq + mgd sin q (filtered).
    r, sides = prob.rows[0], springs[0]
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(r.tc, 2 * (k1 * sides[0][2] + k2 * sides[1][2]), lw=0.8, label="2 (T1 + T2), fitted springs")
    ax.plot(r.tc, M * r.AQ + Dq * r.VQ + mgd * r.G, lw=0.8, ls="--", label="M ddq + Dq dq + mgd sin q")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("torque")
    ax.set_title(f"link equation, first log ({Path(prob.logs[0].name).name})")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "link.png", dpi=110)
    plt.close(fig)
    # 3. Residual histograms.
    res_eq = prob.equations(res.theta)
    fig, axes = plt.subplots(1, 3, figsize=(10, 3))
    for ax, name, e in zip(axes, EQUATIONS, res_eq):
        ax.hist(e, bins=60, color="tab:gray")
        ax.set_title(f"{name}: rms {np.sqrt(np.mean(e * e)):.3g}")
        ax.set_xlabel("residual [torque]")
    fig.tight_layout()
    fig.savefig(out / "residuals.png", dpi=110)
    plt.close(fig)
    sd = res.stddev
    rows = "\n".join(f"| {n} | {getattr(res.params, n):.6g} | {sd[n]:.3g} |"
                     + (f" {100 * sd[n] / abs(getattr(res.params, n)):.3g} % |" if getattr(res.params, n) else " - |")
                     for n in NAMES)
    text = (f"# Identification report\n\nLogs: {', '.join(f'`{s}`' for s in sources)}. Parameters: `{params_file}`.\n\n"
            "| parameter | value | stddev | relative |\n|---|---|---|---|\n" + rows + "\n\n"
            f"Residual rms [torque]: " + ", ".join(f"{e} {res.residual_rms[e]:.3g}" for e in EQUATIONS)
            + f"; {res.rows} filtered samples per equation, {res.blocks} covariance blocks.\n\n"
            "![spring torques per side](springs.png)\n\n![link dynamics](link.png)\n\n![residuals](residuals.png)\n")
    path = out / "identify.md"
    path.write_text(text)
    return path
