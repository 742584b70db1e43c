"""The reduced likelihood of a Kriging fit with its analytic gradient, and the L-BFGS-B search of its
hyperparameters (`kriging.fit_kriging`'s default ``hyper_opt``).

* `ReducedLikelihood`: SMT's reduced likelihood of a model being trained, in log10 theta, with its gradient
  (remembered per theta: a fit's searches come back to the same points).
* `LikelihoodLBFGS`: SMT's hyperparameter strategy, L-BFGS-B from SMT's starts and from a screening of the bounds.
* `MAX_COND`: the largest condition number of R the search accepts.

Hyperparameter search (decision)
--------------------------------
SMT's COBYLA (``hyper_opt='Cobyla'``) was the fit's cost: SciPy >= 1.16 runs PRIMA's pure-Python COBYLA,
whose own bookkeeping took about 3/4 of each fit (cProfile of the 36 aero fits: 47 of 65 s), SMT's
likelihood the rest, 7700 evaluations at 50 a start. The default 'L-BFGS-B' keeps SMT's model, its starts
(theta0, its random start, its LHS starts) and its likelihood, and searches it with L-BFGS-B and the
analytic gradient (`ReducedLikelihood`: one Cholesky factorisation and one inverse per evaluation):

* L-BFGS-B follows the gradient to the nearest optimum where COBYLA's 0.5-decade first steps roam; on a
  multimodal likelihood that lost the interior optimum of the 24-sample C_L fit (see `LikelihoodLBFGS`).
  So the search also starts from the 2 best of 12 x nx screening points (an unscrambled Halton sequence of
  the log bounds; values only).
* On the wind soundings the likelihood peaks where R is numerically singular (long correlation lengths,
  cond_1(R) ~ 4e15, i.e. the nugget's floor): that "optimum" is round-off, the surface no longer
  interpolates, and COBYLA reached it or not by the luck of its path. The search keeps the best optimum
  with cond_1(R) <= `MAX_COND` (1e12; the well-conditioned optima of the seed's surfaces have cond 1e2 to
  3e9), and a singular one only when it found nothing else; the screening skips singular points. (The
  result is the best well-conditioned point any start evaluated: at least as likely as each such start.)

Measured on the seed's surfaces (``python bench/fit.py``): on all 36 aero candidates L-BFGS-B reaches
COBYLA's likelihood or a higher one (up to +0.24), 6-7x faster; the SCVR choices and their max |SCVR| are
docs/method.md's ("Kriging fit cost").
"""
from __future__ import annotations

import numpy as np
from scipy import optimize
from scipy.linalg import lapack
from scipy.stats import qmc
from smt.surrogate_models.krg_based.hyperparam_optim import HyperparamOptimizer

from mdo_ascent.surrogates.predictor import _SQ3, _SQ5

_LN10 = np.log(10.0)
#: -rlf where SMT's likelihood is -inf (R not positive definite, G near-singular): the search backs off.
_PENALTY = 1e20
#: Largest 1-norm condition number of R the L-BFGS-B search accepts (`ReducedLikelihood`); see the module
#: docstring, "Hyperparameter search".
MAX_COND = 1e12


