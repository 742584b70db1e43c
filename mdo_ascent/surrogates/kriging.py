"""Kriging response surfaces with SMT, tuned by the standardized cross-validated residual (seed Sec. IV).

* `fit_kriging(x, y, poly, corr, theta_bounds, ...)`: one SMT ``KRG`` model for one output (maximum
  likelihood hyperparameters; SMT standardises x and y by their sample mean and standard deviation, so
  inputs with different scales, Mach and alpha, are handled and ``theta_bounds`` refer to standardised
  inputs), its likelihood searched by `LikelihoodLBFGS` (below) unless ``hyper_opt`` names SMT's own.
* `ReducedLikelihood`: SMT's reduced likelihood of a model with its analytic gradient in log10 theta.
* `loo_scvr(model)`: leave-one-out standardized cross-validated residuals, seed eq. 11,
  SCVR_i = (f(y_i) - f_{-i}(y_i)) / s_{-i}(y_i).
* `tune_kriging(x, y, ...)`: fits every (regression, correlation, theta bounds) candidate and keeps the one
  with the smallest max |SCVR| (seed Sec. IV: "the parameters are tuned to minimize the maximum of the
  SCVR with the initial sample population"). Returns a `TuningResult` with the SCVR figures of every
  candidate (max |SCVR|, RMS SCVR, fit time) and the chosen one.
* `KrigingPredictor` (module `predictor`, re-exported here): the fitted predictor rebuilt from the model's parameters (beta, gamma, theta,
  normalisation, regression terms) with its value, gradient and Hessian and the variance s'^2 with its
  gradient, in NumPy; checked against SMT's predict_values / predict_derivatives / predict_variances in
  the tests. SMT gives no second derivatives (and no derivatives at all for a quadratic trend), which
  the stability criterion needs (dC_L/dM and dC_L/dalpha are outputs).

How LOO is computed (decision)
------------------------------
Closed form with the full-fit correlation parameters theta (Dubrule 1983). With R the correlation matrix
(nugget included), F the regression matrix and P = R^-1 - R^-1 F (F^T R^-1 F)^-1 F^T R^-1 (the upper-left
block of the inverse of the bordered universal-Kriging matrix [[R, F], [F^T, 0]]):

    e_i = y_i - f_{-i}(y_i) = (P y)_i / P_ii                                (beta re-estimated without i)
    sigma2_{-i} = (y^T P y - (P y)_i^2 / P_ii) / (n - 1)                     (SMT's sigma2 without i)
    s_{-i}^2(y_i) = sigma2_{-i} (1 / P_ii - nugget)

These are exactly the predictions of a model refitted without point i with theta held at the full-fit
value in physical units, beta and sigma2 re-estimated (checked against SMT refits with
``hyper_opt='NoOp'`` in the tests). One O(n^3) factorisation gives all n residuals, against n maximum
likelihood refits for true LOO (``loo_scvr(..., method='refit')``, which re-optimises theta for every
left-out point). On the 50 initial aero samples one ML fit (Cobyla, 5 starts) takes 0.4-0.6 s for a
constant trend and 3-5 s for linear/quadratic ones on this machine (2 shared, loaded cores), so a
true-refit LOO costs 50 such fits (25 s to 4 min) per candidate; the closed form takes 5-20 ms. Holding theta
at its full-fit value makes the LOO slightly optimistic, the usual price of the closed form.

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

Kernels
-------
The predictor's Hessian needs a twice-differentiable correlation: 'squar_exp' (C-inf), 'matern52' (C4) and
'matern32' (C2: its Hessian is continuous but has kinks at the samples). 'abs_exp' (C0) and 'pow_exp'
(power < 2: unbounded second derivative at the samples) can be scored by `tune_kriging` but are not
eligible when ``require_c2=True`` (the default) and `KrigingPredictor` rejects them.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, optimize
from scipy.linalg import lapack
from scipy.stats import qmc
from smt.surrogate_models import KRG
from smt.surrogate_models.krg_based.hyperparam_optim import HyperparamOptimizer
from smt.utils.misc import standardization

from mdo_ascent import seeds
from mdo_ascent.surrogates.predictor import (_SQ3, _SQ5, SMOOTH_KERNELS, KrigingPredictor, PointCache,  # noqa: F401
                                            _regression, kernel_1d)

ALL_KERNELS = ("squar_exp", "matern52", "matern32", "abs_exp")
POLYS = ("constant", "linear", "quadratic")
SMT_DEFAULT_THETA_BOUNDS = (1e-6, 20.0)
SMT_DEFAULT_THETA0 = 1e-2
SMT_DEFAULT_NUGGET = 100.0 * np.finfo(float).eps
# Theta-bound candidates (standardised inputs): SMT's default, and a wider one allowing shorter
# correlation lengths (matern theta multiplies |dx|, squar_exp theta multiplies dx^2).
DEFAULT_THETA_BOUNDS_CANDIDATES = ((1e-6, 20.0), (1e-4, 100.0))
LOO_METHODS = ("closed_form", "refit")
#: Hyperparameter optimisers of `fit_kriging`: SMT's three and 'L-BFGS-B' (`LikelihoodLBFGS`, the default).
HYPER_OPTS = ("L-BFGS-B", "Cobyla", "TNC", "NoOp")
DEFAULT_HYPER_OPT = "L-BFGS-B"


def _check_choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"option '{name}' must be one of {allowed}, got {value!r}")


def _as_2d(x):
    x = np.asarray(x, dtype=float)
    return x[:, None] if x.ndim == 1 else x


# ---------------------------------------------------------------------------------------------------
# The reduced likelihood with its gradient, and the L-BFGS-B hyperparameter search
# ---------------------------------------------------------------------------------------------------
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
        (`rcond` at log10_theta; O(n^2) from the factorisation)."""
        return self._evaluate(log10_theta)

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


