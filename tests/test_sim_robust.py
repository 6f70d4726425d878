"""The robust law in the simulation (`--law robust`), against the acceptance of the robust law:
short versions of the scenarios, the runtime's defaults for every robust-law field, both rates
(1 kHz and 10 kHz) and both precisions. The long versions are `make figures`."""
from __future__ import annotations

import math

import numpy as np
import plot_recorder
import pytest

from vsa2gen import cli, params
from vsa2gen.runtime import RuntimeConfig
from vsa2gen.sim import report, scenarios
from vsa2gen.sim.design import DESIGN, reference
from vsa2gen.sim.loop import Sensor, matched_state, simulate
from vsa2gen.sim.options import Options
from vsa2gen.sim.plant import Plant
from vsa2gen.sim.scenarios import robustness

REGISTRY = scenarios.registry()
LAW_SCENARIOS = [n for n, sc in REGISTRY.items() if "law" in sc.options]


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("sim_robust")


@pytest.fixture(scope="module", autouse=True)
def drawn():
    """Every figure this module's runs draw (tests/plot_recorder.py)."""
    with pytest.MonkeyPatch.context() as mp:
        yield plot_recorder.record(mp)


def _compares(name: str, res: dict) -> None:
    """Every row of the report's paper-vs-robust table resolves in this result."""
    missing = [path for _, path in REGISTRY[name].compare if report._metric(res, path) is None]
    assert not missing, (name, missing)


def test_every_closed_loop_1dof_scenario_takes_law() -> None:
    assert set(LAW_SCENARIOS) == set(REGISTRY) - {"arm2-collision", "contact-sweep", "robust-contact"}
    assert all(sc.compare for n, sc in REGISTRY.items() if n in LAW_SCENARIOS)


@pytest.mark.parametrize("rate", [1000.0, 10000.0])
def test_matched_tracks_within_a_milliradian_both_precisions(out, rate) -> None:
    res = REGISTRY["matched"].run(Options(out / f"m{rate:g}", rate_hz=rate, law="robust", progress=False),
                                  t_end=3.0, integrator_window=(0.3, 0.35))
    assert res["law"] == "robust" and res["run"]["runtime_config"]["law"] == "robust"
    _compares("matched", res)
    for prec in ("f64", "f32"):
        m = res["metrics"][prec]
        assert m["max_q_error_rad"] <= 1e-3, (prec, m)
        assert m["max_sigma_error"] <= 0.01 * DESIGN.ref.sigma_init  # sigma_d >= 2500: 1 % is >= 25 N mm/rad


@pytest.mark.parametrize("rate", [1000.0, 10000.0])
def test_collision_detects_retracts_and_softens(out, rate) -> None:
    res = REGISTRY["collision"].run(Options(out / f"c{rate:g}", rate_hz=rate, law="robust", progress=False), t_end=3.8)
    m = res["metrics"]
    _compares("collision", res)
    assert m["t_detect_s"] - m["t_contact_s"] <= 10e-3
    assert not m["in_contact_at_end"] and m["max_abs_dq_last_0.5s_rad_s"] < 1e-2
    assert m["sigma_final"] == pytest.approx(DESIGN.sigma_react, rel=0.02)
    assert m["q_final_rad"] < DESIGN.obstacle.q_obs - 0.1  # moved away from the contact


@pytest.mark.parametrize("rate", [1000.0, 10000.0])
def test_perturbed_printed_data_in_contact_at_rest(out, rate) -> None:
    res = REGISTRY["perturbed"].run(Options(out / f"p{rate:g}", rate_hz=rate, law="robust", progress=False),
                                    t_end=5.0, m_scan=(0.1,))
    _compares("perturbed", res)
    pm = res["metrics"]["paper_preset"]  # the printed data (M = 0.1, Dq = 100)
    assert pm["fault_rc"] == 0 and pm["stopped"] is None and not pm["false_alarm_before_contact"]
    assert pm["in_contact_at_end"] and pm["max_abs_dq_last_0.5s_rad_s"] < 1e-2
    assert pm["r_final_rel_error"] <= 0.05


