"""The report's verdicts on synthetic numbers: each says "reproduced" only inside its stated
tolerance, says "NOT reproduced" with the numbers outside it, and a number the run did not
produce is never a pass."""
from __future__ import annotations

import math

import pytest

from vsa2gen.sim.scenarios import collision, perturbed
from vsa2gen.sim.verdicts import Check, judge


def test_check_bounds_and_targets() -> None:
    assert Check("e [rad]", 1e-3, 1e-3).passed() and not Check("e [rad]", 1.01e-3, 1e-3).passed()
    assert Check("gap", 0.2, 0.1, at_least=True).passed() and not Check("gap", 0.05, 0.1, at_least=True).passed()
    assert Check("b", 6.0, 2.0, 8.0).passed() and Check("b", 10.0, 2.0, 8.0).passed()
    assert not Check("b", 5.9, 2.0, 8.0).passed() and not Check("b", 10.1, 2.0, 8.0).passed()
    for missing in (None, math.nan, math.inf):
        assert not Check("b", missing, 2.0, 8.0).passed()
    assert Check.condition("no fault", True).passed() and not Check.condition("no fault", False).passed()
    assert not Check.condition("no fault", None).passed()


def test_judge_names_the_numbers() -> None:
    assert judge(Check("e [rad]", 2e-4, 1e-3)) == "reproduced: e [rad] = 0.0002 <= 0.001"
    v = judge(Check("e [rad]", 2e-4, 1e-3), Check("b [deg]", 3.14, 2, 8), note="data not printed")
    assert v == "NOT reproduced: b [deg] = 3.14, outside 8 +- 2; e [rad] = 0.0002 <= 0.001 (data not printed)"
    assert judge(Check("b [deg]", None, 2, 8)) == "NOT reproduced: b [deg] not measured"
    assert judge(Check.condition("in contact", False)) == "NOT reproduced: in contact: no"
    with pytest.raises(ValueError):
        judge()


def _collision(**change) -> dict:
    """Metrics of a run that reproduces Figs. 11-14 (collision_metrics' keys), changed by `change`."""
    m = {"t_contact_s": 2.6, "detection_delay_s": 3e-4, "false_alarm_before_contact": False,
         "peak_contact_torque": 8.62, "bounce_back_deg": 8.5, "rest_distance_from_obstacle_deg": 4.0,
         "sigma_final": 2001.0, "sigma_final_rel_error_to_react": 5e-4, "sigma_settle_time_2pct_s": 3.1,
         "max_residual_error": 0.5, "max_residual_error_vs_ideal_observer": 1e-9, "r_final": 1e-4,
         "max_abs_tau": 400.0, "faults": [], "in_contact_at_end": False, "max_abs_dq_last_0.5s_rad_s": 1e-5}
    m.update(change)
    m["acceptance"] = {"at_rest_out_of_contact": not m["in_contact_at_end"]
                       and m["max_abs_dq_last_0.5s_rad_s"] < collision.REST_DQ}
    return m


def _verdicts(m: dict) -> dict[str, str]:
    return {c["figure"]: c["verdict"] for c in collision.collision_claims(m, 2000.0, 1000.0, 1000.0)}


def test_collision_claims_reproduced_inside_the_tolerances() -> None:
    assert all(v.startswith("reproduced: ") for v in _verdicts(_collision()).values()), _verdicts(_collision())


@pytest.mark.parametrize("figure, change, says", [
    ("Fig. 11", {"bounce_back_deg": 3.1}, "bounce-back [deg] = 3.1, outside 8 +- 2"),
    ("Fig. 11", {"bounce_back_deg": None}, "bounce-back [deg] not measured"),
    ("Fig. 12", {"sigma_final_rel_error_to_react": 0.03}, "|sigma(5 s) - sigma_react| / sigma_react = 0.03 > 0.02"),
    # The robust law's run: 5.81 N mm of lag against an 8.62 N mm peak is not "closely follows".
    ("Fig. 13", {"max_residual_error": 5.81}, "max |r - tau_K| / peak tau_K = 0.674 > 0.2"),
    ("Fig. 13", {"detection_delay_s": 0.012}, "detection delay [s] = 0.012 > 0.01"),
    ("Fig. 13", {"false_alarm_before_contact": True}, "no false alarm: no"),
    ("Fig. 13", {"r_final": -0.5}, "|r(5 s)| / peak tau_K = 0.058 > 0.01"),
    ("Fig. 14", {"in_contact_at_end": True}, "out of contact at 5 s: no"),
    ("Fig. 14", {"max_abs_dq_last_0.5s_rad_s": 0.02}, "max |dq| over the last 0.5 s [rad/s] = 0.02 > 0.001"),
])
def test_collision_claims_not_reproduced_with_the_numbers(figure: str, change: dict, says: str) -> None:
    v = _verdicts(_collision(**change))
    assert v[figure].startswith("NOT reproduced: " + says), v[figure]
    assert all(w.startswith("reproduced: ") for f, w in v.items() if f != figure), v


def _perturbed(**change) -> dict:
    m = {"fault_rc": 0, "stopped": None, "false_alarm_before_contact": False, "in_contact_at_end": True,
         "max_abs_dq_last_0.5s_rad_s": 1e-4, "r_final_rel_error": 0.01}
    m.update(change)
    return m


@pytest.mark.parametrize("change, says", [
    ({"fault_rc": -3}, "no fault: no"), ({"stopped": "phi out of range"}, "no fault: no"),
    ({"in_contact_at_end": False}, "in contact at 5 s: no"),
    ({"max_abs_dq_last_0.5s_rad_s": 0.05}, "max |dq| over the last 0.5 s [rad/s] = 0.05 > 0.01"),
    ({"r_final_rel_error": 0.08}, "|r(5 s) - tau_K| / |tau_K| = 0.08 > 0.05"),
    ({"r_final_rel_error": None}, "|r(5 s) - tau_K| / |tau_K| not measured"),
])
def test_perturbed_fig15_checks(change: dict, says: str) -> None:
    assert judge(*perturbed.fig15_checks(_perturbed())).startswith("reproduced: ")
    assert judge(*perturbed.fig15_checks(_perturbed(**change))).startswith("NOT reproduced: " + says)
