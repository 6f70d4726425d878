"""The simulated plant: model (6) of the 1-dof VSA-II arm and a fixed compliant obstacle.

Written from the paper's equations, independently of vsa2gen's symbolic layer and of the
generated C (the controller under test must not check itself): the spring closed forms
below are differentiated by hand, and the integration runs in the hand-written
`plant.c` (fixed-step RK4, double precision), with a numpy twin (`Plant.rhs`) for scipy
reference solutions and for the contact-stability analysis.

Conventions: state x = (theta1, theta2, q, dtheta1, dtheta2, dq) [rad, rad/s], phi_i =
theta_i - q, device stiffness sigma = 2(sigma(phi1) + sigma(phi2)) > 0 (docs/errata.md).
Units are those of the parameter preset (paper: N mm, kg m mm, s).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .. import compiled
from ..params import Params

_HERE = Path(__file__).resolve().parent
PLANT_ERRORS = {-1: "non-finite input or result", -2: "invalid parameter or deflection outside |phi| < phi_max"}


def spring_terms(phi: np.ndarray | float, r_over_l: float, k: float) -> np.ndarray:
    """One side of the transmission at deflection phi [rad]: array (beta, T, sigma, sigma', sigma'').

    Hand-derived closed forms with h = phi/2, s = sin h, c = cos h, rho = R/L,
    w = 1 - rho^2 s^2 and G(h) = asin(rho s): G' = rho c w^-1/2, G'' = rho (rho^2-1) s w^-3/2,
    G''' = rho (rho^2-1) c (1 + 2 rho^2 s^2) w^-5/2, G'''' = rho (rho^2-1) s w^-7/2
    (-(1 + 2 rho^2 s^2) w + 4 rho^2 c^2 w + 5 rho^2 c^2 (1 + 2 rho^2 s^2)); beta^(n) = G^(n)/2^n
    (minus 1/2 for n = 1). Then T = k b0 b1, sigma = k(b1^2 + b0 b2), sigma' = k(3 b1 b2 + b0 b3),
    sigma'' = k(3 b2^2 + 4 b1 b3 + b0 b4). Valid for |phi| < 2 asin(1/rho).
    """
    phi = np.asarray(phi, dtype=float)
    rho = float(r_over_l)
    h = phi / 2
    s, c = np.sin(h), np.cos(h)
    w = 1.0 - rho**2 * s**2
    if np.any(w <= 0) or np.any(np.abs(phi) >= math.pi):
        raise ValueError(f"phi must satisfy |phi| < phi_max = {2 * math.asin(1 / rho):.6f} rad")
    a = rho * (rho**2 - 1)
    g1 = rho * c * w**-0.5
    g2 = a * s * w**-1.5
    g3 = a * c * (1 + 2 * rho**2 * s**2) * w**-2.5
    g4 = a * s * w**-3.5 * (-(1 + 2 * rho**2 * s**2) * w + 4 * rho**2 * c**2 * w
                            + 5 * rho**2 * c**2 * (1 + 2 * rho**2 * s**2))
    b0 = np.arcsin(rho * s) - h
    b1, b2, b3, b4 = g1 / 2 - 0.5, g2 / 4, g3 / 8, g4 / 16
    return np.array([b0, k * b0 * b1, k * (b1**2 + b0 * b2), k * (3 * b1 * b2 + b0 * b3),
                     k * (3 * b2**2 + 4 * b1 * b3 + b0 * b4)])


def symmetric_stiffness(preload: np.ndarray | float, r_over_l: float, k1: float, k2: float) -> np.ndarray:
    """Device stiffness with phi1 = -phi2 = preload [rad]: 2 (sigma_1 + sigma_2)(preload) (sigma is even),
    for the spring constants k1, k2 of the two sides (sigma_i = k_i times a function of phi)."""
    return 2 * spring_terms(preload, r_over_l, k1 + k2)[2]


def preload_for_stiffness(sigma: float, r_over_l: float, k1: float, k2: float) -> float:
    """The symmetric preload p [rad] with 2 (sigma_1 + sigma_2)(p) = sigma (increasing in p > 0). With
    k1 = k2 that is the rest state at q = 0 without gravity; else a start for a Newton solve."""
    from scipy.optimize import brentq

    pm = 2 * math.asin(1 / r_over_l)
    lo = float(symmetric_stiffness(0.0, r_over_l, k1, k2))
    if not sigma > lo:
        raise ValueError(f"sigma must exceed the lowest stiffness 2 (sigma_1 + sigma_2)(0) = {lo:.6g} (got {sigma})")
    return float(brentq(lambda p: float(symmetric_stiffness(p, r_over_l, k1, k2)) - sigma, 0.0, pm * (1 - 1e-9),
                        xtol=1e-14))


@dataclass(frozen=True)
class Obstacle:
    """Fixed compliant obstacle at q_obs [rad], blocking motion towards larger q.

    stiffness [torque/rad] and damping [torque s/rad] of the Kelvin-Voigt contact; the contact
    torque tau_K = -(stiffness delta + damping d delta/dt) for penetration delta = q - q_obs > 0,
    clamped to tau_K <= 0 (the obstacle pushes, never pulls).
    """

    q_obs: float
    stiffness: float
    damping: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.q_obs):
            raise ValueError(f"q_obs must be finite (got {self.q_obs})")
        if not (self.stiffness >= 0 and math.isfinite(self.stiffness)):
            raise ValueError(f"obstacle stiffness must be finite and >= 0 (got {self.stiffness})")
        if not (self.damping >= 0 and math.isfinite(self.damping)):
            raise ValueError(f"obstacle damping must be finite and >= 0 (got {self.damping})")

    def torque(self, q: np.ndarray | float, dq: np.ndarray | float) -> np.ndarray:
        """Contact torque on the link [torque] at q [rad], dq [rad/s]: -(K (q - q_obs) + D dq) while
        penetrating and pushing, else 0 (the obstacle never pulls)."""
        q, dq = np.asarray(q, float), np.asarray(dq, float)
        f = self.stiffness * (q - self.q_obs) + self.damping * dq
        return np.where((q > self.q_obs) & (f > 0), -f, 0.0)


@dataclass(frozen=True)
class Plant:
    """The simulated arm: the true parameters (which may differ from the controller's model).

    params: model (6) parameters (springs params.k1, params.k2); k_scale: factors on them
    (k_i = k_scale[i] * params.k_i, e.g. (1.05, 0.95) for the perturbed scenario); obstacle or None.
    """

    params: Params
    k_scale: tuple[float, float] = (1.0, 1.0)
    obstacle: Obstacle | None = None

    def __post_init__(self) -> None:
        if len(self.k_scale) != 2 or not all(s > 0 and math.isfinite(s) for s in self.k_scale):
            raise ValueError(f"k_scale must be two finite factors > 0 (got {self.k_scale})")

    @property
    def k(self) -> tuple[float, float]:
        """Spring stiffness of side 1 and side 2 [torque/rad] (k_scale applied)."""
        return (self.k_scale[0] * self.params.k1, self.k_scale[1] * self.params.k2)

    def as_dict(self) -> dict[str, Any]:
        """Parameters, spring factors and obstacle (with units), for the JSON."""
        d: dict[str, Any] = {"params": self.params.as_dict(), "k_scale": list(self.k_scale)}
        d["obstacle"] = None if self.obstacle is None else {**asdict(self.obstacle), "q_obs_unit": "rad",
                                                             "stiffness_unit": "torque/rad",
                                                             "damping_unit": "torque s/rad"}
        return d

    # -- numpy twin of plant.c (reference solutions, analysis)
    def contact_torque(self, q: Any, dq: Any) -> np.ndarray:
        """Contact torque [torque] at q, dq (zeros without an obstacle); arrays broadcast."""
        return np.zeros_like(np.asarray(q, float)) if self.obstacle is None else self.obstacle.torque(q, dq)

    def deflection_torques(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-side torques T_i(phi_i) = k_i beta beta' [torque]."""
        x = np.asarray(x, float)
        rl = self.params.r_over_l
        return (spring_terms(x[0] - x[2], rl, self.k[0])[1], spring_terms(x[1] - x[2], rl, self.k[1])[1])

    def stiffness(self, x: np.ndarray) -> np.ndarray:
        """Device stiffness 2(sigma_1(phi1) + sigma_2(phi2)) [torque/rad] of the true springs."""
        x = np.asarray(x, float)
        rl = self.params.r_over_l
        return 2 * (spring_terms(x[0] - x[2], rl, self.k[0])[2] + spring_terms(x[1] - x[2], rl, self.k[1])[2])

    def rhs(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """dx/dt of model (6) with the obstacle's contact torque."""
        p = self.params
        th1, th2, q, dth1, dth2, dq = np.asarray(x, float)
        T1, T2 = self.deflection_torques(x)
        tK = self.contact_torque(q, dq)
        return np.array([dth1, dth2, dq, (tau[0] - p.D * dth1 - 2 * T1) / p.B, (tau[1] - p.D * dth2 - 2 * T2) / p.B,
                         (2 * (T1 + T2) + tK - p.Dq * dq - p.mgd * np.sin(q)) / p.M])

    def energy(self, x: np.ndarray) -> float:
        """Kinetic + spring + gravity energy [torque rad] (the obstacle is external)."""
        p = self.params
        x = np.asarray(x, float)
        rl = p.r_over_l
        b1 = spring_terms(x[0] - x[2], rl, 1.0)[0]
        b2 = spring_terms(x[1] - x[2], rl, 1.0)[0]
        return float(0.5 * p.B * (x[3]**2 + x[4]**2) + 0.5 * p.M * x[5]**2 + p.mgd * (1 - np.cos(x[2]))
                     + self.k[0] * b1**2 + self.k[1] * b2**2)

    def holding_torques(self, x: np.ndarray) -> np.ndarray:
        """Motor torques 2 T_i(phi_i) that keep the motors at rest at x (velocities zero)."""
        T1, T2 = self.deflection_torques(x)
        return 2 * np.array([float(T1), float(T2)])


@lru_cache(maxsize=None)
def _c_lib() -> tuple[Any, Any]:
    spec = compiled.BuildSpec("vsa2_sim_plant", (_HERE / "plant.h",), (_HERE / "plant.c",), (_HERE,))
    return compiled.build(spec, "f64")


class PlantError(RuntimeError):
    """plant.c returned an error (attribute `code`), e.g. a deflection left |phi| < phi_max."""

    def __init__(self, function: str, code: int, t: float | None = None):
        self.code = code
        at = "" if t is None else f" at t = {t:.6f} s"
        super().__init__(f"{function} returned {code} ({PLANT_ERRORS.get(code, 'unknown')}){at}")


class Integrator:
    """The C plant: `advance(tau, dt)` moves the held state by one control period (RK4, ZOH).

    n_sub RK4 steps per call (a substep that reaches the obstacle is split at the contact
    instant). `x` (numpy view of the C state), `work` = (input work, energy out through
    friction and the obstacle) [torque rad] and `tau_K`, `peak_tau_K`, `t_contact`, `impulse` of the last
    call are kept in C buffers so a control loop costs no allocation per sample.
    """

    def __init__(self, plant: Plant, x0: np.ndarray, n_sub: int):
        if not (isinstance(n_sub, int) and n_sub >= 1):
            raise ValueError(f"n_sub must be an integer >= 1 (got {n_sub!r})")
        self.ffi, self.lib = _c_lib()
        self.plant = plant
        self.n_sub = n_sub
        self.c = self.ffi.new("vsa2_plant *")
        p = plant.params
        for name, val in (("r_over_l", p.r_over_l), ("k1", plant.k[0]), ("k2", plant.k[1]), ("B", p.B), ("D", p.D),
                          ("M", p.M), ("Dq", p.Dq), ("mgd", p.mgd)):
            setattr(self.c, name, float(val))
        ob = plant.obstacle
        self.c.obstacle = 0 if ob is None else 1
        if ob is not None:
            self.c.q_obs, self.c.K_obs, self.c.D_obs = ob.q_obs, ob.stiffness, ob.damping
        self.x = np.array(x0, dtype=np.float64).reshape(6).copy()
        self.work = np.zeros(2)
        self.tau = np.zeros(2)
        self._out = np.array([0.0, 0.0, -1.0, 0.0])
        self._cx = self.ffi.from_buffer("double[]", self.x, require_writable=True)
        self._cw = self.ffi.from_buffer("double[]", self.work, require_writable=True)
        self._ct = self.ffi.from_buffer("double[]", self.tau)
        self._co = self.ffi.from_buffer("double[]", self._out, require_writable=True)
        xd = self.ffi.new("double[6]")
        tk = self.ffi.new("double *")
        rc = self.lib.vsa2_plant_rhs(self.c, self._cx, self._ct, xd, tk)
        if rc != 0:
            raise PlantError("vsa2_plant_rhs", rc)
        self._out[:] = (tk[0], abs(tk[0]), -1.0, 0.0)

    @property
    def tau_K(self) -> float:
        """Contact torque at the end of the last advance [torque]."""
        return float(self._out[0])

    @property
    def peak_tau_K(self) -> float:
        """Largest |contact torque| over the substeps of the last advance [torque]."""
        return float(self._out[1])

    @property
    def impulse(self) -> float:
        """Contact impulse int tau_K dt over the last advance [torque s]."""
        return float(self._out[3])

    @property
    def t_contact(self) -> float | None:
        """Offset [s] of the first contact onset within the last advance, None if none."""
        return None if self._out[2] < 0 else float(self._out[2])

    def advance(self, tau: np.ndarray, dt: float, t: float | None = None) -> None:
        """Hold `tau` over dt [s]; raises PlantError (naming t) if the state leaves the model's domain."""
        self.tau[:] = tau
        rc = self.lib.vsa2_plant_advance(self.c, self._cx, self._cw, self._ct, dt, self.n_sub, self._co)
        if rc != 0:
            raise PlantError("vsa2_plant_advance", rc, t)

    def energy(self) -> float:
        """Mechanical energy of the current state [torque rad]: motors, link, gravity, springs."""
        e = self.ffi.new("double *")
        rc = self.lib.vsa2_plant_energy(self.c, self._cx, e)
        if rc != 0:
            raise PlantError("vsa2_plant_energy", rc)
        return float(e[0])

    def rhs(self, x: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, float]:
        """The C right-hand side at (x, tau) (for cross-checks with Plant.rhs)."""
        xa = np.ascontiguousarray(x, dtype=np.float64)
        ta = np.ascontiguousarray(tau, dtype=np.float64)
        xd = np.zeros(6)
        tk = self.ffi.new("double *")
        rc = self.lib.vsa2_plant_rhs(self.c, self.ffi.from_buffer("double[]", xa), self.ffi.from_buffer("double[]", ta),
                                     self.ffi.from_buffer("double[]", xd, require_writable=True), tk)
        if rc != 0:
            raise PlantError("vsa2_plant_rhs", rc)
        return xd, float(tk[0])
