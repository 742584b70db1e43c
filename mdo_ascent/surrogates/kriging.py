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

Hyperparameter search
---------------------
SMT's likelihood searched by L-BFGS-B with its analytic gradient, from SMT's starts and a screening of the
bounds, preferring a well-conditioned optimum: module `likelihood` (`ReducedLikelihood`, `LikelihoodLBFGS`,
`MAX_COND`, re-exported here), whose docstring gives the decision and its measurements.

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
from scipy import linalg
from smt.surrogate_models import KRG
from smt.utils.misc import standardization

from mdo_ascent import seeds
from mdo_ascent.surrogates.likelihood import MAX_COND, LikelihoodLBFGS, ReducedLikelihood  # noqa: F401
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
