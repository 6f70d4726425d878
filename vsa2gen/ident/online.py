"""The robust law's online spring estimate against the offline fit (`vsa2gen identify`), on the same logs.

The runtime's estimate (docs/robust.md, `t_spring`) reads only the motor side: per step the spring
torque `tau_i - D dtheta_i - B ddtheta_i` against the model's `2 T_i(phi_i)`, both low-passed, and
`kf_i` follows their ratio. `replay` runs that estimator, the C runtime's own code, over a log:
`vsa2_step` on the logged angles (velocities by backward differences, what a runtime with
differenced velocities receives) with the robust law, each step followed by `vsa2_step_applied`
with the logged torques, so the estimate reads what the device applied, whatever the law would have
commanded. On a log the robust law itself recorded (`closed_loop`) this is the runtime's own
estimate again (tests/test_identify.py checks it).

Its uncertainty (docs/identify.md, "Online and offline"): one reading kf_i(t) has the memory of a few
`t_spring` (0.1 s); its error is the low-passed torque error of the motor equation over that window
(mostly the timing of differenced velocities against held torques, not the encoders' rounding, which
the low-pass removes) divided by the low-passed model spring torque xf_i(t). Along a statistically
stationary excitation (the plan of `vsa2gen excite`) that torque error is about stationary while
xf_i(t) follows the preload: a reading's standard deviation is k_i s_i / |xf_i(t)|, s_i the rms of
(kf_i - mean kf_i) xf_i over the settled readings, with the encoders' error in the deflection added
(`summarise`). The mean of the settled readings has the batch-means standard error (batches of
`batch` s, ten memories: nearly independent). Agreement: |online - offline| <= 3 sqrt(sd_online^2 +
sd_offline^2), for the mean and for the last reading.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import Params
from .logs import Log


@dataclass(frozen=True)
class OnlineOptions:
    """t_spring [s]: the estimate's time constant (the runtime's default 0.1); settle [s]: skipped at the
    start of every log (the plan's fade-in and the estimate's convergence from the model's springs);
    batch [s]: batch length of the mean's standard error (>= 10 t_spring); quantum [rad]: one encoder
    step (14 bits per turn)."""

    t_spring: float = 0.1
    settle: float = 2.0
    batch: float = 1.0
    quantum: float = 2 * math.pi / 2**14

    def __post_init__(self) -> None:
        for name in ("t_spring", "settle", "batch", "quantum"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"online {name} = {v!r} is invalid: must be finite and > 0")
        if self.batch < 10 * self.t_spring:
            raise ValueError(f"online batch = {self.batch} s is invalid: must be >= 10 t_spring = "
                             f"{10 * self.t_spring:g} s (batch means must be nearly independent)")


def measured_state(log: Log) -> np.ndarray:
    """The states a runtime with differenced velocities receives from the log's angles, shape (n, 6):
    angles as logged, velocities the backward differences over one sample (the first sample's is
    unknown: 0; its effect on the estimate has decayed by exp(-settle / t_spring) when it is read)."""
    th = np.column_stack([log.theta1, log.theta2, log.q])
    vel = np.diff(th, axis=0) / log.dt
    return np.hstack([th, np.vstack([np.zeros((1, 3)), vel])])


def replay(log: Log, model: Params, options: OnlineOptions = OnlineOptions(), precision: str = "f64") -> np.ndarray:
    """The runtime's spring factors kf (shape (n, 2), after each step) on `log` with `model` as the law's
    parameters: the robust law's estimator (C) reading the logged motion and torques. ValueError if the
    runtime leaves free-motion tracking (the estimate would freeze)."""
    from ..runtime import RuntimeConfig, load_runtime

    rl = load_runtime(precision)
    cfg = RuntimeConfig(law="robust", dt=log.dt, reaction_enabled=False, params=model, t_spring=options.t_spring)
    X = measured_state(log)
    tau = np.column_stack([log.tau1, log.tau2])
    rt = rl.runtime(cfg, X[0])
    kf = np.empty((X.shape[0], 2))
    c = rt.c
    for k in range(X.shape[0]):
        rt.step(X[k])
        if c.mode != 0:
            raise ValueError(f"{log.name}: the runtime left tracking at t = {log.t[k]:.4g} s (rc {rt.rc}, faults "
                             f"{int(c.faults)}): the spring estimate stops there")
        rt.step_applied(tau[k])
        kf[k] = (c.kf[0], c.kf[1])
    return kf


def filtered_spring_torque(log: Log, model: Params, options: OnlineOptions = OnlineOptions()) -> np.ndarray:
    """xf (n, 2) [torque]: the model's spring torques 2 k_i f(phi_i) at the logged deflections, averaged over
    each period and low-passed with t_spring as the estimate does: what a reading is normalised by."""
    from scipy.signal import lfilter

    from .spring import f_and_drho

    a = math.exp(-log.dt / options.t_spring)
    out = []
    for th, k in ((log.theta1, model.k1), (log.theta2, model.k2)):
        t2 = 2 * k * f_and_drho(th - log.q, model.r_over_l)[0]
        out.append(lfilter([1 - a], [1, -a], np.r_[t2[0], 0.5 * (t2[1:] + t2[:-1])]))
    return np.column_stack(out)


@dataclass(frozen=True)
class Online:
    """The online estimate of the springs [torque/rad] per side (arrays of 2). `final`: the last reading,
    `final_sd` its standard deviation; `mean`: the mean of the settled readings, `mean_sd` its batch-means
    standard error; `torque_sd` [torque]: the readings' spread in torque (below); `reading_sd` (n_settled, 2):
    every settled reading's standard deviation; `at_bound`: the estimate touched 1 +- spring_range."""

    final: np.ndarray
    final_sd: np.ndarray
    mean: np.ndarray
    mean_sd: np.ndarray
    torque_sd: np.ndarray
    reading_sd: np.ndarray
    batches: int
    at_bound: bool


def summarise(logs: list[Log], kfs: list[np.ndarray], model: Params, options: OnlineOptions = OnlineOptions(),
              spring_range: float = 0.2) -> Online:
    """The online estimate from the spring factors kf of `replay` on `logs` (one array per log).

    A reading kf_i(t) is the model's factor times its low-passed spring torque xf_i(t) against the
    measured one; its error is a low-passed torque error over xf_i(t). That torque error is about
    stationary along a stationary excitation while xf_i(t) follows the preload, so one reading's
    standard deviation has the part k_i s_i / |xf_i(t)|, with s_i [torque] the rms over the settled
    readings of (kf_i(t) - mean kf_i) xf_i(t): the estimate's own residual in torque over the
    excitation. Added in quadrature: the encoders' error in the deflection (sd quantum / sqrt 6, the
    difference of two rounded angles) through the model's spring, k_i |sigma_i / T_i| quantum / sqrt 6,
    which does not average out while the device rests (it does while it moves)."""
    from ..sim.plant import spring_terms

    k = np.array([model.k1, model.k2])
    dt = logs[0].dt
    skip, per = round(options.settle / dt), round(options.batch / dt)
    xfs = [filtered_spring_torque(lg, model, options)[skip:] for lg in logs]
    kfs = [kf[skip:] for kf in kfs]
    if sum(s.shape[0] for s in kfs) < 2 * per:
        raise ValueError(f"online estimate: less than two batches of {options.batch:g} s after the first "
                         f"{options.settle:g} s of each log")
    means = np.array([s[i * per:(i + 1) * per].mean(axis=0) for s in kfs for i in range(s.shape[0] // per)])
    kf_all, xf_all = np.vstack(kfs), np.vstack(xfs)
    torque_sd = np.sqrt(np.mean(((kf_all - means.mean(axis=0)) * xf_all) ** 2, axis=0))
    eiv = []
    for lg in logs:
        for th in (lg.theta1, lg.theta2):
            st = spring_terms(th[skip:] - lg.q[skip:], model.r_over_l, 1.0)
            eiv.append(np.abs(st[2] / np.where(st[1] != 0, st[1], np.inf)) * options.quantum / math.sqrt(6))
    eiv_all = np.vstack([np.column_stack(eiv[i:i + 2]) for i in range(0, len(eiv), 2)])
    with np.errstate(divide="ignore"):
        reading_sd = k * np.hypot(torque_sd / np.abs(xf_all), eiv_all)
    bound = bool(np.any(np.abs(kf_all - 1.0) >= spring_range * (1 - 1e-12)))
    return Online(final=kfs[-1][-1] * k, final_sd=reading_sd[-1], mean=means.mean(axis=0) * k,
                  mean_sd=k * means.std(axis=0, ddof=1) / math.sqrt(means.shape[0]), torque_sd=torque_sd,
                  reading_sd=reading_sd, batches=int(means.shape[0]), at_bound=bound)


def compare(logs: list[Log], nominal: Params, model: Params | None = None,
            options: OnlineOptions = OnlineOptions()) -> dict:
    """Offline fit (fit.fit from `nominal`) and online estimate (the runtime's, with `model` as the law's
    parameters, default `nominal`) on the same logs. Per side: both values and stddevs [torque/rad] and
    z = (online - offline) / sqrt(sd_online^2 + sd_offline^2) for the mean and for the last reading;
    `agree` if both |z| <= 3."""
    from .fit import fit

    model = nominal if model is None else model
    off = fit(logs, nominal)
    on = summarise(logs, [replay(lg, model, options) for lg in logs], model, options)
    out: dict = {"sides": {}, "batches": on.batches, "at_bound": on.at_bound}
    for i, name in enumerate(("k1", "k2")):
        k_off, s_off = getattr(off.params, name), off.stddev[name]
        z_mean = (on.mean[i] - k_off) / math.hypot(on.mean_sd[i], s_off)
        z_final = (on.final[i] - k_off) / math.hypot(on.final_sd[i], s_off)
        out["sides"][name] = {"offline": k_off, "offline_sd": s_off, "online_mean": float(on.mean[i]),
                              "online_mean_sd": float(on.mean_sd[i]), "online_final": float(on.final[i]),
                              "online_final_sd": float(on.final_sd[i]), "torque_sd": float(on.torque_sd[i]), "z_mean": float(z_mean),
                              "z_final": float(z_final)}
    out["agree"] = bool(not on.at_bound and all(abs(s["z_mean"]) <= 3 and abs(s["z_final"]) <= 3
                                                for s in out["sides"].values()))
    out["fit"], out["online"] = off, on
    return out


def closed_loop(device: Params, model: Params, t_end: float = 5.0, rate_hz: float = 1000.0,
                bits: int = 14) -> tuple[Log, np.ndarray]:
    """The robust law (model `model`, runtime defaults, reaction off) driving the simulated `device`
    (independent plant, RK4 at the design's h_max) on the design's paper reference for t_end [s], with
    `bits`-bit encoders and differenced velocities (the first sample's: 0, as measured_state). Returns
    the log the device would write (angles, commanded torques) and the runtime's telemetry kf (n, 2)."""
    from .. import compiled
    from ..runtime import load_runtime
    from ..sim.design import DESIGN
    from ..sim.loop import matched_state, substeps
    from ..sim.plant import Integrator, Plant
    from .excite import quantise

    cfg = DESIGN.config(model, rate_hz, law="robust", reaction_enabled=False)
    dt, n = cfg.dt, round(t_end * rate_hz) + 1
    qd0, sd0 = compiled.load("f64").reference(cfg.ref, 0.0)
    x0 = matched_state(device, qd0, sd0)
    integ = Integrator(Plant(device), x0, substeps(dt, DESIGN.h_max))
    quantum = 2 * math.pi / 2**bits
    ang, tau, kf = np.empty((n, 3)), np.empty((n, 2)), np.empty((n, 2))
    ang[0] = quantise(x0[:3], quantum)
    rt = load_runtime("f64").runtime(cfg, np.r_[ang[0], 0.0, 0.0, 0.0])
    for k in range(n):
        if k:
            ang[k] = quantise(integ.x[:3], quantum)
        vel = (ang[k] - ang[k - 1]) / dt if k else np.zeros(3)
        tau[k] = rt.step(np.r_[ang[k], vel])
        kf[k] = (rt.c.kf[0], rt.c.kf[1])
        integ.advance(tau[k], dt, k * dt)
    return Log("closed loop", np.arange(n) * dt, *ang.T, *tau.T), kf
