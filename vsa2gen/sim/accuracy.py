"""How accurate is the plant integration? RK4 (plant.c) against scipy's DOP853 at rtol 1e-12.

The reference replays the zero-order-hold torques of a recorded run sample by sample with
the numpy plant (`Plant.rhs`, a second implementation of model (6)) and locates the contact
switches as events (onset delta = 0 going up; release where K delta + D ddelta falls to 0),
so that it integrates only smooth pieces. The RK4 runs the same replay at several step
sizes; the ratio of successive errors gives the observed order of convergence.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .plant import Integrator, Plant


def _reference_step(plant: Plant, x: np.ndarray, tau: np.ndarray, dt: float, rtol: float) -> np.ndarray:
    ob = plant.obstacle
    free = Plant(plant.params, plant.k_scale)  # the same arm without the obstacle
    M = plant.params.M
    if ob is None:
        return solve_ivp(lambda t, z: free.rhs(z, tau), (0.0, dt), x, method="DOP853", rtol=rtol,
                         atol=rtol * 1e-2).y[:, -1]

    def force(z: np.ndarray) -> float:
        return ob.stiffness * (z[2] - ob.q_obs) + ob.damping * z[5]

    on = bool(x[2] > ob.q_obs and force(x) > 0)
    t = 0.0
    z = np.array(x, float)
    for _ in range(1000):
        def f(_t: float, s: np.ndarray, on: bool = on) -> np.ndarray:
            d = free.rhs(s, tau)
            if on:
                d[5] -= force(s) / M
            return d

        def onset(_t: float, s: np.ndarray) -> float:
            return s[2] - ob.q_obs

        def release(_t: float, s: np.ndarray) -> float:
            return force(s)

        ev = release if on else onset
        ev.terminal, ev.direction = True, (-1 if on else 1)  # type: ignore[attr-defined]
        sol = solve_ivp(f, (t, dt), z, method="DOP853", rtol=rtol, atol=rtol * 1e-2, events=ev)
        z, t = sol.y[:, -1], float(sol.t[-1])
        if sol.status != 1 or t >= dt:
            return z
        on = not on
    raise RuntimeError("reference integration: more than 1000 contact switches in one sample")


def integrator_study(plant: Plant, x0: np.ndarray, tau: np.ndarray, dt: float,
                     h_values: tuple[float, ...] = (2e-4, 1e-4, 5e-5, 2e-5, 1e-5),
                     rtol: float = 1e-12) -> dict[str, Any]:
    """Replay torques tau[k] (held over [k dt, (k+1) dt)) from x0; max state errors of RK4 per h.

    Returns {"rows": [{h_s, max_position_error_rad, max_velocity_error_rad_s}], "observed_order"
    (log2 of successive error ratios per halving, velocities), "reference": ..., "wall_s": ...}.
    """
    t0 = time.perf_counter()
    ref = [np.array(x0, float)]
    for k in range(len(tau)):
        ref.append(_reference_step(plant, ref[-1], tau[k], dt, rtol))
    R = np.array(ref)
    t_ref = time.perf_counter() - t0
    rows = []
    for h in h_values:
        n_sub = max(1, int(math.ceil(dt / h - 1e-9)))
        it = Integrator(plant, x0, n_sub)
        X = [it.x.copy()]
        t1 = time.perf_counter()
        for k in range(len(tau)):
            it.advance(tau[k], dt)
            X.append(it.x.copy())
        wall = time.perf_counter() - t1
        err = np.abs(np.array(X) - R).max(axis=0)
        rows.append({"h_s": dt / n_sub, "max_position_error_rad": float(err[:3].max()),
                     "max_velocity_error_rad_s": float(err[3:].max()), "wall_s": wall})
    orders = []
    for a, b in zip(rows, rows[1:]):
        ea, eb = a["max_velocity_error_rad_s"], b["max_velocity_error_rad_s"]
        # At a high rate several h give one substep (h = dt): no order between equal steps.
        same = a["h_s"] == b["h_s"]
        orders.append(math.log(ea / eb) / math.log(a["h_s"] / b["h_s"]) if ea > 0 and eb > 0 and not same else None)
    return {"rows": rows, "observed_order": orders, "samples": len(tau), "dt_s": dt,
            "reference": f"scipy DOP853 rtol {rtol:g}, contact switches as events", "reference_wall_s": t_ref}
