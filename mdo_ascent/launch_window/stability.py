"""The stability criterion W (seed eq. 4) of an optimal trajectory after the fact: the chain of
`components.stability` at the collocation nodes and on the trajectory interpolated between them
(`evaluate_stability`)."""
from __future__ import annotations

import math
import os
import uuid

import numpy as np


def _atmosphere_with_rate(mission, nn):
    from ..components.atmosphere import ExponentialAtmosphereComp, MSISAtmosphereComp
    if mission.physics.atmosphere == "exponential":
        ea = mission.atmosphere
        return ExponentialAtmosphereComp(num_nodes=nn, rho0=ea.rho0, p0=ea.p0, scale_height=ea.scale_height,
                                         r_gas=ea.p0 / (ea.rho0 * ea.temperature), output_rate=True)
    ms, site = mission.msis, mission.launch
    return MSISAtmosphereComp(num_nodes=nn, latitude_deg=float(np.degrees(site.latitude)),
                              longitude_deg=float(np.degrees(site.longitude)), date=ms.date, f107=ms.f107,
                              f107a=ms.f107a, ap=ms.ap, output_rate=True)


def _aero_with_cl_derivatives(mission, nn, aero_factory):
    from ..components.aero import AnalyticAeroComp, ConstantAeroComp
    if aero_factory is not None:
        comp = aero_factory(nn)
        if "output_cl_derivatives" not in comp.options:
            return None
        comp.options["output_cl_derivatives"] = True
        return comp
    if mission.physics.aero == "constant":
        return ConstantAeroComp(num_nodes=nn, cd=float(mission.vehicle.cd), output_cl_derivatives=True)
    return AnalyticAeroComp(num_nodes=nn, output_cl_derivatives=True)


def stability_chain_problem(mission, plan, nn, stab, wind, *, aero_factory=None, name=None, comm=None):
    """A set-up om.Problem evaluating W (seed eq. 4) at `nn` given nodes of one phase.

    Inputs (promoted): time, r, v, m, u, w. The phase's AscentODE gives v_dot and the thrust; the rate
    chain gives dC_L/dt (`components.stability.LiftRateComp`); `StabilityComp` gives W. None when the
    aerodynamics cannot give dC_L/dM and dC_L/dalpha.
    """
    import openmdao.api as om
    from ..components.airflow import RelativeAirflowComp
    from ..trajectory.problem import default_comm
    from ..components.geometry import AltitudeComp
    from ..components.stability import LiftRateComp, StabilityComp
    from ..components.wind import WindComp
    from ..odes import AscentODE
    from ..trajectory import ode_kwargs

    aero = _aero_with_cl_derivatives(mission, nn, aero_factory)
    if aero is None:
        return None
    p = om.Problem(name=name or f"lw_stab_{os.getpid()}_{uuid.uuid4().hex[:8]}", reports=False,
                   comm=comm if comm is not None else default_comm())
    m = p.model
    ivc = m.add_subsystem("nodes", om.IndepVarComp(), promotes=["*"])
    ivc.add_output("time", np.zeros(nn), units="s")
    ivc.add_output("r", np.tile([mission.planet.radius, 0.0, 0.0], (nn, 1)), units="m")
    ivc.add_output("v", np.zeros((nn, 3)), units="m/s")
    ivc.add_output("m", np.ones(nn), units="kg")
    ivc.add_output("u", np.tile([1.0, 0.0, 0.0], (nn, 1)))
    ivc.add_output("w", np.zeros((nn, 3)), units="1/s")
    kw = {k: v for k, v in ode_kwargs(mission, plan, aero_factory=aero_factory, wind=wind).items()
          if k not in ("orbit", "stability_rates")}
    m.add_subsystem("ode", AscentODE(num_nodes=nn, loads=False, **kw), promotes_inputs=["r", "v", "m", "u", "w"])
    m.add_subsystem("alt", AltitudeComp(num_nodes=nn, radius=mission.planet.radius, output_rate=True),
                    promotes=["*"])
    m.add_subsystem("atm", _atmosphere_with_rate(mission, nn), promotes_inputs=["h", "h_dot"],
                    promotes_outputs=["rho", "sos", "sos_dot"])
    m.add_subsystem("wind", WindComp(num_nodes=nn, profile=wind if mission.physics.wind else None,
                                     omega=mission.planet.omega, output_rate=True), promotes=["*"])
    m.add_subsystem("air", RelativeAirflowComp(num_nodes=nn), promotes=["*"])
    m.add_subsystem("aero", aero, promotes=["*"])
    m.add_subsystem("lr", LiftRateComp(num_nodes=nn), promotes=["*"])
    m.add_subsystem("stab", StabilityComp(num_nodes=nn, tau=float(stab.tau),
                                          reference_area=float(mission.vehicle.reference_area),
                                          delta_max=float(stab.delta_max), lcp_over_lg=float(stab.lcp_over_lg)),
                    promotes_inputs=["time", "q", "CL_dot"], promotes_outputs=["W"])
    m.connect("ode.v_dot", "v_dot")
    m.connect("ode.thrust", "stab.thrust")
    p.setup(check=False)
    return p


