"""The online-offline study of docs/identify.md: the robust law's spring estimate (online.py) against
`vsa2gen identify` on the same logs of simulated devices.

Cases (each device drawn from its own seed; 14-bit encoders, the default plan of 20 s unless said):

- `springs`: devices whose springs differ from the preset (k1, k2 x U(0.9, 1.1) independently), the
  rest the preset's; the runtime's model is the preset.
- `identified`: devices that differ in every parameter (excite.random_device); the runtime's model is
  the offline fit of the same log (the runtime configured with identify's file): kf should stay at 1.
- `preset`: the same devices and logs with the preset as the runtime's model: the estimate reads the
  motor equation with the model's B, D and r_over_l, which are wrong here.
- `closed-loop`: springs as in `springs`; the robust law drives the device on the paper's reference
  (5 s) and its own telemetry is the online estimate; identify refuses that log (no stiffness
  change), so the offline side is the fit of the same device's plan log.

Per case: the agreement z of the mean and of the last reading, and, since the devices are simulated,
how the readings' stated standard deviations cover the true springs along the run.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..params import Params, preset
from . import excite, fit, online
from .logs import Log

CASES = ("springs", "identified", "preset", "closed-loop")


def springs_device(rng: np.random.Generator, nominal: Params) -> Params:
    """`nominal` with k1, k2 scaled by U(0.9, 1.1) each."""
    return nominal.replace(k1=nominal.k1 * float(rng.uniform(0.9, 1.1)), k2=nominal.k2 * float(rng.uniform(0.9, 1.1)))


def _truth(kfs: list[np.ndarray], device: Params, model: Params, on: online.Online, skip: int) -> dict:
    """Settled readings against the device's true springs: rms z and the share within 3 stddevs."""
    true = np.array([device.k1, device.k2])
    kf = np.vstack([kf[skip:] for kf in kfs]) * np.array([model.k1, model.k2])
    z = (kf - true) / on.reading_sd
    return {"reading_rms_z": np.sqrt(np.mean(z ** 2, axis=0)).tolist(),
            "reading_within_3sd": np.mean(np.abs(z) <= 3, axis=0).tolist(),
            "mean_true_z": ((on.mean - true) / on.mean_sd).tolist(), "final_true_z": ((on.final - true) / on.final_sd).tolist()}


def _row(case: str, device: Params, offline: fit.Fit, logs: list[Log], kfs: list[np.ndarray], model: Params,
         options: online.OnlineOptions) -> dict:
    on = online.summarise(logs, kfs, model, options)
    row = {"case": case, "true": [device.k1, device.k2], "offline": [offline.params.k1, offline.params.k2],
           "offline_sd": [offline.stddev["k1"], offline.stddev["k2"]], "mean": on.mean.tolist(),
           "mean_sd": on.mean_sd.tolist(), "final": on.final.tolist(), "final_sd": on.final_sd.tolist(),
           "torque_sd": on.torque_sd.tolist(), "at_bound": on.at_bound}
    off, off_sd = np.array(row["offline"]), np.array(row["offline_sd"])
    row["z_mean"] = ((on.mean - off) / np.hypot(on.mean_sd, off_sd)).tolist()
    row["z_final"] = ((on.final - off) / np.hypot(on.final_sd, off_sd)).tolist()
    row.update(_truth(kfs, device, model, on, round(options.settle / logs[0].dt)))
    return row


def one(case: str, index: int, seed: int = 2026, nominal_name: str = "paper") -> list[dict]:
    """Device `index` of `case` (`identified` also returns the `preset` row of the same log)."""
    nominal = preset(nominal_name)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(CASES.index(case), index)))
    opts = online.OnlineOptions()
    if case in ("springs", "closed-loop"):
        device = springs_device(rng, nominal)
    else:
        device = excite.random_device(rng, nominal)
    log = excite.record(excite.plan(), device, seed=int(rng.integers(2**31)))
    off = fit.fit([log], nominal)
    if case == "closed-loop":
        cl, kf = online.closed_loop(device, nominal)
        return [_row(case, device, off, [cl], [kf], nominal, online.OnlineOptions(settle=1.0))]
    if case == "springs":
        return [_row(case, device, off, [log], [online.replay(log, nominal, opts)], nominal, opts)]
    return [_row(c, device, off, [log], [online.replay(log, m, opts)], m, opts)
            for c, m in (("identified", off.params), ("preset", nominal))]


