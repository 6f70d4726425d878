"""The accuracy study of docs/identify.md: `vsa2gen identify` on simulated devices.

Each device differs from the nominal preset in every parameter (excite.random_device: the calibration
acceptance ranges), records the default excitation plan (20 s at 1 kHz, 14-bit encoders, torque
noise 1 N mm) on the independent plant and is fitted from the preset. Per parameter: the largest
and the rms relative error, the rms z-score (error / reported stddev) and the coverage, the share
of devices whose true value lies within 3 reported standard deviations.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..params import Params, preset
from . import excite, fit

# Accuracy targets of the calibration (relative error bounds; D has none).
TARGETS = {"r_over_l": 0.01, "k1": 0.01, "k2": 0.01, "B": 0.03, "Dq": 0.03, "mgd": 0.03, "M": 0.10}


@dataclass(frozen=True)
class Study:
    """The study's settings: number of devices, seed, nominal preset, excitation plan."""

    devices: int = 200
    seed: int = 2026
    preset: str = "paper"
    spec: excite.PlanSpec = excite.PlanSpec()


def one(study: Study, index: int) -> dict:
    """Fit device `index` of the study; its true and fitted values and stddevs."""
    nominal = preset(study.preset)
    rng = np.random.default_rng(np.random.SeedSequence(study.seed, spawn_key=(index,)))
    device = excite.random_device(rng, nominal)
    log = excite.record(excite.plan(study.spec), device, seed=int(rng.integers(2**31)))
    res = fit.fit([log], nominal)
    return {"index": index, "true": device.as_dict(), "fit": res.params.as_dict(), "stddev": res.stddev}


def summarise(rows: list[dict]) -> dict:
    """Per parameter: max and rms |relative error|, rms z, coverage at 3 sigma (D: absolute error)."""
    out = {}
    for n in fit.NAMES:
        t = np.array([r["true"][n] for r in rows])
        e = np.array([r["fit"][n] for r in rows]) - t
        s = np.array([r["stddev"][n] for r in rows])
        rel = e / np.abs(t) if n != "D" else e
        z = e / s
        out[n] = {"max_error": float(np.max(np.abs(rel))), "rms_error": float(np.sqrt(np.mean(rel**2))),
                  "median_stddev": float(np.median(s / np.abs(t))) if n != "D" else float(np.median(s)),
                  "rms_z": float(np.sqrt(np.mean(z**2))), "coverage_3sigma": float(np.mean(np.abs(z) <= 3)),
                  "relative": n != "D", "target": TARGETS.get(n)}
    return out


def _one(args: tuple[Study, int]) -> dict:
    return one(*args)


def run(study: Study, out: Path | None = None, progress: bool = False, jobs: int = 1) -> dict:
    """The study on `jobs` processes; with `out`, the JSON is rewritten every 10 devices (a partial
    result survives an interrupted run)."""
    t0 = time.perf_counter()
    rows: list[dict] = []

    def result() -> dict:
        return {"devices": len(rows), "seed": study.seed, "preset": study.preset,
                "summary": summarise(rows), "rows": rows, "wall_s": time.perf_counter() - t0}

    def save() -> None:
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(result(), indent=1))

    work = [(study, i) for i in range(study.devices)]
    if jobs > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            it = pool.imap(_one, work)
            for row in it:
                rows.append(row)
                if len(rows) % 10 == 0:
                    save()
    else:
        for w in work:
            rows.append(_one(w))
            if len(rows) % 10 == 0:
                save()
            if progress:
                print(f"\rdevice {len(rows)}/{study.devices}", end="", flush=True)
    if progress:
        print()
    save()
    return result()


