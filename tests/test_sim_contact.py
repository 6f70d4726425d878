"""Contact-stability analysis: the hand-derived Jacobian against finite differences through the
generated C law, the equilibrium against the closed-loop vector field, and the predicted growth
rate against a closed-loop simulation with the firmware runtime."""
import math

import numpy as np
import pytest

from vsa2gen import gains
from vsa2gen.params import PAPER
from vsa2gen.sim import contact
from vsa2gen.sim.plant import Obstacle

Q_REF, S_REF = math.pi / 2, 3000.0
DEFAULT = gains.tracking_gains((-30, -30, -50, -50), (-50, -50))
PAPER_GAINS = gains.tracking_gains((-1, -1, -10, -10), (-10, -10))


@pytest.mark.parametrize("M, K, D, g", [(0.1, 200.0, 5.0, DEFAULT), (0.1, 1e4, 0.0, DEFAULT),
                                        (1.0, 100.0, 5.0, DEFAULT), (0.1, 10.0, 5.0, PAPER_GAINS),
                                        (10.0, 1.0, 0.0, PAPER_GAINS)])
def test_jacobian_eigenvalues_match_finite_differences(lib64, M, K, D, g) -> None:
    p = PAPER.replace(M=M)
    ob = Obstacle(0.94, K, D)
    kq, ks = g
    eq = contact.equilibrium(p, kq, ks, Q_REF, S_REF, ob)
    assert eq is not None and eq.penetration > 0 and eq.tau_K < 0
    f = contact.closed_loop_rhs(lib64, p, kq, ks, Q_REF, S_REF, ob)
    # The equilibrium solves the closed loop of the numpy plant and the generated C law.
    scale = np.array([1, 1, 1, 1e3, 1e3, 1e3])
    assert np.max(np.abs(f(eq.x)) / scale) < 1e-8
    ev = np.sort_complex(np.linalg.eigvals(contact.jacobian_z(p, kq, ks, eq, ob)))
    ev_fd = np.sort_complex(np.linalg.eigvals(contact.closed_loop_jacobian_fd(f, eq.x)))
    assert np.max(np.abs(ev - ev_fd)) < 1e-4 * np.max(np.abs(ev))


def test_printed_data_unstable_second_preset_stable() -> None:
    ob = Obstacle(0.94, 200.0, 5.0)
    printed = contact.analyse(PAPER, *DEFAULT, Q_REF, S_REF, ob)
    heavy = contact.analyse(PAPER.replace(M=1.0), *DEFAULT, Q_REF, S_REF, ob)
    assert printed is not None and printed.max_real > 50
    assert heavy is not None and heavy.max_real < -1
    # No equilibrium when the law asks more of the springs than they give inside the domain.
    assert contact.equilibrium(PAPER.replace(M=1.0), *DEFAULT, Q_REF, S_REF, Obstacle(0.94, 1e4, 5.0)) is None


def test_predicted_growth_rate_matches_closed_loop_simulation() -> None:
    from vsa2gen.sim.scenarios import contact_stability

    ob = Obstacle(0.94, 200.0, 5.0)
    pt = contact.analyse(PAPER, *DEFAULT, Q_REF, S_REF, ob)
    sim = contact_stability.growth_rate(PAPER, (-30, -30, -50, -50), (-50, -50), ob, 20000.0, "f64", 0.12)
    assert sim["fitted_rate_1_s"] == pytest.approx(pt.max_real, rel=0.1)


def test_equilibrium_rejects_reference_short_of_the_obstacle() -> None:
    with pytest.raises(ValueError, match="q_ref"):
        contact.equilibrium(PAPER, *DEFAULT, 0.5, S_REF, Obstacle(0.94, 100.0))
