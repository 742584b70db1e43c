import numpy as np
from numpy.testing import assert_allclose

from mdo_ascent.cs_math import Spline1D, atan2, datan2, norm


def test_atan2_complex_step_matches_analytic():
    rng = np.random.default_rng(0)
    y, x = rng.normal(size=50), rng.normal(size=50)
    h = 1e-30
    dy, dx = datan2(y, x)
    assert_allclose(np.real(atan2(y + 0j, x)), np.arctan2(y, x), rtol=1e-15)
    assert_allclose(np.imag(atan2(y + 1j * h, x)) / h, dy, rtol=1e-12)
    assert_allclose(np.imag(atan2(y, x + 1j * h)) / h, dx, rtol=1e-12)


def test_norm_complex_step():
    x = np.array([[3.0, 4.0, 12.0]])
    assert_allclose(norm(x), [13.0])
    h = 1e-30
    xc = x.astype(complex)
    xc[0, 0] += 1j * h
    assert_allclose(np.imag(norm(xc)) / h, [3.0 / 13.0], rtol=1e-14)


def test_spline_exact_on_cubic_and_linear_extrapolation():
    x = np.linspace(0.0, 10.0, 11)
    s = Spline1D(x, 2.0 * x**3 - x + 1.0)
    xs = np.array([0.3, 4.55, 9.9])
    assert_allclose(s(xs), 2.0 * xs**3 - xs + 1.0, rtol=1e-12)
    assert_allclose(s.deriv(xs), 6.0 * xs**2 - 1.0, rtol=1e-10)
    # beyond the table: straight lines with the end slopes
    assert_allclose(s(np.array([12.0])), s(np.array([10.0])) + 2.0 * s.deriv(np.array([10.0])))
    assert_allclose(s.deriv(np.array([-5.0])), s.deriv(np.array([0.0])))
    h = 1e-30
    assert_allclose(np.imag(s(xs + 1j * h)) / h, s.deriv(xs), rtol=1e-12)


def test_spline_rejects_bad_tables():
    import pytest
    with pytest.raises(ValueError, match="increasing"):
        Spline1D([0, 2, 1, 3], [0, 1, 2, 3])
    with pytest.raises(ValueError, match="finite"):
        Spline1D([0, 1, 2, 3], [0, np.nan, 2, 3])
