import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mdo_ascent.eif import expected_improvement, path_eif


def _eq12(f, s, fmin):
    """Seed eq. 12 written out with math.erf, independent of the implementation."""
    z = (fmin - f) / s
    integral = math.sqrt(math.pi / 2.0) * (1.0 + math.erf(z / math.sqrt(2.0)))   # int_{-inf}^z exp(-x^2/2) dx
    return s / math.sqrt(2.0 * math.pi) * (z * integral + math.exp(-z * z / 2.0))


def test_matches_hand_values():
    # z = 0: EIF = s / sqrt(2 pi)
    assert_allclose(expected_improvement(1.0, 0.5, 1.0), 0.5 / math.sqrt(2 * math.pi), rtol=1e-14)
    # z = 1 (f below f_min by one s): s (Phi(1) + phi(1)) = 0.2 * (0.841344746 + 0.241970725)
    assert_allclose(expected_improvement(0.8, 0.2, 1.0), 0.2 * (0.8413447460685429 + 0.24197072451914337),
                    rtol=1e-12)
    rng = np.random.default_rng(1)
    f, s = rng.normal(size=20), rng.uniform(0.01, 2.0, 20)
    ref = [_eq12(fi, si, 0.3) for fi, si in zip(f, s)]
    assert_allclose(expected_improvement(f, s, 0.3), ref, rtol=1e-12)


def test_zero_error_limit():
    f = np.array([-2.0, 0.0, 1.0])
    assert_allclose(expected_improvement(f, np.zeros(3), 0.0), [2.0, 0.0, 0.0])
    # continuity: tiny s gives nearly the limit
    assert_allclose(expected_improvement(f, np.full(3, 1e-9), 0.0), [2.0, 4e-10, 0.0], atol=1e-9)


def test_eif_grows_with_s_and_with_q():
    q = np.array([1e3, 2e4, 3.5e4, 2e4])
    base = path_eif(q, np.full(4, 0.05))
    assert np.argmax(base) == 2                       # same s everywhere: max q wins
    s = np.array([0.05, 0.05, 0.05, 0.5])
    assert np.argmax(path_eif(q, s)) == 3             # a large error at lower q wins
    assert path_eif(q, s)[3] > base[3]


def test_rejects_bad_input():
    with pytest.raises(ValueError):
        expected_improvement(0.0, -1.0, 0.0)
    with pytest.raises(ValueError, match="dynamic pressure"):
        path_eif(np.zeros(3), np.ones(3))
