"""EIF adaptive aero sampling and the fidelity ladder (seed Secs. IV, V, VI).

Three layers, each usable alone:

* **Surrogates of a mission** (seed Sec. VI.A-B): `aero_source` (the "expensive" data source of
  ``[surrogates.aero]``: seed eqs. 13-14 or a CSV of runs), `initial_surrogate` (an `AeroSurrogate` on a
  seeded Latin hypercube of ``initial_samples`` points over the mission's sample box, 50 over
  0 < M < 3, 0 < alpha < 10 deg in the seed), `wind_model` (`KrigingWindProfile` of the sounding, or the
  spline table) and `kriging_aero_factory` (the ``aero_factory`` of `trajectory.build_problem`).
* **The EIF outer loop** (seed Sec. IV, eq. 12): `path_eif_along` evaluates EIF(-q, s') of C_D and C_L
  along an optimal path (each node's Mach, alpha and q; the path densified linearly in time within each
  phase, so the maximum is that of a 1-D function of time: no GA), `select_samples` picks the next
  sample(s) at the largest local maxima, rejecting points closer than ``min_distance`` to a sample, and
  `adaptive_sampling` runs optimise -> EIF -> sample -> refit -> re-optimise on the SAME `om.Problem`:
  the `AeroSurrogate` is refit in place (`KrigingAeroComp` reads it at its next compute) and the driver
  restarts from the current optimum. It stops when the budget is spent, the largest EIF is below
  ``eif_tol`` or no admissible candidate is left; every iteration's samples, surrogate quality and
  optimum are kept (`EIFIteration`).
* **The ladder** (seed Sec. V): `run_ladder` solves the ``[[ladder]]`` levels in order, each on a new
  problem warm started from the previous level's optimum (`trajectory.set_initial_guess`), the last one
  with adaptive sampling, and returns a `LadderResult` whose ``solution.extra`` carries ``levels`` and
  ``eif_history`` (passed to summary.json by results.py).

Which EIF picks the sample (decision)
-------------------------------------
One expensive analysis (a CFD run) gives C_D and C_L at once, so one (M, alpha) is chosen for both.
Both arguments of EIF are made dimensionless: f = -q/q_max (`eif.path_eif`) and s'_k divided by the
spread (standard deviation) of coefficient k's samples, so EIF_k = EIF(-q/q_max, s'_k / std(C_k samples))
and the two coefficients are comparable. The selection criterion is their sum,
``combined = EIF_CD + EIF_CL``; ``eif_tol`` applies to its maximum.

Truth
-----
When the source has exact functions (`AeroDataSource.truth`: seed eqs. 13-14 for the analytic source, the
user's function for ``source = "python"``), every iteration also records the surrogate's error against
them along the path (RMS and q-weighted), which a command (CFD) or table source cannot give; a level with
``aero = "source"`` flies them (`surrogates.source_aero`), the reference optimum of `bench/adaptive.py`
and `bench/adaptive_criteria.py`.

Where samples go (issue #14)
----------------------------
``[adaptive] min_q_fraction``: no sample where q < that fraction of the path's max q (`admissible`).
``[adaptive] criterion = "sensitivity"``: instead of the EIF, the score |dJ/dCD(t)| s'_CD + |dJ/dCL(t)| s'_CL
with dJ/dC the optimum's sensitivity to the aero coefficients at each node (`aero_sensitivities`: IPOPT's
multipliers and OpenMDAO's totals with respect to the aero outputs; `sensitivity_scores`); docs/method.md.
"""
from __future__ import annotations

import contextlib
import copy
import dataclasses
import os
import tempfile
import time as _time
from dataclasses import dataclass, field

import numpy as np

from . import constants as C
from . import trajectory as T
from .checkpoint import LadderCheckpoint
from .eif import path_eif
from .mission import AdaptiveOptions
from .surrogates import (AeroSurrogate, AnalyticAeroSource, KrigingAeroComp, KrigingWindProfile,
                         TableAeroSource, loo_scvr)
from .surrogates import user_sources as U
from .surrogates.source_aero import source_aero_factory

#: Sub-folder of a ladder's checkpoint folder holding a command source's run folders.
AERO_RUNS = "aero_runs"

COEFFICIENTS = ("CD", "CL")


# ======================================================================================================
# Surrogates of a mission
# ======================================================================================================

def aero_source(mission, *, allow_code=False, run_root=None, workers=None):
    """The expensive aero data source of ``mission.surrogates.aero`` (counts its evaluations).

    A ``python`` or ``command`` source runs code the mission file names: it is refused
    (`user_sources.CodeNotAllowed`, one line) unless ``allow_code`` or the mission file's folder is
    trusted (``MDO_ASCENT_TRUSTED_DIRS``). ``run_root``: the folder of a command source's run folders
    (default a new temporary folder; `run_ladder` puts them in its checkpoint folder). ``workers``:
    concurrent samples (default ``[adaptive] workers``)."""
    opt = mission.surrogates.aero
    if opt.source == "analytic":
        return AnalyticAeroSource()
    if opt.source == "file":
        return TableAeroSource(opt.file)
    if opt.source in U.CODE_SOURCES:
        src_file = getattr(mission, "source", None)
        base = os.path.dirname(os.path.abspath(src_file)) if src_file else None
        nw = int(workers if workers is not None else getattr(mission.adaptive, "workers", 1))
        if opt.source == "python":
            U.check_code_allowed("python", opt.function, src_file, allow_code)
            try:
                return U.PythonAeroSource(opt.function, search_dir=base, workers=nw)
            except ValueError as exc:
                raise U.CodeNotAllowed(f"{src_file or 'mission'}: surrogates.aero.function = {opt.function!r}: "
                                       f"{' '.join(str(exc).split())}") from None
        U.check_code_allowed("command", " ".join(opt.command), src_file, allow_code)
        if run_root is None:
            run_root = tempfile.mkdtemp(prefix="mdo_ascent_aero_runs_")
        return U.CommandAeroSource(opt.command, run_root, timeout_s=opt.timeout_s, workers=nw, base_dir=base)
    raise ValueError(f"surrogates.aero.source must be one of 'analytic', 'file', 'python', 'command', "
                     f"got {opt.source!r}")


def aero_runs_dir(checkpoint):
    """Where `run_ladder` puts a command source's run folders: ``<checkpoint>/aero_runs/run-<UTC time>-<pid>``
    (a resumed run adds its own, the earlier runs' folders are kept)."""
    stamp = _time.strftime("%Y%m%dT%H%M%SZ", _time.gmtime())
    return os.path.join(os.fspath(checkpoint), AERO_RUNS, f"run-{stamp}-{os.getpid()}")


def aero_bounds(mission):
    """The sample box ((M_lo, M_hi), (alpha_lo, alpha_hi)) of ``[surrogates.aero]`` (alpha in rad)."""
    o = mission.surrogates.aero
    return ((o.mach_min, o.mach_max), (o.alpha_min, o.alpha_max))


