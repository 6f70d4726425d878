"""The closed loop: plant (plant.c, continuous time) + firmware runtime (vsa2_step, sampled).

Timing is the firmware's: step k runs at t_k = k dt with the state measured at t_k (through
a `Sensor`), and the torques it returns are held over [t_k, t_k + dt) while the plant is
integrated with n_sub RK4 substeps. Everything the supervisor decides (observer, detection,
reaction switch, stiffness drop, guard, saturation, faults) is the C runtime's; this module
only moves numbers between the two and records them.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

from .. import runtime
from ..params import Params
from .plant import Integrator, Plant, PlantError, preload_for_stiffness, spring_terms

TWO_PI = 2 * math.pi


@dataclass(frozen=True)
class Sensor:
    """What the firmware measures of the plant's state.

    encoder_bits: None = exact positions, else each position is quantized to 2 pi / 2^bits
    [rad] (an absolute encoder of that resolution over one turn). velocity: "exact" = the
    plant's velocities, "difference" = backward difference of the measured positions over one
    sample, low-pass filtered (first order, exact discretization) at velocity_filter_hz [Hz]
    (0 = unfiltered). The first sample uses the exact velocity (the arm starts at a known state).
    """

    encoder_bits: int | None = None
    velocity: str = "exact"
    velocity_filter_hz: float = 0.0

    def __post_init__(self) -> None:
        if self.encoder_bits is not None and not (isinstance(self.encoder_bits, int) and 4 <= self.encoder_bits <= 32):
            raise ValueError(f"encoder_bits must be None or an integer in [4, 32] (got {self.encoder_bits!r})")
        if self.velocity not in ("exact", "difference"):
            raise ValueError(f"velocity must be 'exact' or 'difference' (got {self.velocity!r})")
        if not (self.velocity_filter_hz >= 0 and math.isfinite(self.velocity_filter_hz)):
            raise ValueError(f"velocity_filter_hz must be finite and >= 0 (got {self.velocity_filter_hz})")

    @property
    def exact(self) -> bool:
        """True if the sensor passes the plant's state through unchanged."""
        return self.encoder_bits is None and self.velocity == "exact"

    def as_dict(self) -> dict[str, Any]:
        """The sensor's fields and its position resolution [rad] (None: exact), for the JSON."""
        d = asdict(self)
        d["resolution_rad"] = None if self.encoder_bits is None else TWO_PI / 2**self.encoder_bits
        return d


class _SensorState:
    """Per-run memory of a Sensor (previous measured positions, filtered velocities)."""

    def __init__(self, sensor: Sensor, dt: float, x0: np.ndarray):
        self.s = sensor
        self.dt = dt
        self.q = None if sensor.encoder_bits is None else TWO_PI / 2**sensor.encoder_bits
        self.prev = self._pos(x0)
        self.vel = np.array(x0[3:], float)
        self.alpha = math.exp(-TWO_PI * sensor.velocity_filter_hz * dt) if sensor.velocity_filter_hz > 0 else 0.0

    def _pos(self, x: np.ndarray) -> np.ndarray:
        p = np.array(x[:3], float)
        return p if self.q is None else np.round(p / self.q) * self.q

    def measure(self, x: np.ndarray, first: bool) -> np.ndarray:
        pos = self._pos(x)
        if self.s.velocity == "exact":
            vel = x[3:]
        elif first:
            vel = self.vel
        else:
            raw = (pos - self.prev) / self.dt
            self.vel = self.alpha * self.vel + (1 - self.alpha) * raw
            vel = self.vel
        self.prev = pos
        return np.concatenate([pos, vel])


@dataclass
class Trace:
    """Samples of one run; row k is t_k = k dt (the step's time), the last row the final state.

    x: plant state [rad, rad/s]; x_meas: what the runtime received; tau: torques held over
    [t_k, t_k + dt) (the last row repeats the last step's); tau_law: the law's torques before
    guard and saturation; r, r_filtered: residual [torque]; qd, sigma_d: references used by the
    step; mode (0 track, 1 react, 2 fault); faults: latched bits; tau_K: true contact torque at
    t_k; peak_tau_K: max |tau_K| over the substeps of [t_{k-1}, t_k]; impulse: int tau_K dt over
    [t_{k-1}, t_k] [torque s]; onsets: exact times of every contact onset [s]; sigma: true device
    stiffness; tau_J1, tau_J2: true per-side deflection torques T_i(phi_i); work: (input work,
    energy out) [torque rad] since t_0; energy: the plant's mechanical energy.
    """

    dt: float
    t: np.ndarray
    x: np.ndarray
    x_meas: np.ndarray
    tau: np.ndarray
    tau_law: np.ndarray
    r: np.ndarray
    r_filtered: np.ndarray
    qd: np.ndarray
    sigma_d: np.ndarray
    mode: np.ndarray
    faults: np.ndarray
    tau_K: np.ndarray
    peak_tau_K: np.ndarray
    impulse: np.ndarray
    onsets: list[float]
    work: np.ndarray
    t_detect: float | None
    fault_rc: int
    wall_s: float
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_J1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_J2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    energy: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stopped: str | None = None  # why the run ended early (plant left its domain), else None
    qd_all: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))  # q_d .. d4q_d (with commands)
    sd_all: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # sigma_d .. ddsigma_d (with commands)
    refused: list[tuple[int, int]] = field(default_factory=list)  # (step, code) of refused commands


