"""Kriging response surfaces of C_D(M, alpha) and C_L(M, alpha) (seed Sec. IV, VI.A) and their component.

* `AeroSurrogate`: the shared, retrainable object holding one Kriging model per coefficient (tuned by
  minimising the max |SCVR|, seed eq. 11, see `kriging.tune_kriging`). ``add_samples(...)`` and
  ``refit()`` retrain it IN PLACE; every `KrigingAeroComp` that references it reads the current fit at its
  next compute, so an adaptive-sampling loop needs no new Problem setup.
* `KrigingAeroComp`: outputs CD, CL, their predicted standard errors CD_std, CL_std (s'), and
  CL_mach = dC_L/dM, CL_alpha = dC_L/dalpha (for the stability criterion, seed Sec. VI). Analytic,
  diagonal partials; the partials of CL_mach and CL_alpha are second derivatives of the Kriging mean,
  from `kriging.KrigingPredictor`.

Outside the sampled box (decision)
----------------------------------
The flight leaves the 0-10 deg, M < 3 sample box (M up to ~25, alpha up to 90 deg and beyond at lift-off
in wind). A Kriging mean extrapolates to its regression trend, which for a linear or quadratic trend grows
without bound. So the MEAN (CD, CL and their derivatives) is evaluated at smoothly saturated inputs:
per input, with [lo, hi] the box (the design bounds widened to every sample, so it grows as adaptive
samples are added) and w = ``margin`` * (hi - lo),

    sat(x) = x on [lo, hi],   hi + w tanh((x - hi) / w) above,   lo - w tanh((lo - x) / w) below,

which is C2 (value, slope 1 and zero curvature match at the box edges) and tends to hi + w (lo - w): far
outside the box the coefficients are held at the values just beyond the box edge, and their slopes
(CL_mach, CL_alpha) go to zero. The VARIANCE s'^2 is evaluated at the raw inputs, so s' keeps growing away
from the data (to sigma2 (1 + ...) for a constant trend, polynomially for linear/quadratic trends) and an
EIF(-q, s') sampler sees the extrapolated region as uncertain. CD stays finite and positive wherever the
data and its 10 % extrapolation are (checked on M in [0, 25], alpha in [0, 180] deg in the tests).

The standard errors are s' = sqrt(max(s'^2, 0) + std_floor^2): the floor (default 1e-8) keeps s' and its
derivative finite at the samples, where the Kriging variance vanishes like the squared distance.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo_ascent import blas, forked
from mdo_ascent.surrogates.kriging import (DEFAULT_HYPER_OPT, DEFAULT_THETA_BOUNDS_CANDIDATES, POLYS,
                                           SMOOTH_KERNELS, SMT_DEFAULT_NUGGET, SMT_DEFAULT_THETA_BOUNDS,
                                           KrigingPredictor, PointCache, fit_kriging, scaled_theta,
                                           tune_kriging)
from mdo_ascent.surrogates.sampling import AERO_BOUNDS, AERO_INITIAL_SAMPLES, lhs_samples

COEFFICIENTS = ("CD", "CL")

#: Predictions kept by `AeroSurrogate.predict` (three phases, compute and compute_partials of each).
PREDICT_CACHE_SIZE = 8

#: SMT multistart count of a warm refit (`AeroSurrogate.refit` ``warm``): the previous theta plus SMT's
#: one random start.
WARM_REFIT_STARTS = 1
#: whether a warm refit searches from the previous theta alone (`kriging.fit_kriging` ``local``: no random
#: and no screening start): the seed's 20 EIF refits 2.52 -> 0.38 s CPU, the same likelihood after each
#: (docs/method.md, "Kriging fit cost")
WARM_REFIT_LOCAL = True


def saturate(x, lo, hi, width):
    """C2 smooth saturation of x to (lo - width, hi + width), identity on [lo, hi]: returns
    (sat, dsat/dx, d2sat/dx2) (see the module docstring)."""
    c = np.clip(x, lo, hi)
    t = np.tanh((x - c) / width)
    return c + width * t, 1.0 - t * t, -2.0 * t * (1.0 - t * t) / width


class AeroSurrogate:
    """Kriging models of CD and CL vs (Mach, alpha in rad), shared by `KrigingAeroComp` instances.

    Parameters
    ----------
    mach, alpha, cd, cl : 1-D arrays of the samples (alpha in rad).
    bounds : the design box ((M_lo, M_hi), (alpha_lo, alpha_hi)); the saturation box is this box widened
        to the samples.
    tune : True (default): choose regression, correlation and theta bounds per coefficient by minimising
        the max |SCVR| over ``polys`` x ``corrs`` x ``theta_bounds_candidates`` (`kriging.tune_kriging`).
        False: use ``poly``, ``corr``, ``theta_bounds`` for both. The full tuning (18 candidates per
        coefficient) of the 50 initial samples takes about 3 s of CPU with the default L-BFGS-B search (20 s
        with SMT's COBYLA; `kriging.fit_kriging`); it chooses constant/matern52 for CD (max |SCVR| 0.905;
        COBYLA's less accurate optima made it linear/matern52, 0.907) and constant/matern32 for CL (1.10).
        A matern32 mean is C2: the Hessian (the partials of CL_mach, CL_alpha) is continuous but has kinks at
        the samples.
    margin : saturation width as a fraction of the box size (default 0.1).
    std_floor : floor of the standard errors (see the module docstring).
    n_start, seed, nugget, hyper_opt : passed to SMT (see `kriging.fit_kriging`).
    """

    def __init__(self, mach, alpha, cd, cl, bounds=AERO_BOUNDS, tune=True, poly="constant",
                 corr="squar_exp", theta_bounds=SMT_DEFAULT_THETA_BOUNDS, polys=POLYS, corrs=SMOOTH_KERNELS,
                 theta_bounds_candidates=DEFAULT_THETA_BOUNDS_CANDIDATES, margin=0.1, std_floor=1e-8,
                 n_start=3, seed=0, nugget=SMT_DEFAULT_NUGGET, hyper_opt=DEFAULT_HYPER_OPT, fit=True):
        b = np.asarray(bounds, dtype=float)
        if b.shape != (2, 2) or not np.all(np.isfinite(b)) or not np.all(b[:, 1] > b[:, 0]):
            raise ValueError(f"option 'bounds' must be ((M_lo, M_hi), (alpha_lo, alpha_hi)) with lo < hi, "
                             f"got {bounds!r}")
        if not margin > 0.0:
            raise ValueError(f"option 'margin' must be positive, got {margin!r}")
        if not std_floor > 0.0:
            raise ValueError(f"option 'std_floor' must be positive, got {std_floor!r}")
        if corr not in SMOOTH_KERNELS:
            raise ValueError(f"option 'corr' must be one of {SMOOTH_KERNELS} (twice differentiable), "
                             f"got {corr!r}")
        if poly not in POLYS:
            raise ValueError(f"option 'poly' must be one of {POLYS}, got {poly!r}")
        self.bounds = b
        self.margin, self.std_floor = float(margin), float(std_floor)
        self._fit_kw = dict(n_start=n_start, seed=seed, nugget=nugget, hyper_opt=hyper_opt)
        self._tune_kw = dict(polys=tuple(polys), corrs=tuple(corrs),
                             theta_bounds=tuple(tuple(t) for t in theta_bounds_candidates))
        self.settings = {k: dict(poly=poly, corr=corr, theta_bounds=tuple(theta_bounds)) for k in COEFFICIENTS}
        self.tuning = {}
        self.version = 0
        self.x = np.zeros((0, 2))
        self.y = {k: np.zeros(0) for k in COEFFICIENTS}
        self._append(mach, alpha, cd, cl)
        if fit:         # fit=False: the samples only, `refit` (e.g. with `start_tuning`'s jobs) fits it later
            self.refit(retune=tune)

    @classmethod
    def from_source(cls, source, n=AERO_INITIAL_SAMPLES, bounds=AERO_BOUNDS, seed=0, **kwargs):
        """Sample ``source`` (an `aero_data.AeroDataSource`) on an LHS of n points in ``bounds`` (seed
        Sec. VI.A: 50 points, 0 < M < 3, 0 < alpha < 10 deg) and fit (``fit=False``: later, `refit`)."""
        x = lhs_samples(n, bounds, seed)
        cd, cl = source.evaluate(x[:, 0], x[:, 1])
        return cls(x[:, 0], x[:, 1], cd, cl, bounds=bounds, seed=seed, **kwargs)

    def _append(self, mach, alpha, cd, cl):
        arrs = [np.atleast_1d(np.asarray(a, dtype=float)).ravel() for a in (mach, alpha, cd, cl)]
        if len({a.size for a in arrs}) != 1:
            raise ValueError("add_samples: mach, alpha, cd and cl must have the same length")
        if not all(np.all(np.isfinite(a)) for a in arrs):
            raise ValueError("add_samples: samples must be finite")
        x_new = np.column_stack(arrs[:2])
        x_all = np.vstack([self.x, x_new])
        if np.unique(np.round(x_all, 12), axis=0).shape[0] != x_all.shape[0]:
            raise ValueError("add_samples: duplicate (mach, alpha) sample")
        self.x = x_all
        for k, a in zip(COEFFICIENTS, arrs[2:]):
            self.y[k] = np.concatenate([self.y[k], a])

    def add_samples(self, mach, alpha, cd, cl, refit=True, retune=False):
        """Add samples (alpha in rad) and, by default, refit in place (same kernel settings)."""
        self._append(mach, alpha, cd, cl)
        if refit:
            self.refit(retune=retune)

    def sample(self, source, mach, alpha, refit=True, retune=False):
        """Evaluate ``source`` at the new points, add them, refit; returns (cd, cl)."""
        cd, cl = source.evaluate(mach, alpha)
        self.add_samples(mach, alpha, cd, cl, refit=refit, retune=retune)
        return cd, cl

    def start_tuning(self, coefficients=COEFFICIENTS):
        """The SCVR tunings of ``coefficients`` (default both) on the current samples started in forked children
        (`forked.start`: where none can be forked, `refit` makes the calls): {coefficient: job} for
        ``refit(retune=True, started=...)``, which then builds the same surfaces as ``refit(retune=True)``. Meanwhile
        this process is free, e.g. to set up a problem whose `KrigingAeroComp` holds this object (it reads it at
        compute only)."""
        with blas.threads(1):
            return {k: forked.start(tune_kriging, self.x, self.y[k], require_c2=True, **self._tune_kw,
                                    **self._fit_kw) for k in coefficients}

    def refit(self, retune=False, warm=True, started=None):
        """Refit both models on all samples (maximum-likelihood theta); retune=True also re-chooses the
        regression, correlation and theta bounds by the SCVR.

        warm (default True): when a model with the same settings exists, its optimum theta (re-expressed for
        the new input standardisation, `kriging.scaled_theta`) starts the search, alone (`WARM_REFIT_LOCAL`:
        one L-BFGS-B search from it, `kriging.fit_kriging` ``local``; False: with SMT's extra random start,
        `WARM_REFIT_STARTS`, and the screening starts of `likelihood.LikelihoodLBFGS`). After one more sample
        that optimum is next to the new one: adding the seed's 20 EIF samples one by one, the local search
        reached the full search's reduced likelihood at every refit (to 1e-4) in 0.38 s CPU instead of 2.5 s
        for all 20 (docs/method.md, "Kriging fit cost"). warm=False: a fit from scratch.
        started: with retune, the jobs of `start_tuning` (on these samples) whose tunings it takes."""
        prev = getattr(self, "models", {}) if warm and not retune else {}
        self.models, self.predictors = {}, {}
        if retune:
            # without `started`, the second coefficient's candidates tuned in a forked child meanwhile
            # (`start_tuning`: the serial call where no child can be forked or it fails; the same result either
            # way), both processes on one BLAS thread (two OpenBLAS pools spinning on two cores made the pair 3x
            # slower than in turn; `mdo-ascent run` is single-threaded throughout: cli.run); the seed's initial
            # surfaces 2.9 -> 1.5-1.8 s
            with blas.threads(1):
                jobs = started or self.start_tuning(COEFFICIENTS[-1:])
                try:
                    self._refit_models(prev, retune, jobs)
                finally:
                    for job in jobs.values():
                        job.close()
        else:
            self._refit_models(prev, retune, {})
        lo = np.minimum(self.bounds[:, 0], self.x.min(axis=0))
        hi = np.maximum(self.bounds[:, 1], self.x.max(axis=0))
        self.box = np.column_stack([lo, hi])
        self.version += 1
        self._cache = PointCache(PREDICT_CACHE_SIZE)

    def _refit_models(self, prev, retune, jobs):
        """`refit`'s models and predictors: warm from ``prev``, retuned (the `forked.Forked` of ``jobs`` giving the
        `tune_kriging` result of its coefficient), or at the current settings."""
        for k in COEFFICIENTS:
            old = prev.get(k)
            st = self.settings[k]
            if old is not None and old.options["poly"] == st["poly"] and old.options["corr"] == st["corr"]:
                lo, hi = st["theta_bounds"]
                theta0 = np.clip(scaled_theta(old, self.x), lo, hi)
                kw = dict(self._fit_kw, n_start=WARM_REFIT_STARTS)
                self.models[k] = fit_kriging(self.x, self.y[k], **st, theta0=theta0, local=WARM_REFIT_LOCAL, **kw)
            elif retune:
                res = jobs[k].result() if k in jobs else tune_kriging(self.x, self.y[k], require_c2=True,
                                                                      **self._tune_kw, **self._fit_kw)
                self.tuning[k] = res
                c = res.chosen
                self.settings[k] = dict(poly=c.poly, corr=c.corr, theta_bounds=c.theta_bounds)
                self.models[k] = res.model
            else:
                self.models[k] = fit_kriging(self.x, self.y[k], **self.settings[k], **self._fit_kw)
            self.predictors[k] = KrigingPredictor(self.models[k])

    @property
    def n_samples(self):
        return self.x.shape[0]

    def _saturated(self, mach, alpha):
        out = [saturate(v, lo, hi, self.margin * (hi - lo)) for v, (lo, hi) in zip((mach, alpha), self.box)]
        xs = np.column_stack([out[0][0], out[1][0]])
        return xs, np.column_stack([out[0][1], out[1][1]]), np.column_stack([out[0][2], out[1][2]])

    def predict(self, mach, alpha, std=True):
        """Everything `KrigingAeroComp` outputs, with derivatives, at real points (1-D arrays).

        Returns a dict: for each name in CD, CL, CD_std, CL_std, CL_mach, CL_alpha a tuple
        (value, d/dmach, d/dalpha). The last few results are kept (`kriging.PointCache`, cleared by a
        refit): do not modify them. ``std=False``: no Kriging variance (CD_std and CL_std NaN, their
        derivatives zero), for a model in which nothing reads them; the other entries are the same."""
        mach = np.atleast_1d(np.asarray(mach, dtype=float)).ravel()
        alpha = np.atleast_1d(np.asarray(alpha, dtype=float)).ravel()
        key = PointCache.key(mach, alpha, bool(std))           # refit() starts a new cache
        hit = self._cache.get(key)
        return hit if hit is not None else self._cache.put(key, self._predict(mach, alpha, bool(std)))

    def predict_values(self, mach, alpha, std=True):
        """The values of everything `KrigingAeroComp` outputs (a dict name -> (m,) array), without the
        derivatives `predict` adds (no Hessian of the mean, no gradient of the variance): for model runs
        that are never linearised (the explicit simulation, the dropped-stage propagation). Same values as
        `predict` (tests/surrogates/test_kriging_aero.py). ``std=False``: no variance either (CD_std and
        CL_std are NaN), for a model in which nothing reads them."""
        mach = np.atleast_1d(np.asarray(mach, dtype=float)).ravel()
        alpha = np.atleast_1d(np.asarray(alpha, dtype=float)).ravel()
        xs, s1, _ = self._saturated(mach, alpha)
        x_raw = np.column_stack([mach, alpha])
        out = {}
        for k in COEFFICIENTS:
            p = self.predictors[k]
            if k == "CL":                                 # CL_mach, CL_alpha are first derivatives
                out[k], g = p.mean(xs, order=1)
                out["CL_mach"], out["CL_alpha"] = g[:, 0] * s1[:, 0], g[:, 1] * s1[:, 1]
            else:
                out[k] = p.mean(xs)
            out[k + "_std"] = (self._standard_error(p.variance(x_raw)) if std
                               else np.full(mach.shape, np.nan))
        return out

    def _standard_error(self, var):
        """s' = sqrt(max(s'^2, 0) + std_floor^2) of a Kriging variance (module docstring)."""
        return np.sqrt(np.maximum(var, 0.0) + self.std_floor**2)

    def _predict(self, mach, alpha, std=True):
        xs, s1, s2 = self._saturated(mach, alpha)
        x_raw = np.column_stack([mach, alpha])
        out = {}
        for k in COEFFICIENTS:
            p = self.predictors[k]
            v, g, h = p.mean(xs, order=2)
            out[k] = (v, g[:, 0] * s1[:, 0], g[:, 1] * s1[:, 1])
            if k == "CL":
                cross = h[:, 0, 1] * s1[:, 0] * s1[:, 1]
                out["CL_mach"] = (out[k][1], h[:, 0, 0] * s1[:, 0] ** 2 + g[:, 0] * s2[:, 0], cross)
                out["CL_alpha"] = (out[k][2], cross, h[:, 1, 1] * s1[:, 1] ** 2 + g[:, 1] * s2[:, 1])
            if not std:
                zero = np.zeros(mach.shape)
                out[k + "_std"] = (np.full(mach.shape, np.nan), zero, zero)
                continue
            var, dvar = p.variance(x_raw, order=1)
            s = self._standard_error(var)
            out[k + "_std"] = (s, dvar[:, 0] / (2.0 * s), dvar[:, 1] / (2.0 * s))
        return out


_OUTPUTS = {
    "CD": (None, "drag coefficient (Kriging mean)"),
    "CL": (None, "lift coefficient (Kriging mean)"),
    "CD_std": (None, "predicted standard error s' of CD"),
    "CL_std": (None, "predicted standard error s' of CL"),
    "CL_mach": (None, "dCL/dMach of the Kriging mean"),
    "CL_alpha": ("1/rad", "dCL/dalpha of the Kriging mean"),
}


def _check_surrogate(name, value):
    if not isinstance(value, AeroSurrogate):
        raise ValueError(f"option '{name}' must be an AeroSurrogate, got {type(value).__name__}")


class KrigingAeroComp(om.ExplicitComponent):
    """CD, CL (and s', dCL/dM, dCL/dalpha) from the Kriging response surfaces of seed Sec. IV / VI.A.

    The component holds a reference to an `AeroSurrogate` and evaluates its current fit at every compute,
    so the surrogate can be retrained in place between runs. Complex-step safe: a complex input is
    evaluated as value(real) + i * Jacobian(real) . imag (the cs_math trick).
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("surrogate", check_valid=_check_surrogate, recordable=False,
                             desc="AeroSurrogate holding the CD and CL Kriging models (shared, retrainable)")
        self.options.declare("values_only", types=bool, default=False,
                             desc="compute the outputs by AeroSurrogate.predict_values (no derivatives): for "
                                  "models that are run but never linearised; the partials stay exact")
        self.options.declare("std", types=bool, default=True,
                             desc="compute CD_std and CL_std (False: NaN with zero partials, no Kriging variance; "
                                  "for a model in which no input reads them, see unread_std_off)")

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("mach", shape=(nn,), units=None, desc="Mach number")
        self.add_input("alpha", shape=(nn,), units="rad", desc="angle of attack")
        for name, (units, desc) in _OUTPUTS.items():
            self.add_output(name, shape=(nn,), units=units, desc=desc)
        ar = np.arange(nn)
        self.declare_partials(list(_OUTPUTS), ["mach", "alpha"], rows=ar, cols=ar)

    def _predict(self, inputs):
        return self.options["surrogate"].predict(np.real(inputs["mach"]), np.real(inputs["alpha"]),
                                                 std=self.options["std"])

    def compute(self, inputs, outputs):
        mach, alpha = inputs["mach"], inputs["alpha"]
        cplx = np.iscomplexobj(mach) or np.iscomplexobj(alpha)
        if self.options["values_only"] and not cplx:
            for name, v in self.options["surrogate"].predict_values(mach, alpha, std=self.options["std"]).items():
                outputs[name] = v
            return
        pred = self._predict(inputs)
        for name in _OUTPUTS:
            v, dm, da = pred[name]
            outputs[name] = v + 1j * (dm * np.imag(mach) + da * np.imag(alpha)) if cplx else v

    def compute_partials(self, inputs, partials):
        pred = self._predict(inputs)
        for name in _OUTPUTS:
            _, dm, da = pred[name]
            partials[name, "mach"] = dm
            partials[name, "alpha"] = da


def unread_std_off(problem):
    """Switch option ``std`` off on every `KrigingAeroComp` of the set-up `problem` whose CD_std and CL_std
    no input reads (the trajectory's ODEs: the EIF reads s' from the `AeroSurrogate`, not from the model).
    Their Kriging variance and its gradient, about half of the component's cost, are then never computed;
    CD_std and CL_std are NaN there and their partials zero. Returns the components' pathnames. A model that
    connects CD_std or CL_std to an input keeps them; so does a component switched on again with
    ``comp.options["std"] = True``."""
    model = problem.model
    read = set(model._conn_global_abs_in2out.values())          # the outputs some input reads
    off = []
    for comp in model.system_iter(recurse=True, typ=KrigingAeroComp):
        if comp.options["std"] and not any(f"{comp.pathname}.{k}" in read for k in ("CD_std", "CL_std")):
            comp.options["std"] = False
            off.append(comp.pathname)
    return off
