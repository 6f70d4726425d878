"""The estimator of `vsa2gen identify` (docs/identify.md).

Model (6) per side and for the link, with T_i = k_i f(phi_i; r_over_l), f = beta beta':

    motor i:  tau_i = B ddtheta_i + D dtheta_i + 2 k_i f(phi_i)
    link:     2 k1 f(phi_1) + 2 k2 f(phi_2) = M ddq + Dq dq + mgd sin q

Each equation is filtered as a whole by a Gaussian kernel (filters.py: derivatives move onto the
kernel, torques are integrated exactly over their hold intervals), the motor equations with width
sigma_motor, the link equation with the narrower sigma_link (the link's inertia shows only at high
frequency: M w / Dq). Narrower kernels amplify the encoders' quantisation (h'' grows as sigma^-5/2)
into biases of the errors-in-variables kind (docs/identify.md): the defaults keep them below the
reported standard deviations. The weighted residuals of the three equations are minimised over
theta = (r_over_l, k1, k2, B, D, M, Dq, mgd) by scipy's least_squares, the weights being the inverse
residual rms per equation (two passes). The covariance is the sandwich H^-1 S H^-1 with H = J^T J and
S the sum over time blocks (much longer than the kernel) of the outer products of the blocks'
scores J_b^T r_b: it is honest for the filtering's correlation and for unequal noise along the run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..params import ALL_PARAMS, Params
from .filters import Kernel
from .logs import Log
from .spring import f_and_drho

NAMES = tuple(s.name for s in ALL_PARAMS)   # r_over_l, k1, k2, B, D, M, Dq, mgd: theta's order
EQUATIONS = ("motor1", "motor2", "link")
MAX_RELATIVE_STDDEV = 0.2   # above this a parameter is reported as not identifiable


@dataclass(frozen=True)
class FitOptions:
    """sigma_motor, sigma_link: kernel widths [s]; stride: output spacing [samples] (None: a quarter
    third of the narrower kernel); block: time block of the covariance [s]; min_duration [s]."""

    sigma_motor: float = 0.020
    sigma_link: float = 0.012
    stride: int | None = None
    block: float = 0.25
    min_duration: float = 4.0


@dataclass
class _Rows:
    """The fixed regressors of one log at its output centres, and the deflection samples."""

    U: tuple[np.ndarray, np.ndarray]      # filtered motor torques (hold kernel)
    A: tuple[np.ndarray, np.ndarray]      # filtered motor accelerations (h'' * theta)
    V: tuple[np.ndarray, np.ndarray]      # filtered motor rates (h' * theta)
    AQ: np.ndarray
    VQ: np.ndarray
    G: np.ndarray                         # h * sin q
    phi: tuple[np.ndarray, np.ndarray]    # deflection samples (the whole log)
    block: np.ndarray                     # block id of each centre (unique across logs)
    tc: np.ndarray                        # centre times [s]


@dataclass
class Fit:
    """Result: params, stddev and correlation (NAMES order), residual rms per equation [torque],
    rows per equation, blocks, the filtered signals for the report."""

    params: Params
    theta: np.ndarray
    cov: np.ndarray
    residual_rms: dict[str, float]
    rows: int
    blocks: int
    options: FitOptions
    detail: dict = field(default_factory=dict)

    @property
    def stddev(self) -> dict[str, float]:
        """One standard deviation per parameter (the covariance's diagonal), by name."""
        return {n: float(math.sqrt(max(self.cov[i, i], 0.0))) for i, n in enumerate(NAMES)}


class Unidentifiable(ValueError):
    """The logs do not determine some parameter; the message names what is missing."""


def _rows(log: Log, km: Kernel, kl: Kernel, stride: int, block: float, block0: int) -> _Rows:
    # Both kernels report at the same centres: the link kernel is cropped to the motor kernel's range.
    n = log.t.size
    off = km.half - kl.half
    cm = km.centres(n, stride)

    def link(x: np.ndarray, which: str) -> np.ndarray:
        return kl.apply(x, which, 1)[off:off + (cm[-1] - km.half) + 1:stride]

    rows = _Rows(
        U=(km.apply(log.tau1, "hold", stride), km.apply(log.tau2, "hold", stride)),
        A=(km.apply(log.theta1, "ddh", stride), km.apply(log.theta2, "ddh", stride)),
        V=(km.apply(log.theta1, "dh", stride), km.apply(log.theta2, "dh", stride)),
        AQ=link(log.q, "ddh"), VQ=link(log.q, "dh"), G=link(np.sin(log.q), "h"),
        phi=(log.theta1 - log.q, log.theta2 - log.q),
        block=block0 + np.floor((log.t[cm] - log.t[0]) / block).astype(int), tc=log.t[cm])
    rows.link = link  # type: ignore[attr-defined]
    return rows


class Problem:
    """The stacked filtered equations of several logs of one device."""

    def __init__(self, logs: list[Log], options: FitOptions = FitOptions()):
        if not logs:
            raise ValueError("no logs")
        dts = [lg.dt for lg in logs]
        self.dt = dts[0]
        for lg, d in zip(logs, dts):
            if abs(d - self.dt) > 1e-6 * self.dt:
                raise ValueError(f"{lg.name}: sample period {d:.6g} s differs from {logs[0].name}'s {self.dt:.6g} s: "
                                 "the logs of one fit must share their rate")
        self.options = options
        self.km = Kernel.gaussian(options.sigma_motor, self.dt)
        self.kl = Kernel.gaussian(options.sigma_link, self.dt)
        if self.kl.half > self.km.half:
            raise ValueError("sigma_link must not exceed sigma_motor")
        self.stride = options.stride or max(1, int(options.sigma_link / self.dt / 3))
        total = sum(lg.duration for lg in logs)
        if total < options.min_duration:
            raise Unidentifiable(f"too short: {total:.3g} s of data; the fit needs at least {options.min_duration:g} s "
                                 "(about 20 s of an excitation plan, vsa2gen excite)")
        self.rows: list[_Rows] = []
        b0 = 0
        for lg in logs:
            if lg.t.size <= 2 * self.km.half + 1:
                raise Unidentifiable(f"{lg.name}: too short for the equation filter: {lg.t.size} samples, "
                                     f"need more than {2 * self.km.half + 1}")
            r = _rows(lg, self.km, self.kl, self.stride, options.block, b0)
            b0 = int(r.block.max()) + 1
            self.rows.append(r)
        self.n_blocks = b0
        self.logs = logs

    def springs(self, rho: float) -> list[tuple]:
        """Per log: filtered f and df/drho per side, with the motor and the link kernel."""
        out = []
        for r in self.rows:
            sides = []
            for phi in r.phi:
                f, df = f_and_drho(phi, rho)
                sides.append((self.km.apply(f, "h", self.stride), self.km.apply(df, "h", self.stride),
                              r.link(f, "h"), r.link(df, "h")))
            out.append(sides)
        return out

    def equations(self, theta: np.ndarray, jac: bool = False
                  ) -> list[np.ndarray] | tuple[list[np.ndarray], list[np.ndarray]]:
        """Unweighted residuals per equation (3 arrays over all rows) and, with jac, their Jacobians."""
        rho, k1, k2, B, D, M, Dq, mgd = theta
        res = [[], [], []]
        jacs = [[], [], []]
        for r, sides in zip(self.rows, self.springs(rho)):
            (S1, dS1, L1, dL1), (S2, dS2, L2, dL2) = sides
            res[0].append(r.U[0] - B * r.A[0] - D * r.V[0] - 2 * k1 * S1)
            res[1].append(r.U[1] - B * r.A[1] - D * r.V[1] - 2 * k2 * S2)
            res[2].append(2 * k1 * L1 + 2 * k2 * L2 - M * r.AQ - Dq * r.VQ - mgd * r.G)
            if jac:
                z = np.zeros_like(S1)
                jacs[0].append(np.column_stack([-2 * k1 * dS1, -2 * S1, z, -r.A[0], -r.V[0], z, z, z]))
                jacs[1].append(np.column_stack([-2 * k2 * dS2, z, -2 * S2, -r.A[1], -r.V[1], z, z, z]))
                jacs[2].append(np.column_stack([2 * k1 * dL1 + 2 * k2 * dL2, 2 * L1, 2 * L2, z, z, -r.AQ, -r.VQ, -r.G]))
        res = [np.concatenate(x) for x in res]
        return (res, [np.vstack(j) for j in jacs]) if jac else res

    @property
    def blocks(self) -> np.ndarray:
        """The covariance block of every row of one equation (rows of all logs, in order)."""
        return np.concatenate([r.block for r in self.rows])


def _linear_start(prob: Problem, rho: float) -> np.ndarray:
    """The linear parameters at a fixed r_over_l by least squares on the unweighted equations (each
    scaled by its own regressors' size): a start for the nonlinear fit."""
    theta = np.zeros(8)
    theta[0] = rho
    res, jac = prob.equations(np.r_[rho, np.zeros(7)], jac=True)
    blocks = []
    rhs = []
    for r, j in zip(res, jac):
        s = 1.0 / max(np.sqrt(np.mean(j[:, 1:] ** 2)), 1e-300)
        blocks.append(-j[:, 1:] * s)
        rhs.append(r * s)
    sol, *_ = np.linalg.lstsq(np.vstack(blocks), np.concatenate(rhs), rcond=None)
    theta[1:] = sol
    return theta


def torque_scale(prob: Problem, nominal: Params) -> float:
    """Measured over predicted motor torque: the slope of the filtered torques onto what the nominal
    model predicts from the measured motion (1 for a device near the preset, 1e-3 for torques logged in
    a unit 1000x too large)."""
    theta = np.array(nominal.as_tuple())
    num = den = 0.0
    for r, sides in zip(prob.rows, prob.springs(nominal.r_over_l)):
        for i, (S, _, _, _) in enumerate(sides):
            pred = nominal.B * r.A[i] + nominal.D * r.V[i] + 2 * theta[1 + i] * S
            num += float(pred @ r.U[i])
            den += float(pred @ pred)
    return num / den if den > 0 else math.nan


def check_excitation(prob: Problem, quantum: float) -> None:
    """Unidentifiable logs: no motor motion, no link motion, no stiffness change (Unidentifiable)."""
    th1 = np.concatenate([lg.theta1 for lg in prob.logs])
    th2 = np.concatenate([lg.theta2 for lg in prob.logs])
    q = np.concatenate([lg.q for lg in prob.logs])
    need = 20 * quantum
    if max(np.std(th1), np.std(th2)) < need:
        raise Unidentifiable(f"no motor motion (std theta1 {np.std(th1):.2g}, theta2 {np.std(th2):.2g} rad): B, D, k1, "
                             "k2 are not identifiable; record an excitation plan (vsa2gen excite)")
    if np.std(q) < need:
        raise Unidentifiable(f"no link motion (std q {np.std(q):.2g} rad): M, Dq, mgd are not identifiable; "
                             "record an excitation plan (vsa2gen excite)")
    pre = 0.5 * ((th1 - q) - (th2 - q))
    if np.std(pre) < 0.05:
        raise Unidentifiable(f"no stiffness change (the preload (phi1 - phi2)/2 has std {np.std(pre):.2g} rad, "
                             "need >= 0.05): r_over_l is not separable from k1, k2; sweep the preload "
                             "(vsa2gen excite)")


def fit(logs: list[Log], nominal: Params, options: FitOptions = FitOptions(), quantum: float = 2 * math.pi / 2**14,
        tau_scale_limits: tuple[float, float] = (0.2, 5.0)) -> Fit:
    """Identify the parameters of one device from its logs, starting from `nominal` (the preset)."""
    from scipy.optimize import least_squares

    prob = Problem(logs, options)
    check_excitation(prob, quantum)
    scale = torque_scale(prob, nominal)
    if not (tau_scale_limits[0] <= scale <= tau_scale_limits[1]):
        how = f"1/{1 / scale:.0f} of" if 0 < scale < 1 else f"{scale:.3g} times"
        raise Unidentifiable(f"the logged torques are {how} what the preset predicts from the measured motion: "
                             f"tau1, tau2 must be in the preset's torque unit ({nominal.units.split(',')[0]}) "
                             "and the angles in rad")
    theta = _linear_start(prob, nominal.r_over_l)
    w = np.ones(3)
    for _ in range(3):  # weights from the residual rms of the last pass
        def fun(th: np.ndarray) -> np.ndarray:
            return np.concatenate([wi * ri for wi, ri in zip(w, prob.equations(th))])

        def jac(th: np.ndarray) -> np.ndarray:
            _, js = prob.equations(th, jac=True)
            return np.vstack([wi * ji for wi, ji in zip(w, js)])

        lo = np.array([1.0 + 1e-9] + [0.0] * 7)
        lo[7] = -np.inf
        sol = least_squares(fun, np.maximum(theta, lo + 1e-12), jac=jac, bounds=(lo, np.inf), x_scale="jac",
                            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
        theta = sol.x
        res = prob.equations(theta)
        w = np.array([1.0 / max(np.sqrt(np.mean(r * r)), 1e-300) for r in res])
    res, js = prob.equations(theta, jac=True)
    J = np.vstack([wi * ji for wi, ji in zip(w, js)])
    r = np.concatenate([wi * ri for wi, ri in zip(w, res)])
    blocks = np.tile(prob.blocks, 3)
    H_inv = np.linalg.inv(J.T @ J)
    scores = np.zeros((prob.n_blocks, 8))
    np.add.at(scores, blocks, J * r[:, None])
    nb = int(np.count_nonzero(np.any(scores != 0, axis=1)))
    # Neighbouring blocks of one log share the kernel's overlap at their border: their cross terms enter
    # with the Bartlett weight 1/2 (a Newey-West estimate over block scores, lag 1).
    same = np.zeros(prob.n_blocks - 1, bool)
    for r_ in prob.rows:
        same[r_.block[0]:r_.block[-1]] = True
    cross = scores[:-1][same].T @ scores[1:][same]
    meat = (scores.T @ scores + 0.5 * (cross + cross.T)) * (nb / max(nb - 8, 1))
    cov = H_inv @ meat @ H_inv
    params = Params(**dict(zip(NAMES, (float(v) for v in theta))), units=nominal.units)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    # D may be 0; every other parameter must come out with a usable relative precision.
    vague = [f"{n} ({100 * sd[i] / abs(theta[i]):.3g} %)" for i, n in enumerate(NAMES)
             if n != "D" and not sd[i] <= MAX_RELATIVE_STDDEV * abs(theta[i])]
    if vague:
        raise Unidentifiable(f"not identifiable from these logs: {', '.join(vague)} relative stddev above "
                             f"{MAX_RELATIVE_STDDEV:.0%}; record a longer or richer excitation (vsa2gen excite)")
    return Fit(params, theta, cov, {e: float(np.sqrt(np.mean(x * x))) for e, x in zip(EQUATIONS, res)},
               rows=res[0].size, blocks=nb, options=options, detail={"problem": prob, "weights": w})
