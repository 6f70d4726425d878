"""Short versions of every scenario (the full ones are `make figures`): the JSON contract, and
numbers against expectations that do not come from the simulation itself."""
import json
import math

import numpy as np
import plot_recorder
import pytest

from vsa2gen import cli, params
from vsa2gen.sim import report, scenarios
from vsa2gen.sim.design import DESIGN
from vsa2gen.sim.loop import Sensor
from vsa2gen.sim.options import Options
from vsa2gen.sim.scenarios import initial_error, robustness
from vsa2gen.sim.scenarios._common import stem as stem_of

REGISTRY = scenarios.registry()

COMMON = ("scenario", "params", "gains", "rate_hz", "precision", "metrics")


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("sim")


@pytest.fixture(scope="module")
def ctx(out):
    return Options(out, progress=False)


@pytest.fixture(scope="module")
def results():
    return {}


@pytest.fixture(scope="module", autouse=True)
def drawn():
    """Every figure this module's runs draw (tests/plot_recorder.py)."""
    with pytest.MonkeyPatch.context() as mp:
        yield plot_recorder.record(mp)


def _run(ctx, results, name, **short):
    """Run the registered scenario `name` (shortened) and check its JSON contract (COMMON, METRICS)."""
    res = results[name] = REGISTRY[name].run(ctx, **short)
    keys = REGISTRY[name].metrics
    assert all(k in res for k in COMMON)
    assert res["scenario"] == name
    assert keys and all(k in res["metrics"] for k in keys), set(keys) - set(res["metrics"])
    stem = stem_of(ctx, name)  # NAME, or NAME-robust with --law robust
    on_disk = json.loads((ctx.out_dir / f"{stem}.json").read_text())
    assert on_disk["metrics"].keys() == res["metrics"].keys()
    assert (ctx.out_dir / f"{stem}.png").stat().st_size > 10_000
    return res


def test_registry_matches_cli_names() -> None:
    sub = next(a for a in cli.parser()._subparsers._group_actions[0].choices["simulate"]._actions
               if a.dest == "scenario")
    assert sorted(REGISTRY) == sorted(scenarios.names()) == sorted(set(sub.choices) - {"all"})
    assert list(REGISTRY)[:2] == ["det", "matched"]  # in ORDER, the paper's figure order
    for sc in REGISTRY.values():
        assert sc.title and set(sc.options) <= {"rate_hz", "precision", "preset"} | set(Options.__dataclass_fields__)


def test_det(ctx, results) -> None:
    res = _run(ctx, results, "det")
    m = res["metrics"]
    assert m["nonsingular_off_line"] and m["max_rel_error_vs_closed_form"] < 1e-12
    assert m["max_abs_det_on_singular_line"] < 1e-12 * max(abs(v) for v in m["det_range"])


def test_matched_short(ctx, results) -> None:
    res = _run(ctx, results, "matched", t_end=0.6, integrator_window=(0.3, 0.35))
    m = res["metrics"]
    assert m["max_q_error_rad"] < 1e-3 and m["max_sigma_error"] < 1.0
    assert m["f32"]["max_q_error_rad"] < 2e-3
    assert m["energy_balance_rel_error"] < 1e-9  # energy of the plant = net work of the motors and friction
    assert res["run"]["x0"] and res["run"]["runtime_config"]["dt"] == pytest.approx(1e-3)


def test_initial_error_short_follows_linear_error_dynamics(ctx, results) -> None:
    res = _run(ctx, results, "initial-error", t_end=1.5, high_rate=10000.0)
    fast = res["metrics"]["runs"][2]  # default gains: the error decays as the placed poles say
    assert fast["max_abs_dev_from_linear_theory_q_rad"] < 0.1 * initial_error.INITIAL_Q_ERROR
    slow_hi = res["metrics"]["runs"][1]
    assert slow_hi["max_q_error_rad"] == pytest.approx(slow_hi["linear_theory_max_q_error_rad"], rel=0.1)


def test_collision_short(ctx, results) -> None:
    res = _run(ctx, results, "collision", t_end=3.8)
    m = res["metrics"]
    ref, ob = DESIGN.ref, DESIGN.obstacle
    t_cross = ref.t_mid - math.log(ref.q_amp / (ob.q_obs - ref.q_init) - 1) / ref.a
    assert m["t_contact_s"] == pytest.approx(t_cross, abs=1e-3)
    assert all(m["acceptance"].values())
    assert isinstance(m["in_contact_at_end"], bool) and not m["in_contact_at_end"]
    assert res["obstacle"]["stiffness"] == ob.stiffness and res["sigma_init"] == ref.sigma_init
    assert res["r_coll"] == DESIGN.r_coll


def test_perturbed_short(ctx, results) -> None:
    res = _run(ctx, results, "perturbed", t_end=4.0, m_scan=(1.0,))
    m = res["metrics"]
    assert res["params"]["preset"] == "paper-m1"
    # At rest in contact the residual's steady state is tau_K whatever the model errors (eq. 15).
    assert m["in_contact_at_end"]
    assert abs(m["r_final"] - m["tau_K_final"]) < 0.05 * abs(m["tau_K_final"])
    assert m["paper_preset"]["fault_rc"] != 0  # the printed data diverge under this perturbation