class _KRG(KRG):
    """SMT's KRG with one more ``hyper_opt`` value, 'L-BFGS-B' (`LikelihoodLBFGS`, through SMT's
    ``_create_optimizer`` hook): the same starts and the same likelihood as SMT's COBYLA, searched with the
    analytic gradient."""

    def _initialize(self):
        super()._initialize()
        self.options.declare("hyper_opt", DEFAULT_HYPER_OPT, values=HYPER_OPTS,
                             desc="Optimiser for hyperparameters optimisation")

    def _create_optimizer(self):
        if self._hyper_opt == "L-BFGS-B" and isinstance(self.options["corr"], str):
            return LikelihoodLBFGS(ReducedLikelihood.of(self), local=getattr(self, "_local_search", False))
        return super()._create_optimizer()


def fit_kriging(x, y, poly="constant", corr="squar_exp", theta_bounds=SMT_DEFAULT_THETA_BOUNDS,
                theta0=None, nugget=SMT_DEFAULT_NUGGET, n_start=3, seed=0, hyper_opt=DEFAULT_HYPER_OPT,
                local=False):
    """Fit one SMT ``KRG`` model of y (n,) at x (n, nx) by maximum likelihood.

    ``n_start`` is SMT's multistart count (starts: theta0, one random point, plus n_start LHS points when
    n_start > 1); SMT's default 10 costs 5-25 s for 50 points on this machine. The likelihood is
    multimodal: with n_start=1 the 50-sample CD fit can land on a degenerate optimum (theta at its lower
    bound, cond(R) ~ 1e15); 3 is the default here.

    ``hyper_opt`` (`HYPER_OPTS`): 'L-BFGS-B' (default) searches SMT's likelihood from SMT's starts with its
    analytic gradient (`ReducedLikelihood`, `LikelihoodLBFGS`); 'Cobyla', 'TNC' and 'NoOp' are SMT's own.
    SciPy >= 1.16's COBYLA is PRIMA's pure-Python port: on the 50 aero samples its own bookkeeping took
    about 3/4 of a fit and SMT's likelihood the rest (0.5-1.5 s a fit); L-BFGS-B needs 10-30 evaluations a
    start at 0.1-0.3 ms each and reaches the likelihood COBYLA reached or a higher one (docs/method.md,
    "Kriging fit cost"). SMT's TNC spends its time in SMT's likelihood gradient.
    ``theta0`` defaults to SMT's 1e-2 per input, clipped into ``theta_bounds``. ``seed`` (SMT's random and LHS
    starts) is shifted by `seeds.OFFSET` (0 unless the test suite perturbs it). ``local=True`` (L-BFGS-B only):
    one search from ``theta0`` alone (no random, LHS or screening start), for a refit whose ``theta0`` is the
    previous optimum (`AeroSurrogate.refit`'s warm refit).
    """
    _check_choice("poly", poly, POLYS)
    _check_choice("corr", corr, ALL_KERNELS + ("pow_exp",))
    _check_choice("hyper_opt", hyper_opt, HYPER_OPTS)
    x = _as_2d(x)
    y = np.asarray(y, dtype=float).ravel()
    if x.shape[0] != y.size:
        raise ValueError(f"fit_kriging: x has {x.shape[0]} rows but y has {y.size} values")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("fit_kriging: samples must be finite")
    lo, hi = float(theta_bounds[0]), float(theta_bounds[1])
    if not 0.0 < lo < hi:
        raise ValueError(f"option 'theta_bounds' must satisfy 0 < lower < upper, got {theta_bounds!r}")
    nx = x.shape[1]
    if theta0 is None:
        theta0 = np.full(nx, min(max(SMT_DEFAULT_THETA0, lo), hi))
    theta0 = np.broadcast_to(np.asarray(theta0, dtype=float), (nx,)).copy()
    model = _KRG(poly=poly, corr=corr, theta0=theta0, theta_bounds=[lo, hi], nugget=float(nugget),
                n_start=int(n_start), seed=seeds.shifted(seed), hyper_opt=hyper_opt, print_global=False)
    model._local_search = bool(local)
    model.set_training_values(x, y)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.train()
    return model