@pytest.mark.parametrize("rate", [1000.0, 10000.0])
def test_14_bit_encoders_with_differenced_velocities(rate) -> None:
    """RuntimeConfig(law='robust', dt=...) with every other field at its default (the contract)."""
    cfg = RuntimeConfig(law="robust", dt=1.0 / rate, ref=DESIGN.ref, reaction_enabled=False)
    qd0, sd0 = reference(DESIGN.ref, 0.0)
    x0 = matched_state(params.PAPER, qd0, sd0)
    tr = simulate(Plant(params.PAPER), cfg, "f64", 5.0, x0, sensor=Sensor(14, "difference"))
    err = float(np.max(np.abs(tr.x[:, 2] - tr.qd)))
    print(f"\n{rate:g} Hz, 14-bit, differenced velocities: max |q - q_d| = {err:.3g} rad")
    assert tr.fault_rc == 0 and err <= 1e-2


def test_robustness_rates_and_cli_runs(out) -> None:
    cases = (robustness.RobustCase("exact"), robustness.RobustCase("14-bit encoders, exact velocities", Sensor(14)),
             robustness.RobustCase("14-bit encoders, differenced velocities", Sensor(14, "difference")),
             robustness.RobustCase("20-bit encoders, differenced + 100 Hz low-pass", Sensor(20, "difference", 100.0)))
    res = REGISTRY["robustness"].run(Options(out / "r", law="robust", progress=False, preset="paper"), t_end=3.0,
                                     cases=cases)
    assert res["metrics"]["cases"][2]["max_q_error_before_contact_rad"] < 1e-2
    # The report's rows index the full case list; this short run has its first four cases.
    assert all(report._metric(res, path) is not None for _, path in REGISTRY["robustness"].compare
               if int(path.split("/")[1]) < len(cases))
    res = REGISTRY["rate-study"].run(Options(out / "rs", law="robust", progress=False), rates=(500.0,), t_end=0.6,
                                     bisect_steps=1)
    assert all(r["max_q_error_rad"] < 1e-3 for r in res["metrics"]["rows"] if r["gains"] == "default")
    _compares("rate-study", res)
    res = REGISTRY["initial-error"].run(Options(out / "ie", law="robust", progress=False), t_end=1.5,
                                        high_rate=2000.0)
    assert res["law"] == "robust" and math.isfinite(res["metrics"]["max_q_error_rad"])
    _compares("initial-error", res)
    assert cli.main(["simulate", "matched", "--law", "robust", "--out", str(out / "cli"), "--quiet"]) == 0


def test_det_and_contact_stability_take_law(out) -> None:
    res = REGISTRY["det"].run(Options(out / "det", law="robust", progress=False))
    m = res["metrics"]
    assert m["matrix"].startswith("J") and m["nonsingular_off_line"] and m["max_rel_error_vs_closed_form"] < 1e-12
    _compares("det", res)
    res = REGISTRY["contact-stability"].run(Options(out / "cs", law="robust", progress=False), k_grid=(0.1, 200.0, 1e6))
    m = res["metrics"]
    _compares("contact-stability", res)
    for rows in m["rest_points"].values():
        for r in rows:
            assert r["in_contact"] and r["max_abs_eig"] < 1.0 and r["rest_residual"] < 1e-6, r
    for c in m["fd_checks"]:  # the nudged loop follows its linearization (J^k dz), and decays
        assert c["linear_prediction_rel_error"] < 0.05, c
        assert c["fitted_decay_rate_1_s"] < 0 and c["predicted_slowest_rate_1_s"] < 0, c


def test_every_figure_names_the_robust_law(drawn) -> None:
    """Runs with --law robust above: title and file name say so; the collision legend is the
    robust law's (it retracts, the paper's law freezes q_d)."""
    drawn_by = {c["path"].name: c for c in drawn}
    if "collision-robust.png" not in drawn_by:
        pytest.skip("needs this module's scenario runs (run the whole file)")
    for call in drawn:
        assert call["path"].stem.endswith("-robust") and "law robust" in call["title"], (call["path"], call["title"])
    assert {"matched-robust.png", "perturbed-robust.png", "det-robust.png", "contact-stability-robust.png",
            "robustness-robust.png", "rate-study-robust.png", "initial-error-robust.png"} <= set(drawn_by)
    labels = plot_recorder.labels(drawn_by["collision-robust.png"])
    assert "q_d (retract path after detection)" in labels and not any("frozen" in x for x in labels)
