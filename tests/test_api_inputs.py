"""Bad arguments of the Python wrappers (vsa2gen.compiled) raise before any C call, naming the
argument: wrong shape (not just size), strings, complex, scalar for vector, unknown keys."""
from __future__ import annotations

import numpy as np
import pytest

from vsa2gen import checks, compiled, params
from vsa2gen.runtime import Reference

P = params.PAPER
X = [0.88, -0.88, 0.0, 0.0, 0.0, 0.0]
KQ, KS, KR = [3.6e5, 6e4, 3700.0, 100.0], [900.0, 60.0], [1e4, 1e3, 100.0]
QD, SD = [0.1, 0, 0, 0, 0], [2000.0, 0, 0]


@pytest.fixture(scope="module")
def lib() -> compiled.Library:
    return compiled.load("f64")


@pytest.mark.parametrize("bad, error, text", [
    (np.array(X).reshape(2, 3), ValueError, "x = [[0.88, -0.88, 0.0], [0.0, 0.0, 0.0]] is invalid: must be an array "
                                            "of shape (6,)"),
    (X[:5], ValueError, "x = [0.88, -0.88, 0.0, 0.0, 0.0] is invalid: must be an array of shape (6,)"),
    (0.88, ValueError, "x = 0.88 is invalid: must be an array of shape (6,) of real numbers (theta1, theta2, q [rad]"),
    ("0.88 -0.88 0 0 0 0", TypeError, "x = '0.88 -0.88 0 0 0 0' is invalid"),
    (np.array(X) + 0j, TypeError, "(real, not complex)"),
    ([0.88, -0.88, 0.0, 0.0, 0.0, None], TypeError, "x = [0.88, -0.88, 0.0, 0.0, 0.0, None] is invalid"),
    ({"q": 0.0}, TypeError, "x = {'q': 0.0} is invalid"),
    ([[0.88], [-0.88, 0.0]], ValueError, "x = [[0.88], [-0.88, 0.0]] is invalid"),
])
def test_state_shape_and_kind(lib: compiled.Library, bad, error, text: str) -> None:
    with pytest.raises(error) as e:
        lib.outputs(P, bad)
    assert text in str(e.value)


def test_every_law_argument_is_named(lib: compiled.Library) -> None:
    good = dict(kq=KQ, ks=KS, x=X, qd=QD, sd=SD)
    for name, value in good.items():
        with pytest.raises(ValueError, match=rf"^{name} = .* is invalid: must be an array of shape \({len(value)},\)"):
            lib.track(P, **{**good, name: np.array(value)[None, :]})  # (1, n): same size, wrong shape
    with pytest.raises(ValueError, match=r"^kR = \[1.0, 2.0\] is invalid: must be a real number"):
        lib.react(P, KR, [1.0, 2.0], KS, X, 0.0, SD)
    with pytest.raises(ValueError, match=r"^r = \[0.0\] is invalid: must be a real number"):
        lib.react(P, KR, 2e5, KS, X, [0.0], SD)
    with pytest.raises(TypeError, match=r"^r = \(1\+2j\) is invalid: must be a real number .*complex"):
        lib.react(P, KR, 2e5, KS, X, 1 + 2j, SD)
    with pytest.raises(TypeError, match=r"^phi = '0.1' is invalid"):
        lib.spring(P, 1, "0.1")
    with pytest.raises(ValueError, match=r"^tau = .* shape \(2,\)"):
        lib.observer(P, 1e3, 1e-3, X).step(X, [1.0, 2.0, 3.0])


def test_params_keys_and_lengths(lib: compiled.Library) -> None:
    d = {k: v for k, v in P.as_dict().items()}
    assert lib.params_check(d) == 0                    # as_dict() (with "units") is accepted
    with pytest.raises(ValueError, match=r"^p\['mass'\] = 1.0 is invalid: must be absent: the fields are r_over_l, k"):
        lib.outputs({**d, "mass": 1.0}, X)
    del d["k2"]
    with pytest.raises(ValueError, match=r"missing k2$"):
        lib.outputs(d, X)
    with pytest.raises(ValueError, match=r"^p = .* shape \(8,\)"):
        lib.outputs(P.as_tuple()[:7], X)
    with pytest.raises(TypeError, match=r"^p\['k1'\] = 'stiff' is invalid"):
        lib.outputs({**P.as_dict(), "k1": "stiff"}, X)
    # Out-of-range values are not a Python error: they are the C code's VSA2_E_RANGE.
    assert lib.params_check(P.as_tuple()[:1] + (-500.0,) + P.as_tuple()[2:]) == -2


def test_reference_parameters_are_length_checked(lib: compiled.Library) -> None:
    ref = Reference()
    qd, sd = lib.reference(ref, 2.5)                    # a dataclass, as the scenarios pass it
    qd2, sd2 = lib.reference([ref.q_init, ref.q_amp, ref.a, ref.t_mid, ref.sigma_init, ref.sigma_drop], 2.5)
    np.testing.assert_array_equal(qd, qd2)
    np.testing.assert_array_equal(sd, sd2)
    assert qd[0] == pytest.approx(ref.q_init + ref.q_amp / 2, rel=1e-15)  # s(t_mid) = 1/2
    assert sd[0] == pytest.approx(ref.sigma_init - ref.sigma_drop, rel=1e-15)  # 4 s (1 - s) = 1
    with pytest.raises(ValueError, match=r"^rp = \[0.0, 1.0, 4.0, 2.5, 3000.0\] is invalid: must be an array of "
                                         r"shape \(6,\) of real numbers \(q_init, q_amp, a, t_mid, sigma_init"):
        lib.reference([0.0, 1.0, 4.0, 2.5, 3000.0], 0.0)
    with pytest.raises(ValueError, match=r"^rp\['t_end'\] = 5 is invalid"):
        lib.reference({**vars(ref), "t_end": 5}, 0.0)
    with pytest.raises(ValueError, match=r"^t = \[0.0, 1.0\] is invalid"):
        lib.reference(ref, [0.0, 1.0])


def test_checks_helpers() -> None:
    assert checks.real_scalar(np.float32(2.5), "v") == 2.5
    assert checks.real_scalar(np.array(3), "v") == 3.0
    assert checks.real_array((1, 2), 2, "v").dtype == np.float64
    assert np.isnan(checks.real_array([np.nan, 1.0], (2,), "v")[0])  # finiteness is the C code's check
    with pytest.raises(ValueError, match=r"^v = \[1.0\] is invalid"):
        checks.real_scalar([1.0], "v")
    with pytest.raises(ValueError, match=r"shape \(2, 2\).*got shape \(4,\)"):
        checks.real_array([1, 2, 3, 4], (2, 2), "A")
