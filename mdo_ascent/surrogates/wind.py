"""One-dimensional Kriging "surfaces" of wind speed and direction vs altitude (seed Sec. VI.B).

`KrigingWindProfile` implements the ``WindProfile`` interface of ``mdo_ascent.components.wind`` (so
``WindComp`` accepts it) from a balloon sounding: by default the shipped representative profile
(``wind_profile_representative.csv``); ``KrigingWindProfile.from_csv(path)`` loads a user's
``altitude_km,speed_m_s,direction_deg`` file through the same loader as ``TableWindProfile.from_csv``.

* Inside the sounding: Kriging means of the speed and of the unwrapped direction (rad), tuned by the max
  |SCVR| (``tune=True``, `kriging.tune_kriging`) or with a given kernel. ``speed_std(h)`` and
  ``direction_std(h)`` give s' for the seed's +/- 3 s' band (Fig. 3).
* Outside (seed Sec. VI.B): exactly as ``TableWindProfile``: above the top sample the speed is held at the
  top sample value and the direction at the circular mean of all samples (on the branch nearest the top
  sample), below the bottom sample both are held at the bottom sample values, reached from the surface's
  end value and slope by a C1 cubic Hermite over ``blend_m`` (default 1 km) beyond the end sample. s' is the
  Kriging s' at the raw altitude (it grows away from the data) even where the mean is held.
* Derivatives: ``dspeed_dh``, ``ddirection_dh`` and the second derivatives ``d2speed_dh2``,
  ``d2direction_dh2`` (the wind shear rate for the stability criterion), all complex-step safe by the
  real-value-plus-derivative trick (f(h + i e) = f(h) + i e f'(h), using the Kriging mean's derivatives up
  to the third). The second derivatives jump at the ends of the Hermite bands (the blend is C1, as in
  ``TableWindProfile``).
"""
from __future__ import annotations

import copy
import math
import time

import numpy as np

from mdo_ascent import forked
from mdo_ascent.components.wind import (TableWindProfile, WindProfile, check_convention, circular_mean,
                                        representative_profile)
from mdo_ascent.surrogates.kriging import (DEFAULT_HYPER_OPT, DEFAULT_THETA_BOUNDS_CANDIDATES, SMOOTH_KERNELS,
                                           SMT_DEFAULT_THETA_BOUNDS, KrigingPredictor, PointCache, fit_kriging,
                                           tune_kriging)

WIND_TUNE_POLYS = ("constant", "linear")

#: [value, d/dh, d2/dh2, d3/dh3] arrays kept per quantity (`kriging.PointCache`): the wind and stability
#: components ask for the speed, its slope and curvature (and the direction's) at the same altitudes.
DERIVS_CACHE_SIZE = 16


def _hermite_to_constant_derivs(t, v0, m0, c, order=3):
    """The C1 cubic Hermite of ``components.wind._hermite_to_constant`` (v0, slope m0 per unit t at t = 0,
    constant c with zero slope at t = 1; c for t >= 1) and its derivatives in t: [f, f', f'', f'''][:order + 1]."""
    h = [lambda: (2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, 3 * t**2 - 2 * t**3),
         lambda: (6 * t**2 - 6 * t, 3 * t**2 - 4 * t + 1, 6 * t - 6 * t**2),
         lambda: (12 * t - 6, 6 * t - 4, 6 - 12 * t),
         lambda: (12.0 + 0 * t, 6.0 + 0 * t, -12.0 + 0 * t)]
    beyond = t >= 1.0
    out = []
    for k in range(order + 1):
        h00, h10, h01 = h[k]()
        val = v0 * h00 + m0 * h10 + c * h01
        out.append(np.where(beyond, c if k == 0 else 0.0, val))
    return out


