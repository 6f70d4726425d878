"""The `arm-collision` campaign (`vsa2gen campaign --scenario arm-collision`): the arm-collision scenario
(vsa2gen.arm.collision) of one arm over random obstacle placements, on Dask like the other campaigns.

Draw I of seed S (numpy default_rng(SeedSequence(S, spawn_key=(I,))), campaign.draws.rng): a link
uniformly among those with a length (a or d), the fraction s ~ U(0.3, 1) along it, the touch time
t_touch ~ U(0.2, 0.8) of the move, the radius ~ U(0.5, 1.5) x the scenario's default. A placement whose
point moves slower than MIN_SPEED at t_touch, or whose sphere touches the arm at the start pose, is
redrawn from the same generator (up to 100 times), so every draw is a pure function of (S, I).

A draw passes by collision.passed: detected, not before the first contact, within 10 ms of it; no fault;
at the end out of contact and at rest.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from .draws import rng

MIN_SPEED = 0.05      # [length/s] the touching point's least speed at t_touch (a graze is no collision)
CRITERIA = ("detected_within_10ms", "no_false_alarm", "no_fault", "out_of_contact_at_end", "at_rest_at_end")
ENGINES = ("mujoco", "builtin")


@dataclass(frozen=True)
class ArmSpec:
    """What an arm-collision campaign runs: the arm (`arm_file` TOML, or `urdf_file` with an optional
    `vsa_file`; default arms/arm2.toml), the engine, the law, the control rate [Hz], the seed."""

    law: str = "robust"
    engine: str = "mujoco"
    arm_file: str | None = None
    urdf_file: str | None = None
    vsa_file: str | None = None
    rate_hz: float = 1000.0
    seed: int = 0
    scenario: str = "arm-collision"   # evaluate's dispatch key

    def __post_init__(self) -> None:
        from ..arm import collision

        if self.law not in collision.LAWS:
            raise ValueError(f"law {self.law!r} is invalid: must be one of {', '.join(collision.LAWS)}")
        if self.engine not in ENGINES:
            raise ValueError(f"engine {self.engine!r} is invalid: must be one of {', '.join(ENGINES)}")
        if not (math.isfinite(self.rate_hz) and 100.0 <= self.rate_hz <= 1e5):
            raise ValueError(f"rate {self.rate_hz!r} Hz is invalid: must be in [100, 1e5] Hz")
        rng(self.seed, 0)  # ValueError naming a bad seed
        self.arm()  # the description's own errors, named

    def arm(self) -> Any:
        """The Arm of the spec (collision.load_arm, read once per process)."""
        return _arm(self.arm_file, self.urdf_file, self.vsa_file)

    def config(self) -> Any:
        """The scenario's default configuration of the arm at the spec's rate (no placement)."""
        from ..arm import collision

        return replace(collision.default_config(self.arm(), None), rate_hz=self.rate_hz)


@functools.lru_cache(maxsize=8)
def _arm(arm_file: str | None, urdf_file: str | None, vsa_file: str | None) -> Any:
    from ..arm import collision

    return collision.load_arm(*(None if v is None else Path(v) for v in (arm_file, urdf_file, vsa_file)))


def placement(spec: ArmSpec, index: int) -> Any:
    """The obstacle placement of draw `index` (module doc)."""
    from ..arm import collision

    arm, cfg = spec.arm(), spec.config()
    default = collision.default_config(arm).placement
    links = [j for j, l in enumerate(arm.links) if l.a != 0.0 or l.d != 0.0]
    g = rng(spec.seed, index)
    for _ in range(100):
        pm = collision.Placement(link=int(links[int(g.integers(len(links)))]), s=float(g.uniform(0.3, 1.0)),
                                 t_touch=cfg.t_move + cfg.move_time * float(g.uniform(0.2, 0.8)),
                                 radius=default.radius * float(g.uniform(0.5, 1.5)))
        c = replace(cfg, placement=pm)
        try:
            collision.place(arm, c)
        except ValueError:
            continue
        if collision.point_speed(arm, c) >= MIN_SPEED:
            return pm
    raise RuntimeError(f"draw {index} of seed {spec.seed}: no valid placement in 100 tries")


def criteria(res: dict) -> dict[str, bool]:
    """The pass criteria (module doc) of one result of collision.simulate."""
    d = res["detect_delay_s"]
    return {"detected_within_10ms": d is not None and 0.0 <= d <= 0.010,
            "no_false_alarm": not res["false_alarm"],
            "no_fault": res["fault_rc"] == 0,
            "out_of_contact_at_end": not res["in_contact_at_end"],
            "at_rest_at_end": bool(res["at_rest"])}


def evaluate(spec: ArmSpec, index: int) -> dict:
    """Draw `index`, run and judged: its record (plain Python values: it travels back from the workers)."""
    from ..arm import collision

    pm = placement(spec, index)
    res = collision.simulate(spec.arm(), replace(spec.config(), placement=pm), spec.engine, spec.law)
    res.pop("_trace")
    ok = criteria(res)
    reasons = [name for name, v in ok.items() if not v]
    m = {k: res[k] for k in ("fault_rc", "fault_where", "detect_delay_s", "t_contact_s", "t_detect_s",
                             "max_tracking_error_rad", "max_abs_dq_last_0_1_s", "clearance_at_end",
                             "realtime_factor", "sigma_final")}
    return {"index": index, "passed": all(ok.values()) and bool(res["pass"]), "criteria": ok,
            "reason": ", ".join(reasons) + (f" ({res['fault_where']})" if res["fault_where"] and not ok["no_fault"]
                                           else ""),
            "placement": {"link": pm.link, "s": pm.s, "t_touch": pm.t_touch, "radius": pm.radius,
                          "centre": res["obstacle"]["centre"]},
            "metrics": collision._jsonable(m)}


def summarise(spec: ArmSpec, outcome: Any) -> dict:
    """The campaign JSON: pass fraction, per-criterion fractions, failures, the detection delays and
    realtime factors (median, worst), every draw's placement and verdict."""
    recs = outcome.records
    n = len(recs)
    fails = [r for r in recs if not r["passed"]]
    delays = [r["metrics"]["detect_delay_s"] for r in recs if r["metrics"]["detect_delay_s"] is not None]
    rtf = [r["metrics"]["realtime_factor"] for r in recs]
    track = [r["metrics"]["max_tracking_error_rad"] for r in recs if r["metrics"]["max_tracking_error_rad"] is not None]
    arm = spec.arm()
    return {
        "scenario": "arm-collision", "arm": arm.name, "joints": arm.n, "engine": spec.engine, "law": spec.law,
        "draws": n, "seed": spec.seed, "rate_hz": spec.rate_hz,
        "arm_source": {"arm": spec.arm_file, "urdf": spec.urdf_file, "vsa": spec.vsa_file},
        "pass_fraction": (n - len(fails)) / n, "passed": n - len(fails),
        "criterion_fractions": {c: sum(r["criteria"][c] for r in recs) / n for c in CRITERIA},
        "detect_delay_s": {"median": float(np.median(delays)) if delays else None,
                           "max": max(delays) if delays else None},
        "max_tracking_error_rad": max(track) if track else None,
        "realtime_factor": {"median": float(np.median(rtf)), "min": min(rtf)},
        "failures": [{k: r[k] for k in ("index", "reason", "placement", "criteria", "metrics")} for r in fails],
        "samples": [{"index": r["index"], "passed": r["passed"], **r["placement"]} for r in recs],
        "seeding": "draw I of seed S: numpy default_rng(SeedSequence(S, spawn_key=(I,))), then link, s, t_touch, "
                   "radius (campaign.arm_collision.placement)",
        "rerun": f"vsa2gen campaign --scenario arm-collision --law {spec.law} --engine {spec.engine} "
                 + (f"--arm {spec.arm_file} " if spec.arm_file else "")
                 + (f"--urdf {spec.urdf_file} " if spec.urdf_file else "")
                 + (f"--vsa {spec.vsa_file} " if spec.vsa_file else "") + f"--seed {spec.seed} --index I",
        "version": __version__, "wall_s": outcome.wall_s, "workers": outcome.workers,
    }