@pytest.mark.parametrize("law", ["robust", "paper"])
def test_commanded(out, results, law) -> None:
    """The host scenario: the generator's references within their limits, the link on the streamed
    path within 1e-3 rad, the watchdog's stop within v/a + a/j + j/s, the contact detected within 10 ms
    without a false alarm, and every command sent while reacting refused with VSA2_E_MODE."""
    res = _run(Options(out / law, progress=False, law=law), results, "commanded")
    m = res["metrics"]
    assert all(v <= 1 + 1e-9 for v in m["limit_ratios"].values()) and m["limit_ratios"]["d4q"] == 1.0
    assert m["max_link_error_streaming_rad"] <= 1e-3
    assert 0 < m["watchdog_rest_after_deadline_s"] <= m["watchdog_bound_s"] and m["stale_set"]
    assert not m["false_alarm"] and 0 <= m["detection_delay_s"] <= 0.010
    assert m["refused_while_reacting"] and m["fault_rc"] == 0
    assert m["max_abs_residual_before_contact"] < 0.01 * res["run"]["runtime_config"]["r_coll"]


def test_rate_study_short(ctx, results) -> None:
    res = _run(ctx, results, "rate-study", rates=(500.0, 1000.0), t_end=0.6, bisect_steps=1)
    rows = res["metrics"]["rows"]
    assert {"rate_hz", "gains", "precision", "max_q_error_rad"} <= rows[0].keys()
    e = {(r["gains"], r["precision"], r["rate_hz"]): r["max_q_error_rad"] for r in rows}
    # Zero-order hold: the error shrinks about in proportion to the period.
    assert 1.4 < e[("default", "f64", 500.0)] / e[("default", "f64", 1000.0)] < 3.0
    assert res["metrics"]["min_rate_hz_1e-3"] == 500.0


def test_robustness_short(ctx, results) -> None:
    cases = (robustness.RobustCase("exact"), robustness.RobustCase("14-bit encoders, exact velocities", Sensor(14)),
             robustness.RobustCase("14-bit encoders, differenced velocities", Sensor(14, "difference")),
             robustness.RobustCase("20-bit encoders, differenced + 100 Hz low-pass", Sensor(20, "difference", 100.0)))
    res = _run(ctx, results, "robustness", t_end=3.0, cases=cases)
    for rows in res["metrics"]["by_preset"].values():
        for r in rows:
            # The runtime's detection equals the documented test |r_filtered| > r_coll on its residual.
            if r["runtime_t_detect_s"] is None or r["offline_t_detect_at_r_coll_s"] == "false alarm":
                continue
            assert r["runtime_t_detect_s"] == pytest.approx(r["offline_t_detect_at_r_coll_s"], abs=1e-9)
        exact = rows[0]
        assert exact["false_alarm_floor"] < 1e-2 and exact["delay_at_lowest_safe_threshold_s"] < 0.01


def test_contact_stability_short(ctx, results) -> None:
    res = _run(ctx, results, "contact-stability", k_grid=(10.0, 1000.0), m_grid=(0.1, 1.0), sim_t_end=0.15)
    m = res["metrics"]
    assert all(c["max_rel_eig_diff"] < 1e-4 for c in m["fd_checks"] if c["equilibrium"])
    assert m["max_real_eig"]["default"][0][0] > 0  # printed M unstable
    sim = m["simulated_growth"]["printed_M"]
    assert sim["fitted_rate_1_s"] == pytest.approx(sim["predicted_max_real_1_s"], rel=0.1)


def test_contact_sweep_short(ctx, results) -> None:
    """The stiff end of the sweep (the full one is make figures): the robust law settles against 1e4
    and 1e5 N mm/rad with its deflections inside the guard, nominal and perturbed; the paper's law
    faults on every row."""
    res = _run(ctx, results, "contact-sweep", t_end=5.0, stiffnesses=(1e4, 1e5))  # the perturbed 1e4 row settles after 3.5 s
    rows = res["metrics"]["rows"]
    assert len(rows) == 8 and {"law", "perturbed", "stiffness", "fault_rc", "settled", "max_abs_deflection_rad",
                               "peak_contact_torque", "q_final_rad"} <= rows[0].keys()
    for r in rows:
        if r["law"] == "robust":
            assert r["settled"] and r["fault_rc"] == 0 and r["max_abs_deflection_rad"] <= DESIGN.phi_guard, r
            assert r["in_contact_at_end"] and "limited" in r["faults"]  # pressing at the band's torque
        else:
            assert r["fault_rc"] != 0 and not r["settled"]
    assert res["metrics"]["acceptance"]["robust_settled_in_every_row_within_phi_guard"]


