"""Record the closed-loop trajectories the firmware replays: `python firmware/record.py --out-dir DIR`.

The trajectory is the simulation's collision scenario (vsa2gen.sim, Figs. 11-14 of the paper):
the plant of vsa2gen.sim.plant (model (6), RK4, the compliant obstacle of sim.design.DESIGN)
in closed loop with the firmware runtime itself (vsa2gen.runtime: the compiled
c_runtime/vsa2_runtime.c, double precision) at the design's rate, one vsa2_step per period with
the torques held over it: free motion, contact, detection and reaction. It is recorded twice:
with the paper's law (the runtime's default) and with the robust law (docs/robust.md, its
runtime defaults), the same scenario otherwise. A third recording is a commanded run: the `commanded`
scenario (vsa2gen.sim.scenarios.commanded: goals, a reversal mid-motion, a 100 Hz stream with jitter and
drops, the watchdog's stop, a collision and its reaction) with the robust law at the design's rate; its
replay inputs carry the host's commands as the runtime received them.

Writes, per law, DIR/trajectory{SUFFIX}.npz (t, measured states, torques, modes, residual,
contact torque) and the replay inputs DIR/replay{SUFFIX}_in_f32.bin and
DIR/replay{SUFFIX}_in_f64.bin (firmware/replay.h): the same measured states and recorded
torques, stored in each precision. SUFFIX is "" for the paper's law and "_robust" for the
robust law (fwtools.LAWS), "_commanded" for the commanded run (fwtools.COMMANDED).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fwtools  # noqa: E402

from vsa2gen import runtime  # noqa: E402
from vsa2gen.params import PAPER  # noqa: E402
from vsa2gen.sim.design import DESIGN, reference  # noqa: E402
from vsa2gen.sim.loop import matched_state, simulate  # noqa: E402
from vsa2gen.sim.options import Options  # noqa: E402
from vsa2gen.sim.plant import Plant  # noqa: E402
from vsa2gen.sim.scenarios import commanded  # noqa: E402
from vsa2gen.sim.scenarios._common import config  # noqa: E402


def record(law: str) -> dict[str, np.ndarray]:
    """The collision scenario with the paper's preset at DESIGN.rate_hz over DESIGN.t_end, under
    `law` ("paper" or "robust")."""
    cfg = DESIGN.config(PAPER, DESIGN.rate_hz, law=law)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(PAPER, qd0, sd0)
    tr = simulate(Plant(PAPER, obstacle=DESIGN.obstacle), cfg, "f64", DESIGN.t_end, x0, DESIGN.h_max)
    if tr.stopped:
        raise RuntimeError(f"the simulation stopped early: {tr.stopped}")
    n = len(tr.t) - 1  # the last row is the final state, with no step run on it
    cfg_c = runtime.load_runtime("f64").config(cfg)
    scenario = {"source": "vsa2gen.sim collision scenario (sim.design.DESIGN, paper preset)", "law": law,
                "rate_hz": DESIGN.rate_hz, "t_end": DESIGN.t_end, "obstacle": vars(DESIGN.obstacle),
                "t_detect": tr.t_detect}
    return {"t": tr.t[:n], "x0": x0, "states": tr.x_meas[:n], "tau": tr.tau[:n], "mode": tr.mode[:n].astype(np.int32),
            "r": tr.r[:n], "tau_K": tr.tau_K[:n], "cfg": np.array(fwtools.config_values(cfg_c)),
            "scenario": np.array(json.dumps(scenario))}


def record_commanded() -> dict[str, np.ndarray]:
    """The `commanded` scenario with the robust law and the paper's preset at DESIGN.rate_hz over
    its 6 s, as the scenario runs it; also the commands (step, q, dq, sigma) and the refused ones
    (step, code)."""
    ctx = Options(rate_hz=DESIGN.rate_hz, precision="f64", law="robust", progress=False)
    cfg = config(ctx, PAPER, reference="command", t_watchdog=commanded.T_WATCHDOG)
    x0 = matched_state(PAPER, np.zeros(5), np.array([3000.0, 0.0, 0.0]))
    t_end = 6.0
    cmds = commanded.host_commands(cfg.dt, t_end=t_end)
    tr = simulate(Plant(PAPER, obstacle=commanded.OBSTACLE), cfg, "f64", t_end, x0, DESIGN.h_max, commands=cmds)
    if tr.stopped:
        raise RuntimeError(f"the simulation stopped early: {tr.stopped}")
    n = len(tr.t) - 1
    cfg_c = runtime.load_runtime("f64").config(cfg)
    scenario = {"source": "vsa2gen.sim commanded scenario (robust law, paper preset)", "law": "robust",
                "rate_hz": DESIGN.rate_hz, "t_end": t_end, "obstacle": vars(commanded.OBSTACLE),
                "t_watchdog": commanded.T_WATCHDOG, "commands": len(cmds), "refused": len(tr.refused),
                "t_detect": tr.t_detect}
    return {"t": tr.t[:n], "x0": x0, "states": tr.x_meas[:n], "tau": tr.tau[:n], "mode": tr.mode[:n].astype(np.int32),
            "r": tr.r[:n], "tau_K": tr.tau_K[:n], "qd": tr.qd_all[:n], "sd": tr.sd_all[:n],
            "faults": tr.faults[:n].astype(np.int32), "cfg": np.array(fwtools.config_values(cfg_c)),
            "commands": np.array([(c.k, c.q, c.dq, c.sigma) for c in cmds], dtype=np.float64).reshape(-1, 4),
            "refused": np.array(tr.refused, dtype=np.int64).reshape(-1, 2), "scenario": np.array(json.dumps(scenario))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=Path, default=fwtools.BUILD)
    args = ap.parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    rec = record_commanded()
    sfx = fwtools.COMMANDED
    np.savez(args.out_dir / f"trajectory{sfx}.npz", **rec)
    for prec in ("f32", "f64"):
        fwtools.write_input(args.out_dir / f"replay{sfx}_in_{prec}.bin", rec["cfg"], rec["x0"], rec["states"],
                            rec["tau"], prec, rec["commands"])
    modes = np.bincount(rec["mode"], minlength=3)
    print(f"recorded {len(rec['t'])} steps of commanded motion with the robust law: {modes[0]} free motion, "
          f"{modes[1]} reaction, {modes[2]} fault; {len(rec['commands'])} commands, {len(rec['refused'])} refused")
    for law, sfx in reversed(fwtools.LAWS.items()):  # trajectory.npz, make's target, last
        rec = record(law)
        np.savez(args.out_dir / f"trajectory{sfx}.npz", **rec)
        for prec in ("f32", "f64"):
            fwtools.write_input(args.out_dir / f"replay{sfx}_in_{prec}.bin", rec["cfg"], rec["x0"], rec["states"],
                                rec["tau"], prec)
        modes = np.bincount(rec["mode"], minlength=3)
        print(f"recorded {len(rec['t'])} steps with the {law} law: {modes[0]} free motion, {modes[1]} reaction, "
              f"{modes[2]} fault; first contact at t = {rec['t'][np.argmax(rec['tau_K'] != 0)]:.4f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