def summary(rows: list[dict]) -> dict:
    """Per case: devices, largest |mean - offline| / offline, rms and largest |z| of the mean and of the
    last reading, the share of |z| <= 3, and the readings' coverage of the true springs."""
    out = {}
    for case in CASES:
        rs = [r for r in rows if r["case"] == case]
        if not rs:
            continue
        zm, zf = np.array([r["z_mean"] for r in rs]).ravel(), np.array([r["z_final"] for r in rs]).ravel()
        rel = np.abs(np.array([r["mean"] for r in rs]) - np.array([r["offline"] for r in rs])) / np.array(
            [r["offline"] for r in rs])
        relf = np.abs(np.array([r["final"] for r in rs]) - np.array([r["offline"] for r in rs])) / np.array(
            [r["offline"] for r in rs])
        out[case] = {"devices": len(rs), "max_rel_mean": float(rel.max()), "max_rel_final": float(relf.max()),
                     "median_mean_sd_rel": float(np.median(np.array([r["mean_sd"] for r in rs]) /
                                                           np.array([r["offline"] for r in rs]))),
                     "median_final_sd_rel": float(np.median(np.array([r["final_sd"] for r in rs]) /
                                                            np.array([r["offline"] for r in rs]))),
                     "median_offline_sd_rel": float(np.median(np.array([r["offline_sd"] for r in rs]) /
                                                              np.array([r["offline"] for r in rs]))),
                     "rms_z_mean": float(np.sqrt(np.mean(zm ** 2))), "max_abs_z_mean": float(np.max(np.abs(zm))),
                     "within_3_mean": float(np.mean(np.abs(zm) <= 3)),
                     "rms_z_final": float(np.sqrt(np.mean(zf ** 2))), "max_abs_z_final": float(np.max(np.abs(zf))),
                     "within_3_final": float(np.mean(np.abs(zf) <= 3)),
                     "reading_rms_z": float(np.sqrt(np.mean(np.array([r["reading_rms_z"] for r in rs]) ** 2))),
                     "reading_within_3sd": float(np.mean([r["reading_within_3sd"] for r in rs])),
                     "torque_sd": float(np.median([r["torque_sd"] for r in rs])),
                     "at_bound": int(sum(r["at_bound"] for r in rs))}
    return out


def _one(args: tuple[str, int]) -> list[dict]:
    return one(*args)


def run(devices: int = 100, closed_loop_devices: int = 20, jobs: int = 1, out: Path | None = None) -> dict:
    """The study: `devices` per plan case (springs; identified and preset share theirs) and
    `closed_loop_devices` closed-loop runs; with `out`, the JSON."""
    t0 = time.perf_counter()
    work = ([("springs", i) for i in range(devices)] + [("identified", i) for i in range(devices)]
            + [("closed-loop", i) for i in range(closed_loop_devices)])
    if jobs > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            parts = pool.map(_one, work)
    else:
        parts = [_one(w) for w in work]
    rows = [r for p in parts for r in p]
    res = {"summary": summary(rows), "decomposition": decomposition(min(3, devices)), "rows": rows,
           "wall_s": time.perf_counter() - t0}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(res, indent=1))
    return res


_LABELS = {"springs": "springs off the preset, model = preset",
           "identified": "every parameter off, model = identified",
           "preset": "every parameter off, model = preset",
           "closed-loop": "closed loop (robust law, paper's reference), springs off"}