class ReducedLikelihood:
    """SMT's reduced likelihood of a KRG model being trained, in log10(theta), with its analytic gradient.

    With the standardised samples (SMT's ``X_norma``, ``y_norma``, regression matrix ``F``), R(theta) the
    correlation matrix (1 + nugget on the diagonal), a = P y and P = R^-1 - R^-1 F (F^T R^-1 F)^-1 F^T R^-1
    (the module docstring), SMT's value is rlf = -n log10(y^T P y / n) - log10 det R, and

        d rlf / d log10(theta_k) = theta_k [n a^T dR_k a / (y^T P y) - tr(R^-1 dR_k)],

    dR_k = R o (d log g_k / d theta_k) elementwise (SMT's product kernels; zero on the diagonal), from
    d(y^T P y) = -a^T dR a and d log det R = tr(R^-1 dR). One Cholesky factorisation and one inverse per
    evaluation, in NumPy/LAPACK, checked against SMT's own value and against finite differences in the tests.
    """

    def __init__(self, Z, y, F, corr, nugget, power=2.0, max_cond=MAX_COND):
        self.max_cond = float(max_cond)
        self.Z = np.asarray(Z, dtype=float)
        self.y = np.asarray(y, dtype=float).ravel()
        self.F = np.asarray(F, dtype=float).reshape(self.y.size, -1)
        self.corr, self.nugget = corr, float(nugget)
        n = self.y.size
        self._iu = np.triu_indices(n, 1)
        self._ad = np.abs(self.Z[self._iu[0]] - self.Z[self._iu[1]])      # (pairs, nx): |dz| per pair i < j
        self._adp = self._ad ** (2.0 if corr == "squar_exp" else 1.0 if corr == "abs_exp" else power)
        self._Fy = np.column_stack([self.F, self.y])
        self._lower = self._iu[1] * n + self._iu[0]          # flat index of pair (i, j) in R's lower triangle
        self._memo = {}                                       # value_and_gradient's results by theta

    @classmethod
    def of(cls, model):
        """The likelihood of an SMT KRG model whose training has standardised its data (X_norma, F)."""
        return cls(model.X_norma, model.y_norma, model.F, model.options["corr"], model.options["nugget"],
                   power=getattr(model, "_pow_exp_power", 2.0))

    def _log_factors(self, theta):
        """log g per pair and input (pairs, nx) and d log g / d theta (pairs, nx)."""
        ad = self._ad
        if self.corr in ("squar_exp", "abs_exp", "pow_exp"):
            return -theta * self._adp, -self._adp
        # (the operations of log(1 + t + t t / 3) - t and -sqrt5 ad t (1 + t) / (3 poly) in that order, in place)
        if self.corr == "matern52":
            t = _SQ5 * theta * ad
            poly = t * t
            poly /= 3.0
            poly += 1.0 + t
            logg = np.log(poly)
            logg -= t
            d = -_SQ5 * ad
            d *= t
            d *= 1.0 + t
            d /= 3.0 * poly
            return logg, d
        if self.corr == "matern32":
            t = _SQ3 * theta * ad
            logg = np.log1p(t)
            logg -= t
            d = -_SQ3 * ad
            d *= t
            d /= 1.0 + t
            return logg, d
        raise ValueError(f"ReducedLikelihood: kernel {self.corr!r} is not supported")

    def _factor(self, theta):
        """(r per pair, lower Cholesky factor L of R, 1-norm of R), or None where R is not positive definite."""
        n = self.y.size
        logg, dlogg = self._log_factors(theta)
        s = logg[:, 0]                                    # the sum over the inputs, in order (as logg.sum(axis=1))
        for k in range(1, logg.shape[1]):
            s = s + logg[:, k]
        r = np.exp(s)
        iu = self._iu
        R = np.empty((n, n))
        R.ravel()[self._lower] = r                        # LAPACK reads the lower triangle
        R.flat[::n + 1] = 1.0 + self.nugget
        norm1 = 1.0 + self.nugget + np.max(np.bincount(iu[0], r, n) + np.bincount(iu[1], r, n))
        L, info = lapack.dpotrf(R, lower=1, clean=1, overwrite_a=1)
        return None if info != 0 else (r, dlogg, L, norm1)

    def rcond(self, log10_theta):
        """LAPACK's estimate of 1 / cond_1(R) (0 where R is not positive definite)."""
        f = self._factor(10.0 ** np.asarray(log10_theta, dtype=float).ravel())
        if f is None:
            return 0.0
        rc, info = lapack.dpocon(f[2], f[3], uplo="L")
        return float(rc) if info == 0 else 0.0

    def well_conditioned(self, log10_theta):
        """Whether cond_1(R) <= ``max_cond`` (`MAX_COND`)."""
        return self.rcond(log10_theta) * self.max_cond >= 1.0

    def value_and_gradient(self, log10_theta):
        """(rlf, d rlf / d log10 theta); (-inf, zeros) where SMT's likelihood is -inf. Sets ``last_rcond``
        (`rcond` at log10_theta; O(n^2) from the factorisation).

        Remembered per theta (its bytes): the searches of one fit come back to the same points, above all to a
        bound (20-27 % of the seed's evaluations were repeats, most at theta's upper bound); a repeat returns
        the numbers the evaluation gave."""
        key = np.asarray(log10_theta, dtype=float).tobytes()
        hit = self._memo.get(key)
        if hit is None:
            rlf, grad = self._evaluate(log10_theta)
            hit = self._memo[key] = (rlf, grad, self.last_rcond)
        self.last_rcond = hit[2]
        return hit[0], hit[1].copy()

    def conditioned_value(self, log10_theta):
        """rlf where R is well conditioned (`well_conditioned`), else -inf: ``value_and_gradient(log10_theta)[0] if
        well_conditioned(log10_theta) else -inf`` from one factorisation and without the gradient."""
        return self._evaluate(log10_theta, gradient=False)

    def _evaluate(self, log10_theta, gradient=True):
        """`value_and_gradient` (``gradient``), else `conditioned_value`: the same operations on the same numbers."""
        theta = 10.0 ** np.asarray(log10_theta, dtype=float).ravel()
        n, p = self.F.shape
        fail = (-np.inf, np.zeros(theta.size)) if gradient else -np.inf
        self.last_rcond = 0.0
        f = self._factor(theta)
        if f is None:                                     # not positive definite: SMT's -inf
            return fail
        r, dlogg, L, norm1 = f
        rc, info = lapack.dpocon(L, norm1, uplo="L")
        self.last_rcond = float(rc) if info == 0 else 0.0
        if not gradient and not self.last_rcond * self.max_cond >= 1.0:
            return fail
        RiFy, info = lapack.dpotrs(L, self._Fy, lower=1)
        Ri, info2 = lapack.dpotri(L, lower=1) if gradient else (None, 0)     # R^-1, lower triangle
        if info != 0 or info2 != 0:
            return fail
        RiF, Riy = RiFy[:, :p], RiFy[:, p]
        A = self.F.T @ RiF                                # G^T G: rcond(G) = sqrt(rcond(A))
        if p == 1:                                        # (LAPACK's eigenvalue and solve of a 1 x 1: A and b / A)
            if not A[0, 0] > 1e-20 * A[0, 0]:
                return fail
            beta = (self.F.T @ Riy) / A[0]
        else:
            ev = np.linalg.eigvalsh(A)
            if not ev[0] > 1e-20 * ev[-1]:                # SMT's rcond(G) < 1e-10: -inf
                return fail
            beta = np.linalg.solve(A, self.F.T @ Riy)
        a = Riy - RiF @ beta
        yPy = float(self.y @ a)
        if not yPy > 0.0:
            return fail
        rlf = -n * np.log10(yPy / n) - 2.0 * np.sum(np.log(np.diag(L))) / _LN10
        if not gradient:
            return rlf
        # per pair (i < j), both off-diagonal entries: a^T dR a = 2 sum a_i a_j dR_ij, tr = 2 sum Ri_ij dR_ij
        iu = self._iu
        w = 2.0 * r * (n * a.take(iu[0]) * a.take(iu[1]) / yPy - Ri.ravel().take(self._lower))
        return rlf, theta * (w @ dlogg)


