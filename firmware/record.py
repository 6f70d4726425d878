"""Record the closed-loop trajectory the firmware replays: `python firmware/record.py --out-dir DIR`.

Closed loop: the simulation plant of vsa2gen.sim.plant (model (6), RK4, a compliant obstacle)
driven by the firmware runtime itself (vsa2gen.runtime, the compiled c_runtime/vsa2_runtime.c,
double precision), one vsa2_step per control period with the torques held over the period.
Scenario (FirmwareScenario): the runtime's default configuration (paper preset and reference,
10 kHz) moving towards an obstacle at q_obs, so the trajectory holds free motion, the collision,
detection and the reaction.

Writes DIR/trajectory.npz (t, states, torques, modes, residual, contact torque of the loop) and
the replay inputs DIR/replay_in_f32.bin and DIR/replay_in_f64.bin (firmware/replay.h): the same
measured states and recorded torques, stored in each precision.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fwtools  # noqa: E402

from vsa2gen import runtime  # noqa: E402
from vsa2gen.sim.plant import Integrator, Obstacle, Plant, preload_for_stiffness  # noqa: E402


@dataclass(frozen=True)
class FirmwareScenario:
    """The replayed scenario. t_end [s] of the recording; obstacle at q_obs [rad] (midway of
    the paper's 90 degree motion) with contact stiffness [N mm/rad] and damping [N mm s/rad];
    n_sub RK4 substeps of the plant per control period. Controller: RuntimeConfig() defaults."""

    t_end: float = 3.2
    q_obs: float = math.pi / 4
    obstacle_stiffness: float = 1000.0
    obstacle_damping: float = 10.0
    n_sub: int = 4


def record(sc: FirmwareScenario) -> dict[str, np.ndarray]:
    cfg = runtime.RuntimeConfig()
    p = cfg.params
    preload = preload_for_stiffness(cfg.ref.sigma_init, p.r_over_l, p.k)
    # At rest at q = q_init with the symmetric preload of sigma_init (q_init = 0: no gravity load).
    x0 = np.array([cfg.ref.q_init + preload, cfg.ref.q_init - preload, cfg.ref.q_init, 0.0, 0.0, 0.0])
    plant = Plant(p, obstacle=Obstacle(sc.q_obs, sc.obstacle_stiffness, sc.obstacle_damping))
    sim = Integrator(plant, x0, sc.n_sub)
    rl = runtime.load_runtime("f64")
    rt = rl.runtime(cfg, x0)
    n = int(round(sc.t_end / cfg.dt))
    states, tau, mode, r, tau_K = (np.zeros((n, 6)), np.zeros((n, 2)), np.zeros(n, np.int32), np.zeros(n),
                                   np.zeros(n))
    for k in range(n):
        states[k] = sim.x
        tau[k] = rt.step(sim.x)
        mode[k] = int(rt.c.mode)
        r[k] = float(rt.c.r)
        sim.advance(tau[k], cfg.dt, k * cfg.dt)
        tau_K[k] = sim.tau_K
    return {"t": np.arange(n) * cfg.dt, "x0": x0, "states": states, "tau": tau, "mode": mode, "r": r,
            "tau_K": tau_K, "cfg": np.array(fwtools.config_values(rl.config(cfg))),
            "scenario": np.array(json.dumps(asdict(sc)))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=Path, default=fwtools.BUILD)
    args = ap.parse_args(argv)
    rec = record(FirmwareScenario())
    args.out_dir.mkdir(parents=True, exist_ok=True)
    np.savez(args.out_dir / "trajectory.npz", **rec)
    for prec in ("f32", "f64"):
        fwtools.write_input(args.out_dir / f"replay_in_{prec}.bin", rec["cfg"], rec["x0"], rec["states"], rec["tau"], prec)
    modes = np.bincount(rec["mode"], minlength=3)
    print(f"recorded {len(rec['t'])} steps: {modes[0]} free motion, {modes[1]} reaction, {modes[2]} fault; "
          f"first contact at t = {rec['t'][np.argmax(rec['tau_K'] != 0)]:.4f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
