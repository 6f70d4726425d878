"""The accuracy study of docs/identify.md: `vsa2gen identify` on simulated devices.

Each device differs from the nominal preset in every parameter (excite.random_device: issue 20's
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

# Targets of issue 20 (relative error bounds; D has none).
TARGETS = {"r_over_l": 0.01, "k1": 0.01, "k2": 0.01, "B": 0.03, "Dq": 0.03, "mgd": 0.03, "M": 0.10}


@dataclass(frozen=True)
class Study:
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


def run(study: Study, out: Path | None = None, progress: bool = False) -> dict:
    t0 = time.perf_counter()
    rows = []
    for i in range(study.devices):
        rows.append(one(study, i))
        if progress:
            print(f"\rdevice {i + 1}/{study.devices}", end="", flush=True)
    if progress:
        print()
    result = {"devices": study.devices, "seed": study.seed, "preset": study.preset,
              "summary": summarise(rows), "rows": rows, "wall_s": time.perf_counter() - t0}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
    return result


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
    """python -m vsa2gen.ident.accuracy [DEVICES] [OUT.json]: the study, its table on stdout."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else Study.devices
    out = Path(argv[1]) if len(argv) > 1 else None
    res = run(Study(devices=n), out, progress=sys.stderr.isatty())
    print(markdown(res), end="")
    print(f"wall {res['wall_s']:.0f} s", file=sys.stderr)
    return 0 if all(math.isfinite(v["rms_z"]) for v in res["summary"].values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