class LikelihoodLBFGS(HyperparamOptimizer):
    """SMT hyperparameter strategy: L-BFGS-B on `ReducedLikelihood` (analytic gradient, log10 theta within the
    bounds) from each of SMT's starts and from the ``n_best`` best points of a screening of the bounds
    (``screen_per_dim`` x nx points of an unscrambled Halton sequence, value only); the best optimum wins.

    The screening is what a local, gradient-following search needs on a multimodal likelihood: from SMT's
    default start theta = 1e-2 L-BFGS-B alone climbed to the corner theta = (20, 20) of the 24-sample C_L
    likelihood (rlf 31.5) where COBYLA's 0.5-decade first steps had found the interior optimum (59.5).
    ``limit`` (SMT's per-start budget) caps the L-BFGS-B iterations of each start."""

    def __init__(self, likelihood, gtol=1e-7, ftol=1e-12, screen_per_dim=12, n_best=2, local=False):
        self.likelihood = likelihood
        self.gtol, self.ftol = float(gtol), float(ftol)
        self.screen_per_dim, self.n_best = int(screen_per_dim), int(n_best)
        self.local = bool(local)        # only the first of SMT's starts (theta0), no screening: a local search

    def _objective(self, log10_theta):
        lik = self.likelihood
        rlf, g = lik.value_and_gradient(log10_theta)
        if not np.isfinite(rlf):
            return _PENALTY, np.zeros_like(g)
        key = lik.last_rcond * lik.max_cond >= 1.0        # the best point seen, per conditioning
        if self._best[key] is None or -rlf < self._best[key][0]:
            self._best[key] = (-rlf, np.array(log10_theta, dtype=float))
        return -rlf, -g

    def _screened_starts(self, bounds):
        """The ``n_best`` screening points of the highest likelihood where R is well conditioned."""
        b = np.asarray(bounds, dtype=float)
        nx = b.shape[0]
        if self.n_best <= 0 or self.screen_per_dim <= 0:
            return np.zeros((0, nx))
        u = qmc.Halton(d=nx, scramble=False).random(self.screen_per_dim * nx + 1)[1:]
        pts = b[:, 0] + u * (b[:, 1] - b[:, 0])
        lik = self.likelihood
        vals = np.array([lik.conditioned_value(p) for p in pts])
        order = [i for i in np.argsort(-vals) if np.isfinite(vals[i])]
        return pts[order[:self.n_best]]

    def optimize(self, objective, theta_starts, gradient=None, hessian=None, constraints=None, bounds=None,
                 limit=50):
        """L-BFGS-B from SMT's starts and the screened ones. Returns {'x', 'fun'} of the point of the highest
        likelihood among all the searches evaluated where R is well conditioned
        (`ReducedLikelihood.well_conditioned`), else among all of them; None if no evaluation was finite.
        So the result is at least as likely as every well-conditioned start."""
        starts = np.atleast_2d(theta_starts)[:1] if self.local else \
            np.vstack([np.atleast_2d(theta_starts), self._screened_starts(bounds)])
        self._best = {True: None, False: None}
        for x0 in starts:
            self._minimize(objective, x0, gradient, hessian, constraints, bounds, limit)
        best = self._best[True] or self._best[False]
        return None if best is None else {"x": best[1], "fun": best[0]}

    def _minimize(self, objective, x0, gradient, hessian, constraints, bounds, limit):
        res = optimize.minimize(self._objective, np.asarray(x0, dtype=float), jac=True, method="L-BFGS-B",
                                bounds=[tuple(b) for b in bounds],
                                options={"maxiter": int(limit), "gtol": self.gtol, "ftol": self.ftol})
        return None if res.fun >= _PENALTY else res     # (optimize keeps the best point evaluated)
