"""EIF along an optimal path (seed Sec. IV, eq. 12): `path_eif_along` evaluates EIF(-q, s') of C_D and C_L
along the path (densified linearly in time within each phase), `select_samples` picks the next sample(s) at
its largest local maxima where a sample may go (`admissible`), and `surrogate_quality` reports the
surfaces' cross-validation and, with a source's exact functions, their error along the path."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..eif import path_eif
from ..surrogates import loo_scvr
from .sources import COEFFICIENTS

@dataclass
class EIFPath:
    """EIF(-q, s') along a flight path, at the nodes and on the densified path (``dense_*``)."""
    time: np.ndarray
    phase: np.ndarray
    mach: np.ndarray
    alpha: np.ndarray           # rad
    q: np.ndarray               # Pa
    std: dict                   # coefficient -> s' at the nodes
    eif: dict                   # coefficient -> EIF at the nodes
    dense_time: np.ndarray
    dense_phase: np.ndarray
    dense_mach: np.ndarray
    dense_alpha: np.ndarray
    dense_q: np.ndarray
    dense_eif: dict             # coefficient -> EIF; plus "combined"
    scale: dict                 # coefficient -> normalisation of s' (std of the samples)
    dense_score: np.ndarray = None    # the "sensitivity" criterion on the dense path (None: EIF's "combined")

    def max_eif(self):
        return {k: float(np.max(v)) for k, v in self.dense_eif.items()}


def _unique_time(t, *arrays):
    keep = np.concatenate([[True], np.diff(t) > 1e-9 * max(1.0, abs(t[-1]))])
    return (t[keep],) + tuple(a[keep] for a in arrays)


def _densify(ts, n_sub):
    """(time, phase, mach, alpha, q) interpolated linearly in time, n_sub points per node interval, phase
    by phase (never across a phase boundary)."""
    t_all, ph_all = np.asarray(ts["time"], float), np.asarray(ts["phase"]).astype(str)
    out = {k: [] for k in ("time", "phase", "mach", "alpha", "q")}
    for name in dict.fromkeys(ph_all):
        sel = ph_all == name
        t, m, a, q = _unique_time(t_all[sel], *(np.asarray(ts[k], float).ravel()[sel] for k in
                                                ("mach", "alpha", "q")))
        if t.size < 2:
            td = t
        else:
            frac = np.linspace(0.0, 1.0, n_sub + 1)[:-1]
            td = np.concatenate([(t[:-1, None] + frac[None, :] * np.diff(t)[:, None]).ravel(), t[-1:]])
        out["time"].append(td)
        out["phase"].append(np.full(td.size, name, dtype=object))
        for k, y in (("mach", m), ("alpha", a), ("q", q)):
            out[k].append(np.interp(td, t, y) if t.size > 1 else y)
    return {k: np.concatenate(v) for k, v in out.items()}


def coefficient_scales(surrogate):
    """Normalisation of each coefficient's s' in the EIF: the std of its samples."""
    return {k: float(max(np.std(surrogate.y[k]), 1e-12)) for k in COEFFICIENTS}


def path_eif_along(solution, surrogate, *, n_sub=8, scale=None):
    """EIF(-q, s') of C_D and C_L (seed eq. 12 with f = -q/q_max, `eif.path_eif`) along the path of
    ``solution`` (a Solution or its timeseries), using each node's (M, alpha) and the surrogate's s'.

    The dense path interpolates M, alpha and q linearly in time between the nodes of each phase
    (``n_sub`` points per interval). ``scale`` (default `coefficient_scales`) normalises s' of each
    coefficient (module docstring): ``std`` holds the raw s', ``eif`` and ``dense_eif`` the EIF of the
    normalised s'."""
    ts = solution.timeseries if hasattr(solution, "timeseries") else solution
    t = np.asarray(ts["time"], float)
    mach, alpha, q = (np.asarray(ts[k], float).ravel() for k in ("mach", "alpha", "q"))
    dense = _densify(ts, n_sub)
    scale = coefficient_scales(surrogate) if scale is None else scale
    qmax = float(np.max(dense["q"]))
    pred = surrogate.predict_values(mach, alpha)        # s' only: no derivatives (`predict`'s Hessians)
    pred_d = surrogate.predict_values(dense["mach"], dense["alpha"])
    std = {k: pred[k + "_std"] for k in COEFFICIENTS}
    eif_nodes = {k: _eif(q, std[k] / scale[k], qmax) for k in COEFFICIENTS}
    eif_dense = {k: _eif(dense["q"], pred_d[k + "_std"] / scale[k], qmax) for k in COEFFICIENTS}
    eif_dense["combined"] = sum(eif_dense[k] for k in COEFFICIENTS)
    return EIFPath(t, np.asarray(ts["phase"]), mach, alpha, q, std, eif_nodes, dense["time"], dense["phase"],
                   dense["mach"], dense["alpha"], dense["q"], eif_dense, dict(scale))


def _eif(q, s, qmax):
    """path_eif with a given q_max (the dense path's), so nodes and dense points share one f_min."""
    q = np.asarray(q, float)
    return path_eif(np.append(q, qmax), np.append(s, 1.0))[:-1]


def _box_scale(surrogate):
    b = surrogate.bounds
    return b[:, 1] - b[:, 0]


def _distances(x, samples, scale):
    d = (x[:, None, :] - samples[None, :, :]) / scale
    return np.sqrt(np.sum(d * d, axis=-1))

def admissible(path, min_q_fraction=0.0):
    """Mask of the dense path's points where a sample may go: q >= ``min_q_fraction`` * the path's max q
    (``[adaptive] min_q_fraction``; 0: everywhere). Where the dynamic pressure is a small fraction of its
    maximum the aerodynamic force hardly moves the trajectory, whatever the surrogate's s' there."""
    q = np.asarray(path.dense_q, float)
    return q >= float(min_q_fraction) * float(np.max(q)) if q.size else np.zeros(0, bool)


def select_samples(path, surrogate, batch=1, min_distance=0.01, min_q_fraction=0.0):
    """The next sample points: the ``batch`` largest local maxima (in time) of the combined EIF along the
    dense path, each farther than ``min_distance`` (in units of the sample box) from every sample and from
    the points already chosen, among the points where q >= ``min_q_fraction`` * max q (`admissible`; the
    criterion is taken as 0 elsewhere, so the edge of the admissible stretch can be a maximum). Returns
    (points (k, 2) of (M, alpha rad), indices into the dense path, number of maxima rejected as too close)."""
    crit = path.dense_eif["combined"] if path.dense_score is None else path.dense_score
    e = np.where(admissible(path, min_q_fraction), crit, 0.0)
    x = np.column_stack([path.dense_mach, path.dense_alpha])
    # local maxima along each phase's time axis (plateaus: first point)
    same_l = np.concatenate([[False], path.dense_phase[1:] == path.dense_phase[:-1]])
    same_r = np.concatenate([path.dense_phase[:-1] == path.dense_phase[1:], [False]])
    left = np.where(same_l, np.concatenate([[-np.inf], e[:-1]]), -np.inf)
    right = np.where(same_r, np.concatenate([e[1:], [-np.inf]]), -np.inf)
    peaks = np.flatnonzero((e > left) & (e >= right) & (e > 0.0))
    order = peaks[np.argsort(-e[peaks], kind="stable")]
    scale = _box_scale(surrogate)
    chosen, idx, rejected = [], [], 0
    for i in order:
        if len(chosen) >= batch:
            break
        ref = np.vstack([surrogate.x] + ([np.array(chosen)] if chosen else []))
        if np.min(_distances(x[i:i + 1], ref, scale)) < max(min_distance, 1e-9):
            rejected += 1
            continue
        chosen.append(x[i])
        idx.append(int(i))
    return np.array(chosen).reshape(-1, 2), np.array(idx, dtype=int), rejected

# ======================================================================================================
# Surrogate quality
# ======================================================================================================

def surrogate_quality(surrogate, path=None, truth=None):
    """max |SCVR| per coefficient (closed-form LOO, seed eq. 11), and with ``truth`` (a callable
    (mach, alpha) -> (CD, CL), e.g. the analytic source's functions) the errors along ``path`` (an
    EIFPath): RMS over the nodes and q-weighted RMS sqrt(sum q^2 dC^2 / sum q^2)."""
    out = {"n_samples": int(surrogate.n_samples)}
    for k in COEFFICIENTS:
        try:
            out[f"max_abs_scvr_{k}"] = float(np.max(np.abs(loo_scvr(surrogate.models[k]))))
        except Exception:                   # pragma: no cover - quality is a report, never a failure
            out[f"max_abs_scvr_{k}"] = None
    if path is not None:
        for k in COEFFICIENTS:
            out[f"path_max_std_{k}"] = float(np.max(path.std[k]))
        if truth is not None:
            pred = surrogate.predict_values(path.mach, path.alpha, std=False)
            exact = dict(zip(COEFFICIENTS, truth(path.mach, path.alpha)))
            w = path.q ** 2
            for k in COEFFICIENTS:
                err = pred[k] - exact[k]
                out[f"path_rms_error_{k}"] = float(np.sqrt(np.mean(err * err)))
                out[f"path_q_rms_error_{k}"] = float(np.sqrt(np.sum(w * err * err) / max(np.sum(w), 1e-300)))
    return out


def analytic_truth(mach, alpha):
    """Seed eqs. 13-14 (the exact functions behind `AnalyticAeroSource`)."""
    from ..components.aero import seed_cd, seed_cl
    return seed_cd(mach, alpha), seed_cl(mach, alpha)


def _truth_of(source):
    """The exact aero functions behind a source, when known (`aero_data.AeroDataSource.truth`: seed eqs.
    13-14 for the analytic source, the user's function for a python source, the source behind a resumed
    run's cache, a CallableAeroSource's ``truth``), else None (a table, a command)."""
    return getattr(source, "truth", None)