def markdown(res: dict) -> str:
    """The tables of docs/identify.md."""
    lines = [("| case | devices x sides | max rel. diff (mean / last) | median sd: online mean / last reading / offline "
              "| rms z (mean / last) | max abs z (mean / last) | within 3 sd (mean / last) | readings: rms z, within 3 sd "
              "of the true spring |"), "|---|---|---|---|---|---|---|---|"]

    def pct(v: float) -> str:
        return f"{100 * v:.2g} %"

    def both(case: str, a: str, b: str) -> str:
        # The closed-loop run is not stationary (motion, then rest): its mean has no batch-means error.
        return f"- / {b}" if case == "closed-loop" else f"{a} / {b}"

    for case, s in res["summary"].items():

        lines.append(" | ".join([
            f"| {_LABELS[case]}", f"{s['devices']} x 2", both(case, pct(s["max_rel_mean"]), pct(s["max_rel_final"])),
            both(case, pct(s["median_mean_sd_rel"]), pct(s["median_final_sd_rel"]))
            + f" / {pct(s['median_offline_sd_rel'])}",
            both(case, f"{s['rms_z_mean']:.2f}", f"{s['rms_z_final']:.2f}"),
            both(case, f"{s['max_abs_z_mean']:.3g}", f"{s['max_abs_z_final']:.3g}"),
            both(case, f"{100 * s['within_3_mean']:.0f} %", f"{100 * s['within_3_final']:.0f} %"),
            f"{s['reading_rms_z']:.2f}, {100 * s['reading_within_3sd']:.1f} % |"]))
    if res.get("decomposition"):
        lines += ["", ("Every parameter off, model = preset: the online mean's error against the true springs (side 1 / "
                       "side 2) with the model's r_over_l, B, D replaced by the device's:"), "",
                  ("| device | r_over_l, B off by; D | model = preset | + true r_over_l | + true B | + true D | "
                   "+ true r_over_l, B, D |"), "|---|---|---|---|---|---|---|"]
        for d in res["decomposition"]:
            cells = " | ".join(f"{100 * e[0]:+.3g} % / {100 * e[1]:+.3g} %{' (at bound)' if b else ''}"
                               for e, b in zip(d["rel_error"], d["at_bound"]))
            lines.append(f"| {d['index']} | {100 * d['r_over_l_off']:+.2f} %, {100 * d['B_off']:+.1f} %; "
                         f"{d['D']:.2f} | {cells} |")
    return "\n".join(lines) + "\n"


def decomposition(devices: int = 3, seed: int = 2026, nominal_name: str = "paper") -> list[dict]:
    """Why `preset` disagrees: on the first `devices` devices of `identified` (the same logs), the online
    mean's relative error against the true springs with the preset's model, then with the device's own
    r_over_l, B, D in the model one at a time and all three."""
    nominal = preset(nominal_name)
    opts = online.OnlineOptions()
    out = []
    for i in range(devices):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(CASES.index("identified"), i)))
        dev = excite.random_device(rng, nominal)
        log = excite.record(excite.plan(), dev, seed=int(rng.integers(2**31)))
        models = (nominal, nominal.replace(r_over_l=dev.r_over_l), nominal.replace(B=dev.B), nominal.replace(D=dev.D),
                  nominal.replace(r_over_l=dev.r_over_l, B=dev.B, D=dev.D))
        errs, bounds = [], []
        for m in models:
            on = online.summarise([log], [online.replay(log, m, opts)], m, opts)
            errs.append(((on.mean - [dev.k1, dev.k2]) / [dev.k1, dev.k2]).tolist())
            bounds.append(on.at_bound)
        out.append({"index": i, "r_over_l_off": dev.r_over_l / nominal.r_over_l - 1, "B_off": dev.B / nominal.B - 1,
                    "D": dev.D, "rel_error": errs, "at_bound": bounds})
    return out


def main(argv: list[str] | None = None) -> int:
    """python -m vsa2gen.ident.agreement [DEVICES] [CLOSED_LOOP_DEVICES] [OUT.json] [JOBS]: the tables on stdout."""
    import sys

    argv = sys.argv[1:] if argv is None else argv
    n = int(argv[0]) if argv else 100
    ncl = int(argv[1]) if len(argv) > 1 else 20
    out = Path(argv[2]) if len(argv) > 2 else None
    jobs = int(argv[3]) if len(argv) > 3 else 1
    res = run(n, ncl, jobs, out)
    print(markdown(res), end="")
    print(f"wall {res['wall_s']:.0f} s", file=sys.stderr)
    return 0 if all(math.isfinite(s["rms_z_mean"]) for s in res["summary"].values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
