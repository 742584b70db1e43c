"""The reentry problem: scaling, driver and the one Dymos phase of either formulation (`build_problem`)."""
from __future__ import annotations

import math
import time as _time

import openmdao.api as om
import dymos as dm

from ..drivers.ipopt import make_driver
from ..drivers.linear import FeedForwardDirectSolver
from ..trajectory import make_transcription, new_problem
from .eci import TIMESERIES_OUTPUTS, ReentryODE
from .guess import set_initial_guess
from .models import _W_PER_BTU_FT2_S, BTU_FT2_S, PHASE, TRAJ, has_heating, is_spherical
from .spherical import SPHERICAL_TIMESERIES_OUTPUTS, ReentrySphericalODE, _add_spherical_states

def scales(mission):
    """Scaling references (SI). ECI: r, v refs and defect refs. Spherical (as Dymos' shuttle example, in
    SI): altitude ref0/ref the terminal and entry altitudes with a defect ref of 1/300 of the entry altitude
    (about 1000 ft for the shuttle), speed ref0/ref the terminal and entry speeds, angles 1 rad, duration ref
    a tenth of the guessed duration, objective ref 0.01 rad."""
    e, tm = mission.entry, mission.terminal
    if is_spherical(mission):
        h_lo = tm.altitude if tm.altitude is not None and tm.altitude < e.altitude else 0.0
        v_lo = tm.speed if tm.speed is not None and tm.speed < e.speed else 0.0
        return {"h0": h_lo, "h": e.altitude, "h_defect": e.altitude / 300.0, "v0": v_lo, "v": e.speed,
                "t": mission.time.duration_guess / 10.0, "objective": 0.01}
    return {"r": mission.planet.radius, "v": 10.0 ** math.floor(math.log10(e.speed)),
            "t": 10.0 ** math.floor(math.log10(mission.time.duration_guess)),
            "r_defect": 1.0e4, "v_defect": 10.0}

#: IPOPT options used for ``states = "eci"`` when the file gives none (docs/reentry.md: with IPOPT's L-BFGS
#: Hessian the ECI formulation never converged; the exact Hessian with a monotone barrier does).
ECI_IPOPT_OPTIONS = {"hessian": "fd-colored", "mu_strategy": "monotone", "mu_init": 0.01}

#: the IpoptDriver Hessian for ``states = "spherical"`` when the file names none: 'auto' = the exact Hessian from
#: the ODE's per-node second derivatives (docs/drivers.md, "hessian='collocation'"). Measured, 8 perturbed
#: starts each at 20 segments: free 11 iterations in every run (L-BFGS 87-106), q <= 70 20-23 (L-BFGS 94-365),
#: the same crossrange to 1e-5 deg; the 20/50/100 sequence 18 instead of 129 and 48 instead of 278 iterations.
SPHERICAL_HESSIAN = "auto"

_OBJECTIVE_REFS = {"crossrange": -1.0, "downrange": -1.0, "latitude": -1.0}   # rad: maximise


def _make_driver(mission):
    opt = mission.optimizer
    if opt.name.lower() == "ipopt":
        settings = {"max_iter": int(opt.max_iter), "tol": float(opt.tol), "print_level": int(opt.print_level)}
        if not is_spherical(mission) and not opt.options and opt.hessian is None:
            settings.update(ECI_IPOPT_OPTIONS)     # measured: L-BFGS does not converge in ECI states
        settings.update(opt.options)
        # a driver option, not an IPOPT one: the file's, else in spherical states the exact collocation Hessian
        # where it applies (SPHERICAL_HESSIAN)
        hessian = settings.pop("hessian", opt.hessian or (SPHERICAL_HESSIAN if is_spherical(mission) else None))
        drv = make_driver("ipopt", opt_settings=settings)
        if hessian is not None:
            drv.options["hessian"] = hessian
        drv.options["print_results"] = opt.print_level > 0
        return drv
    if opt.name.lower() == "slsqp":
        return make_driver("slsqp", maxiter=int(opt.max_iter), tol=float(opt.tol), disp=opt.print_level > 0)
    return make_driver(opt.name, opt_settings=dict(opt.options))

