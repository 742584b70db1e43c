"""The fitted Kriging predictor rebuilt from SMT's parameters, in NumPy (`kriging` fits it).

`KrigingPredictor`: the predictor rebuilt from the model's parameters (beta, gamma, theta, normalisation,
regression terms) with its value, gradient and Hessian and the variance s'^2 with its gradient; checked
against SMT's predict_values / predict_derivatives / predict_variances in tests/surrogates. SMT gives no
second derivatives (and no derivatives at all for a quadratic trend), which the stability criterion needs
(dC_L/dM and dC_L/dalpha are outputs). `kernel_1d` and `_regression` are its correlation factors and trend
terms; `PointCache` keeps its last results per point set.
"""
from __future__ import annotations

import numpy as np
from scipy import linalg

#: the correlation kernels whose predictor has the second derivatives the stability criterion needs
SMOOTH_KERNELS = ("squar_exp", "matern52", "matern32")

_SQ3, _SQ5 = np.sqrt(3.0), np.sqrt(5.0)


def kernel_1d(corr, theta, d, order=2):
    """One factor g(d) of SMT's product correlation and its derivatives up to ``order`` (<= 3) in the
    standardised difference d: [g, g', g'', g'''][:order + 1].

    squar_exp: g = exp(-theta d^2); matern52: (1 + sqrt5 t + 5/3 t^2) exp(-sqrt5 t); matern32:
    (1 + sqrt3 t) exp(-sqrt3 t), with t = theta |d| (SMT's conventions)."""
    a = theta
    if corr == "squar_exp":
        g = np.exp(-a * d * d)
        terms = (lambda: -2.0 * a * d * g, lambda: (4.0 * a * a * d * d - 2.0 * a) * g,
                 lambda: (12.0 * a * a * d - 8.0 * a**3 * d**3) * g)
    elif corr == "matern52":
        t = a * np.abs(d)
        e = np.exp(-_SQ5 * t)
        g = (1.0 + _SQ5 * t + 5.0 / 3.0 * t * t) * e
        terms = (lambda: -5.0 / 3.0 * a * a * d * (1.0 + _SQ5 * t) * e,
                 lambda: -5.0 / 3.0 * a * a * (1.0 + _SQ5 * t - 5.0 * t * t) * e,
                 lambda: 25.0 / 3.0 * a**4 * d * (3.0 - _SQ5 * t) * e)
    elif corr == "matern32":
        t = a * np.abs(d)
        e = np.exp(-_SQ3 * t)
        g = (1.0 + _SQ3 * t) * e
        terms = (lambda: -3.0 * a * a * d * e, lambda: -3.0 * a * a * (1.0 - _SQ3 * t) * e,
                 lambda: 3.0 * _SQ3 * a**3 * np.sign(d) * (2.0 - _SQ3 * t) * e)
    else:
        raise ValueError(f"kernel {corr!r} is not twice differentiable; use one of {SMOOTH_KERNELS}")
    return [g] + [term() for term in terms[:order]]     # only the derivatives asked for are computed


def _regression(poly, z, order):
    """SMT's regression basis f(z) (m, p) and its derivatives df (m, p, nx), d2f (m, p, nx, nx)."""
    m, nx = z.shape
    cols, dcols, d2cols = [np.ones(m)], [np.zeros((m, nx))], [np.zeros((m, nx, nx))]
    if poly in ("linear", "quadratic"):
        for k in range(nx):
            cols.append(z[:, k])
            dk = np.zeros((m, nx))
            dk[:, k] = 1.0
            dcols.append(dk)
            d2cols.append(np.zeros((m, nx, nx)))
    if poly == "quadratic":
        for k in range(nx):
            for j in range(k, nx):                         # SMT order: x_k * x[k:]
                cols.append(z[:, k] * z[:, j])
                dk = np.zeros((m, nx))
                dk[:, k] += z[:, j]
                dk[:, j] += z[:, k]
                dcols.append(dk)
                h = np.zeros((m, nx, nx))
                h[:, k, j] += 1.0
                h[:, j, k] += 1.0
                d2cols.append(h)
    out = [np.stack(cols, axis=1)]
    if order >= 1:
        out.append(np.stack(dcols, axis=1))
    if order >= 2:
        out.append(np.stack(d2cols, axis=1))
    return out