class KrigingWindProfile(WindProfile):
    """Kriging wind profile (see the module docstring).

    Parameters
    ----------
    alt_m, speed_m_s, direction_deg : the sounding (altitude strictly increasing, >= 4 samples).
    convention : 'from' (default) or 'towards', as in ``TableWindProfile``.
    blend_m : width of the Hermite bands beyond the end samples, m.
    tune : choose regression/correlation/theta bounds per quantity by the max |SCVR| (default True; about
        2.5 s of CPU for the 89-sample representative profile, 6.6 s with SMT's COBYLA) or use ``poly``,
        ``corr``, ``theta_bounds``. On the representative profile the likelihood often peaks at a
        degenerate, very long correlation length (theta ~ 1e-4, cond(R) ~ 1e15: the "surface" then no
        longer passes through the samples); the default search prefers a well-conditioned optimum
        (`likelihood.MAX_COND`), the SCVR rejects what degenerate ones remain (max |SCVR| 13-17, squar_exp)
        and keeps linear/matern32 for the speed (3.35) and linear/matern52 for the direction (2.93).
    n_start, seed, hyper_opt : passed to SMT (see `kriging.fit_kriging`).
    tuned : {"speed" | "direction": `kriging.TuningResult`} of quantities tuned already (`start`: the
        `tune_kriging` of the same data and options), used instead of tuning them here.
    """

    def __init__(self, alt_m, speed_m_s, direction_deg, convention="from", blend_m=1000.0, tune=True,
                 poly="constant", corr="matern32", theta_bounds=SMT_DEFAULT_THETA_BOUNDS,
                 polys=WIND_TUNE_POLYS, corrs=SMOOTH_KERNELS,
                 theta_bounds_candidates=DEFAULT_THETA_BOUNDS_CANDIDATES, n_start=3, seed=0,
                 hyper_opt=DEFAULT_HYPER_OPT, tuned=None):
        check_convention(convention)
        if corr not in SMOOTH_KERNELS:
            raise ValueError(f"option 'corr' must be one of {SMOOTH_KERNELS}, got {corr!r}")
        # validation of the samples (and the seed's constants) exactly as the tabulated profile
        table = TableWindProfile(alt_m, speed_m_s, direction_deg, convention=convention, blend_m=blend_m)
        self.table = table
        self.convention, self.blend_m = convention, table.blend_m
        self.alt_m, self.speed_m_s, self.direction_deg = table.alt_m, table.speed_m_s, table.direction_deg
        self.h_bottom, self.h_top = table.h_bottom, table.h_top
        psi = self._quantities(table)["direction"]
        self.direction_mean = circular_mean(psi)
        top = self.direction_mean + 2.0 * math.pi * round((psi[-1] - self.direction_mean) / (2.0 * math.pi))
        self._ends = {"speed": (self.speed_m_s[0], self.speed_m_s[-1]), "direction": (psi[0], top)}
        self._cache = PointCache(DERIVS_CACHE_SIZE)
        self.models, self.predictors, self.tuning = {}, {}, {}
        tuned = tuned or {}
        for name, y in self._quantities(table).items():
            if tune:
                res = tuned.get(name) or tune_kriging(self.alt_m, y, polys=polys, corrs=corrs,
                                                      theta_bounds=theta_bounds_candidates, n_start=n_start,
                                                      seed=seed, hyper_opt=hyper_opt)
                self.tuning[name], model = res, res.model
            else:
                model = fit_kriging(self.alt_m, y, poly=poly, corr=corr, theta_bounds=theta_bounds,
                                    n_start=n_start, seed=seed, hyper_opt=hyper_opt)
            self.models[name] = model
            self.predictors[name] = KrigingPredictor(model)

    @staticmethod
    def _quantities(table):
        """The fitted quantities of a sounding (a validated `TableWindProfile`): the speed and the unwrapped
        direction in rad."""
        return {"speed": table.speed_m_s, "direction": np.unwrap(np.radians(table.direction_deg))}

    @classmethod
    def start(cls, table, convention="from", **kwargs):
        """`of_table` with the quantities' SCVR tunings started beside the caller, each in a forked child
        (`forked.start`, with the constructor's tuning options); `StartedWindProfile.result` builds the profile
        from them (where no child could be forked, the tunings run there: the same profile either way). Without
        tuning (``tune=False``) nothing is started."""
        args = (table.alt_m, table.speed_m_s, table.direction_deg)
        kwargs = dict(kwargs, convention=convention, blend_m=table.blend_m)
        check_convention(convention)
        jobs = {}
        if kwargs.get("tune", True):
            opts = {k: v for k, v in kwargs.items() if k in ("n_start", "seed", "hyper_opt")}
            opts.update(polys=kwargs.get("polys", WIND_TUNE_POLYS), corrs=kwargs.get("corrs", SMOOTH_KERNELS),
                        theta_bounds=kwargs.get("theta_bounds_candidates", DEFAULT_THETA_BOUNDS_CANDIDATES))
            jobs = {name: forked.start(_timed_tuning, table.alt_m, y, **opts)
                    for name, y in cls._quantities(table).items()}
        return StartedWindProfile(cls, args, kwargs, jobs)

    @classmethod
    def of_table(cls, table, convention="from", **kwargs):
        """Fit the sounding of a `TableWindProfile` (its samples and ``blend_m``)."""
        return cls(table.alt_m, table.speed_m_s, table.direction_deg, convention=convention, blend_m=table.blend_m,
                   **kwargs)

    @classmethod
    def from_csv(cls, path, convention="from", blend_m=1000.0, **kwargs):
        """Fit a sounding CSV ``altitude_km,speed_m_s,direction_deg`` (``TableWindProfile.from_csv``)."""
        return cls.of_table(TableWindProfile.from_csv(path, convention=convention, blend_m=blend_m), convention,
                            **kwargs)

    @classmethod
    def representative(cls, convention="from", **kwargs):
        """The shipped representative sounding (``components.wind.representative_profile``)."""
        return cls.of_table(representative_profile(convention=convention), convention, **kwargs)

    # --- real evaluation: [value, d/dh, d2/dh2, d3/dh3] ------------------------------------------
    def values_only(self):
        """A view of this profile (same fit, same values) whose speed(h) and direction(h) compute the values
        alone, without the derivatives up to the third that a call otherwise computes and caches for the
        derivative methods: for models that are run but never linearised (the explicit simulation, the
        dropped-stage propagation). The derivative methods are unchanged."""
        view = copy.copy(self)
        view._values_order = 0
        return view

    _values_order = 3               # the derivatives computed (and cached) with a value

    def _derivs(self, name, h, order=3):
        hr = np.asarray(h, dtype=float)
        key = PointCache.key(name, order, hr)
        hit = self._cache.get(key)
        return hit if hit is not None else self._cache.put(key, self._derivs_uncached(name, hr, order))

    def _derivs_uncached(self, name, h, order=3):
        p = self.predictors[name]
        lo, hi, b = self.h_bottom, self.h_top, self.blend_m
        hr = np.asarray(h, dtype=float).ravel()
        inside = p.mean_1d(np.clip(hr, lo, hi), order=order)
        if hr.size and lo <= hr.min() and hr.max() <= hi:          # no Hermite band: the Kriging mean itself
            return [v.reshape(np.shape(h)) for v in inside]
        (v_lo, v_hi), (m_lo, m_hi) = self._end_slopes(name)
        c_lo, c_hi = self._ends[name]
        up, down = hr > hi, hr < lo
        # only the bands some altitude is in
        above = _hermite_to_constant_derivs((hr - hi) / b, v_hi, m_hi * b, c_hi, order) if up.any() else None
        below = _hermite_to_constant_derivs((lo - hr) / b, v_lo, -m_lo * b, c_lo, order) if down.any() else None
        res = []
        for k in range(order + 1):
            v = inside[k] if above is None else np.where(up, above[k] / b**k, inside[k])
            v = v if below is None else np.where(down, below[k] * (-1.0 / b) ** k, v)
            res.append(v.reshape(np.shape(h)))
        return res

    def _end_slopes(self, name):
        """The Kriging mean and its slope at the bottom and the top sample: ((v_lo, v_hi), (m_lo, m_hi))."""
        cache = self.__dict__.setdefault("_end_slope_cache", {})
        if name not in cache:
            cache[name] = self.predictors[name].mean_1d(np.array([self.h_bottom, self.h_top]), order=1)
        return cache[name]

    def _cs(self, name, h, k):
        """k-th derivative of ``name`` at h, complex-step safe."""
        if np.iscomplexobj(h):
            d = self._derivs(name, np.real(h))
            return d[k] + 1j * np.imag(h) * d[k + 1]
        d = self._derivs(name, np.asarray(h, dtype=float), order=max(k, self._values_order))
        return d[k].copy()                  # the cached array stays untouched

    def speed(self, h):
        return self._cs("speed", h, 0)

    def dspeed_dh(self, h):
        return self._cs("speed", h, 1)

    def d2speed_dh2(self, h):
        """Second derivative of the wind speed, 1/(m s) (wind shear rate)."""
        return self._cs("speed", h, 2)

    def direction(self, h):
        return self._cs("direction", h, 0)

    def ddirection_dh(self, h):
        return self._cs("direction", h, 1)

    def d2direction_dh2(self, h):
        """Second derivative of the wind direction, rad/m^2."""
        return self._cs("direction", h, 2)

    def _std(self, name, h):
        s2 = self.predictors[name].variance(np.real(np.asarray(h)).ravel()[:, None])
        return np.sqrt(np.maximum(s2, 0.0)).reshape(np.shape(h))

    def speed_std(self, h):
        """Kriging standard error s' of the speed, m/s (real; the +/- 3 s' band of seed Fig. 3)."""
        return self._std("speed", h)

    def direction_std(self, h):
        """Kriging standard error s' of the direction, rad (real)."""
        return self._std("direction", h)