def matched_state(params: Params, qd: np.ndarray, sd: np.ndarray, k_scale: tuple[float, float] = (1.0, 1.0)) -> np.ndarray:
    """The state whose outputs (q, dq, ddq, d3q, sigma, dsigma) equal (qd[0:4], sd[0:2]), tau_K = 0.

    From model (6) by hand: ddq = (2(T1 + T2) - Dq dq - mgd sin q)/M and sigma = 2(sigma1 + sigma2)
    fix the deflections (Newton from the symmetric preload); d3q = (2(sigma1 w1 + sigma2 w2) -
    Dq ddq - mgd cos q dq)/M and dsigma = 2(sigma1' w1 + sigma2' w2), with w_i = dtheta_i - dq,
    are linear in the deflection rates. k_scale: per-side spring factors of the plant.
    """
    p = params
    q, dq, ddq, d3q = (float(v) for v in qd[:4])
    sig, dsig = float(sd[0]), float(sd[1])
    ks = (p.k1 * k_scale[0], p.k2 * k_scale[1])
    tau_link = p.M * ddq + p.Dq * dq + p.mgd * math.sin(q)
    pre = preload_for_stiffness(sig, p, ks[0], ks[1])
    ph = np.array([pre, -pre])
    for _ in range(100):
        s1, s2 = spring_terms(ph[0], p, ks[0]), spring_terms(ph[1], p, ks[1])
        F = np.array([2 * (s1[1] + s2[1]) - tau_link, 2 * (s1[2] + s2[2]) - sig])
        if np.max(np.abs(F)) < 1e-12 * max(1.0, sig):
            break
        ph = ph - np.linalg.solve(np.array([[2 * s1[2], 2 * s2[2]], [2 * s1[3], 2 * s2[3]]]), F)
    else:
        raise ValueError(f"no deflections give sigma = {sig} and link torque {tau_link}: reference out of reach")
    s1, s2 = spring_terms(ph[0], p, ks[0]), spring_terms(ph[1], p, ks[1])
    A = np.array([[2 * s1[2] / p.M, 2 * s2[2] / p.M], [2 * s1[3], 2 * s2[3]]])
    w = np.linalg.solve(A, [d3q + (p.Dq * ddq + p.mgd * math.cos(q) * dq) / p.M, dsig])
    return np.array([ph[0] + q, ph[1] + q, q, w[0] + dq, w[1] + dq, dq])


def substeps(dt: float, h_max: float) -> int:
    """RK4 substeps per control period so that the step is at most h_max [s]."""
    return max(1, int(math.ceil(dt / h_max - 1e-9)))


@dataclass(frozen=True)
class Command:
    """A command of a host to the runtime (vsa2_runtime_command), given between steps k - 1 and k:
    link position q [rad], stiffness sigma [torque/rad], arrival velocity dq [rad/s]."""

    k: int
    q: float
    sigma: float
    dq: float = 0.0


