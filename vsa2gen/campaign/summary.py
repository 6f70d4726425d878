"""The campaign JSON (results/campaign-LAW.json) from the records of every draw.

Keys (a contract): law, draws, seed, rate_hz, precision, pass_fraction, criterion_fractions (each
criterion's fraction of draws meeting it), failures (index, parameters, reason, per failed draw,
by index), wall_s, workers; and what is needed to read or rerun it: the factors' distributions,
the nominal preset, the fixed setup, the seeding rule, the parameters' influence, and one column
per factor over all draws (samples), and how close the draws in contact come to the limits
(worst_in_contact). Everything but wall_s and workers depends on (law, draws,
seed, rate, precision) alone.
"""
from __future__ import annotations

from dataclasses import asdict

import numpy as np
from scipy.stats import spearmanr

from .. import __version__
from ..params import Params
from ..sim.design import DESIGN
from ..sim.scenarios._common import jsonable, params_json
from ..sim.scenarios.perturbed import PERTURB_R_COLL, PERTURB_R_FILTER_HZ, PERTURB_REST_TOL
from .draws import FACTOR_NAMES, factors_json
from .evaluate import CRITERIA, R_TOL, Spec
from .execute import Outcome, batch_size

SEEDING = ("draw I of seed S: numpy default_rng(SeedSequence(S, spawn_key=(I,))) (the I-th child of "
           "SeedSequence(S).spawn), then one uniform per factor in the order " + ", ".join(FACTOR_NAMES))


def influence(records: list[dict], nominal: Params) -> list[dict]:
    """Each factor's Spearman rank correlation with the draws' severity (evaluate.severity: the worst
    criterion's ratio to its limit, faults worst), strongest first; plus the pass fraction of the
    draws below and above the factor's median. Severity rather than pass/fail, so the ranking is
    defined also when every draw passes or every draw fails. A factor of a parameter that is 0 in the
    nominal preset changes nothing: its correlation is None (ranked last)."""
    sev = np.array([r["severity"] for r in records])
    ok = np.array([r["passed"] for r in records])
    inert = {name for name, d in factors_json(nominal).items() if d["nominal"] == 0}  # D of the paper preset
    out = []
    for name in FACTOR_NAMES:
        f = np.array([r["parameters"]["factors"][name] for r in records])
        rho = (float(spearmanr(f, sev).statistic) if len(f) > 2 and np.ptp(sev) > 0 and name not in inert
               else None)
        low = f <= np.median(f)
        out.append({"factor": name, "spearman_vs_severity": rho,
                    "pass_fraction_below_median": float(ok[low].mean()) if low.any() else None,
                    "pass_fraction_above_median": float(ok[~low].mean()) if (~low).any() else None})
    return sorted(out, key=lambda d: -abs(d["spearman_vs_severity"] or 0.0))


def worst(records: list[dict]) -> dict:
    """The largest |dq| over the last 0.5 s and |r - tau_K|/|tau_K| at 5 s among the draws that ran
    to 5 s in contact without fault (how close the passing draws come to the limits), with the index."""
    ran = [r for r in records if r["criteria"]["no_fault"] and r["criteria"]["in_contact_at_5s"]]
    out: dict = {}
    for key, limit in (("max_abs_dq_last_0.5s_rad_s", PERTURB_REST_TOL), ("r_final_rel_error", R_TOL)):
        vals = [(r["metrics"][key], r["index"]) for r in ran if r["metrics"][key] is not None]
        v, i = max(vals) if vals else (None, None)
        out[key] = {"value": v, "index": i, "limit": limit}
    return out


def summarise(spec: Spec, outcome: Outcome) -> dict:
    """The campaign JSON (module docstring) of one run."""
    recs = outcome.records
    n = len(recs)
    fails = [r for r in recs if not r["passed"]]
    res = {
        "law": spec.law, "draws": n, "seed": spec.seed, "rate_hz": spec.rate_hz, "precision": spec.precision,
        "pass_fraction": (n - len(fails)) / n, "passed": n - len(fails),
        "criterion_fractions": {c: sum(r["criteria"][c] for r in recs) / n for c in CRITERIA},
        "failures": [{"index": r["index"], "parameters": r["parameters"], "reason": r["reason"],
                      "criteria": r["criteria"], "metrics": r["metrics"]} for r in fails],
        "criteria": {"no_fault": "no latched runtime fault (nonfinite, range, singular) and the plant never left "
                                 "its domain",
                     "in_contact_at_5s": "tau_K != 0 at t = 5 s",
                     "at_rest_at_5s": f"|dq| < {PERTURB_REST_TOL:g} rad/s over the last 0.5 s",
                     "r_within_5pct_of_tau_K": f"|r - tau_K| <= {R_TOL:g} |tau_K| at t = 5 s (r unfiltered)"},
        "factors": factors_json(spec.nominal),
        "nominal": params_json(spec.nominal_name, spec.nominal),
        "controller_model": "nominal (the preset's values, whatever the plant draw)",
        "setup": {"scenario": "perturbed", "t_end_s": DESIGN.t_end, "obstacle": asdict(DESIGN.obstacle),
                  "reaction": False, "r_filter_hz": PERTURB_R_FILTER_HZ, "r_coll": PERTURB_R_COLL,
                  "reference": asdict(DESIGN.ref), "gains": DESIGN.gains_dict(), "h_max_s": DESIGN.h_max},
        "seeding": SEEDING,
        "rerun": f"vsa2gen campaign --law {spec.law} --seed {spec.seed} --rate {spec.rate_hz:g} "
                 f"--precision {spec.precision} --index I",
        "influence": influence(recs, spec.nominal),
        "worst_in_contact": worst(recs),
        "samples": {"index": [r["index"] for r in recs], "passed": [r["passed"] for r in recs],
                    "severity": [r["severity"] for r in recs],
                    **{name: [r["parameters"]["factors"][name] for r in recs] for name in FACTOR_NAMES}},
        "draws_per_task": batch_size(n),
        "version": __version__,
        "wall_s": outcome.wall_s, "workers": outcome.workers,
    }
    return jsonable(res)