#: spacing of the dense stability check, as a fraction of the pulse duration tau
DENSE_STEP = 0.125


def _phase_nodes(ts, sel):
    """Node values of one phase with repeated times (segment boundaries) removed."""
    t = np.asarray(ts["time"], float)[sel]
    keep = np.concatenate([[True], np.diff(t) > 1e-9 * max(1.0, abs(t[-1]))])
    out = {"time": t[keep]}
    for key in ("r", "v", "m", "u", "w"):
        out[key] = np.asarray(ts[key], float)[sel][keep]
    return out


def dense_states(ts, sel, step):
    """The optimal trajectory of one phase at times spaced `step` apart: r, v, m, u by cubic splines through
    the nodes (the collocation polynomials are smooth inside a phase), w linearly."""
    from scipy.interpolate import CubicSpline
    nodes = _phase_nodes(ts, sel)
    t = nodes["time"]
    n = max(int(math.ceil((t[-1] - t[0]) / step)), 1)
    td = np.linspace(t[0], t[-1], n + 1)
    out = {"time": td}
    for key in ("r", "v", "m", "u", "w"):
        if key != "w" and t.size >= 3:
            out[key] = CubicSpline(t, nodes[key], axis=0)(td)
        else:
            a = nodes[key].reshape(t.size, -1)
            out[key] = np.stack([np.interp(td, t, a[:, j]) for j in range(a.shape[1])], -1).reshape(
                (td.size,) + nodes[key].shape[1:])
    return out


def _chain_W(mission, plan, stab, wind, states, aero_factory, comm):
    p = stability_chain_problem(mission, plan, int(states["time"].size), stab, wind, aero_factory=aero_factory,
                                comm=comm)
    if p is None:
        return None
    p.set_val("time", states["time"], units="s")
    for key, units in (("r", "m"), ("v", "m/s"), ("m", "kg"), ("u", None), ("w", "1/s")):
        p.set_val(key, states[key], units=units) if units else p.set_val(key, states[key])
    p.run_model()
    return np.asarray(p.get_val("W"), float).copy()


def evaluate_stability(mission, sol, wind, *, aero_factory=None, comm=None, dense=True):
    """Max W per ``[[constraints.stability]]`` entry of the optimal trajectory `sol` (list of dicts), [] without
    stability entries.

    Each dict: phase, w_max, max_W_nodes (at the collocation nodes: ``sol.timeseries['W']`` when the
    trajectory computed it, source 'trajectory', else the chain of `stability_chain_problem` at the nodes,
    source 'post-hoc'), max_W_dense (with ``dense``: the chain on the trajectory interpolated every
    ``DENSE_STEP * tau`` s, `dense_states`: a shear layer that falls between nodes is seen there), max_W (the
    larger), t_max_s, source (of max_W); max_W None with a 'note' when W cannot be evaluated.
    """
    from ..trajectory import plan_phases
    ts = sol.timeseries
    out = []
    plans = {p.name: p for p in plan_phases(mission)}
    ph_all = np.asarray(ts.get("phase", []))
    for stab in mission.constraints.stability:
        row = {"phase": stab.phase, "w_max": float(stab.w_max), "max_W": None, "t_max_s": None, "source": None,
               "max_W_nodes": None, "max_W_dense": None}
        sel = ph_all == stab.phase
        if not np.any(sel):
            row["note"] = f"phase {stab.phase!r} not in the solution"
            out.append(row)
            continue
        t = np.asarray(ts["time"], float)[sel]
        cands = []
        try:
            if "W" in ts and np.asarray(ts["W"]).size == ph_all.size and np.all(np.isfinite(np.asarray(ts["W"])[sel])):
                W, src = np.asarray(ts["W"], float).reshape(-1)[sel], "trajectory"
            else:
                W = _chain_W(mission, plans[stab.phase], stab, wind,
                             {k: np.asarray(ts[k], float)[sel] for k in ("time", "r", "v", "m", "u", "w")},
                             aero_factory, comm)
                src = "post-hoc"
            if W is not None:
                k = int(np.argmax(W))
                row["max_W_nodes"] = float(W[k])
                cands.append((float(W[k]), float(t[k]), src))
            if dense:
                states = dense_states(ts, sel, DENSE_STEP * float(stab.tau))
                Wd = _chain_W(mission, plans[stab.phase], stab, wind, states, aero_factory, comm)
                if Wd is not None:
                    k = int(np.argmax(Wd))
                    row["max_W_dense"] = float(Wd[k])
                    cands.append((float(Wd[k]), float(states["time"][k]), "dense check"))
        except Exception as err:  # noqa: BLE001 - a missing W is reported, never raised
            row["note"] = f"W not available: {type(err).__name__}: {' '.join(str(err).split())}"
        if cands:
            w, tm, src = max(cands)
            row.update(max_W=w, t_max_s=tm, source=src)
        else:
            row.setdefault("note", "W not available: the aerodynamics give no dC_L/dalpha, dC_L/dM")
        out.append(row)
    return out
