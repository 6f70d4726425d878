"""Soak and fault-injection campaign: the closed loop (plant.c + the firmware runtime) for many
control steps per law and precision while sensors, drive and model misbehave. `make soak` runs
10^7 steps for each of {paper, robust} x {f64, f32} and writes results/soak.json; tests/test_soak.py
runs 10^5 each.

The run is a sequence of episodes of `episode_s` seconds. Each starts with vsa2_runtime_init at
the measured state and a new reference (18) from the current link position; the plant's
parameters are drawn per episode around the controller's (parameter noise), and about one
episode in three has a compliant obstacle on the way (ahead of the link's start: collision, detection, reaction). Episodes
also start off the reference and are pushed while they start:

  start_offset  robust law: the reference starts up to 0.5 rad from the measured link position
                (the bumpless start fades the mismatch out over t_start)
  start_push    an external link torque of 100..300 N mm, from 0.02..0.45 s for 0.05..0.6 s: a
                collision during the start (detected while the start offsets have not faded)

Within an episode, at random steps, the measurement the runtime receives is corrupted:

  nan           one element NaN for one sample (fatal: the rates are unknown, zero torque)
  spike         one position (0.05..1 rad) or rate (5..50 rad/s) offset for one sample
  stuck         the whole measurement frozen for 2..50 samples
  dropped       one sample lost: the driver hands over the previous measurement again
  encoder_wrap  one motor position off by one turn (2 pi) for 1..20 samples

and the drive clips the torques at a random fraction (0.5..1) of tau_max in some episodes
(torque_clip counts the clipped steps), reporting the applied torques with vsa2_step_applied.
A latched fault ends the episode once the safe output is done (zero torque) and 20 ms have
passed: the next episode re-initialises from a fresh measurement, as a firmware would.

Counted per law and precision (results/soak.json, one run each): steps, faults_injected (by kind),
faults_latched (fatal faults), nonfinite_outputs (torques that were NaN/inf: must be 0),
max_abs_deflection_rad (of the true plant: must stay below phi_max, and below phi_guard for the
robust law), max_abs_tau (must stay within tau_max) and lost_samples (control periods spent in
mode FAULT, without control).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import runtime
from ..params import PAPER, Params
from .plant import Integrator, Obstacle, Plant, PlantError, preload_for_stiffness

RUN_KEYS = ("law", "precision", "steps", "faults_injected", "faults_latched", "nonfinite_outputs", "max_abs_deflection_rad",
            "max_abs_tau", "lost_samples")
KINDS = ("nan", "spike", "stuck", "dropped", "encoder_wrap", "torque_clip", "param_noise", "start_offset", "start_push")
LAWS = ("paper", "robust")
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SoakConfig:
    """steps: control steps per precision; dt [s]; episode_s: episode length [s]; fault_per_s:
    mean sensor faults per second of each kind (Poisson); clip_share: share of episodes with
    torque clipping; obstacle_share: share of episodes with an obstacle; param_noise: relative
    spread of the plant's parameters; offset_share (robust law) / push_share: share of episodes that
    start up to max_offset [rad] off the reference / are pushed during the start; seed: of the
    random generator."""

    steps: int = 10_000_000
    dt: float = 1e-4
    episode_s: float = 2.0
    fault_per_s: float = 0.4
    clip_share: float = 0.3
    obstacle_share: float = 0.35
    param_noise: float = 0.05
    offset_share: float = 0.5
    max_offset: float = 0.5
    push_share: float = 0.3
    seed: int = 20091011

    def __post_init__(self) -> None:
        if not (isinstance(self.steps, int) and self.steps >= 1):
            raise ValueError(f"steps = {self.steps!r} is invalid: must be an integer >= 1")
        for name in ("dt", "episode_s"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} = {getattr(self, name)!r} is invalid: must be finite and > 0")
        for name in ("fault_per_s", "param_noise"):
            if not (getattr(self, name) >= 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} = {getattr(self, name)!r} is invalid: must be finite and >= 0")
        if not (0 <= self.max_offset <= 1):
            raise ValueError(f"max_offset = {self.max_offset!r} is invalid: must be in [0, 1] rad")
        for name in ("clip_share", "obstacle_share", "offset_share", "push_share"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} = {getattr(self, name)!r} is invalid: must be in [0, 1]")


def _episode_plant(rng: np.random.Generator, sc: SoakConfig, p: Params) -> tuple[Plant, bool]:
    noise = sc.param_noise
    f = lambda: float(1.0 + noise * rng.uniform(-1.0, 1.0))  # noqa: E731
    plant_p = p.replace(M=p.M * f(), B=p.B * f(), Dq=p.Dq * f(), mgd=p.mgd * f())
    obstacle = Obstacle(q_obs=float(rng.uniform(0.5, 1.2)), stiffness=float(rng.uniform(100.0, 2000.0)),
                        damping=5.0) if rng.random() < sc.obstacle_share else None
    return Plant(plant_p, k_scale=(f(), f()), obstacle=obstacle), noise > 0


def _obstacle_ahead(plant: Plant, q0: float) -> tuple[Plant, bool]:
    """The episode's plant with its obstacle on the way: one drawn at q_obs <= q0 + 0.05 rad (the
    link, where the last episode left it, would start inside it: up to 1.7 rad deep, a contact torque
    of 2,170 N mm at t = 0, four times the 525 N mm the band holds at 3000 N mm/rad, which no torque
    within tau_max can follow) moves to q0 + 0.05 + (q_obs - 0.5) rad, the same 0.05..0.75 rad
    spread ahead of the link; and whether it moved."""
    ob = plant.obstacle
    if ob is None or ob.q_obs > q0 + 0.05:
        return plant, False
    return replace(plant, obstacle=replace(ob, q_obs=q0 + 0.05 + (ob.q_obs - 0.5))), True


def _episode_config(rng: np.random.Generator, sc: SoakConfig, q0: float, law: str) -> tuple[runtime.RuntimeConfig, bool]:
    """The episode's configuration, and whether its reference starts off the measured q0."""
    amp = float(rng.uniform(-1.0, 1.0))
    off = law == "robust" and rng.random() < sc.offset_share
    q_init = q0 - (float(rng.uniform(-sc.max_offset, sc.max_offset)) if off else 0.0)
    ref = runtime.Reference(q_init=q_init, q_amp=amp, a=8.0, t_mid=0.6 * sc.episode_s / 2, sigma_init=3000.0,
                            sigma_drop=float(rng.uniform(0.0, 800.0)))
    return runtime.RuntimeConfig(ref=ref, dt=sc.dt, law=law), off


