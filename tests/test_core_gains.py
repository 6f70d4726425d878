"""vsa2gen.gains: poles -> Hurwitz coefficients in the C API's order (lowest order first)."""
from __future__ import annotations

import numpy as np
import pytest

from vsa2gen import gains


def _roots(coeffs_ascending) -> np.ndarray:
    return np.sort_complex(np.roots([1.0, *coeffs_ascending[::-1]]))


@pytest.mark.parametrize("q_poles, s_poles", [
    ((-2, -3, -5, -8), (-4, -6)),
    ((-3 + 2j, -3 - 2j, -5, -70), (-4 + 1j, -4 - 1j)),
    ((-1 + 1j, -1 - 1j, -20 + 5j, -20 - 5j), (-0.5, -300)),
])
def test_tracking_gains_have_the_poles(q_poles, s_poles) -> None:
    kq, ks = gains.tracking_gains(q_poles, s_poles)
    assert len(kq) == 4 and len(ks) == 2 and all(isinstance(v, float) for v in kq + ks)
    np.testing.assert_allclose(_roots(kq), np.sort_complex(np.array(q_poles, complex)), rtol=1e-9)
    np.testing.assert_allclose(_roots(ks), np.sort_complex(np.array(s_poles, complex)), rtol=1e-9)
    assert all(v > 0 for v in kq + ks)  # necessary for Hurwitz


def test_repeated_poles_and_known_values() -> None:
    """Hand-expanded: (s+1)^2 (s+10)^2 = s^4 + 22 s^3 + 141 s^2 + 220 s + 100; (s+30)^2 =
    s^2 + 60 s + 900; (s+110)(s+87)(s+23) = s^3 + 220 s^2 + 14101 s + 220110."""
    kq, ks = gains.tracking_gains((-1, -1, -10, -10), (-30, -30))
    assert kq == (100.0, 220.0, 141.0, 22.0) and ks == (900.0, 60.0)
    assert gains.reaction_gains((-110, -87, -23)) == (220110.0, 14101.0, 220.0)
    # Repeated roots are ill-conditioned for numpy.roots (error ~ sqrt(eps)): loose check.
    np.testing.assert_allclose(_roots(kq), [-10, -10, -1, -1], rtol=1e-6)


def test_reaction_gains_have_the_poles() -> None:
    poles = (-23.0, -40 + 30j, -40 - 30j)
    kr = gains.reaction_gains(poles)
    np.testing.assert_allclose(_roots(kr), np.sort_complex(np.array(poles, complex)), rtol=1e-10)


@pytest.mark.parametrize("call, name, fragment", [
    (lambda: gains.tracking_gains((-1, -2, 0, -3), (-1, -2)), "q_poles", "real part < 0"),
    (lambda: gains.tracking_gains((-1, -2, -3, -4), (-1, 2)), "s_poles", "real part < 0"),
    (lambda: gains.tracking_gains((-1, -2, -3, -4), (-1, float("nan"))), "s_poles", "finite"),
    (lambda: gains.tracking_gains((-1, -2, -3 + 1j, -3 + 1j), (-1, -2)), "q_poles", "conjugate"),
    (lambda: gains.tracking_gains((-1, -2, -3 + 1j, -4), (-1, -2)), "q_poles", "conjugate"),
    (lambda: gains.tracking_gains((-1, -2, -3), (-1, -2)), "q_poles", "exactly 4"),
    (lambda: gains.tracking_gains((-1, -2, -3, -4), (-1,)), "s_poles", "exactly 2"),
    (lambda: gains.reaction_gains((-1, -2, -3, -4)), "poles", "exactly 3"),
    (lambda: gains.reaction_gains((-1 + 1e-3j, -2, -3)), "poles", "conjugate"),
    (lambda: gains.reaction_gains((-1j, 1j, -3)), "poles", "real part < 0"),
    (lambda: gains.reaction_gains(5.0), "poles", "sequence"),
])
def test_invalid_poles_name_the_parameter(call, name: str, fragment: str) -> None:
    with pytest.raises(ValueError) as e:
        call()
    assert str(e.value).startswith(name) and fragment in str(e.value), str(e.value)


@pytest.mark.parametrize("poles", [gains.PAPER_TRACKING, gains.FIRMWARE_TRACKING, gains.SIMULATION_TRACKING])
def test_named_pole_sets_place_their_poles(poles) -> None:
    # Independent of np.poly: the roots of the characteristic polynomials are the named poles.
    kq, ks = poles.gains()
    for k, want in ((kq, poles.q), (ks, poles.s)):
        roots = np.roots([1.0, *reversed(k)])
        assert np.allclose(np.sort(roots.real), np.sort(want), rtol=1e-5) and np.allclose(roots.imag, 0, atol=1e-4)
    kr = gains.reaction_gains(gains.PAPER_REACTION)
    assert np.allclose(np.sort(np.roots([1.0, *reversed(kr)]).real), np.sort(gains.PAPER_REACTION))