def initial_surrogate(mission, source=None, *, n=None, seed=None, tune=None, **kwargs):
    """The initial `AeroSurrogate`: ``n`` (default ``initial_samples``) seeded LHS points of ``source``
    (default `aero_source`) over the mission's sample box; a 'file' source uses its tabulated points.

    ``tune`` (default ``[surrogates.aero] tune``) chooses the kernels by the max |SCVR|; without tuning
    the ``poly``/``corr`` of the mission are used. Extra keyword arguments go to `AeroSurrogate`."""
    o = mission.surrogates.aero
    source = source if source is not None else aero_source(mission)
    tune = o.tune if tune is None else bool(tune)
    kw = dict(bounds=aero_bounds(mission), tune=tune, poly=o.poly, corr=o.corr,
              seed=o.seed if seed is None else seed)
    kw.update(kwargs)
    if isinstance(source, TableAeroSource):
        x = source.points()
        cd, cl = source.evaluate(x[:, 0], x[:, 1])
        return AeroSurrogate(x[:, 0], x[:, 1], cd, cl, **kw)
    return AeroSurrogate.from_source(source, n=o.initial_samples if n is None else int(n), **kw)


def kriging_aero_factory(surrogate):
    """``aero_factory(num_nodes)`` for `trajectory.build_problem`: a `KrigingAeroComp` on the shared,
    in-place retrainable ``surrogate``."""
    def factory(num_nodes):
        return KrigingAeroComp(num_nodes=num_nodes, surrogate=surrogate)
    factory.surrogate = surrogate
    return factory


def wind_model(mission, tune=None):
    """The wind profile of a mission with wind: `KrigingWindProfile` of the sounding (``[wind] file`` or
    the shipped one) when ``[surrogates.wind] model = "kriging"`` (seed Sec. VI.B), else the spline table
    (`trajectory.wind_profile`)."""
    o = mission.surrogates.wind
    tune = o.tune if tune is None else bool(tune)
    conv = mission.wind.direction_convention
    if o.model == "table":
        return T.wind_profile(dataclasses.replace(mission, physics=dataclasses.replace(mission.physics,
                                                                                        wind=True)))
    if mission.wind.file:
        return KrigingWindProfile.from_csv(mission.wind.file, convention=conv, tune=tune)
    return KrigingWindProfile.representative(convention=conv, tune=tune)


# ======================================================================================================
# Levels and problems
# ======================================================================================================

def level_mission(mission, level):
    """The mission at one `mission.FidelityLevel`: its physics, and constraints.max_q_alpha and
    constraints.stability only when the level asks for them (the other constraints unchanged)."""
    phys = dataclasses.replace(mission.physics, gravity=level.gravity, atmosphere=level.atmosphere,
                               wind=level.wind, thrust_at_altitude=level.thrust_at_altitude, aero=level.aero)
    cons = dataclasses.replace(mission.constraints,
                               max_q_alpha=mission.constraints.max_q_alpha if level.q_alpha else None,
                               stability=list(mission.constraints.stability) if level.stability else [])
    return dataclasses.replace(mission, physics=phys, constraints=cons)


def build_level_problem(mission, *, num_segments=None, aero_factory=None, wind=None, guess=None, name=None):
    """A set-up problem of `trajectory.build_problem` with ``wind`` (a WindProfile, e.g. the Kriging wind
    surfaces) in place of the mission's table profile, holding ``guess`` (a Solution: warm start) or the
    automatic guess."""
    prob = T.build_problem(mission, num_segments=num_segments, setup=True, name=name,
                           aero_factory=aero_factory, wind=wind if mission.physics.wind else None)
    T.set_initial_guess(prob, mission, guess)
    return prob


def _phases_before_setup(prob):
    """The Dymos phases of a problem built with setup=False (static subsystems: not set up yet)."""
    info = prob.model._static_subsystems_allprocs.get(T.TRAJ)
    if info is None:
        raise RuntimeError("build_level_problem: no trajectory in the problem")
    return list(info.system._phases.values())


def stability_applied(prob):
    """Whether the set-up problem holds a `StabilityComp` (the W <= 1 constraint of seed eq. 4)."""
    from .components.stability import StabilityComp
    return any(isinstance(s, StabilityComp) for s in prob.model.system_iter(recurse=True))


# ======================================================================================================
# EIF along the path
# ======================================================================================================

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
    pred = surrogate.predict(mach, alpha)
    pred_d = surrogate.predict(dense["mach"], dense["alpha"])
    std = {k: pred[k + "_std"][0] for k in COEFFICIENTS}
    eif_nodes = {k: _eif(q, std[k] / scale[k], qmax) for k in COEFFICIENTS}
    eif_dense = {k: _eif(dense["q"], pred_d[k + "_std"][0] / scale[k], qmax) for k in COEFFICIENTS}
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


# ======================================================================================================
# The goal-oriented criterion ("sensitivity")
# ======================================================================================================

@dataclass
class AeroSensitivity:
    """dL/dC_k at every node of the optimum's timeseries (``node``: coefficient -> array in the
    timeseries' order; L = f + lambda^T g, the driver-scaled objective and non-linear constraints with
    IPOPT's multipliers) and their density in time (``rate``: per second of flight, the node's value divided
    by its share of the phase's duration; nodes at the same time, a segment boundary, are summed)."""
    time: np.ndarray
    phase: np.ndarray
    node: dict
    rate: dict


def _aero_components(prob):
    from .surrogates.source_aero import SourceAeroComp
    return list(prob.model.system_iter(recurse=True, typ=(KrigingAeroComp, SourceAeroComp)))