def _timed_tuning(x, y, **options):
    """(`tune_kriging(x, y, **options)`, the seconds it took)."""
    t0 = time.perf_counter()
    return tune_kriging(x, y, **options), time.perf_counter() - t0


class StartedWindProfile:
    """A `KrigingWindProfile` whose tunings run in forked children (`KrigingWindProfile.start`). ``profile``: the
    object `result` returns, empty until then (a problem may hold it meanwhile: a `WindComp` reads its profile at
    compute only). ``seconds``: how long the fit took once `result` has returned (the longest child's tuning, or
    all of it where it ran there)."""

    def __init__(self, cls, args, kwargs, jobs):
        self._build = (cls, args, kwargs)
        self._jobs = jobs
        self.forked = any(job.forked for job in jobs.values())     # whether any child was started
        self.seconds = None
        self.profile = cls.__new__(cls)

    def result(self):
        """The profile, built from the children's tunings (each one made here if its child failed)."""
        cls, args, kwargs = self._build
        t0 = time.perf_counter()
        try:
            done = {name: job.result() for name, job in self._jobs.items()}
            built = cls(*args, **kwargs, tuned={name: res for name, (res, _) in done.items()})
        finally:
            self.close()
        self.profile.__dict__.update(built.__dict__)
        self.seconds = max((secs for _, secs in done.values()), default=0.0) if self.forked \
            else time.perf_counter() - t0
        return self.profile

    def close(self):
        """Stop the children still tuning (a caller that no longer wants the profile)."""
        for job in self._jobs.values():
            job.close()