def simulate(plant: Plant, cfg: runtime.RuntimeConfig, precision: str, t_end: float, x0: np.ndarray,
             h_max: float = 2e-5, sensor: Sensor = Sensor(), progress: Callable[[float], None] | None = None,
             commands: list[Command] | None = None) -> Trace:
    """Run the closed loop from x0 for t_end [s] at the runtime's period cfg.dt.

    The plant's RK4 step is dt / ceil(dt / h_max). If the plant leaves its domain (a deflection
    reaches phi_max: only possible if the guard fails), the run stops there and Trace.stopped
    says why. progress(fraction) is called about 20 times. commands (cfg.reference = "command"):
    given before their step (sorted by k); a refused one is recorded in Trace.refused as
    (k, code) and changes nothing; with commands the trace also keeps every derivative of the
    references (Trace.qd_all, sd_all).
    """
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ValueError(f"t_end must be finite and > 0 (got {t_end})")
    dt = float(cfg.dt)
    n = int(round(t_end / dt))
    rl = runtime.load_runtime(precision)
    rt = rl.runtime(cfg, x0)
    integ = Integrator(plant, x0, substeps(dt, h_max))
    sens = None if sensor.exact else _SensorState(sensor, dt, np.asarray(x0, float))
    c = rt.c
    X = np.empty((n + 1, 6))
    XM = np.empty((n + 1, 6))
    TAU = np.empty((n + 1, 2))
    LAW = np.empty((n + 1, 2))
    R = np.empty((n + 1, 2))
    QD = np.empty(n + 1)
    SD = np.empty(n + 1)
    MODE = np.empty(n + 1, dtype=np.int8)
    FAULT = np.empty(n + 1, dtype=np.int16)
    TK = np.empty((n + 1, 3))
    W = np.empty((n + 1, 2))
    stopped = None
    onsets: list[float] = []
    every = max(1, n // 20)
    cmds = sorted(commands or [], key=lambda cm: cm.k)
    QDA = np.zeros((n + 1, 5) if commands is not None else (0, 5))
    SDA = np.zeros((n + 1, 3) if commands is not None else (0, 3))
    refused: list[tuple[int, int]] = []
    j = 0
    t0 = time.perf_counter()
    k = 0
    for k in range(n + 1):
        X[k] = integ.x
        TK[k] = (integ.tau_K, integ.peak_tau_K, integ.impulse)
        W[k] = integ.work
        xm = integ.x if sens is None else sens.measure(integ.x, k == 0)
        XM[k] = xm
        if k == n:
            break
        while j < len(cmds) and cmds[j].k <= k:
            try:
                rt.command(cmds[j].q, cmds[j].sigma, cmds[j].dq)
            except (runtime.CommandRefused, runtime.InvalidCommand) as e:
                refused.append((k, e.code))
            j += 1
        tau = rt.step(xm)
        if commands is not None:
            QDA[k] = tuple(c.qd)
            SDA[k] = tuple(c.sd)
        TAU[k] = tau
        LAW[k] = (c.tau_law[0], c.tau_law[1])
        R[k] = (c.obs.r, c.r_filtered)
        QD[k] = c.qd[0]
        SD[k] = c.sd[0]
        MODE[k] = c.mode
        FAULT[k] = c.faults
        try:
            integ.advance(tau, dt, k * dt)
        except PlantError as e:
            stopped = str(e)
            break
        if integ.t_contact is not None:
            onsets.append(k * dt + integ.t_contact)
        if progress is not None and k % every == 0:
            progress(k / n)
    m = k + 1
    if stopped is None:  # the final row: state at t_n, nothing commanded there
        TAU[n], LAW[n], R[n], QD[n], SD[n], MODE[n], FAULT[n] = TAU[n - 1], LAW[n - 1], R[n - 1], QD[n - 1], SD[n - 1], \
            MODE[n - 1], FAULT[n - 1]
    wall = time.perf_counter() - t0
    detected = bool(c.detected)
    tr = Trace(dt=dt, t=np.arange(m) * dt, x=X[:m], x_meas=XM[:m], tau=TAU[:m], tau_law=LAW[:m], r=R[:m, 0],
               r_filtered=R[:m, 1], qd=QD[:m], sigma_d=SD[:m], mode=MODE[:m], faults=FAULT[:m], tau_K=TK[:m, 0],
               peak_tau_K=TK[:m, 1], impulse=TK[:m, 2], onsets=onsets, work=W[:m], t_detect=float(c.k_detect) * dt if detected else None,
               fault_rc=int(c.fault_rc), wall_s=wall, stopped=stopped)
    if commands is not None:
        QDA[n], SDA[n] = QDA[n - 1], SDA[n - 1]
        tr.qd_all, tr.sd_all, tr.refused = QDA[:m], SDA[:m], refused
    _derived(plant, tr)
    return tr


def _derived(plant: Plant, tr: Trace) -> None:
    """True stiffness, deflection torques and energy along the trace (numpy plant, vectorized)."""
    x = tr.x.T
    tr.sigma = plant.stiffness(x)
    tr.tau_J1, tr.tau_J2 = plant.deflection_torques(x)
    p = plant.params
    b1 = spring_terms(x[0] - x[2], p, 1.0)[0]
    b2 = spring_terms(x[1] - x[2], p, 1.0)[0]
    tr.energy = (0.5 * p.B * (x[3]**2 + x[4]**2) + 0.5 * p.M * x[5]**2 + p.mgd * (1 - np.cos(x[2]))
                 + plant.k[0] * b1**2 + plant.k[1] * b2**2)


class Progress:
    """A one-line progress display for sweeps: `with Progress("rate-study", n) as p: p.tick()`.

    It redraws its line with carriage returns, so it writes only to a terminal (stream, default
    stderr, with isatty() true): a log file or a notebook gets nothing.
    """

    def __init__(self, label: str, total: int, stream: Any = None):
        self.label, self.total, self.done = label, max(1, total), 0
        self.stream = stream or sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.live = bool(isatty and isatty())
        self.t0 = time.perf_counter()

    def __enter__(self) -> "Progress":
        self._show()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.live:
            self.stream.write("\n")
            self.stream.flush()

    def tick(self, note: str = "") -> None:
        """One more item done; `note` (at most 60 characters shown) describes it."""
        self.done += 1
        self._show(note)

    def _show(self, note: str = "") -> None:
        if not self.live:
            return
        el = time.perf_counter() - self.t0
        self.stream.write(f"\r  {self.label}: {self.done}/{self.total} ({el:.1f} s) {note[:60]:<60}")
        self.stream.flush()
