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


def test_spline_second_derivative_exact_on_cubic_zero_outside_and_complex_step():
    x = np.linspace(0.0, 10.0, 11)
    s = Spline1D(x, 2.0 * x**3 - x + 1.0)
    xs = np.array([0.3, 4.55, 9.9, 10.0])
    assert_allclose(s.deriv2(xs), 12.0 * xs, rtol=1e-10)
    assert_allclose(s.deriv2(np.array([-1.0, 10.5])), [0.0, 0.0], atol=0)   # linear extrapolation
    # complex step of deriv gives deriv2, of deriv2 gives the third derivative (12 for this cubic)
    rng = np.random.default_rng(2)
    xr = rng.uniform(0.05, 9.95, 30)
    xr = xr[np.abs(xr - np.round(xr)) > 1e-3]          # away from the knots, where d3 jumps
    h = 1e-30
    s2 = Spline1D(x, np.sin(x), bc_type="natural")
    assert_allclose(np.imag(s2.deriv(xr + 1j * h)) / h, s2.deriv2(xr), rtol=1e-12, atol=1e-14)
    assert_allclose(np.imag(s.deriv2(xr + 1j * h)) / h, 12.0, rtol=1e-9)
    assert_allclose(np.real(s2.deriv2(xr + 1j * h)), s2.deriv2(xr), rtol=1e-15)
    # a non-cubic: second derivative of the spline of sin on a fine grid ~ -sin
    xf = np.linspace(0.0, 6.0, 601)
    sf = Spline1D(xf, np.sin(xf))
    xm = np.array([1.234, 3.3, 5.01])
    assert_allclose(sf.deriv2(xm), -np.sin(xm), atol=1e-4)
