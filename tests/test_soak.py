"""The soak campaign of `make soak`, short: 10^5 control steps per precision with every fault
kind injected; the invariants (no non-finite torque, |tau| <= tau_max, the true plant's
deflections below phi_max) hold and results/soak.json has exactly the documented keys."""
from __future__ import annotations

import json
from pathlib import Path

from vsa2gen.sim import soak


def test_short_soak(tmp_path: Path) -> None:
    out = tmp_path / "soak.json"
    res = soak.campaign(soak.SoakConfig(steps=100_000), out)
    data = json.loads(out.read_text())
    assert list(data) == ["runs"] and [r["precision"] for r in data["runs"]] == ["f64", "f32"]
    for r, full in zip(data["runs"], res["runs"]):
        assert tuple(r) == soak.RUN_KEYS
        assert r["steps"] == 100_000
        assert set(r["faults_injected"]) == set(soak.KINDS) and all(v > 0 for v in r["faults_injected"].values())
        # nan faults are fatal by design; every one latched, plus the range faults of wraps/spikes
        assert r["faults_latched"] >= r["faults_injected"]["nan"] > 0
        assert 0 < r["lost_samples"] < r["steps"] // 2
        assert soak.violations(full) == [], full
        assert r["nonfinite_outputs"] == 0 and r["max_abs_tau"] <= full["tau_max"]
        assert r["max_abs_deflection_rad"] < full["phi_max_rad"]
