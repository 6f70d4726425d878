"""The reference plant: model (6) of the 1-dof VSA-II arm and a fixed compliant obstacle.

The one plant of the simulation, the campaign, the tests, the examples and the fuzz tests. Model
(6) and the integration are hand-written in `plant.c` (fixed-step RK4, double precision) from the
paper's equations, independently of vsa2gen's derivation and of the generated controller (the
controller under test must not check itself); the spring of one side is the registered
geometry's beta(phi) differentiated by CasADi (generated/vsa2_plant_spring.h, see plant_spring.py),
and Python evaluates that same C (`spring_terms`), so Python and C share one source. `Plant.rhs` is
a numpy twin of the C right-hand side for scipy reference solutions and the contact analysis.

Conventions: state x = (theta1, theta2, q, dtheta1, dtheta2, dq) [rad, rad/s], phi_i =
theta_i - q, device stiffness sigma = 2(sigma(phi1) + sigma(phi2)) > 0 (docs/errata.md).
Units are those of the parameter preset (paper: N mm, kg m mm, s).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Sequence, Union

import numpy as np

from .. import compiled
from ..geometry import ACTIVE
from ..params import Params
from ..paths import generated_dir

_HERE = Path(__file__).resolve().parent
PLANT_ERRORS = {-1: "non-finite input or result", -2: "invalid parameter or deflection outside |phi| < phi_max"}
# Length of vsa2_plant.geom (plant.h).
_MAX_GEOM = 4

# The geometry's parameters: a Params (its geometry fields are taken), one value (a geometry with
# one parameter, like the four-bar's R/L) or the values in the geometry's order.
GeometryLike = Union[Params, float, Sequence[float]]


def geometry_values(geom: GeometryLike) -> tuple[float, ...]:
    """The geometry's parameter values of `geom`, in its order (ACTIVE.params)."""
    names = [s.name for s in ACTIVE.params]
    if isinstance(geom, Params):
        vals = tuple(float(getattr(geom, n)) for n in names)
    else:
        vals = tuple(float(v) for v in np.atleast_1d(np.asarray(geom, dtype=float)))
    if len(vals) != len(names):
        raise ValueError(f"geometry {ACTIVE.name} takes {len(names)} parameter(s) ({', '.join(names)}), "
                         f"got {len(vals)}")
    return vals


def _geom(ffi: Any, geom: GeometryLike) -> Any:
    vals = geometry_values(geom)
    return ffi.new("double[4]", list(vals) + [0.0] * (_MAX_GEOM - len(vals)))


def phi_max(geom: GeometryLike) -> float:
    """Deflection limit of the geometry [rad] (four-bar: 2 asin(L/R)); ValueError for parameters
    without a domain."""
    ffi, lib = _c_lib()
    pm, ng = ffi.new("double *"), ffi.new("int *")
    rc = lib.vsa2_plant_phi_max(_geom(ffi, geom), pm, ng)
    if rc != 0:
        raise ValueError(f"geometry {ACTIVE.name} parameters {geometry_values(geom)} have no valid domain "
                         f"({PLANT_ERRORS.get(rc, rc)})")
    return float(pm[0])


def _domain_error(geom: GeometryLike) -> ValueError:
    return ValueError(f"phi must satisfy |phi| < phi_max = {phi_max(geom):.6f} rad")


def spring_terms(phi: np.ndarray | float, geom: GeometryLike, k: float) -> np.ndarray:
    """One side of the transmission at deflection phi [rad]: array (beta, T, sigma, sigma', sigma'')
    (stacked along a first axis of 5 for an array phi), with T = k b0 b1, sigma = k (b1^2 + b0 b2),
    sigma' = k (3 b1 b2 + b0 b3), sigma'' = k (3 b2^2 + 4 b1 b3 + b0 b4), b_n the n-th derivative
    of beta, by the plant's C (plant.c). ValueError outside |phi| < phi_max."""
    ffi, lib = _c_lib()
    ph = np.ascontiguousarray(np.asarray(phi, dtype=float).ravel())
    out = np.zeros((ph.size, 5))
    rc = lib.vsa2_plant_springs(_geom(ffi, geom), float(k), ph.size, ffi.from_buffer("double[]", ph),
                                ffi.from_buffer("double[]", out, require_writable=True))
    if rc != 0:
        raise _domain_error(geom) if rc == -2 else ValueError(f"spring_terms: {PLANT_ERRORS.get(rc, rc)}")
    return out.T.reshape((5, *np.shape(phi)))


def spring_dgeom(phi: np.ndarray | float, geom: GeometryLike) -> tuple[np.ndarray, np.ndarray]:
    """Per unit spring constant: (f, df/dgeom) with f = beta beta' (T = k f) at phi [rad] and
    df/dgeom of shape (n_geom, *phi.shape), the derivatives in the geometry's parameters (fits)."""
    ffi, lib = _c_lib()
    ph = np.ascontiguousarray(np.asarray(phi, dtype=float).ravel())
    n_geom = len(ACTIVE.params)
    out = np.zeros((ph.size, 1 + n_geom))
    rc = lib.vsa2_plant_spring_dgeom(_geom(ffi, geom), ph.size, ffi.from_buffer("double[]", ph),
                                     ffi.from_buffer("double[]", out, require_writable=True))
    if rc != 0:
        raise _domain_error(geom) if rc == -2 else ValueError(f"spring_dgeom: {PLANT_ERRORS.get(rc, rc)}")
    shape = np.shape(phi)
    return out[:, 0].reshape(shape), out[:, 1:].T.reshape((n_geom, *shape))