def _training(model):
    x, y = model.training_points[None][0]
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float).ravel()


def _bordered_p(model):
    """P = R^-1 - R^-1 F (F^T R^-1 F)^-1 F^T R^-1 of a fitted model, as C^-T (I - Q Q^T) C^-1 with
    R = C C^T and C^-1 F = Q G (SMT's factors; better conditioned than forming R^-1)."""
    C, Q = model.optimal_par["C"], model.optimal_par["Q"]
    Cinv = linalg.solve_triangular(C, np.eye(C.shape[0]), lower=True)
    W = Cinv - Q @ (Q.T @ Cinv)
    return Cinv.T @ W


def loo_closed_form(model):
    """Closed-form LOO of a fitted KRG (see the module docstring): returns (e, s2) arrays of the LOO errors
    y_i - f_{-i}(y_i) and the LOO variances s_{-i}^2(y_i), in the units of y."""
    _, y = _training(model)
    P = _bordered_p(model)
    Py = P @ y
    Pii = np.diag(P)
    n = y.size
    e = Py / Pii
    sigma2 = (y @ Py - Py * Py / Pii) / (n - 1)
    s2 = sigma2 * (1.0 / Pii - model.options["nugget"])
    return e, np.maximum(s2, 0.0)


def scaled_theta(model, x_keep):
    """The full-fit theta expressed for a model standardised on x_keep (same physical length scales)."""
    scale_new = standardization(x_keep.copy(), np.zeros((x_keep.shape[0], 1)))[4]
    ratio = scale_new / model.X_scale
    power = 2.0 if model.options["corr"] == "squar_exp" else 1.0
    return np.asarray(model.optimal_theta) * ratio**power


def loo_refit(model, hold_theta=False, n_start=None):
    """LOO by n refits of the same model class without point i: returns (e, s2).

    hold_theta=True refits with theta fixed at the full-fit value (``hyper_opt='NoOp'``, same physical
    length scales), which the closed form reproduces exactly; hold_theta=False re-optimises theta (true LOO).
    """
    x, y = _training(model)
    o = model.options
    n = y.size
    e, s2 = np.empty(n), np.empty(n)
    for i in range(n):
        keep = np.arange(n) != i
        kw = dict(poly=o["poly"], corr=o["corr"], theta_bounds=o["theta_bounds"], nugget=o["nugget"],
                  n_start=o["n_start"] if n_start is None else n_start, seed=0)
        if hold_theta:
            kw.update(theta0=scaled_theta(model, x[keep]), hyper_opt="NoOp",
                      theta_bounds=[1e-300, 1e300])
        m = fit_kriging(x[keep], y[keep], **kw)
        xi = x[i:i + 1]
        e[i] = y[i] - m.predict_values(xi)[0, 0]
        if o["poly"] == "constant" or o["corr"] not in SMOOTH_KERNELS:
            s2[i] = m.predict_variances(xi)[0, 0]
        else:  # SMT 2.15 predict_variances mis-solves with G^T for non-constant trends (see KrigingPredictor)
            s2[i] = KrigingPredictor(m).variance(xi)[0]
    return e, s2