def build_problem(mission, *, num_segments=None, setup=True, name=None, driver=True, aero_factory=None):
    """The `om.Problem` of a reentry mission (one Dymos phase; see the module docstring). ``aero_factory``
    (callable(num_nodes) -> component with inputs mach, alpha rad and outputs CD, CL, e.g.
    `adaptive.kriging_aero_factory`) replaces the vehicle's polynomials (None)."""
    nseg = mission.grid.segments.get(PHASE, mission.grid.num_segments) if num_segments is None else int(num_segments)
    sc = scales(mission)
    cons, ctl, tm = mission.constraints, mission.controls, mission.terminal
    heat = has_heating(mission)
    if cons.max_heat_flux is not None and not heat:
        raise ValueError("constraints.max_heat_flux needs a heating model ([heating] coefficients)")
    if mission.objective.kind == "heat_load" and not heat:
        raise ValueError("objective heat_load needs a heating model ([heating] coefficients)")

    pname = name or f"reentry_{mission.name}_{nseg}seg_{int(_time.time() * 1e3) % 100000}"
    prob = new_problem(pname)
    traj = prob.model.add_subsystem(TRAJ, dm.Trajectory())
    spherical = is_spherical(mission)
    phase = dm.Phase(ode_class=ReentrySphericalODE if spherical else ReentryODE,
                     ode_init_kwargs={"mission": mission, "aero_factory": aero_factory},
                     transcription=make_transcription(mission.grid, nseg))
    traj.add_phase(PHASE, phase)
    phase.set_time_options(fix_initial=True, initial_val=0.0, units="s", duration_ref=sc["t"],
                           duration_bounds=(mission.time.duration_min, mission.time.duration_max),
                           targets=[] if spherical else ["time"])
    if spherical:
        _add_spherical_states(phase, mission, sc)
    else:
        phase.add_state("r", shape=(3,), units="m", rate_source="r_dot", targets=["r"], fix_initial=True,
                        ref=sc["r"], defect_ref=sc["r_defect"])
        phase.add_state("v", shape=(3,), units="m/s", rate_source="v_dot", targets=["v"], fix_initial=True,
                        ref=sc["v"], defect_ref=sc["v_defect"])
    if mission.objective.kind == "heat_load":
        q_ref = 1.0e6 * sc["t"] / 10.0
        phase.add_state("heat_load", units="J/m**2", rate_source="heat_flux", fix_initial=True,
                        ref=q_ref, defect_ref=q_ref)
    phase.add_control("alpha", units="rad", targets=["alpha"], lower=ctl.alpha_min, upper=ctl.alpha_max,
                      ref=1.0, continuity=True, rate_continuity=True)
    phase.add_control("bank", units="rad", targets=["bank"], lower=ctl.bank_min, upper=ctl.bank_max,
                      ref=1.0, continuity=True, rate_continuity=True)
    phase.add_parameter("m", units="kg", val=mission.vehicle.mass, opt=False, targets=["m"], static_target=False)

    if not spherical:          # spherical: the terminal states are fixed (fix_final), see _add_spherical_states
        if tm.altitude is not None:
            phase.add_boundary_constraint("h", loc="final", equals=tm.altitude, units="m", ref=1.0e4)
        if tm.speed is not None:
            phase.add_boundary_constraint("airspeed", loc="final", equals=tm.speed, units="m/s", ref=1.0e3)
        if tm.flight_path_angle is not None:
            phase.add_boundary_constraint("fpa_rel", loc="final", equals=tm.flight_path_angle, units="rad", ref=0.1)

    if cons.max_heat_flux is not None:
        lim = cons.max_heat_flux / _W_PER_BTU_FT2_S
        phase.add_path_constraint("heat_flux", upper=lim, units=BTU_FT2_S, ref=lim)
    if cons.max_q is not None:
        phase.add_path_constraint("q", upper=cons.max_q, units="Pa", ref=cons.max_q)
    if cons.max_load_factor is not None:
        phase.add_path_constraint("load_factor", upper=cons.max_load_factor, ref=cons.max_load_factor)
    if cons.min_altitude is not None:
        phase.add_path_constraint("h", lower=cons.min_altitude, units="m", ref=1.0e4)

    for out in (SPHERICAL_TIMESERIES_OUTPUTS if spherical else TIMESERIES_OUTPUTS):
        if out == "heat_flux" and not heat:
            continue
        phase.add_timeseries_output(out)

    kind = mission.objective.kind
    if kind == "heat_load":
        phase.add_objective("heat_load", loc="final", ref=q_ref)
    else:
        phase.add_objective(kind if kind != "latitude" else "lat", loc="final",
                            ref=_OBJECTIVE_REFS[kind] * (sc["objective"] if spherical else 1.0))

    if driver:
        prob.driver = _make_driver(mission)
    prob.model.linear_solver = FeedForwardDirectSolver()
    if setup:
        prob.setup(check=False)
        set_initial_guess(prob, mission)
    prob._mdo_ascent = {"mission": mission, "scales": sc}
    return prob
