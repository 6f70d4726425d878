"""The sampled closed loop as a map, linearized by finite differences: any law, any obstacle.

One control period maps z = (x, law state) (plant state and, for the robust law, the runtime's
state that feeds back: the Newton start phi*, the link integrator's offset, the spring estimate
and its filters) to the next one: vsa2_step on x (the firmware runtime, compiled C), then the C plant over dt with the torques
held. Its Jacobian by central differences gives the eigenvalues lambda of the sampled loop; the
loop is stable when every |lambda| < 1, and ln|lambda| / dt is the equivalent continuous-time rate.
Nothing is modelled by hand here: this is the loop the simulation runs, linearized numerically
around a rest state it reached by itself.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import runtime
from .loop import substeps
from .plant import Integrator, Plant


# The robust law's runtime fields that carry over from one period to the next (vsa2_runtime), with
# their lengths: Newton start, link integrator, spring factors, the estimate's filter states and the
# model's spring torques of the last step, and the torques of the last step (the estimate's input).
ROBUST_STATE = (("phi_star", 2), ("tau_link", 1), ("kf", 2), ("kf_state", 6), ("tsp", 2), ("tau", 2))
TAU_LINK = 8  # index of tau_link in z


@dataclass(frozen=True)
class Linearization:
    """z_eq: rest state (x, robust-law state); eigenvalues of the one-period map; max_rate_1_s = max ln|lambda|/dt;
    residual: max |F(z_eq) - z_eq| / max(|z_eq|, 1) (how close to a rest state the linearization point
    is, per state relative to its size: torques are hundreds of N mm); frozen: the
    indices into z of law states outside the loop at this point: the map leaves them unchanged
    whatever z is (row e_i), nothing else depends on them (column e_i: the integrator's offset
    while the band sets the torque), or the link integrator while its anti-windup holds it (then
    it only keeps the offset the spring estimate hands it: a family of rest states, one per
    offset). Each is an eigenvalue 1 outside the loop, so they are left out."""

    z_eq: np.ndarray
    eigenvalues: np.ndarray
    max_rate_1_s: float
    residual: float
    frozen: tuple[int, ...] = ()
    jacobian: np.ndarray | None = None  # the one-period map's full Jacobian at z_eq


class SampledLoop:
    """The runtime (configured by cfg, started at x0) and the plant, stepped together from Python."""

    def __init__(self, plant: Plant, cfg: runtime.RuntimeConfig, precision: str, x0: np.ndarray, h_max: float = 2e-5):
        self.rl = runtime.load_runtime(precision)
        self.rt = self.rl.runtime(cfg, x0)
        self.plant, self.dt, self.n_sub = plant, float(cfg.dt), substeps(cfg.dt, h_max)
        self.x = np.array(x0, float)
        # The robust law carries ROBUST_STATE from one period to the next; the paper's law has no
        # state that feeds back (the observer only decides the switch, off here, and the robust
        # law's integrator gate, closed in contact).
        self.nz = 6 + sum(n for _, n in ROBUST_STATE) if cfg.law == "robust" else 6

    def run(self, t: float) -> None:
        """Advance the loop by t [s]."""
        integ = Integrator(self.plant, self.x, self.n_sub)
        for _ in range(int(round(t / self.dt))):
            tau = self.rt.step(integ.x)
            integ.advance(tau, self.dt)
        self.x = integ.x.copy()

    def _law_state(self, c) -> list[float]:
        out: list[float] = []
        for name, n in ROBUST_STATE:
            v = getattr(c, name)
            out += [float(v)] if n == 1 else [float(v[i]) for i in range(n)]
        return out

    def _set_law_state(self, c, z: np.ndarray) -> None:
        i = 6
        for name, n in ROBUST_STATE:
            if n == 1:
                setattr(c, name, float(z[i]))
            else:
                arr = getattr(c, name)
                for j in range(n):
                    arr[j] = float(z[i + j])
            i += n

    def z(self) -> np.ndarray:
        """The loop's current z: plant state (6,) [rad, rad/s], then the robust law's ROBUST_STATE."""
        if self.nz == 6:
            return self.x.copy()
        return np.concatenate([self.x, self._law_state(self.rt.c)])

    def step_map(self, z: np.ndarray) -> np.ndarray:
        """One period from z with the runtime in its current state (a copy: the loop is not advanced)."""
        ffi = self.rl.ffi
        c = ffi.new("vsa2_runtime *")
        ffi.memmove(c, self.rt.c, ffi.sizeof("vsa2_runtime"))
        if self.nz > 6:
            self._set_law_state(c, z)
        xin = ffi.new(f"{self.rl.real}[6]", [float(v) for v in z[:6]])
        tau = ffi.new(f"{self.rl.real}[2]")
        self.rl.lib.vsa2_step(c, xin, tau)
        integ = Integrator(self.plant, z[:6], self.n_sub)
        integ.advance(np.array([tau[0], tau[1]]), self.dt)
        return integ.x if self.nz == 6 else np.concatenate([integ.x, self._law_state(c)])

    def integrator_open(self, z: np.ndarray) -> bool:
        """Whether the robust law's link integrator integrates on the period from z (its anti-windup:
        mode track, the contact torque not limited, |r_filtered| <= r_coll after the step)."""
        ffi = self.rl.ffi
        c = ffi.new("vsa2_runtime *")
        ffi.memmove(c, self.rt.c, ffi.sizeof("vsa2_runtime"))
        self._set_law_state(c, z)
        c.faults = 0
        xin = ffi.new(f"{self.rl.real}[6]", [float(v) for v in z[:6]])
        self.rl.lib.vsa2_step(c, xin, ffi.new(f"{self.rl.real}[2]"))
        return (c.mode == 0 and c.cfg.ki_link > 0 and not (c.faults & 32)
                and not abs(c.r_filtered) > c.cfg.r_coll)

    def linearize(self, rel_step: float = 1e-7) -> Linearization:
        """The one-period map's Jacobian at the current z by central differences (step rel_step
        times max(|z_i|, 1)), and its eigenvalues."""
        z0 = self.z()
        scale = np.maximum(np.abs(z0), 1.0)
        J = np.empty((self.nz, self.nz))
        for i in range(self.nz):
            h = rel_step * scale[i]
            e = np.zeros(self.nz)
            e[i] = h
            J[:, i] = (self.step_map(z0 + e) - self.step_map(z0 - e)) / (2 * h)
        eye = np.eye(self.nz)
        frozen = tuple(i for i in range(6, self.nz)
                       if min(np.max(np.abs(J[i] - eye[i])), np.max(np.abs(J[:, i] - eye[i]))) < 1e-6
                       or (i == TAU_LINK and not self.integrator_open(z0)))
        keep = [i for i in range(self.nz) if i not in frozen]
        lam = np.linalg.eigvals(J[np.ix_(keep, keep)])
        rate = float(np.max(np.log(np.maximum(np.abs(lam), 1e-300)))) / self.dt
        return Linearization(z0, lam, rate, float(np.max(np.abs(self.step_map(z0) - z0) / scale)), frozen, J)