def aero_sensitivities(prob, mission, solution):
    """`AeroSensitivity` of the optimum ``solution`` of ``prob`` (the problem the driver left at it): the
    envelope theorem's dJ*/dC_k(t_i) = df/dC_k(t_i) + lambda^T dg/dC_k(t_i), from OpenMDAO's totals of the
    objective and the non-linear constraints with respect to the aero components' CD and CL outputs
    (treated as independent at each node) and the multipliers of the IPOPT driver's last run."""
    drv = prob.driver
    mult = getattr(drv, "multipliers", None)
    if mult is None or not hasattr(drv, "_con_slices"):
        raise ValueError("[adaptive] criterion = \"sensitivity\" needs the optimizer's multipliers: the IPOPT "
                         "driver (optimizer name = \"ipopt\") after a solve")
    comps = _aero_components(prob)
    phases = [c.pathname.split(".")[2] for c in comps]           # traj.phases.<pid>.rhs_all.aero
    obj = drv._obj_name
    cons = [c for c in drv._nl_cons if np.any(mult["lagrange"][drv._con_slices[c]] != 0.0)]
    wrt = [f"{c.pathname}.{k}" for c in comps for k in COEFFICIENTS]
    jac = prob.compute_totals(of=[obj] + cons, wrt=wrt, driver_scaling=True, return_format="dict")
    ts = solution.timeseries
    t_all = np.asarray(ts["time"], float).ravel()
    ph_all = np.asarray(ts["phase"]).astype(str)
    node = {k: np.zeros(t_all.size) for k in COEFFICIENTS}
    rate = {k: np.zeros(t_all.size) for k in COEFFICIENTS}
    names = {p.pid: p.name for p in T.plan_phases(mission)}
    for comp, pid in zip(comps, phases):
        sel = np.flatnonzero(ph_all == names.get(pid, pid))
        for k in COEFFICIENTS:
            w = f"{comp.pathname}.{k}"
            g = np.array(jac[obj][w], dtype=float).ravel()
            for c in cons:
                g = g + mult["lagrange"][drv._con_slices[c]] @ np.asarray(jac[c][w], dtype=float)
            if sel.size != g.size:
                raise RuntimeError(f"aero_sensitivities: phase {pid}: {g.size} aero nodes, {sel.size} timeseries rows")
            node[k][sel] = g
            t = t_all[sel]
            # nodes at one time summed, then divided by the node's share of the phase's duration
            ut, inv = np.unique(np.round(t, 9), return_inverse=True)
            gs = np.bincount(inv, weights=g, minlength=ut.size)
            share = np.gradient(ut) if ut.size > 1 else np.ones(1)
            rate[k][sel] = (gs / np.maximum(share, 1e-12))[inv]
    return AeroSensitivity(t_all, ph_all, node, rate)


def sensitivity_scores(path, sens, surrogate):
    """The "sensitivity" criterion along the dense path: |dJ/dCD(t)| s'_CD + |dJ/dCL(t)| s'_CL with the
    sensitivity densities (`AeroSensitivity.rate`, linear in time within each phase) and the surrogate's
    raw s' (not normalised: the product is in objective units per second)."""
    pred = surrogate.predict(path.dense_mach, path.dense_alpha)
    score = np.zeros(path.dense_time.size)
    for name in dict.fromkeys(path.dense_phase):
        sel = path.dense_phase == name
        nsel = sens.phase == str(name)
        t, keep = np.unique(sens.time[nsel], return_index=True)
        for k in COEFFICIENTS:
            r = np.abs(sens.rate[k][nsel][keep])
            score[sel] += np.interp(path.dense_time[sel], t, r) * pred[k + "_std"][0][sel]
    return score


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
            pred = surrogate.predict(path.mach, path.alpha)
            exact = dict(zip(COEFFICIENTS, truth(path.mach, path.alpha)))
            w = path.q ** 2
            for k in COEFFICIENTS:
                err = pred[k][0] - exact[k]
                out[f"path_rms_error_{k}"] = float(np.sqrt(np.mean(err * err)))
                out[f"path_q_rms_error_{k}"] = float(np.sqrt(np.sum(w * err * err) / max(np.sum(w), 1e-300)))
    return out


def analytic_truth(mach, alpha):
    """Seed eqs. 13-14 (the exact functions behind `AnalyticAeroSource`)."""
    from .components.aero import seed_cd, seed_cl
    return seed_cd(mach, alpha), seed_cl(mach, alpha)


def _truth_of(source):
    """The exact aero functions behind a source, when known (`aero_data.AeroDataSource.truth`: seed eqs.
    13-14 for the analytic source, the user's function for a python source, the source behind a resumed
    run's cache, a CallableAeroSource's ``truth``), else None (a table, a command)."""
    return getattr(source, "truth", None)


def _trajectory_module(mission):
    """The module that runs and extracts a mission's problem: `reentry` for ``type = "reentry"``, else
    `trajectory`."""
    if getattr(mission, "type", None) == "reentry":
        from . import reentry
        return reentry
    return T


def _optimum_text(solution):
    """The optimum's figure of merit for the progress messages (final mass, or a reentry's crossrange)."""
    if "crossrange_deg" in solution.extra:
        return f"crossrange {solution.extra['crossrange_deg']:.5f} deg"
    return f"final mass {solution.final_mass:.3f} kg"


# ======================================================================================================
# The adaptive loop on one problem
# ======================================================================================================

@dataclass
class EIFIteration:
    """One outer iteration: the optimum it started from, the EIF there, the samples it added."""
    iteration: int
    n_samples: int                      # samples in the surrogate when the EIF was evaluated
    final_mass_kg: float                # optimum the EIF was evaluated on
    converged: bool
    nlp_iterations: int
    wall_time_s: float
    eif_max: dict                       # CD, CL, combined
    new_samples: list                   # [{mach, alpha_deg, CD, CL, time_s, eif_CD, eif_CL}]
    rejected: int
    quality: dict
    stop: str = ""                      # why the loop stopped after this iteration ("" if it did not)
    num_segments: int = 0               # segments per phase of the optimum (0: not recorded)
    path: EIFPath = field(default=None, repr=False)
    solution: object = field(default=None, repr=False)

    def record(self):
        """JSON-ready dict (no arrays)."""
        return {"iteration": self.iteration, "n_samples": self.n_samples, "final_mass_kg": self.final_mass_kg,
                "converged": self.converged, "nlp_iterations": self.nlp_iterations,
                "wall_time_s": self.wall_time_s, "eif_max": self.eif_max, "new_samples": self.new_samples,
                "rejected_candidates": self.rejected, "quality": self.quality, "stop": self.stop,
                "num_segments": self.num_segments}


#: Whether EIF re-solves start IPOPT from the previous optimum's multipliers (IpoptDriver
#: warm_start_multipliers). Off: measured on the seed ladder (10 segments, batch 5, 3 perturbed runs each,
#: ladder / cold wall seconds): with multipliers 31.9/33.0, 32.8/30.3, 40.1/27.1 (the first re-solve after
#: level 4 took up to 174 iterations); without 24.5/36.0, 26.6/25.4, 52.9/35.3. Both are dominated by
#: single re-solves that wander for hundreds of iterations (docs/method.md); the option stays available.
WARM_MULTIPLIERS = False


