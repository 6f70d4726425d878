"""The arm2-collision closed loop (shortened to the collision and the rest after it)."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from vsa2gen import compiled, params
from vsa2gen.arm import plant, scenario


@pytest.fixture(scope="module")
def result(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("arm2")
    sc = dataclasses.replace(scenario.Scenario(), duration=3.3)
    return scenario.run(out, None, "f64", scenario=sc), out


def test_outputs_and_keys(result) -> None:
    res, out = result
    assert json.loads((out / "arm2-collision.json").read_text()) == res
    assert (out / "arm2-collision.png").stat().st_size > 10_000
    assert {"scenario", "params", "gains", "rate_hz", "precision", "metrics"} <= set(res)
    assert res["scenario"] == "arm2-collision" and res["rate_hz"] == 1000.0 and res["precision"] == "f64"
    for key in ("t_contact_s", "t_detect_s", "residual_angle_deg", "in_contact_at_end", "sigma_final"):
        assert key in res["metrics"]


def test_collision_detected_reacted_and_softened(result) -> None:
    m = result[0]["metrics"]
    assert not m["false_alarm"]
    # contact from the plant's geometry: the post is placed where the reference meets it at 2.6 s
    assert 2.5 < m["t_contact_s"] < 2.65
    assert 0 <= m["t_detect_s"] - m["t_contact_s"] <= 0.010
    # the residual vector points along the true contact torque J^T F n
    assert m["residual_angle_deg"] < 5.0
    assert not m["in_contact_at_end"] and m["clearance_at_end_mm"] > 1.0
    assert max(abs(v) for v in m["dq_final_rad_s"]) < 1e-2
    # every joint softened to its lowest feasible level, from the 1500-2000 of free motion
    for s, low in zip(m["sigma_final"], m["sigma_low"]):
        assert abs(s - low) <= 0.02 * low and low < 1000.0
    assert m["min_deflection_margin_rad"] > 0  # never left |phi| < phi_max
    assert m["max_q_error_before_contact_rad"] < 1e-3


def test_lowest_feasible_sigma_holds_the_torque() -> None:
    """Independent check with the plant's own spring formula: at the returned stiffness the
    joint carries tau with phi2 = -phi_min."""
    one, p1 = compiled.load("f64"), params.Params(Dq=1.0)
    tau, phi_min = 120.0, 0.3
    sigma = scenario.lowest_feasible_sigma(one, p1, tau, phi_min)
    lo, hi = phi_min, 1.2
    for _ in range(80):  # phi1 from the torque balance, with the plant's T
        mid = 0.5 * (lo + hi)
        bal = 2 * (plant.spring_T(np.array(mid), 1.75, 500.0) + plant.spring_T(np.array(-phi_min), 1.75, 500.0))
        lo, hi = (mid, hi) if bal < tau else (lo, mid)
    phi1 = 0.5 * (lo + hi)
    h = 1e-6
    sig = lambda ph: float((plant.spring_T(np.array(ph + h), 1.75, 500.0)  # noqa: E731
                            - plant.spring_T(np.array(ph - h), 1.75, 500.0)) / (2 * h))
    assert math.isclose(sigma, 2 * (sig(phi1) + sig(-phi_min)), rel_tol=1e-6)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="precision"):
        scenario.run(Path("/nonexistent"), None, "f16")
    with pytest.raises(ValueError, match="rate_hz"):
        scenario.run(Path("/nonexistent"), -5.0, "f64")
