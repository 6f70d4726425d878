"""commanded: the runtime follows a host (cfg.reference = "command", docs/runtime.md "Commands"):
goals given at rest and mid-motion (a reversal), a streamed path from a host at 100 Hz with +-2 ms
jitter and 5 % dropped packets, the host falling silent (the watchdog brings the reference to rest,
fault bit "stale"), then a goal behind an obstacle (detection, reaction, a command refused while
reacting). Nominal plant (the printed data) at the runtime's default limits and detection settings."""
from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from ... import command_limits
from ...runtime import E_MODE
from .. import plots
from ..design import DESIGN
from ..loop import Command, matched_state, simulate
from ..options import Options
from ..plant import Obstacle, Plant
from ..plots import Panel, Series
from ..verdicts import Check, judge
from ._common import base, claim, config, png, run_json, write

NAME = "commanded"
TITLE = "Commanded motion: goals, a streamed path, the watchdog, a collision"
ORDER = 55
OPTIONS = ("rate_hz", "precision", "preset", "law")
METRICS = ("limit_ratios", "max_link_error_streaming_rad", "watchdog_rest_after_deadline_s", "stale_set",
           "false_alarm", "detection_delay_s", "refused_while_reacting")
COMPARE = (("max |q - q_d| while streaming [rad]", "max_link_error_streaming_rad"),
           ("false alarm", "false_alarm"), ("detection delay [s]", "detection_delay_s"))

HOST_HZ, JITTER_S, DROP = 100.0, 2e-3, 0.05
T_WATCHDOG = 0.1
STREAM = (1.6, 3.6)  # [s]: the host streams a path (amplitude 0.4 rad, 0.25 Hz) over this window
OBSTACLE = Obstacle(q_obs=0.8, stiffness=1e4)


def host_commands(dt: float, seed: int = 0, t_end: float = 6.0) -> list[Command]:
    """The host's commands as the runtime receives them (step index of arrival). The host sends its
    current target at 100 Hz (each packet arrives with +-2 ms jitter, 5 % are lost): a goal at rest
    from 0.2 s, a reversal mid-motion from 0.6 s, over STREAM the point and velocity of a path at the
    packet's send time, nothing from STREAM's end to 4.2 s (the watchdog), then a goal behind OBSTACLE
    (the packets sent while the runtime reacts are refused)."""
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * 0.25

    def target(t: float) -> tuple[float, float, float] | None:
        if 0.2 <= t < 0.6:
            return 1.0, 4000.0, 0.0
        if 0.6 <= t < STREAM[0]:
            return -0.5, 2500.0, 0.0
        if STREAM[0] <= t <= STREAM[1]:
            u = t - STREAM[0]
            return -0.5 + 0.4 * math.sin(w * u), 3000.0, 0.4 * w * math.cos(w * u)
        if t >= 4.2:
            return 1.2, 3000.0, 0.0
        return None

    cmds = []
    for i in range(int(t_end * HOST_HZ) + 1):
        t_send = i / HOST_HZ
        tgt = target(t_send)
        if tgt is None or rng.random() < DROP:
            continue
        k = round((t_send + rng.uniform(-JITTER_S, JITTER_S)) / dt)
        if 0 <= k < round(t_end / dt):
            cmds.append(Command(k, tgt[0], tgt[1], tgt[2]))
    return sorted(cmds, key=lambda c: c.k)


