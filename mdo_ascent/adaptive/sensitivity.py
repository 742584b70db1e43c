"""The goal-oriented criterion (``[adaptive] criterion = "sensitivity"``): the optimum's sensitivity to the
aero coefficients at each node (`aero_sensitivities`: IPOPT's multipliers and OpenMDAO's totals with respect
to the aero outputs) and the score |dJ/dCD(t)| s'_CD + |dJ/dCL(t)| s'_CL along the path
(`sensitivity_scores`); docs/method.md."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import trajectory as T
from ..surrogates import KrigingAeroComp
from .sources import COEFFICIENTS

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
    from ..surrogates.source_aero import SourceAeroComp
    return list(prob.model.system_iter(recurse=True, typ=(KrigingAeroComp, SourceAeroComp)))


def _driver_scaler(meta, n):
    """Column (n, 1) of the driver's scale factors of a response (scaled = (value + adder) * scaler)."""
    sc = meta.get("total_scaler")
    return np.ones((n, 1)) if sc is None else np.broadcast_to(np.asarray(sc, dtype=float).ravel(), (n,))[:, None]


def has_multipliers(driver):
    """Whether ``driver`` keeps the optimizer's multipliers of its last run (the IPOPT driver after a solve)."""
    return getattr(driver, "multipliers", None) is not None and hasattr(driver, "_con_slices")


def aero_sensitivities(prob, mission, solution):
    """`AeroSensitivity` of the optimum ``solution`` of ``prob`` (the problem the driver left at it): the
    envelope theorem's dJ*/dC_k(t_i) = df/dC_k(t_i) + lambda^T dg/dC_k(t_i), from OpenMDAO's totals of the
    objective and the non-linear constraints with respect to the aero components' CD and CL outputs
    (treated as independent at each node) and the multipliers of the IPOPT driver's last run."""
    drv = prob.driver
    if not has_multipliers(drv):
        raise ValueError("[adaptive] criterion = \"sensitivity\" needs the optimizer's multipliers: the IPOPT "
                         "driver (optimizer name = \"ipopt\") after a solve")
    mult = drv.multipliers
    comps = _aero_components(prob)
    phases = [c.pathname.split(".")[2] for c in comps]           # traj.phases.<pid>.rhs_all.aero
    obj = drv._obj_name
    cons = [c for c in drv._nl_cons if np.any(mult["lagrange"][drv._con_slices[c]] != 0.0)]
    wrt = [f"{c.pathname}.{k}" for c in comps for k in COEFFICIENTS]
    # driver_scaling=True leaves the totals unscaled when ``wrt`` is not a design variable (OpenMDAO 3.45:
    # a velocity defect's row came out 1/defect_ref = 1000 times too large): model-unit totals, then each
    # response's own driver scaling (``total_scaler``: units and ref/scaler) applied here
    jac = prob.compute_totals(of=[obj] + cons, wrt=wrt, driver_scaling=False, return_format="dict")
    metas = {obj: drv._objs[obj], **{c: drv._cons[c] for c in cons}}
    jac = {of: {w: _driver_scaler(metas[of], np.shape(d)[0]) * np.asarray(d, dtype=float) for w, d in row.items()}
           for of, row in jac.items()}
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
    pred = surrogate.predict_values(path.dense_mach, path.dense_alpha)      # s' only, no derivatives
    score = np.zeros(path.dense_time.size)
    for name in dict.fromkeys(path.dense_phase):
        sel = path.dense_phase == name
        nsel = sens.phase == str(name)
        t, keep = np.unique(sens.time[nsel], return_index=True)
        for k in COEFFICIENTS:
            r = np.abs(sens.rate[k][nsel][keep])
            score[sel] += np.interp(path.dense_time[sel], t, r) * pred[k + "_std"][sel]
    return score