def loo_scvr(model, method="closed_form"):
    """Seed eq. 11 for every sample: SCVR_i = (f(y_i) - f_{-i}(y_i)) / s_{-i}(y_i)."""
    _check_choice("method", method, LOO_METHODS)
    e, s2 = loo_closed_form(model) if method == "closed_form" else loo_refit(model)
    return e / np.sqrt(np.maximum(s2, np.finfo(float).tiny))


@dataclass
class CandidateScore:
    """SCVR figures of one Kriging candidate."""
    poly: str
    corr: str
    theta_bounds: tuple
    max_abs_scvr: float
    rms_scvr: float
    fit_time_s: float
    loo_time_s: float
    eligible: bool
    theta: tuple = ()

    @property
    def label(self):
        return f"{self.poly}/{self.corr}/[{self.theta_bounds[0]:g}, {self.theta_bounds[1]:g}]"


@dataclass
class TuningResult:
    """All candidates' SCVR figures and the chosen one (smallest max |SCVR| among the eligible)."""
    scores: list
    chosen: CandidateScore
    model: object = field(repr=False)
    models: list = field(default_factory=list, repr=False)     # the fitted model of every candidate
    loo_method: str = "closed_form"

    def table(self):
        """A plain-text table of the candidates (chosen one marked with '*')."""
        lines = [f"{'candidate':44s} {'max|SCVR|':>10s} {'RMS SCVR':>9s} {'fit s':>7s} {'LOO s':>7s}  theta"]
        for s in self.scores:
            mark = "*" if s is self.chosen else (" " if s.eligible else "x")
            th = ", ".join(f"{t:.3g}" for t in s.theta)
            lines.append(f"{mark}{s.label:43s} {s.max_abs_scvr:10.3f} {s.rms_scvr:9.3f} "
                         f"{s.fit_time_s:7.2f} {s.loo_time_s:7.3f}  [{th}]")
        return "\n".join(lines)


def tune_kriging(x, y, polys=POLYS, corrs=SMOOTH_KERNELS, theta_bounds=DEFAULT_THETA_BOUNDS_CANDIDATES,
                 require_c2=True, nugget=SMT_DEFAULT_NUGGET, n_start=3, seed=0, hyper_opt=DEFAULT_HYPER_OPT):
    """Fit every (poly, corr, theta bounds) candidate, score it by the closed-form LOO SCVR, return the
    `TuningResult` whose ``model`` is the eligible candidate with the smallest max |SCVR| (ties: the
    smaller RMS). Candidates whose fit fails (e.g. a quadratic trend with too few samples) are skipped."""
    for p in polys:
        _check_choice("polys", p, POLYS)
    for c in corrs:
        _check_choice("corrs", c, ALL_KERNELS)
    scores, models = [], []
    for poly in polys:
        for corr in corrs:
            for tb in theta_bounds:
                t0 = time.perf_counter()
                try:
                    m = fit_kriging(x, y, poly=poly, corr=corr, theta_bounds=tb, nugget=nugget,
                                    n_start=n_start, seed=seed, hyper_opt=hyper_opt)
                    t1 = time.perf_counter()
                    scvr = loo_scvr(m)
                except Exception:            # SMT raises a bare Exception for an ill-conditioned F
                    continue
                t2 = time.perf_counter()
                if not np.all(np.isfinite(scvr)):
                    continue
                scores.append(CandidateScore(poly, corr, tuple(float(b) for b in tb),
                                             float(np.max(np.abs(scvr))), float(np.sqrt(np.mean(scvr**2))),
                                             t1 - t0, t2 - t1, (corr in SMOOTH_KERNELS) or not require_c2,
                                             tuple(float(t) for t in np.atleast_1d(m.optimal_theta))))
                models.append(m)
    eligible = [i for i, s in enumerate(scores) if s.eligible]
    if not eligible:
        raise ValueError("tune_kriging: no candidate could be fitted")
    best = min(eligible, key=lambda i: (scores[i].max_abs_scvr, scores[i].rms_scvr))
    return TuningResult(scores, scores[best], models[best], models=models)
