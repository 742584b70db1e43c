"""Aerodynamic data sources: the "expensive" analyses (CFD runs, wind-tunnel tests) the response surfaces
are built from (seed Sec. III.A, IV, VI.A).

Interface (`AeroDataSource`): ``evaluate(mach, alpha, re=None) -> (CD, CL)`` at arrays of points (alpha in
rad, Re' the Reynolds number per metre, optional). Every evaluated point is an expensive sample: the
source counts them (``n_evaluations``) and logs them (``log``: one record per call with the points and the
results; ``samples()`` concatenates them), so an adaptive loop can report its sampling budget.
``truth``: the source's exact functions ``(mach, alpha) -> (CD, CL)`` when they are cheap to call (not
counted as samples): the adaptive loop reports the surfaces' errors against them and ``aero = "source"``
flies them (`source_aero.SourceAeroComp`); None when the source cannot answer cheaply (a table, a command).

* `AnalyticAeroSource`: the seed's analytic model, eqs. 13-14 (``components.aero.seed_cd``/``seed_cl``),
  the stand-in for CFD / wind-tunnel runs in the seed's example (Sec. VI.A). Re' is ignored.
* `TableAeroSource`: a CSV of samples ``mach,alpha_deg,CD,CL`` (header required; '#' comments and blank
  lines skipped; a bad line raises ValueError naming the file and line). Two modes (option ``mode``):
  'exact' (default) returns only tabulated points (a query that is not in the table, to 1e-9 relative,
  raises ValueError): a table of wind-tunnel or CFD runs cannot answer a new condition without a new run,
  and interpolating it would feed the Kriging surface interpolated values dressed up as data (its s'
  would then be meaningless). 'grid' interpolates bilinearly when the points form a full regular
  Mach x alpha grid (ValueError otherwise, and outside the grid), for tables that are already a
  trusted, dense aero database.
* `CallableAeroSource(fn)`: any user callable ``fn(mach, alpha[, re]) -> (CD, CL)``.
* `CachedAeroSource(inner, csv)`: ``inner`` behind the samples of an earlier run (``mdo-ascent run
  --resume``): only points not in the file are evaluated.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from mdo_ascent import constants as C
from mdo_ascent.components.aero import seed_cd, seed_cl
from mdo_ascent.tables import read_numeric_rows

AERO_CSV_COLUMNS = ("mach", "alpha_deg", "CD", "CL")
TABLE_MODES = ("exact", "grid")
TABLE_MATCH_TOL = 1e-9          # a query matches a tabulated point within this (box-scaled) distance


class AeroDataSource:
    """Base class: subclasses implement ``_evaluate(mach, alpha, re) -> (CD, CL)`` on 1-D float arrays."""

    uses_re = False
    truth = None            # exact (mach, alpha) -> (CD, CL), or None (module docstring)

    def __init__(self):
        self.n_evaluations = 0
        self.log = []

    def evaluate(self, mach, alpha, re=None):
        """CD and CL at the points (mach, alpha[, re]); alpha in rad. Counts and logs every point."""
        mach = np.atleast_1d(np.asarray(mach, dtype=float)).ravel()
        alpha = np.atleast_1d(np.asarray(alpha, dtype=float)).ravel()
        if mach.shape != alpha.shape:
            raise ValueError(f"evaluate: mach has {mach.size} points but alpha has {alpha.size}")
        if re is not None:
            re = np.broadcast_to(np.asarray(re, dtype=float).ravel(), mach.shape).copy()
        if not (np.all(np.isfinite(mach)) and np.all(np.isfinite(alpha))):
            raise ValueError("evaluate: mach and alpha must be finite")
        cd, cl = self._evaluate(mach, alpha, re)
        cd = np.broadcast_to(np.asarray(cd, dtype=float), mach.shape).copy()
        cl = np.broadcast_to(np.asarray(cl, dtype=float), mach.shape).copy()
        if not (np.all(np.isfinite(cd)) and np.all(np.isfinite(cl))):
            raise ValueError("evaluate: the source returned non-finite CD or CL")
        self.n_evaluations += mach.size
        self.log.append({"mach": mach, "alpha": alpha, "re": re, "CD": cd, "CL": cl})
        return cd, cl

    def samples(self):
        """All evaluated points so far: dict of 1-D arrays mach, alpha (rad), CD, CL."""
        keys = ("mach", "alpha", "CD", "CL")
        if not self.log:
            return {k: np.zeros(0) for k in keys}
        return {k: np.concatenate([rec[k] for rec in self.log]) for k in keys}

    def _evaluate(self, mach, alpha, re):
        raise NotImplementedError


class AnalyticAeroSource(AeroDataSource):
    """Seed eqs. 13-14 (``seed_cd``, ``seed_cl``) as an expensive source."""

    @staticmethod
    def truth(mach, alpha):
        """Seed eqs. 13-14 (not counted as samples)."""
        return seed_cd(mach, alpha), seed_cl(mach, alpha)

    def _evaluate(self, mach, alpha, re):
        return seed_cd(mach, alpha), seed_cl(mach, alpha)


class CallableAeroSource(AeroDataSource):
    """A user callable ``fn(mach, alpha) -> (CD, CL)`` (or ``fn(mach, alpha, re)`` with uses_re=True);
    ``truth``: its exact functions, if cheap (e.g. ``truth=fn``; default None: not called outside samples)."""

    def __init__(self, fn, uses_re=False, truth=None):
        if not callable(fn):
            raise ValueError(f"option 'fn' must be callable, got {fn!r}")
        super().__init__()
        self.fn = fn
        if truth is not None:
            self.truth = truth
        self.uses_re = bool(uses_re)

    def _evaluate(self, mach, alpha, re):
        if self.uses_re:
            if re is None:
                raise ValueError("evaluate: this source needs re (Reynolds number per metre)")
            return self.fn(mach, alpha, re)
        return self.fn(mach, alpha)


def read_aero_csv(path):
    """Read a ``mach,alpha_deg,CD,CL`` CSV: returns (mach, alpha_rad, CD, CL) arrays. A bad line raises
    ValueError naming the file and line number."""
    path = Path(path)
    rows = []
    for lineno, vals in read_numeric_rows(path, AERO_CSV_COLUMNS):
        if vals[0] < 0.0:
            raise ValueError(f"{path}:{lineno}: negative Mach number {vals[0]}")
        rows.append(vals)
    if not rows:
        raise ValueError(f"{path}: no samples")
    a = np.array(rows)
    key = np.round(a[:, :2], 12)
    if np.unique(key, axis=0).shape[0] != a.shape[0]:
        raise ValueError(f"{path}: duplicate (mach, alpha_deg) points")
    return a[:, 0], a[:, 1] * C.DEG, a[:, 2], a[:, 3]


class TableAeroSource(AeroDataSource):
    """Tabulated aero samples from a ``mach,alpha_deg,CD,CL`` CSV (see the module docstring for ``mode``)."""

    def __init__(self, path, mode="exact"):
        if mode not in TABLE_MODES:
            raise ValueError(f"option 'mode' must be one of {TABLE_MODES}, got {mode!r}")
        super().__init__()
        self.path = Path(path)
        self.mode = mode
        self.mach, self.alpha, self.cd, self.cl = read_aero_csv(self.path)
        if mode == "grid":
            mg, ag = np.unique(self.mach), np.unique(self.alpha)
            if mg.size < 2 or ag.size < 2 or mg.size * ag.size != self.mach.size:
                raise ValueError(f"{self.path}: mode 'grid' needs a full regular Mach x alpha grid "
                                 f"({mg.size} x {ag.size} values for {self.mach.size} points)")
            im, ia = np.searchsorted(mg, self.mach), np.searchsorted(ag, self.alpha)
            cd_g, cl_g = np.empty((mg.size, ag.size)), np.empty((mg.size, ag.size))
            cd_g[im, ia], cl_g[im, ia] = self.cd, self.cl
            self._interp = [RegularGridInterpolator((mg, ag), g, bounds_error=False, fill_value=np.nan)
                            for g in (cd_g, cl_g)]

    def points(self):
        """The tabulated points, (n, 2) columns (mach, alpha rad): the design an 'exact' table offers."""
        return np.column_stack([self.mach, self.alpha])

    def _evaluate(self, mach, alpha, re):
        if self.mode == "grid":
            pts = np.column_stack([mach, alpha])
            cd, cl = (f(pts) for f in self._interp)
            bad = ~np.isfinite(cd)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ValueError(f"{self.path}: point M={mach[i]:g}, alpha={alpha[i] / C.DEG:g} deg is "
                                 "outside the tabulated grid")
            return cd, cl
        idx, hit = self.lookup(mach, alpha)
        if not np.all(hit):
            i = int(np.argmin(hit))
            raise ValueError(f"{self.path}: point M={mach[i]:g}, alpha={alpha[i] / C.DEG:g} deg is not "
                             "tabulated (mode 'exact' returns only the tabulated samples)")
        return self.cd[idx], self.cl[idx]

    def lookup(self, mach, alpha):
        """(idx, hit): for each point the nearest tabulated row and whether it is that row (to
        `TABLE_MATCH_TOL` in box-scaled units); does not count as an evaluation."""
        mach = np.atleast_1d(np.asarray(mach, dtype=float))
        alpha = np.atleast_1d(np.asarray(alpha, dtype=float))
        scale = np.array([max(np.ptp(self.mach), 1.0), max(np.ptp(self.alpha), C.DEG)])
        d = (np.abs(mach[:, None] - self.mach[None, :]) / scale[0]
             + np.abs(alpha[:, None] - self.alpha[None, :]) / scale[1])
        idx = np.argmin(d, axis=1)
        return idx, d[np.arange(mach.size), idx] <= TABLE_MATCH_TOL


class CachedAeroSource(AeroDataSource):
    """``inner`` behind the samples of an earlier run (a ``mach,alpha_deg,CD,CL`` CSV, e.g. the
    aero_samples.csv a failed ladder left in its checkpoint): a point found there (`TableAeroSource.lookup`)
    is answered from the file, any other by ``inner``, the only expensive evaluations
    (``inner.n_evaluations``; ``n_cached`` counts the answers from the file). ``unused()``: the file's rows
    not asked for yet (a checkpoint keeps them)."""

    def __init__(self, inner, path):
        super().__init__()
        self.inner = inner
        self.uses_re = inner.uses_re
        self.table = TableAeroSource(path)
        self.n_cached = 0
        self._used = np.zeros(self.table.mach.size, dtype=bool)

    @property
    def truth(self):
        """The exact functions of the source behind the file."""
        return self.inner.truth

    def _evaluate(self, mach, alpha, re):
        idx, hit = self.table.lookup(mach, alpha)
        cd, cl = np.empty(mach.size), np.empty(mach.size)
        cd[hit], cl[hit] = self.table.cd[idx[hit]], self.table.cl[idx[hit]]
        self._used[idx[hit]] = True
        self.n_cached += int(np.count_nonzero(hit))
        miss = ~hit
        if np.any(miss):
            try:
                cd[miss], cl[miss] = self.inner.evaluate(mach[miss], alpha[miss], None if re is None else re[miss])
            except Exception as exc:
                done = getattr(exc, "completed", None)
                if done is not None:        # user_sources.AeroSampleError: keep the file's answers too
                    exc.completed = tuple(np.concatenate([a[hit], np.asarray(b, float)])
                                          for a, b in zip((mach, alpha, cd, cl), done))
                raise
        return cd, cl

    def unused(self):
        """(mach, alpha rad, CD, CL) of the file's rows no evaluation has asked for yet."""
        keep = ~self._used
        return self.table.mach[keep], self.table.alpha[keep], self.table.cd[keep], self.table.cl[keep]