def test_robust_contact_short(ctx, results) -> None:
    """The robust law's acceptance, the whole matrix (1 and 10 kHz, f64 and f32; about 15 s): sustained
    contact keeps sigma within 2 % and presses with >= 95 % of the band's largest torque at sigma_d (or
    tau_contact_max = 150 within [135, 157.5]); model errors keep q within 1e-3 rad and, for spring
    errors, sigma within 1 % after 1 s."""
    from vsa2gen.sim.plant import spring_terms
    res = _run(ctx, results, "robust-contact")
    m = res["metrics"]
    # The band's largest torque at sigma_d = 3000 against a brute-force search of the band (no edge argument).
    p = params.PAPER
    g = np.linspace(0.05, 1.05, 1501)
    P1, P2 = np.meshgrid(g, -g)
    s1, s2 = spring_terms(P1, p.r_over_l, p.k1), spring_terms(P2, p.r_over_l, p.k2)
    tau, sig = 2 * (s1[1] + s2[1]), 2 * (s1[2] + s2[2])
    near = np.abs(sig - 3000.0) < 5.0
    assert m["band"]["max_tau_J_at_sigma_d"] == pytest.approx(float(tau[near].max()), rel=5e-3)
    assert m["band"]["max_tau_J_at_sigma_d"] == pytest.approx(525.4, abs=0.1)  # the table: 525 N mm
    assert len(m["contact"]) == 24 and len(m["model_error"]) == 12
    for r in m["contact"]:
        assert r["fault_rc"] == 0 and r["at_rest"] and r["in_contact"] and abs(r["sigma_rel_error"]) <= 0.02, r
        if r["tau_contact_max"]:
            assert 135.0 <= r["tau_J"] <= 157.5, r
        else:
            assert r["tau_J_over_band_max"] >= 0.95, r
    for r in m["model_error"]:
        assert r["fault_rc"] == 0 and r["max_q_error_rad"] <= 1e-3, r
        if r["inertia"] == 1.0:
            assert r["max_sigma_rel_error_after_1s"] <= 0.01, r
    assert m["acceptance"] == {"contact_rows_ok": True, "model_rows_ok": True}


def test_report_from_this_run(ctx, results) -> None:
    # Every registered scenario has its short run above (arm2-collision: tests/test_arm_scenario.py,
    # arm-collision: tests/test_arm_mujoco.py).
    assert set(results) == set(REGISTRY) - {"arm2-collision", "arm-collision"}
    path = report.write(ctx.out_dir, results, {k: 1.0 for k in results}, 1.0,
                        {"arm2-collision": "skipped here", "arm-collision": "skipped here"})
    text = path.read_text()
    for name in results:
        assert f"## {name}:" in text and f"![]({name}.png)" in text
    m = results["matched"]["metrics"]
    assert f"{m['f64']['max_q_error_rad']:.3e}" in text  # numbers come from the passed results


def test_cli_runs_one_scenario(out, capsys) -> None:
    assert cli.main(["simulate", "det", "--out", str(out / "cli"), "--quiet", "--precision", "f32"]) == 0
    data = json.loads((out / "cli" / "det.json").read_text())
    assert data["precision"] == "f32" and data["params"]["preset"] == "paper"
    assert cli.main(["simulate", "det", "--out", str(out / "cli"), "--rate", "5"]) == 2  # rate out of range
    assert "rate" in capsys.readouterr().err
    assert "paper-m1" in params.PRESETS and params.PRESETS["paper-m1"].M == 10 * params.PAPER.M
    assert np.isfinite(data["metrics"]["det_at_sigma_init_preload"])


def test_options_travel_in_one_object() -> None:
    ap = cli.parser()
    args = ap.parse_args(["simulate", "det", "--rate", "2000", "--quiet", "--preset", "paper-m1"])
    from vsa2gen.sim import options
    opts = options.from_arguments(args)
    assert opts == Options(rate_hz=2000.0, progress=False, preset="paper-m1")
    # det takes no rate: the option that does not apply is named (what a strict CLI reports).
    assert opts.inapplicable(REGISTRY["det"].options) == ["--rate"]
    assert opts.inapplicable(REGISTRY["matched"].options) == []
    assert Options().inapplicable(()) == []
    with pytest.raises(ValueError, match="rate"):
        Options(rate_hz=5.0)
    with pytest.raises(KeyError, match="paper-m1"):
        Options(preset="nope")


def test_every_figure_names_its_law(drawn, results) -> None:
    """The paper's law (the default) ran above: every title says so (contact-sweep: both laws),
    file names carry no law suffix; the collision legend is the paper's law's (17): q_d frozen."""
    if "collision" not in results:
        pytest.skip("needs this module's scenario runs (run the whole file)")
    for call in drawn:
        if call["path"].parent.name == "robust":  # test_commanded's robust-law run
            continue
        law = {"contact-sweep": "laws paper and robust", "robust-contact": "law robust"}.get(call["path"].stem, "law paper")
        assert law in call["title"] and not call["path"].stem.endswith("-robust"), (call["path"], call["title"])
    collision_fig = next(c for c in drawn if c["path"].name == "collision.png")
    assert "law paper, preset paper" in collision_fig["title"]
    assert "q_d (frozen at detection)" in plot_recorder.labels(collision_fig)