def _push(rng: np.random.Generator, sc: SoakConfig) -> tuple[int, int, float]:
    """(first step, end step, torque) of a push during the start, or (-1, -1, 0) for none."""
    if not rng.random() < sc.push_share:
        return -1, -1, 0.0
    k0 = int(round(float(rng.uniform(0.02, 0.45)) / sc.dt))
    return k0, k0 + int(round(float(rng.uniform(0.05, 0.6)) / sc.dt)), float(rng.uniform(100.0, 300.0) * rng.choice((-1.0, 1.0)))


def _events(rng: np.random.Generator, sc: SoakConfig, n: int) -> list[tuple[int, str]]:
    """(step, kind) of the sensor faults of one episode of n steps, in step order."""
    lam = sc.fault_per_s * n * sc.dt
    ev = [(int(k), kind) for kind in ("nan", "spike", "stuck", "dropped", "encoder_wrap")
          for k in rng.integers(1, n, rng.poisson(lam))]
    return sorted(ev)


def run(precision: str, sc: SoakConfig = SoakConfig(), progress: Callable[[float], None] | None = None,
        law: str = "paper") -> dict:
    """One soak run of `law` ("paper"/"robust") in `precision` ("f64"/"f32"); returns its record
    (the keys of results/soak.json)."""
    if law not in LAWS:
        raise ValueError(f"law = {law!r} is invalid: must be one of {LAWS}")
    rng = np.random.default_rng(sc.seed + (1 if precision == "f32" else 0) + (2 if law == "robust" else 0))
    rl = runtime.load_runtime(precision)
    p = PAPER
    phi_max = p.phi_max
    injected = {k: 0 for k in KINDS}
    latched = nonfinite = lost = 0
    max_phi = max_tau = 0.0
    pre = preload_for_stiffness(3000.0, p, p.k1, p.k2)
    x = np.array([pre, -pre, 0.0, 0.0, 0.0, 0.0])
    n_ep = int(round(sc.episode_s / sc.dt))
    n_sub = max(1, int(math.ceil(sc.dt / 2e-5 - 1e-9)))
    done = 0
    tau_max = runtime.RuntimeConfig().tau_max
    phi_guard = runtime.RuntimeConfig().phi_guard
    step, step_applied = rl.lib.vsa2_step, rl.lib.vsa2_step_applied
    t_start = time.perf_counter()
    while done < sc.steps:
        plant, noisy = _episode_plant(rng, sc, p)
        injected["param_noise"] += int(noisy)
        clip = float(rng.uniform(0.5, 1.0)) * tau_max if rng.random() < sc.clip_share else math.inf
        x = _start_state(x, plant)
        plant, _ = _obstacle_ahead(plant, float(x[2]))
        integ = Integrator(plant, x, n_sub)
        n = min(n_ep, sc.steps - done)
        events = _events(rng, sc, n)
        ei = 0
        cfg, off = _episode_config(rng, sc, float(x[2]), law)
        injected["start_offset"] += int(off)
        k_push, k_push_end, push = _push(rng, sc)
        injected["start_push"] += int(k_push >= 0)
        rt = rl.runtime(cfg, x)
        # The loop talks to the C code through the runtime's own buffers (no allocation per step).
        c, xbuf, tbuf, xa = rt.c, rt._x, rt._tau, rt._xa
        xs = integ.x  # numpy view of the plant state
        meas, prev = np.array(xs), np.array(xs)
        stuck_until = wrap_until = -1
        wrap_side, wrap_sign = 0, 1.0
        hold = None
        k = 0
        for k in range(n):
            if k == k_push:
                integ.push(push)
            elif k == k_push_end:
                integ.push(0.0)
            meas[:] = xs
            while ei < len(events) and events[ei][0] == k:
                kind = events[ei][1]
                injected[kind] += 1
                if kind == "nan":
                    meas[int(rng.integers(0, 6))] = math.nan
                elif kind == "spike":
                    i = int(rng.integers(0, 6))
                    meas[i] += (rng.uniform(0.05, 1.0) if i < 3 else rng.uniform(5.0, 50.0)) * rng.choice((-1.0, 1.0))
                elif kind == "stuck":
                    stuck_until = k + int(rng.integers(2, 51))
                elif kind == "dropped":
                    meas[:] = prev
                else:
                    wrap_until = k + int(rng.integers(1, 21))
                    wrap_side, wrap_sign = int(rng.integers(0, 2)), float(rng.choice((-1.0, 1.0)))
                ei += 1
            if k < stuck_until:
                meas[:] = prev
            if k < wrap_until:
                meas[wrap_side] += wrap_sign * TWO_PI
            prev[:] = meas
            xa[:] = meas
            step(c, xbuf, tbuf)
            t0, t1 = tbuf[0], tbuf[1]
            if not (math.isfinite(t0) and math.isfinite(t1)):
                nonfinite += 1
                t0 = t1 = 0.0
            max_tau = max(max_tau, abs(t0), abs(t1))
            a0, a1 = min(max(t0, -clip), clip), min(max(t1, -clip), clip)
            if a0 != t0 or a1 != t1:
                injected["torque_clip"] += 1
            tbuf[0], tbuf[1] = a0, a1
            step_applied(c, tbuf)  # the drive's measured (clipped) torques
            if c.mode == 2:
                lost += 1
                if hold is None:
                    latched += 1
                    hold = k + int(round(0.02 / sc.dt))
            try:
                integ.advance((a0, a1), sc.dt)
            except PlantError:  # left the model's domain: the invariant fails, visibly
                max_phi = max(max_phi, phi_max)
                break
            max_phi = max(max_phi, abs(xs[0] - xs[2]), abs(xs[1] - xs[2]))
            if hold is not None and k >= hold and c.safe_left == 0:
                break  # the safe output is done: re-initialise in a new episode
        done += k + 1
        integ.push(0.0)
        x = integ.x.copy()
        if progress is not None:
            progress(done / sc.steps)
    return {"law": law, "precision": precision, "steps": done, "faults_injected": injected, "faults_latched": latched,
            "nonfinite_outputs": nonfinite, "max_abs_deflection_rad": max_phi, "max_abs_tau": max_tau,
            "lost_samples": lost, "phi_max_rad": phi_max, "phi_guard_rad": phi_guard, "tau_max": tau_max,
            "wall_s": time.perf_counter() - t_start}


