"""Float results carry their accuracy: where the float tracking and reaction laws return VSA2_OK,
their torques are within the documented bound (README, vsa2.h: 2e-3, max-norm relative) of the
double laws evaluated at the same (float-rounded) inputs: on lines that approach the singular
line theta1 = theta2 from both sides (closer to it the float laws return VSA2_E_SINGULAR), and
at random states over the whole domain."""
from __future__ import annotations

import numpy as np
import pytest
from test_core_errors import VALID

from vsa2gen import compiled

BOUND = 2e-3
P = VALID["p"]
KQ, KS, QD, SD, KR = VALID["kq"], VALID["ks"], VALID["qd"], VALID["sd"], VALID["kr"]
# (theta1, q) bases: small deflections like the reported case, and wide antagonistic ones.
BASES = [(0.70327134, 0.70322579), (0.3, 0.2), (0.9, 0.0), (0.5, 0.45), (1.0, 0.1), (-0.4, -0.2)]
RATES = (-0.3401, 0.1842, 1.8779)


def _sweep(law: str):
    l32, l64 = compiled.load("f32"), compiled.load("f64")
    worst, codes = 0.0, set()
    for th1, q in BASES:
        for side in (1.0, -1.0):
            for gap in np.logspace(-1, -7, 61):
                x = np.array([th1, th1 - side * gap, q, *RATES], dtype=np.float32).astype(float)
                if law == "track":
                    rc32, t32 = l32.track(P, KQ, KS, x, QD, SD, check=False)
                    rc64, t64 = l64.track(P, KQ, KS, x, QD, SD, check=False)
                else:
                    rc32, t32 = l32.react(P, KR, 2e5, KS, x, 3.0, SD, check=False)
                    rc64, t64 = l64.react(P, KR, 2e5, KS, x, 3.0, SD, check=False)
                codes.add(rc32)
                if rc32 == 0:
                    assert rc64 == 0, (x, rc64)
                    err = float(np.max(np.abs(t32 - t64)) / np.max(np.abs(t64)))
                    assert err <= BOUND, (law, x.tolist(), err)
                    worst = max(worst, err)
    return worst, codes


@pytest.mark.parametrize("law", ["track", "react"])
def test_float_law_within_bound_near_the_singular_line(law: str) -> None:
    worst, codes = _sweep(law)
    assert codes == {0, -3}  # both regimes reached: OK farther away, SINGULAR close to the line
    assert worst > 1e-4  # the sweep does reach the ill-conditioned states (measured worst 4.6e-4)


def test_float_law_within_bound_at_random_states() -> None:
    """Deflections up to 0.99 phi_max, rates N(0, 3) rad/s, references around the state."""
    l32, l64 = compiled.load("f32"), compiled.load("f64")
    rng = np.random.default_rng(13)
    pm = 2 * np.arcsin(1 / P[0])
    worst, n_ok = 0.0, 0
    for _ in range(3000):
        q = rng.uniform(-1, 1)
        x = np.array([q + rng.uniform(-0.99, 0.99) * pm, q + rng.uniform(-0.99, 0.99) * pm, q,
                      *rng.normal(0, 3, 3)], dtype=np.float32).astype(float)
        sd = np.array([rng.uniform(500, 6000), *rng.normal(0, 500, 2)])
        qd = np.array([q + rng.normal(0, 0.1), *rng.normal(0, 1, 4)])
        rc32, t32 = l32.track(P, KQ, KS, x, qd, sd, check=False)
        rc64, t64 = l64.track(P, KQ, KS, x, qd, sd, check=False)
        if rc32 == 0:
            assert rc64 == 0
            err = float(np.max(np.abs(t32 - t64)) / np.max(np.abs(t64)))
            assert err <= BOUND, (x.tolist(), err)
            worst, n_ok = max(worst, err), n_ok + 1
    assert n_ok > 2900 and worst > 1e-5


def test_reported_state() -> None:
    """The state of the review (float law 11.8 % off the double one with VSA2_OK)."""
    x = np.array([0.70327134, 0.70327101, 0.70322579, -0.3401, 0.1842, 1.8779], dtype=np.float32).astype(float)
    rc32, t32 = compiled.load("f32").track(P, KQ, KS, x, QD, SD, check=False)
    rc64, t64 = compiled.load("f64").track(P, KQ, KS, x, QD, SD, check=False)
    assert rc64 == 0
    assert rc32 == -3 or np.max(np.abs(t32 - t64)) <= BOUND * np.max(np.abs(t64))