class PointCache:
    """The last ``size`` results of a pure function of arrays, keyed by exact array contents.

    The ODE components call the same predictor several times at the same nodes (compute, then
    compute_partials at the same point; the three phases in turn; speed, its slope and curvature): a hit
    returns the stored result, which callers must not modify."""

    def __init__(self, size=8):
        self.size = int(size)
        self._items = {}

    @staticmethod
    def key(*parts):
        """A hashable key: arrays by dtype, shape and bytes, anything else as is."""
        return tuple((a.dtype.str, a.shape, a.tobytes()) if isinstance(a, np.ndarray) else a for a in parts)

    def get(self, key):
        return self._items.get(key)

    def put(self, key, value):
        self._items.pop(key, None)
        self._items[key] = value                    # dicts keep insertion order: the oldest goes first
        while len(self._items) > self.size:
            self._items.pop(next(iter(self._items)))
        return value


class KrigingPredictor:
    """A fitted SMT KRG model's predictor in NumPy, with derivatives (physical input units).

    mean(x) = y_mean + y_std [f(z) beta + r(z) gamma],  z = (x - X_offset) / X_scale,
    r_i(z) = prod_k g_k(z_k - Z_ik),
    s'^2(x) = sigma2 [1 - r^T R^-1 r + u^T (F^T R^-1 F)^-1 u],  u = F^T R^-1 r - f.

    The variance is computed with SMT's factors (R = C C^T, C^-1 F = Q G). Note: SMT 2.15's own
    ``predict_variances`` solves G^T v = ... with ``solve_triangular(G.T, ...)`` without ``lower=True``, i.e.
    with the wrong triangle, so for linear and quadratic trends its variance is slightly wrong (1e-3
    relative on the aero samples); for a constant trend (G is 1 x 1) the two agree to round-off.
    """

    def __init__(self, model):
        corr = model.options["corr"]
        if corr not in SMOOTH_KERNELS:
            raise ValueError(f"KrigingPredictor: kernel {corr!r} is not twice differentiable; "
                             f"use one of {SMOOTH_KERNELS}")
        self.corr, self.poly = corr, model.options["poly"]
        self.theta = np.asarray(model.optimal_theta, dtype=float).ravel()
        self.x_offset = np.asarray(model.X_offset, dtype=float).ravel()
        self.x_scale = np.asarray(model.X_scale, dtype=float).ravel()
        self.y_mean = float(np.ravel(model.y_mean)[0])
        self.y_std = float(np.ravel(model.y_std)[0])
        self.Z = np.asarray(model.X_norma, dtype=float)
        par = model.optimal_par
        self.beta = np.asarray(par["beta"], dtype=float).ravel()
        self.gamma = np.asarray(par["gamma"], dtype=float).ravel()
        self.sigma2 = float(np.ravel(par["sigma2"])[0])
        self._C, self._Ft, self._G = par["C"], par["Ft"], par["G"]
        self.nx = self.Z.shape[1]

    def _corr(self, z, order):
        """r (m, n), dr (m, n, nx), d2r (m, n, nx, nx) in standardised coordinates."""
        d = z[:, None, :] - self.Z[None, :, :]
        gs = [kernel_1d(self.corr, self.theta[k], d[..., k], order) for k in range(self.nx)]

        def prod_except(fac):           # the product of the nx factors, left to right (as np.prod would)
            out = fac[0]
            for f in fac[1:]:
                out = out * f
            return out
        r = prod_except([g[0] for g in gs])
        out = [r]
        if order >= 1:
            dr = np.empty(d.shape)
            for k in range(self.nx):
                dr[..., k] = prod_except([gs[j][1] if j == k else gs[j][0] for j in range(self.nx)])
            out.append(dr)
        if order >= 2:
            d2r = np.empty(d.shape + (self.nx,))
            for k in range(self.nx):
                for l in range(self.nx):
                    if k == l:
                        fac = [gs[j][2] if j == k else gs[j][0] for j in range(self.nx)]
                    else:
                        fac = [gs[j][1] if j in (k, l) else gs[j][0] for j in range(self.nx)]
                    d2r[..., k, l] = prod_except(fac)
            out.append(d2r)
        return out

    def _z(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None] if self.nx == 1 else x[None, :]
        if x.shape[1] != self.nx:
            raise ValueError(f"KrigingPredictor: expected {self.nx} inputs per point, got {x.shape[1]}")
        return (x - self.x_offset) / self.x_scale

    def mean(self, x, order=0):
        """Mean at x (m, nx) and, for order >= 1, its gradient (m, nx) and, order 2, Hessian (m, nx, nx)."""
        z = self._z(x)
        rs = self._corr(z, order)
        fs = _regression(self.poly, z, order)
        out = [self.y_mean + self.y_std * (fs[0] @ self.beta + rs[0] @ self.gamma)]
        if order >= 1:
            g = np.einsum("mpk,p->mk", fs[1], self.beta) + np.einsum("mnk,n->mk", rs[1], self.gamma)
            out.append(g * self.y_std / self.x_scale)
        if order >= 2:
            h = (np.einsum("mpkl,p->mkl", fs[2], self.beta)
                 + np.einsum("mnkl,n->mkl", rs[2], self.gamma))
            out.append(h * self.y_std / np.outer(self.x_scale, self.x_scale))
        return out if order else out[0]

    def variance(self, x, order=0):
        """Kriging variance s'^2 at x (m,) and, order 1, its gradient (m, nx) (physical units)."""
        z = self._z(x)
        rs = self._corr(z, order)
        fs = _regression(self.poly, z, order)
        r, f = rs[0], fs[0]
        m = r.shape[0]
        rt = linalg.solve_triangular(self._C, r.T, lower=True)                     # (n, m)
        u = linalg.solve_triangular(self._G, self._Ft.T @ rt - f.T, trans="T")    # (p, m)
        s2 = self.sigma2 * (1.0 - np.sum(rt * rt, axis=0) + np.sum(u * u, axis=0))
        if not order:
            return s2
        dr, df = rs[1], fs[1]
        n, p = self._C.shape[0], self._Ft.shape[1]
        drt = linalg.solve_triangular(self._C, dr.transpose(1, 0, 2).reshape(n, -1), lower=True)
        du = linalg.solve_triangular(self._G, self._Ft.T @ drt - df.transpose(1, 0, 2).reshape(p, -1),
                                     trans="T")
        drt, du = drt.reshape(n, m, self.nx), du.reshape(p, m, self.nx)
        ds2 = 2.0 * self.sigma2 * (np.einsum("pm,pmk->mk", u, du) - np.einsum("nm,nmk->mk", rt, drt))
        return s2, ds2 / self.x_scale

    def _trend_coefs(self, k):
        """The factors j (j - 1) ... (j - k + 1) of the k-th derivative of the trend's z^j terms (0 for j < k)."""
        cache = self.__dict__.setdefault("_trend_coef_cache", {})
        if k not in cache:
            cache[k] = np.array([np.prod(np.arange(j - k + 1, j + 1)) if j >= k else 0.0
                                 for j in range(self.beta.size)])
        return cache[k]

    def mean_1d(self, x, order=3):
        """For a 1-D model: the mean at x (m,) and its first ``order`` (<= 3) derivatives, a list of (m,)
        arrays [value, d/dx, d2/dx2, d3/dx3][:order + 1] (physical units)."""
        if self.nx != 1:
            raise ValueError("mean_1d needs a model with one input")
        z = (np.asarray(x, dtype=float).ravel() - self.x_offset[0]) / self.x_scale[0]
        gs = kernel_1d(self.corr, self.theta[0], z[:, None] - self.Z[None, :, 0], order)
        powers = range(self.beta.size)                         # 1, 2 or 3 terms: 1, z, z^2
        out = []
        for k in range(order + 1):
            coef = self._trend_coefs(k)
            trend = sum(coef[j] * self.beta[j] * z ** max(j - k, 0) for j in powers if j >= k)
            val = (trend if np.ndim(trend) else np.full(z.shape, float(trend))) + gs[k] @ self.gamma
            out.append(val * self.y_std / self.x_scale[0] ** k)
        out[0] = out[0] + self.y_mean
        return out