def _start_state(x: np.ndarray, plant: Plant) -> np.ndarray:
    """The plant state an episode starts from: where the last one ended, unless the runtime could
    not start there (theta1 <= theta2 + 0.2 rad, a deflection beyond 0.95 phi_max, or far out);
    then the motors are homed to the symmetric preload of 3000 N mm/rad around the link, at rest
    (the homing itself is not simulated)."""
    p = plant.params
    q = float(x[2]) if abs(x[2]) < 3.0 else 0.0
    if (np.all(np.isfinite(x)) and abs(x[2]) < 3.0 and abs(x[0] - x[2]) < 0.95 * p.phi_max
            and abs(x[1] - x[2]) < 0.95 * p.phi_max and x[0] > x[1] + 0.2):
        return x
    pre = preload_for_stiffness(3000.0, p, p.k1, p.k2)
    return np.array([q + pre, q - pre, q, 0.0, 0.0, 0.0])


def campaign(sc: SoakConfig = SoakConfig(), out: Path | None = None, precisions: tuple[str, ...] = ("f64", "f32"),
             progress: Callable[[str, float], None] | None = None, laws: tuple[str, ...] = LAWS) -> dict[str, Any]:
    """Every law in every precision (one run each, law-major); writes out (results/soak.json) when given."""
    runs = [run(prec, sc, None if progress is None else (lambda f, tag=f"{law} {prec}": progress(tag, f)), law)
            for law in laws for prec in precisions]
    result = {"runs": [{k: r[k] for k in RUN_KEYS} for r in runs]}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=2) + "\n")
    return {"runs": runs, "config": asdict(sc)}