def adaptive_sampling(prob, mission, surrogate, source, *, solution=None, options=None, progress=None,
                      max_cycles=None, on_cycle=None):
    """The EIF outer loop on an already set-up (and, if ``solution`` is given, already solved) problem.

    Each cycle: EIF along the current optimum -> ``select_samples`` -> evaluate ``source`` there ->
    add to ``surrogate`` and refit IN PLACE -> re-run the driver of the SAME problem from the current
    point -> extract the new optimum. Stops when ``options.budget`` samples have been added, the largest
    combined EIF is below ``options.eif_tol``, no admissible candidate is left, or after ``max_cycles``.

    Returns (final Solution, [EIFIteration]); the last iteration evaluates the EIF of the final optimum
    and adds no sample (its ``stop`` says why the loop ended). ``on_cycle(history)``, if given, is called
    with the list of EIFIteration so far as soon as each batch of samples is in the surrogate (before the
    re-optimisation) and at the stop: the ladder's checkpoint.

    A reentry mission (``type = "reentry"``, a `reentry.build_problem` problem with a Kriging
    ``aero_factory``) is run and extracted by `reentry` instead of `trajectory`; without ``options`` it
    uses the defaults of `mission.AdaptiveOptions` (a reentry file has no ``[adaptive]``). Its
    ``final_mass_kg`` is the constant vehicle mass: the figure of merit is ``solution.extra["crossrange_deg"]``.
    """
    say = progress or (lambda msg: None)
    notify = on_cycle or (lambda history: None)
    opt = options or getattr(mission, "adaptive", None) or AdaptiveOptions()
    truth = _truth_of(source)
    traj = _trajectory_module(mission)
    # IPOPT leaves a duration at its upper bound plus a rounding hair: let the restart push it back inside
    prob.driver.options["invalid_desvar_behavior"] = "ignore"
    settings = getattr(prob.driver, "opt_settings", None)
    if traj is T and settings is not None and "mu_init" not in mission.optimizer.options:
        # every re-solve restarts from the current optimum: a warm start (trajectory.set_initial_guess's
        # rule), whatever the first solve used (a cold one or a ladder level: IPOPT's 0.1)
        settings["mu_init"] = T.WARM_MU_INIT
    if WARM_MULTIPLIERS and "warm_start_multipliers" in prob.driver.options:
        # and from the previous optimum's multipliers: only the surrogate changed
        prob.driver.options["warm_start_multipliers"] = True
    if solution is None:
        ok, it, msg, secs = traj.run_problem(prob)
        solution = traj.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs,
                                         message=msg)
    history = []
    added = 0
    cycle = 0
    while True:
        path = path_eif_along(solution, surrogate)
        emax = path.max_eif()
        fq = float(getattr(opt, "min_q_fraction", 0.0))
        if getattr(opt, "criterion", "eif") == "sensitivity":
            path.dense_score = sensitivity_scores(path, aero_sensitivities(prob, mission, solution), surrogate)
            emax["sensitivity"] = float(np.max(path.dense_score))
        crit = path.dense_eif["combined"] if path.dense_score is None else path.dense_score
        if fq > 0.0 or path.dense_score is not None:    # the stop test sees only where a sample may go
            emax["combined_admissible"] = float(np.max(crit[admissible(path, fq)]))
        quality = surrogate_quality(surrogate, path, truth)
        rec = EIFIteration(cycle, surrogate.n_samples, float(solution.final_mass), bool(solution.converged),
                           int(solution.nlp_iterations), float(solution.wall_time), emax, [], 0, quality,
                           path=path, solution=solution)
        history.append(rec)
        remaining = int(opt.budget) - added
        if remaining <= 0:
            rec.stop = "budget spent"
        elif emax.get("combined_admissible", emax["combined"]) < float(opt.eif_tol):
            rec.stop = (f"max EIF {emax.get('combined_admissible', emax['combined']):.3g} below eif_tol "
                        f"{float(opt.eif_tol):.3g}" + (f" where q >= {fq:g} max q" if fq > 0.0 else ""))
        elif max_cycles is not None and cycle >= max_cycles:
            rec.stop = "max_cycles reached"
        if rec.stop:
            say(f"adaptive: stop ({rec.stop}) with {surrogate.n_samples} samples")
            notify(history)
            break
        pts, idx, rej = select_samples(path, surrogate, min(int(opt.batch), remaining), float(opt.min_distance),
                                       min_q_fraction=fq)
        rec.rejected = rej
        if pts.shape[0] == 0:
            rec.stop = "no admissible candidate (all maxima too close to samples)"
            say(f"adaptive: stop ({rec.stop})")
            notify(history)
            break
        cd, cl = surrogate.sample(source, pts[:, 0], pts[:, 1], retune=bool(opt.retune))
        added += pts.shape[0]
        for j, i in enumerate(idx):
            rec.new_samples.append({"mach": float(pts[j, 0]), "alpha_deg": float(pts[j, 1] / C.DEG),
                                    "CD": float(cd[j]), "CL": float(cl[j]), "time_s": float(path.dense_time[i]),
                                    "phase": str(path.dense_phase[i]),
                                    "q_fraction": float(path.dense_q[i] / max(np.max(path.dense_q), 1e-300)),
                                    "eif_CD": float(path.dense_eif["CD"][i]),
                                    "eif_CL": float(path.dense_eif["CL"][i]),
                                    **({} if path.dense_score is None else
                                       {"sensitivity_score": float(path.dense_score[i])})})
        notify(history)                 # the new (expensive) samples are on disk before the re-solve
        say(f"adaptive {cycle + 1}: +{pts.shape[0]} sample(s) at " + ", ".join(
            f"(M {p[0]:.3f}, alpha {p[1] / C.DEG:.2f} deg)" for p in pts)
            + f", max EIF CD {emax['CD']:.3g}, CL {emax['CL']:.3g}; re-optimising")
        ok, it, msg, secs = traj.run_problem(prob)         # same problem, from the current optimum
        solution = traj.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs,
                                         message=msg)
        say(f"adaptive {cycle + 1}: {'converged' if ok else 'NOT converged'} in {it} iterations, "
            f"{secs:.1f} s, {_optimum_text(solution)}")
        cycle += 1
    return solution, history


# ======================================================================================================
# The ladder
# ======================================================================================================

@dataclass
class LevelResult:
    level: object                       # mission.FidelityLevel
    solution: object                    # Solution
    n_aero_samples: int
    guess: str                          # "automatic" | "warm: <level name>"
    stability_requested: bool
    stability_applied: bool
    eif_history: list = field(default_factory=list)     # [EIFIteration] (adaptive levels)
    initial_eif: EIFPath = field(default=None, repr=False)   # EIF of the optimum on the initial surfaces
    setup_time_s: float = 0.0
    nlp_iterations_total: int = 0
    wall_time_s: float = 0.0
    num_segments: int = 0               # segments per phase of the level's grid
    loop_segments: int = 0              # of its EIF loop, when coarser (`LevelPlan.coarse_loop`); else 0

    def record(self):
        sol = self.solution
        lv = self.level
        out = {"name": lv.name, "final_mass_kg": sol.final_mass, "converged": sol.converged,
               "nlp_iterations": self.nlp_iterations_total, "wall_time_s": self.wall_time_s,
               "n_aero_samples": self.n_aero_samples, "guess": self.guess, "num_segments": self.num_segments,
               "physics": {"gravity": lv.gravity, "atmosphere": lv.atmosphere, "wind": lv.wind,
                           "thrust_at_altitude": lv.thrust_at_altitude, "aero": lv.aero},
               "q_alpha": lv.q_alpha, "stability_requested": self.stability_requested,
               "stability_applied": self.stability_applied, "adaptive": lv.adaptive,
               "final_time_s": sol.final_time, "message": sol.message}
        if self.loop_segments:
            out["loop_segments"] = self.loop_segments
        if self.stability_requested and not self.stability_applied:
            out["note"] = "stability constraint W <= 1 requested but not in the trajectory yet; q*alpha only"
        return out