def figure(path: Path, res: dict) -> Path:
    """Obstacle centres (pass green, fail red) in the first two base coordinates, and the detection delays."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = res["samples"]
    ok = np.array([d["passed"] for d in s], bool)
    c = np.array([d["centre"] for d in s])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ax[0].scatter(c[ok, 0], c[ok, 1], s=10, c="tab:green", label=f"pass ({ok.sum()})")
    ax[0].scatter(c[~ok, 0], c[~ok, 1], s=18, c="tab:red", marker="x", label=f"fail ({(~ok).sum()})")
    ax[0].set_xlabel("obstacle centre x [length]")
    ax[0].set_ylabel("y")
    ax[0].set_aspect("equal", adjustable="datalim")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.suptitle(f"campaign arm-collision: {res['arm']} ({res['joints']} joints), law {res['law']}, engine "
                 f"{res['engine']}, {res['draws']} placements, seed {res['seed']}: pass fraction "
                 f"{res['pass_fraction']:.3f}", fontsize=10)
    d = res["detect_delay_s"]
    ax[1].bar(list(res["criterion_fractions"]), list(res["criterion_fractions"].values()), color="tab:blue")
    ax[1].axhline(0.99, color="0.4", ls=":")
    ax[1].set_ylim(0, 1.05)
    ax[1].tick_params(axis="x", labelsize=7, rotation=20)
    ax[1].set_title(f"fraction meeting each criterion; detection delay median {d['median']} s, max {d['max']} s",
                    fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