def markdown(result: dict) -> str:
    """The accuracy table of docs/identify.md."""
    lines = [f"{result['devices']} simulated devices (seed {result['seed']}), preset `{result['preset']}`:", "",
             "| parameter | target | max error | rms error | median stddev | rms z | within 3 stddev |",
             "|---|---|---|---|---|---|---|"]
    for n, s in result["summary"].items():
        fmt = (lambda v: f"{100 * v:.3g} %") if s["relative"] else (lambda v: f"{v:.3g}")  # noqa: E731
        tgt = f"{100 * s['target']:.0f} %" if s["target"] else "-"
        lines.append(f"| {n} | {tgt} | {fmt(s['max_error'])} | {fmt(s['rms_error'])} | {fmt(s['median_stddev'])} | "
                     f"{s['rms_z']:.2f} | {100 * s['coverage_3sigma']:.1f} % |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """python -m vsa2gen.ident.accuracy [DEVICES] [OUT.json] [JOBS]: the study, its table on stdout."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else Study.devices
    out = Path(argv[1]) if len(argv) > 1 else None
    jobs = int(argv[2]) if len(argv) > 2 else 1
    res = run(Study(devices=n), out, progress=sys.stderr.isatty(), jobs=jobs)
    print(markdown(res), end="")
    print(f"wall {res['wall_s']:.0f} s", file=sys.stderr)
    return 0 if all(math.isfinite(v["rms_z"]) for v in res["summary"].values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())


def free_motion(true: Params, model: Params, law: str, rate_hz: float) -> dict:
    """One law (`robust` or `paper`) with `model` driving the simulated device `true` (independent plant)
    on the design's paper reference from a matched start, free motion, reaction off: whether it
    faulted and when [s] (the first step in fault, else None), when it stopped [s], the fault's return
    code, max |q - q_d| [rad] and max |sigma - sigma_d| / sigma_d."""
    from ..sim.design import DESIGN
    from ..sim.loop import matched_state, simulate
    from ..sim.plant import Plant

    cfg = DESIGN.config(model, rate_hz, law=law, reaction_enabled=False)
    qd0, sd0 = _reference0(DESIGN)
    x0 = matched_state(true, qd0, sd0)
    tr = simulate(Plant(true), cfg, "f64", DESIGN.t_end, x0, DESIGN.h_max)
    ok = tr.mode != 2
    return {"fault": bool(not np.all(ok)) or tr.stopped is not None,
            "t_fault_s": None if np.all(ok) else float(tr.t[int(np.argmax(~ok))]), "fault_rc": int(tr.fault_rc),
            "t_end_s": float(tr.t[-1]),
            "max_q_error_rad": float(np.max(np.abs(tr.x[:, 2] - tr.qd))),
            "max_sigma_error_rel": float(np.max(np.abs(tr.sigma - tr.sigma_d) / tr.sigma_d))}


def figs_15_17_device(nominal: Params) -> Params:
    """The device of the paper's Figs. 15-17: `nominal` with springs +5 % / -5 %."""
    from ..sim.scenarios.perturbed import PERTURB_K_SCALE

    return nominal.replace(k1=nominal.k1 * PERTURB_K_SCALE[0], k2=nominal.k2 * PERTURB_K_SCALE[1])


def closed_loop(devices: int = 3, seed: int = 2026, rate_hz: float = 10_000.0) -> dict:
    """The control laws with identified parameters on the devices they were identified on:
    the robust law on `devices` random devices (free motion on the paper's reference: max |q - q_d| and
    max |sigma - sigma_d| / sigma_d, against the same with the preset's model), and the paper's law
    at rate_hz on the device of Figs. 15-17 (the preset with springs +5 % / -5 %) that its preset model,
    the figures' 30 % inertia error included, drives singular."""
    from ..sim.scenarios.perturbed import PERTURB_INERTIA

    nominal = preset("paper")
    out: dict = {"robust": []}
    for i in range(devices):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(10_000 + i,)))
        dev = excite.random_device(rng, nominal)
        ident = fit.fit([excite.record(excite.plan(), dev, seed=i)], nominal).params
        out["robust"].append({"identified": free_motion(dev, ident, "robust", 1000.0),
                              "preset": free_motion(dev, nominal, "robust", 1000.0)})
    fig = figs_15_17_device(nominal)
    ident = fit.fit([excite.record(excite.plan(), fig, seed=99)], nominal).params
    model = nominal.replace(M=nominal.M * PERTURB_INERTIA, B=nominal.B * PERTURB_INERTIA)
    out["paper_figs_15_17"] = {"identified": free_motion(fig, ident, "paper", rate_hz),
                               "preset_with_inertia_error": free_motion(fig, model, "paper", rate_hz)}
    return out


def _reference0(design) -> tuple[np.ndarray, np.ndarray]:
    from .. import compiled

    return compiled.load("f64").reference(design.ref, 0.0)