@dataclass
class LadderResult:
    levels: list                        # [LevelResult]
    surrogate: object                   # AeroSurrogate, after adaptive sampling
    initial_surrogate: object           # a copy of the surrogate before any adaptive sample
    source: object
    wind: object                        # WindProfile used by the wind levels (or None)
    wall_time_s: float = 0.0
    mission: object = None              # the mission (for the atmosphere figure)
    truth: object = None                # exact aero functions (analytic source) for the surface figures

    @property
    def solution(self):
        """The last level's Solution, with extra['levels'] and extra['eif_history']."""
        return self.levels[-1].solution

    @property
    def eif_history(self):
        return [it for lv in self.levels for it in lv.eif_history]


def select_levels(mission, levels=None):
    """The ladder levels to run: all (None), or a list of 1-based indices or names."""
    ladder = list(mission.ladder)
    if not ladder:
        raise ValueError("the mission defines no [[ladder]] levels")
    if levels is None:
        return ladder
    out = []
    for key in levels:
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            if not 1 <= key <= len(ladder):
                raise ValueError(f"level {key} out of range 1..{len(ladder)}")
            out.append(ladder[key - 1])
        else:
            match = [lv for lv in ladder if lv.name == str(key)]
            if not match:
                raise ValueError(f"no ladder level {key!r}; levels are {[lv.name for lv in ladder]}")
            out.append(match[0])
    return out