class Spring:
    """The plant's spring for one set of geometry parameters, for scalar calls in hot loops (about
    1 us a call, against ~20 us for spring_terms' array path): `terms(phi, k)` is the tuple
    (beta, T, sigma, sigma', sigma'') of spring_terms, ValueError outside the domain."""

    def __init__(self, geom: GeometryLike):
        self._ffi, self._lib = _c_lib()
        self.geom = geometry_values(geom)
        self._g = _geom(self._ffi, geom)
        self._phi = self._ffi.new("double[1]")
        self._out = self._ffi.new("double[5]")

    def terms(self, phi: float, k: float) -> tuple[float, float, float, float, float]:
        """(beta, T, sigma, sigma', sigma'') at deflection phi [rad] for spring constant k [torque/rad]."""
        self._phi[0] = phi
        rc = self._lib.vsa2_plant_springs(self._g, k, 1, self._phi, self._out)
        if rc != 0:
            raise _domain_error(self.geom) if rc == -2 else ValueError(f"Spring.terms: {PLANT_ERRORS.get(rc, rc)}")
        o = self._out
        return o[0], o[1], o[2], o[3], o[4]


def symmetric_stiffness(preload: np.ndarray | float, geom: GeometryLike, k1: float, k2: float) -> np.ndarray:
    """Device stiffness with phi1 = -phi2 = preload [rad]: 2 (sigma_1 + sigma_2)(preload) (sigma is even),
    for the spring constants k1, k2 of the two sides (sigma_i = k_i times a function of phi)."""
    return 2 * spring_terms(preload, geom, k1 + k2)[2]


def preload_for_stiffness(sigma: float, geom: GeometryLike, k1: float, k2: float) -> float:
    """The symmetric preload p [rad] with 2 (sigma_1 + sigma_2)(p) = sigma (increasing in p > 0). With
    k1 = k2 that is the rest state at q = 0 without gravity; else a start for a Newton solve."""
    from scipy.optimize import brentq

    pm = phi_max(geom)
    lo = float(symmetric_stiffness(0.0, geom, k1, k2))
    if not sigma > lo:
        raise ValueError(f"sigma must exceed the lowest stiffness 2 (sigma_1 + sigma_2)(0) = {lo:.6g} (got {sigma})")
    return float(brentq(lambda p: float(symmetric_stiffness(p, geom, k1, k2)) - sigma, 0.0, pm * (1 - 1e-9),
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
        p = self.params
        return (spring_terms(x[0] - x[2], p, self.k[0])[1], spring_terms(x[1] - x[2], p, self.k[1])[1])

    def stiffness(self, x: np.ndarray) -> np.ndarray:
        """Device stiffness 2(sigma_1(phi1) + sigma_2(phi2)) [torque/rad] of the true springs."""
        x = np.asarray(x, float)
        p = self.params
        return 2 * (spring_terms(x[0] - x[2], p, self.k[0])[2] + spring_terms(x[1] - x[2], p, self.k[1])[2])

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
        b1 = spring_terms(x[0] - x[2], p, 1.0)[0]
        b2 = spring_terms(x[1] - x[2], p, 1.0)[0]
        return float(0.5 * p.B * (x[3]**2 + x[4]**2) + 0.5 * p.M * x[5]**2 + p.mgd * (1 - np.cos(x[2]))
                     + self.k[0] * b1**2 + self.k[1] * b2**2)

    def holding_torques(self, x: np.ndarray) -> np.ndarray:
        """Motor torques 2 T_i(phi_i) that keep the motors at rest at x (velocities zero)."""
        T1, T2 = self.deflection_torques(x)
        return 2 * np.array([float(T1), float(T2)])


@lru_cache(maxsize=None)
def _c_lib() -> tuple[Any, Any]:
    spec = compiled.BuildSpec("vsa2_sim_plant", (_HERE / "plant.h",), (_HERE / "plant.c",), (_HERE, generated_dir()))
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
        self.c.geom = list(geometry_values(p)) + [0.0] * (_MAX_GEOM - len(ACTIVE.params))
        for name, val in (("k1", plant.k[0]), ("k2", plant.k[1]), ("B", p.B), ("D", p.D),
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

    def push(self, torque: float) -> None:
        """Hold an external torque on the link [torque] from the next advance on (0 ends it): a
        push by a person or a tool, which the controller sees only through its residual."""
        if not math.isfinite(torque):
            raise ValueError(f"push torque must be finite (got {torque})")
        self.c.tau_ext = float(torque)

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
