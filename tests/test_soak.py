"""The soak campaign of `make soak`, short: 10^5 control steps for each law and precision with every
fault kind injected (start offsets with the robust law only: the bumpless start is its feature);
the invariants (no non-finite torque, |tau| <= tau_max, the true plant's deflections below phi_max,
and below phi_guard with the robust law) hold and results/soak.json has exactly the documented keys."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from vsa2gen.sim import soak


def test_short_soak(tmp_path: Path) -> None:
    out = tmp_path / "soak.json"
    # 10 s per run: at 1.5 faults/s of each kind a kind is missing with probability e^-15 (3e-7)
    # for any seed; at make soak's 0.4/s it was e^-4 (2 %), and one seed did miss the spikes.
    res = soak.campaign(soak.SoakConfig(steps=100_000, fault_per_s=1.5), out)
    data = json.loads(out.read_text())
    assert list(data) == ["runs"]
    assert [(r["law"], r["precision"]) for r in data["runs"]] == [("paper", "f64"), ("paper", "f32"),
                                                                   ("robust", "f64"), ("robust", "f32")]
    for r, full in zip(data["runs"], res["runs"]):
        assert tuple(r) == soak.RUN_KEYS
        assert r["steps"] == 100_000
        inj = r["faults_injected"]
        assert set(inj) == set(soak.KINDS)
        assert all(v > 0 for k, v in inj.items() if k != "start_offset")
        assert (inj["start_offset"] > 0) == (r["law"] == "robust")
        # nan faults are fatal by design; every one latched, plus the range faults of wraps/spikes
        assert r["faults_latched"] >= inj["nan"] > 0
        assert 0 < r["lost_samples"] < r["steps"] // 2
        assert soak.violations(full) == [], full
        assert r["nonfinite_outputs"] == 0 and r["max_abs_tau"] <= full["tau_max"]
        assert r["max_abs_deflection_rad"] < (full["phi_guard_rad"] if r["law"] == "robust" else full["phi_max_rad"])


def test_obstacles_lie_ahead_of_the_links_start() -> None:
    """An obstacle drawn behind the link's start (the link would begin inside it: 1.65 rad deep at
    1315 N mm/rad was a 2,170 N mm torque at t = 0) moves to q0 + 0.05 + (q_obs - 0.5); one ahead stays."""
    from vsa2gen.params import PAPER
    from vsa2gen.sim.plant import Obstacle, Plant

    plant = Plant(PAPER, obstacle=Obstacle(q_obs=0.6, stiffness=1315.0, damping=5.0))
    moved, did = soak._obstacle_ahead(plant, 2.2)
    assert did and moved.obstacle.q_obs == pytest.approx(2.2 + 0.05 + 0.1) and moved.obstacle.stiffness == 1315.0
    assert soak._obstacle_ahead(plant, 0.0) == (plant, False)
    assert soak._obstacle_ahead(Plant(PAPER), 2.2)[1] is False
