"""Complex-step-safe elementary functions and 1-D splines.

OpenMDAO's complex-step partial checks (and complex-step totals) perturb inputs with an imaginary part.
NumPy's ``arctan2``, ``arccos`` and SciPy splines either reject complex input or drop the imaginary part,
silently giving zero derivatives. These helpers evaluate the real part exactly and carry the imaginary
part to first order, f(x + ih) = f(x) + i h f'(x), which is all complex step needs.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


def norm(x, axis=-1):
    """Euclidean norm along `axis`, complex-step safe (``np.linalg.norm`` is not)."""
    return np.sqrt(np.sum(x * x, axis=axis))


def atan2(y, x):
    """arctan2(y, x) for real or complex-step inputs."""
    if np.iscomplexobj(y) or np.iscomplexobj(x):
        yr, xr = np.real(y), np.real(x)
        r2 = xr * xr + yr * yr
        return np.arctan2(yr, xr) + 1j * (xr * np.imag(y) - yr * np.imag(x)) / r2
    return np.arctan2(y, x)


def datan2(y, x):
    """Partials of arctan2(y, x): returns (d/dy, d/dx)."""
    r2 = x * x + y * y
    return x / r2, -y / r2


class Spline1D:
    """Cubic spline of tabulated data y(x) with linear extrapolation beyond the table.

    ``value(x)``, ``deriv(x)`` and ``deriv2(x)`` accept complex-step inputs. Linear extrapolation keeps the
    value and the slope continuous at the table ends, so an optimizer that strays outside the table sees no
    kink. The second derivative is that of the cubic inside the table and 0 outside it (it jumps at the table
    ends unless the spline is 'natural'); at the knots it is continuous, its own derivative is not.
    """

    def __init__(self, x, y, bc_type="not-a-knot"):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.size < 4:
            raise ValueError("Spline1D needs at least 4 table points in a 1-D array")
        if np.any(np.diff(x) <= 0.0):
            raise ValueError("Spline1D table abscissae must be strictly increasing")
        if not np.all(np.isfinite(y)):
            raise ValueError("Spline1D table values must be finite")
        self.x = x
        self.y = y
        self._cs = CubicSpline(x, y, bc_type=bc_type, extrapolate=True)
        self._d1 = self._cs.derivative(1)
        self._d2 = self._cs.derivative(2)
        self._d3 = self._cs.derivative(3)
        self._lo, self._hi = x[0], x[-1]
        self._ylo, self._yhi = self._cs(self._lo), self._cs(self._hi)
        self._slo, self._shi = self._d1(self._lo), self._d1(self._hi)

    def _real_value(self, xr):
        out = self._cs(np.clip(xr, self._lo, self._hi))
        out = np.where(xr < self._lo, self._ylo + self._slo * (xr - self._lo), out)
        return np.where(xr > self._hi, self._yhi + self._shi * (xr - self._hi), out)

    def _real_deriv(self, xr):
        out = self._d1(np.clip(xr, self._lo, self._hi))
        out = np.where(xr < self._lo, self._slo, out)
        return np.where(xr > self._hi, self._shi, out)

    def _real_deriv2(self, xr):
        inside = (xr >= self._lo) & (xr <= self._hi)
        return np.where(inside, self._d2(np.clip(xr, self._lo, self._hi)), 0.0)

    def _real_deriv3(self, xr):
        inside = (xr >= self._lo) & (xr <= self._hi)
        return np.where(inside, self._d3(np.clip(xr, self._lo, self._hi)), 0.0)

    def value(self, x):
        if np.iscomplexobj(x):
            xr = np.real(x)
            return self._real_value(xr) + 1j * np.imag(x) * self._real_deriv(xr)
        return self._real_value(np.asarray(x, dtype=float))

    def deriv(self, x):
        if np.iscomplexobj(x):
            xr = np.real(x)
            return self._real_deriv(xr) + 1j * np.imag(x) * self._real_deriv2(xr)
        return self._real_deriv(np.asarray(x, dtype=float))

    def deriv2(self, x):
        """Second derivative d2y/dx2 (0 in the linear extrapolation beyond the table)."""
        if np.iscomplexobj(x):
            xr = np.real(x)
            return self._real_deriv2(xr) + 1j * np.imag(x) * self._real_deriv3(xr)
        return self._real_deriv2(np.asarray(x, dtype=float))

    __call__ = value