def violations(record: dict) -> list[str]:
    """The invariants a run must meet (empty when it does)."""
    bad = []
    tag = f"{record['law']} {record['precision']}"
    if record["nonfinite_outputs"] != 0:
        bad.append(f"{tag}: {record['nonfinite_outputs']} non-finite torques")
    if not record["max_abs_tau"] <= record["tau_max"]:
        bad.append(f"{tag}: max |tau| {record['max_abs_tau']} > tau_max {record['tau_max']}")
    if not record["max_abs_deflection_rad"] < record["phi_max_rad"]:
        bad.append(f"{tag}: max |phi| {record['max_abs_deflection_rad']} >= phi_max")
    if record["law"] == "robust" and not record["max_abs_deflection_rad"] < record["phi_guard_rad"]:
        bad.append(f"{tag}: max |phi| {record['max_abs_deflection_rad']} >= phi_guard")
    return bad


def main(argv: list[str] | None = None) -> int:
    """`python -m vsa2gen.sim.soak [--steps N] [--out PATH]` (make soak): runs the campaign, prints a
    summary per precision, writes the JSON; exit status 1 if an invariant is violated."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m vsa2gen.sim.soak", description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=SoakConfig.steps,
                    help="control steps per law and precision (default 1e7)")
    ap.add_argument("--law", choices=LAWS, action="append", help="one law only (repeatable; default both)")
    ap.add_argument("--out", type=Path, default=Path("results/soak.json"), help="JSON output (default results/soak.json)")
    args = ap.parse_args(argv)

    def show(prec: str, f: float) -> None:
        print(f"\r  soak {prec}: {100 * f:5.1f} %", end="", flush=True)

    res = campaign(SoakConfig(steps=args.steps), args.out, progress=show, laws=tuple(args.law or LAWS))
    print()
    bad = []
    for r in res["runs"]:
        print(f"\n{r['law']} {r['precision']}: {r['steps']} steps in {r['wall_s']:.0f} s, injected {r['faults_injected']}, "
              f"latched {r['faults_latched']}, lost {r['lost_samples']}, non-finite {r['nonfinite_outputs']}, "
              f"max |phi| {r['max_abs_deflection_rad']:.4f} rad (phi_max {r['phi_max_rad']:.4f}), "
              f"max |tau| {r['max_abs_tau']:.1f} (tau_max {r['tau_max']:g})")
        bad += violations(r)
    print(f"wrote {args.out}")
    for b in bad:
        print("INVARIANT VIOLATED:", b)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