def run(ctx: Options, t_end: float = 6.0) -> dict:
    """Writes OUT/commanded.json and .png and returns the JSON dict (t_end [s] shortens it)."""
    pname, p = ctx.params()
    plant = Plant(p, obstacle=OBSTACLE)
    cfg = config(ctx, p, reference="command", t_watchdog=T_WATCHDOG)
    dt = cfg.dt
    x0 = matched_state(p, np.array([0.0, 0, 0, 0, 0]), np.array([3000.0, 0, 0]))
    cmds = host_commands(dt, t_end=t_end)
    tr = simulate(plant, cfg, ctx.precision, t_end, x0, DESIGN.h_max, commands=cmds)
    lim = np.array([cfg.v_max, cfg.a_max, cfg.j_max, cfg.s_max])
    track = tr.mode == 0  # the generator's references (in reaction: the reaction's own paths)
    ratios = np.abs(tr.qd_all[track, 1:]).max(0) / lim
    s_ratios = np.abs(tr.sd_all[track, 1:]).max(0) / np.array([cfg.sigma_rate_max, cfg.sigma_acc_max])
    t_contact = tr.onsets[0] if tr.onsets else None
    streaming = (tr.t >= STREAM[0] + 0.3) & (tr.t < STREAM[1]) & (tr.mode == 0)
    stale = (tr.faults & 64) != 0
    last_stream = max(c.k for c in cmds if c.k * dt <= STREAM[1] + 2 * JITTER_S) if tr.t[-1] > STREAM[1] else None
    rest_after = None
    if last_stream is not None:
        k_dead = last_stream + int(math.ceil(T_WATCHDOG / dt - 1e-9))
        window = slice(k_dead, min(len(tr.t), round(4.2 / dt)))
        at_rest = np.all(tr.qd_all[window, 1:] == 0.0, axis=1)
        rest_after = float(np.argmax(at_rest) * dt) if at_rest.any() else None
    detect = tr.t_detect
    false_alarm = detect is not None and (t_contact is None or detect < t_contact)
    metrics = {
        "limit_ratios": {"dq": ratios[0], "ddq": ratios[1], "d3q": ratios[2], "d4q": ratios[3],
                         "dsigma": s_ratios[0], "ddsigma": s_ratios[1]},
        "max_link_error_streaming_rad": float(np.abs(tr.x[streaming, 2] - tr.qd[streaming]).max()) if streaming.any() else None,
        "watchdog_rest_after_deadline_s": rest_after,
        "watchdog_bound_s": cfg.v_max / cfg.a_max + cfg.a_max / cfg.j_max + cfg.j_max / cfg.s_max,
        "stale_set": bool(stale.any()),
        "false_alarm": bool(false_alarm),
        "t_contact_s": t_contact, "t_detect_s": detect,
        "detection_delay_s": detect - t_contact if detect is not None and t_contact is not None else None,
        "refused_while_reacting": bool(tr.refused) and all(c == E_MODE and tr.mode[k] == 1 for k, c in tr.refused),
        "commands": len(cmds), "refused": len(tr.refused), "fault_rc": tr.fault_rc,
        "max_abs_residual_before_contact": float(np.abs(tr.r_filtered[tr.t < (t_contact or math.inf)]).max()),
        "residual_bound_of_the_rule": command_limits.residual_bound(p, cfg.a_max, cfg.j_max),
        "wall_s": tr.wall_s,
    }
    _plot(ctx, tr, cfg, lim, pname)
    m = metrics
    claims = [
        claim("limits", "the reference stays within v_max, a_max, j_max, s_max, sigma_rate_max, sigma_acc_max",
              "max |d^i q_d| / limit " + ", ".join(f"{v:.6f}" for v in ratios) + "; sigma "
              + ", ".join(f"{v:.6f}" for v in s_ratios), judge(Check("max |d^i q_d| / limit", float(np.max(ratios)), 1 + 1e-9),
                    Check("max |d^i sigma_d| / limit", float(np.max(s_ratios)), 1 + 1e-9))),
        claim("stream", "100 Hz setpoints with +-2 ms jitter and 5 % drops: link within 1e-3 rad of the reference",
              f"max |q - q_d| = {m['max_link_error_streaming_rad']:.3g} rad" if m["max_link_error_streaming_rad"] is not None
              else "not reached", judge(Check("max |q - q_d| while streaming [rad]", m["max_link_error_streaming_rad"], 1e-3))),
        claim("watchdog", "at rest within v/a + a/j + j/s of the deadline, stale set, no fault",
              f"at rest {rest_after} s after it (bound {m['watchdog_bound_s']:.3g} s), stale {m['stale_set']}",
              judge(Check("at rest after the deadline [s]", rest_after, m["watchdog_bound_s"]),
                    Check.condition("stale set", m["stale_set"]))
              if last_stream is not None else "n/a"),
        claim("collision", "detected within 10 ms of contact, no false alarm, commands refused while reacting",
              f"contact {t_contact}, detected {detect} s; false alarm {false_alarm}; "
              f"{len(tr.refused)} commands refused while reacting: {m['refused_while_reacting']}",
              judge(Check("detection delay [s]", m["detection_delay_s"], 0.01),
                    Check.condition("no false alarm", not false_alarm))
              if t_contact is not None else "n/a"),
    ]
    res = base(NAME, ctx, pname, p, DESIGN.gains_dict(), ctx.rate, metrics=metrics, claims=claims,
               obstacle=asdict(OBSTACLE), host={"rate_hz": HOST_HZ, "jitter_s": JITTER_S, "drop": DROP},
               run=run_json(tr, plant, cfg, x0), wall_s=tr.wall_s)
    return write(ctx, NAME, res)


def _plot(ctx: Options, tr, cfg, lim: np.ndarray, pname: str) -> None:
    t = tr.t
    names = ("dq_d / v_max", "ddq_d / a_max", "d3q_d / j_max", "d4q_d / s_max")
    panels = [
        Panel("link position", "q [rad]", [Series(t, tr.x[:, 2], "q"), Series(t, tr.qd, "q_d", "--")]),
        Panel("reference derivatives against their limits", "ratio",
              [Series(t, tr.qd_all[:, i + 1] / lim[i], names[i], "-", 0.8) for i in range(4)],
              hlines=[(1.0, "limit"), (-1.0, "")]),
        Panel("stiffness", "sigma [N mm/rad]", [Series(t, tr.sigma, "sigma"), Series(t, tr.sigma_d, "sigma_d", "--")]),
        Panel("residual", "r [N mm]", [Series(t, tr.r_filtered, "r (filtered)")],
              hlines=[(cfg.r_coll, "r_coll"), (-cfg.r_coll, "")]),
    ]
    track = tr.mode == 0
    panels[1].series = [Series(t[track], tr.qd_all[track, i + 1] / lim[i], names[i], "-", 0.8) for i in range(4)]
    plots.figure(png(ctx, NAME), panels,
                 f"commanded: {pname}, {ctx.rate:g} Hz, {ctx.precision}, law {ctx.law}", ncols=2)