def blas_threads(n=1):
    """Context manager limiting the BLAS threads (threadpoolctl; a no-op without it). The Kriging
    predictor's many small triangular solves ran 8x slower with OpenBLAS threads on 2 loaded cores."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:                                   # pragma: no cover
        return contextlib.nullcontext()
    return threadpool_limits(limits=n, user_api="blas")


def same_nlp(a, b):
    """Whether two `mission.FidelityLevel` define the same NLP (physics, constraints and grid; the name and
    the adaptive flag aside): an adaptive level after such a level starts its EIF loop on that level's
    problem and optimum instead of re-solving it."""
    keys = ("gravity", "atmosphere", "wind", "thrust_at_altitude", "aero", "q_alpha", "stability",
            "num_segments")
    return all(getattr(a, k) == getattr(b, k) for k in keys)


def _level_segments(num_segments, k, level, mission):
    """Segments per phase of the k-th chosen level: ``num_segments`` (an int for every level, or one entry
    per chosen level, None entries falling through), else the level's own, else the mission grid's."""
    if num_segments is not None and not isinstance(num_segments, (int, np.integer)):
        seq = list(num_segments)
        n = seq[k] if k < len(seq) else None
    else:
        n = num_segments
    return int(n or level.num_segments or mission.grid.num_segments)


#: IPOPT options of the intermediate ladder levels (`run_ladder` ``intermediate_options``): their optima only
#: start the next, different NLP, so they stop at a loose "acceptable" point (objective change 1e-4
#: relative over 3 iterations, driver-scaled constraints 1e-3). Measured on the seed case (6 segments
#: per phase): levels 1-3 took 25 + 38 + 15 NLP iterations instead of 87 + 77 + 121 with the final masses
#: within 28, 0.6 and 0.5 kg of the tight ones, and level 4 needed 102 iterations from that guess
#: against 106 from the tight one.
INTERMEDIATE_IPOPT = {"acceptable_obj_change_tol": 1e-4, "acceptable_iter": 3, "acceptable_constr_viol_tol": 1e-3}


#: Segments per phase of the intermediate ladder levels (`run_ladder` ``intermediate_segments``): a coarse
#: grid for the levels whose optimum only starts the next, different NLP (mesh sequencing: the next level
#: interpolates the coarse optimum onto its own grid). Measured on the seed case with
#: `INTERMEDIATE_IPOPT`: levels 1-3 on 3 segments take 59-61 iterations and 2.9-5.0 s, on 6-10 segments
#: 72-78 iterations and 4.9-12.5 s. What level 4 needs after them is not predictable: 58-329 iterations
#: from the 3-segment optimum, 57-181 from the same-grid one, 91-212 cold (grids 5-10; docs/method.md).
INTERMEDIATE_SEGMENTS = 3

#: IPOPT's initial barrier parameter for a ladder level warm started from the previous level's optimum
#: (`run_ladder` ``level_mu_init``): that point is the optimum of another NLP (level 4 adds q*alpha and
#: W <= 1 and moves the optimum by ~1100 kg), not this one's, so IPOPT's own default 0.1 replaces
#: trajectory.WARM_MU_INIT (1e-6, for a guess near this NLP's optimum). Level 4 from the 3-segment level 3
#: on 5/6/7/8/10 segments: 95/131/127/126/83 iterations with 0.1, 71/172/99/107/300 (max_iter, not
#: converged) with 1e-6.
LEVEL_MU_INIT = 0.1


@dataclass
class LevelPlan:
    """How `run_ladder` solves one chosen level (`ladder_plan`)."""
    grid: int                   # segments per phase of the problem the level builds (or continues on)
    final_grid: int             # the level's own grid; > grid: after its EIF loop, one solve on this grid
    intermediate: bool          # the solves on ``grid`` only start another solve: ``intermediate_options``
    final_intermediate: bool    # the final solve (final_grid > grid) only starts the next level
    continued: bool             # the next (adaptive, `same_nlp`) level runs its EIF loop on this problem

    @property
    def coarse_loop(self):
        return self.final_grid > self.grid


def _check_segments(name, value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative int (0: off), got {value!r}")
    return int(value)


def ladder_plan(mission, chosen, num_segments=None, *, reuse=True, intermediate_segments=None, loop_segments=None):
    """The grid and IPOPT options of each chosen level in `run_ladder` (a `LevelPlan` per level).

    Every level's own grid is `_level_segments`. Then, unless ``num_segments`` is a per-level sequence
    (taken as given):

    * an adaptive level runs its EIF loop on min(loop_segments, own grid) segments per phase
      (``loop_segments`` None: the mission's ``[adaptive] loop_segments``; 0: its own grid). On a coarser
      grid than its own (a *coarse loop*) the loop's solves only place the samples: they get the
      intermediate options, and one final solve on the level's own grid, warm started from the loop's
      last optimum with the final surfaces, gives the level's answer;
    * a level whose NLP the next, adaptive level shares (`same_nlp`, same own grid; ``reuse``) is
      *continued*: it is solved on the next level's loop grid and the EIF loop starts on its problem and
      optimum. It is intermediate when that loop is coarse;
    * every other level but the last only starts the next, different NLP: intermediate, and (if not
      adaptive) on min(intermediate_segments, its grid).
    """
    n_inter = _check_segments("intermediate_segments", intermediate_segments)
    lp = _check_segments("loop_segments", mission.adaptive.loop_segments if loop_segments is None else loop_segments)
    n = len(chosen)
    own = [_level_segments(num_segments, k, lv, mission) for k, lv in enumerate(chosen)]
    explicit = num_segments is not None and not isinstance(num_segments, (int, np.integer))
    loop = [min(lp, own[k]) if lv.adaptive and lp and not explicit else own[k] for k, lv in enumerate(chosen)]
    cont = [bool(reuse and k + 1 < n and chosen[k + 1].adaptive and same_nlp(lv, chosen[k + 1])
                 and own[k] == own[k + 1]) for k, lv in enumerate(chosen)]
    plans = []
    for k, lv in enumerate(chosen):
        last = k + 1 == n
        if cont[k]:                 # solved on the next level's loop grid; its final solve is the next one's
            grid = final = loop[k + 1]
            inter = loop[k + 1] < own[k + 1]
        else:
            grid, final = loop[k], own[k]
            inter = (lv.adaptive and loop[k] < own[k]) or not last
            if not last and not lv.adaptive and n_inter and not explicit and not (k > 0 and cont[k - 1]):
                grid = final = min(n_inter, grid)
        plans.append(LevelPlan(grid, final, bool(inter), not last, cont[k]))
    return plans


def level_grids(mission, chosen, num_segments=None, *, reuse=True, intermediate_segments=None, loop_segments=None):
    """Segments per phase of the problem each chosen level builds (or continues on) in `run_ladder`
    (`ladder_plan` ``grid``: an adaptive level with a coarse EIF loop ends with one more solve on its own
    grid, ``final_grid``)."""
    return [p.grid for p in ladder_plan(mission, chosen, num_segments, reuse=reuse,
                                        intermediate_segments=intermediate_segments, loop_segments=loop_segments)]


def run_ladder(mission, *, levels=None, num_segments=None, surrogate=None, source=None, wind=None,
               guess=None, progress=None, name=None, adaptive_options=None, max_cycles=None, threads=1,
               reuse=True, intermediate_options=INTERMEDIATE_IPOPT, intermediate_segments=INTERMEDIATE_SEGMENTS,
               level_mu_init=LEVEL_MU_INIT, loop_segments=None, checkpoint=None, simulate=True):
    """Solve the fidelity ladder of ``mission`` (seed Sec. V), each level warm started from the previous
    level's optimum; adaptive levels run `adaptive_sampling` after their first optimum.

    levels: subset (1-based indices or names; default all). num_segments: overrides the levels' grids, an
    int for every level or a sequence with one entry per chosen level (mesh sequencing: coarse early
    levels, each warm start interpolated onto the next grid; None entries keep the level's own grid).
    surrogate / source / wind: reuse given objects (default: `initial_surrogate`, `aero_source`,
    `wind_model` of the mission, built once and shared by all levels). guess: warm start of the first
    level (default automatic). threads: BLAS threads during the run (`blas_threads`; None: unchanged).
    max_cycles: cap on the adaptive iterations.

    reuse (default True): an adaptive level whose NLP is that of the level before it (`same_nlp`, same
    grid) does not re-solve it: its EIF loop starts on that level's problem and optimum (the first EIF
    is evaluated there; the optimizer runs only after each batch of samples). If that level did not
    converge, the adaptive level first re-runs the optimizer from its last iterate (a new solve from the
    same guess would repeat the same iterations).
    With reuse=False every level builds and solves its own problem (the previous behaviour).

    intermediate_options: IPOPT options (added to the mission's) for the levels whose optimum only serves
    as the next, different NLP's starting point (every level followed by one that is not `same_nlp`
    with it); default `INTERMEDIATE_IPOPT`, a looser ``acceptable_*`` exit: their optima are continuation
    steps, reported but only approximately converged. None or {}: the mission's options at every level.

    intermediate_segments: segments per phase of those intermediate levels (default
    `INTERMEDIATE_SEGMENTS`, 3; never more than the level's own grid; `level_grids`): they are solved on a
    coarse grid and the next level interpolates their optimum onto its grid. Ignored when
    ``num_segments`` is a per-level sequence; None or 0: every level on its own grid.

    level_mu_init: IPOPT ``mu_init`` of every level warm started from the previous level's optimum (default
    `LEVEL_MU_INIT`, IPOPT's 0.1; None: trajectory.WARM_MU_INIT as for any warm start), unless the
    mission's optimizer options set one. A user ``guess`` of the first level keeps the warm value.

    loop_segments: segments per phase of the adaptive levels' EIF loops (None: the mission's
    ``[adaptive] loop_segments``; 0: the level's own grid). A loop on a coarser grid than the level's
    (a *coarse loop*: the seed mission's 6 of 10) solves with ``intermediate_options``, the level continued
    into it too, and ends with one solve on the level's own grid from the loop's last optimum with the
    final surfaces (its record is the last of the level's ``eif_history``). `ladder_plan` says which
    level gets which grid and options.

    checkpoint: a directory (created if needed) where `checkpoint.LadderCheckpoint` keeps
    ``ladder_progress.json`` (status, the finished levels' records, the EIF history so far) and
    ``aero_samples.csv`` (every aero sample, written as soon as it is taken) up to date; on an exception
    the status says "failed: ..." before the exception propagates. None: nothing written.

    simulate (default True): the final solution's controls are integrated explicitly with the last level's
    physics and final surfaces (``simulate_terminal_error``, as `trajectory.solve` does).

    Returns a `LadderResult`; its ``solution.extra`` holds ``levels`` and ``eif_history`` (JSON-ready
    records), ``solved_physics`` / ``solved_level`` (what produced the answer) and ``nlp_iterations_ladder``,
    its ``solution.figure_data`` the objects plots.py draws.
    """
    with contextlib.nullcontext() if threads is None else blas_threads(threads):
        return _run_ladder(mission, levels=levels, num_segments=num_segments, surrogate=surrogate, source=source,
                           wind=wind, guess=guess, progress=progress, name=name,
                           adaptive_options=adaptive_options, max_cycles=max_cycles, reuse=reuse,
                           intermediate_options=intermediate_options, intermediate_segments=intermediate_segments,
                           level_mu_init=level_mu_init, loop_segments=loop_segments, checkpoint=checkpoint,
                           simulate=simulate)


def _final_solve(mission, level, surrogate, source, wind, guess, plan, options, name, say, iteration):
    """The solve after a coarse EIF loop (`LevelPlan.coarse_loop`): the level's physics and final surfaces
    on its own grid (``plan.final_grid``), warm started from the loop's last optimum ``guess``.
    Returns (Solution, EIFIteration of that optimum: no sample added, ``stop`` says what it was)."""
    t0 = _time.perf_counter()
    prob = build_level_problem(mission, num_segments=plan.final_grid, aero_factory=kriging_aero_factory(surrogate),
                               wind=wind if level.wind else None, guess=guess, name=name)
    if options and hasattr(prob.driver, "opt_settings"):
        prob.driver.opt_settings.update(options)
    say(f"final solve on {plan.final_grid} segments (the EIF loop ran on {plan.grid}), "
        f"{surrogate.n_samples} samples")
    ok, it, msg, secs = T.run_problem(prob)
    sol = T.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
    prob.cleanup()
    say(f"final solve: {'converged' if ok else 'NOT converged'} in {it} iterations, {secs:.1f} s, "
        f"{_optimum_text(sol)} ({_time.perf_counter() - t0:.1f} s with the build)")
    path = path_eif_along(sol, surrogate)
    rec = EIFIteration(iteration, surrogate.n_samples, float(sol.final_mass), bool(sol.converged), int(it),
                       float(secs), path.max_eif(), [], 0, surrogate_quality(surrogate, path, _truth_of(source)),
                       stop=f"final solve on the level's grid ({plan.final_grid} segments per phase)",
                       num_segments=plan.final_grid, path=path, solution=sol)
    return sol, rec


def _failed_samples(source, err=None, with_log=False):
    """Samples to keep in the checkpoint beside the surrogate's: a resumed run's file rows not asked for
    yet (`CachedAeroSource.unused`), the completed samples of a failed call (`user_sources.AeroSampleError`
    ``completed``) and, with ``with_log`` (no surrogate yet), every sample the source logged. None if none."""
    parts = []
    if hasattr(source, "unused"):
        parts.append(source.unused())
    if with_log:
        smp = source.samples()
        parts.append((smp["mach"], smp["alpha"], smp["CD"], smp["CL"]))
    done = getattr(err, "completed", None)
    if done is not None and not with_log:
        parts.append(done)
    parts = [tuple(np.atleast_1d(np.asarray(a, float)) for a in p) for p in parts if np.size(p[0])]
    if not parts:
        return None
    arr = np.column_stack([np.concatenate([p[j] for p in parts]) for j in range(4)])
    _, first = np.unique(np.round(arr[:, :2], 12), axis=0, return_index=True)
    arr = arr[np.sort(first)]
    return tuple(arr[:, j] for j in range(4))


def _hopeless(mission):
    """True when the ideal delta-v of all the propellant is below the orbital speed (trajectory's pre-check)."""
    dv_ideal, dv_needed = T.ideal_delta_v(mission)
    return dv_ideal < dv_needed


def _run_ladder(mission, *, levels=None, num_segments=None, surrogate=None, source=None, wind=None,
                guess=None, progress=None, name=None, adaptive_options=None, max_cycles=None, reuse=True,
                intermediate_options=INTERMEDIATE_IPOPT, intermediate_segments=None, level_mu_init=None,
                loop_segments=None, checkpoint=None, simulate=True):
    """`run_ladder` without the BLAS thread limit."""
    say = progress or (lambda msg: None)
    t_start = _time.perf_counter()
    chosen = select_levels(mission, levels)
    if loop_segments is None:
        loop_segments = (adaptive_options or mission.adaptive).loop_segments
    plan = ladder_plan(mission, chosen, num_segments, reuse=reuse, intermediate_segments=intermediate_segments,
                       loop_segments=loop_segments)
    grids = [p.grid for p in plan]
    if source is None:
        source = aero_source(mission, run_root=aero_runs_dir(checkpoint) if checkpoint is not None else None)
    ckpt = LadderCheckpoint(checkpoint) if checkpoint is not None else None
    if surrogate is None and any(lv.aero == "kriging" for lv in chosen):
        t0 = _time.perf_counter()
        try:
            surrogate = initial_surrogate(mission, source)
        except BaseException as err:        # the initial design's completed (paid) samples are kept
            if ckpt is not None:
                with contextlib.suppress(Exception):
                    ckpt.write([], [], status=f"failed: {type(err).__name__}: {err}",
                               samples=_failed_samples(source, err, with_log=True))
            raise
        say(f"aero surfaces: {surrogate.n_samples} LHS samples, {surrogate.settings['CD']['poly']}/"
            f"{surrogate.settings['CD']['corr']} (CD), {surrogate.settings['CL']['poly']}/"
            f"{surrogate.settings['CL']['corr']} (CL), {_time.perf_counter() - t0:.1f} s")
    initial = copy.deepcopy(surrogate) if surrogate is not None else None
    if wind is None and any(lv.wind for lv in chosen):
        t0 = _time.perf_counter()
        wind = wind_model(mission)
        say(f"wind surfaces: {type(wind).__name__}, {_time.perf_counter() - t0:.1f} s")
    results = []
    prev, prev_name = guess, "given" if guess is not None else None
    base = name or f"ladder_{T._phase_id(mission.name).lower()}"      # build_problem makes repeats unique
    held = None                 # (problem, level, segments) of the previous level, kept for reuse
    live = {"hist": []}              # EIF iterations of the running level, for the checkpoint

    def save(status="running", err=None):
        if ckpt is not None:
            ckpt.write(results, live["hist"], surrogate=surrogate,
                       n_initial=initial.n_samples if initial is not None else 0, status=status,
                       extra_samples=_failed_samples(source, err))

    def on_cycle(hist):
        live["hist"] = hist
        save()

    try:
        for k, lv in enumerate(chosen):
            lm = level_mission(mission, lv)
            nseg = grids[k]
            factory = (kriging_aero_factory(surrogate) if lv.aero == "kriging"
                       else source_aero_factory(source) if lv.aero == "source" else None)
            t0 = _time.perf_counter()
            continue_on = held is not None
            if continue_on:
                prob = held[0]
                held = None
                prev_res = results[-1]
                sol = prev_res.solution
                it = 0
                applied = prev_res.stability_applied
                t_setup = 0.0
                if sol.converged:
                    gtxt = f"optimum of: {prev_res.level.name} (same NLP, not re-solved)"
                    say(f"level {k + 1}/{len(chosen)} '{lv.name}': same NLP as '{prev_res.level.name}', "
                        f"EIF loop from its optimum ({sol.final_mass:.3f} kg)")
                else:
                    # the same NLP from the same guess would fail the same way: go on from the last iterate
                    gtxt = f"last iterate of: {prev_res.level.name} (same NLP, not converged: re-solved from there)"
                    say(f"level {k + 1}/{len(chosen)} '{lv.name}': same NLP as '{prev_res.level.name}' (not "
                        f"converged): re-solving from its last iterate")
                    prob.driver.options["invalid_desvar_behavior"] = "ignore"
                    if hasattr(prob.driver, "opt_settings") and "mu_init" not in mission.optimizer.options:
                        prob.driver.opt_settings["mu_init"] = T.WARM_MU_INIT      # a guess of this very NLP
                    ok, it, msg, secs = T.run_problem(prob)
                    sol = T.extract_solution(prob, lm, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
                    say(f"level {k + 1}: {'converged' if ok else 'NOT converged'} in {it} iterations, {secs:.1f} s, "
                        f"final mass {sol.final_mass:.3f} kg ({msg})")
            elif k == 0 and _hopeless(lm):
                # not even an ideal burn of all the propellant reaches orbit: trajectory.solve reports it
                # without optimising, and no level above can do better
                sol = T.solve(lm, grids=[nseg or lm.grid.num_segments], simulate=False, name=f"{base}_{k + 1}",
                              aero_factory=factory, wind=wind if lv.wind else None)
                say(f"level {k + 1}: {sol.message}")
                res = LevelResult(lv, sol, 0, "automatic", bool(lv.stability and lm.constraints.stability), False,
                                  setup_time_s=0.0, num_segments=nseg)
                res.nlp_iterations_total = 0
                res.wall_time_s = _time.perf_counter() - t0
                results.append(res)
                break
            else:
                prob = build_level_problem(lm, num_segments=nseg, aero_factory=factory,
                                           wind=wind if lv.wind else None, guess=prev, name=f"{base}_{k + 1}")
                t_setup = _time.perf_counter() - t0
                if level_mu_init is not None and k > 0 and prev is not None and hasattr(prob.driver, "opt_settings") \
                        and "mu_init" not in mission.optimizer.options:
                    prob.driver.opt_settings["mu_init"] = float(level_mu_init)
                if intermediate_options and plan[k].intermediate and hasattr(prob.driver, "opt_settings"):
                    prob.driver.opt_settings.update(intermediate_options)
                applied = stability_applied(prob)
                gtxt = "automatic" if prev is None else f"warm: {prev_name}"
                say(f"level {k + 1}/{len(chosen)} '{lv.name}': {nseg} segments, {gtxt} guess"
                    + (" (stability W <= 1 requested, not in the trajectory yet: q*alpha only)"
                       if lv.stability and lm.constraints.stability and not applied else ""))
                ok, it, msg, secs = T.run_problem(prob)
                sol = T.extract_solution(prob, lm, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
                say(f"level {k + 1}: {'converged' if ok else 'NOT converged'} in {it} iterations, {secs:.1f} s, "
                    f"final mass {sol.final_mass:.3f} kg ({msg})")
            res = LevelResult(lv, sol, surrogate.n_samples if surrogate is not None and lv.aero == "kriging" else 0,
                              gtxt,
                              bool(lv.stability and lm.constraints.stability), applied, setup_time_s=t_setup,
                              num_segments=plan[k].final_grid)
            if initial is not None:
                res.initial_eif = path_eif_along(sol, initial)
            total_it = it
            if lv.adaptive:
                sol, hist = adaptive_sampling(prob, lm, surrogate, source, solution=sol,
                                              options=adaptive_options or mission.adaptive, progress=say,
                                              max_cycles=max_cycles, on_cycle=on_cycle)
                for h in hist:
                    h.num_segments = nseg
                total_it += sum(h.nlp_iterations for h in hist[1:])
                if plan[k].coarse_loop:
                    res.loop_segments = nseg
                    sol, last = _final_solve(lm, lv, surrogate, source, wind, sol, plan[k],
                                             intermediate_options if plan[k].final_intermediate else None,
                                             f"{base}_{k + 1}_final", say, len(hist))
                    hist.append(last)
                    total_it += last.nlp_iterations
                res.eif_history = hist
                if continue_on and sol is hist[0].solution:     # no re-optimisation: never relabel level k-1's
                    sol = copy.copy(sol)
                    sol.extra = dict(sol.extra)
                res.solution = sol
                res.n_aero_samples = surrogate.n_samples
            if plan[k].continued and not lv.adaptive:
                held = (prob, lv, nseg)                  # the next level's EIF loop starts on this problem
            else:
                prob.cleanup()
            res.nlp_iterations_total = total_it
            res.wall_time_s = _time.perf_counter() - t0
            sol.nlp_iterations = total_it
            results.append(res)
            live["hist"] = []
            save()
            if not sol.converged and (sol.infeasibility or {}).get("verdict") == "insufficient performance":
                say(f"level {k + 1}: insufficient performance: the ladder stops here")
                break
            if sol.converged or prev is None or not getattr(prev, "converged", True):
                prev, prev_name = sol, lv.name
        if held is not None:
            held[0].cleanup()
    except BaseException as err:
        try:
            save(f"failed: {type(err).__name__}: {err}", err)
        except Exception:  # noqa: BLE001 - a checkpoint that cannot be written never hides the error
            pass
        raise
    save("done")
    out = LadderResult(results, surrogate, initial, source, wind, _time.perf_counter() - t_start,
                       mission=mission, truth=_truth_of(source))
    final = out.solution
    final.extra["levels"] = [r.record() for r in results]
    final.extra["eif_history"] = [h.record() for r in results for h in r.eif_history]
    final.extra["ladder_wall_time_s"] = out.wall_time_s
    final.wall_time = out.wall_time_s          # summary.json wall_time_s: the whole ladder, not its last solve
    final.extra["aero_samples_evaluated"] = int(getattr(getattr(source, "inner", source), "n_evaluations", 0))
    if hasattr(source, "n_cached"):             # a resumed run (aero_data.CachedAeroSource)
        final.extra["aero_samples_from_cache"] = int(source.n_cached)
    final.figure_data = out        # plots.py draws the ladder figures from it
    _honest_summary(mission, out, wind, say, simulate)
    return out


def _honest_summary(mission, out, wind, say, simulate):
    """The ladder's answer reported like a single solve's: simulated with the physics and surfaces of the
    level that produced it, that physics (``extra['solved_physics']``) and the ladder's NLP iterations
    (``extra['nlp_iterations_ladder']``; ``nlp_iterations`` stays the last level's)."""
    final, last = out.solution, out.levels[-1]
    lm = level_mission(mission, last.level)
    final.extra["solved_physics"] = dataclasses.asdict(lm.physics)
    final.extra["solved_level"] = last.level.name
    final.extra["nlp_iterations_ladder"] = int(sum(r.nlp_iterations_total for r in out.levels))
    if simulate and final.converged:
        factory = kriging_aero_factory(out.surrogate) if last.level.aero == "kriging" else None
        T.attach_simulation(lm, final, aero_factory=factory, wind=wind if last.level.wind else None, say=say)
        from .dropped import attach_dropped_stages
        attach_dropped_stages(lm, final, aero_factory=factory, wind=wind if last.level.wind else None)
