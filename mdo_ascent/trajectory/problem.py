"""Building the problem: the transcription, one Dymos phase per mission phase, the links (seed eqs. 2),
path constraints, objective, solver and driver (`build_problem`), and the names and work folder of the
OpenMDAO problems the package creates (`new_problem`)."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import dymos as dm

from ..drivers.control_interp import fast_control_transcription
from ..drivers.ipopt import make_driver
from ..drivers.linear import FeedForwardDirectSolver
from ..odes import AscentODE
from .constraints import (_add_sized_drop, _add_stability, _add_terminal_constraints, _drops_mass,
                          _promote_sizing_inputs, _sized_duration, _sized_time, final_index)
from .guess import set_initial_guess
from .plan import (STABILITY_TIMESERIES_OUTPUTS, TIMESERIES_OUTPUTS, TRAJ, _phase_id, launch_state, ode_kwargs,
                   plan_phases, scales, stability_criteria, vertical_liftoff, wind_profile)

_TRANSCRIPTIONS = ("radau", "gauss-lobatto", "birkhoff")

def make_transcription(grid, nseg):
    """The Dymos transcription of `grid` (mission.Grid) with `nseg` segments (Birkhoff: nseg * order + 1 nodes),
    its control partials without per-call sparse-matrix construction (drivers.control_interp: same values)."""
    kind = grid.transcription.lower()
    if kind == "radau":
        return fast_control_transcription(dm.Radau(num_segments=nseg, order=grid.order, compressed=True))
    if kind == "gauss-lobatto":
        order = grid.order if grid.order % 2 == 1 else grid.order + 1
        return fast_control_transcription(dm.GaussLobatto(num_segments=nseg, order=order, compressed=True))
    if kind == "birkhoff":
        return fast_control_transcription(dm.Birkhoff(num_nodes=nseg * grid.order + 1))
    raise ValueError(f"grid.transcription must be one of {_TRANSCRIPTIONS}, got {grid.transcription!r}")

def _problem_name(mission, nseg):
    return f"{_phase_id(mission.name).lower()}_{nseg}seg"


_ISSUED_NAMES = {}


def unique_problem_name(name):
    """`name` the first time this process asks for it, then ``name_2``, ``name_3``, ...: problem names are
    deterministic (the same script gives the same names) and never collide (OpenMDAO warns on a repeat)."""
    k = _ISSUED_NAMES.get(name, 0) + 1
    _ISSUED_NAMES[name] = k
    return name if k == 1 else f"{name}_{k}"


def openmdao_work_dir():
    """Where OpenMDAO's ``<problem name>_out`` folders go: ``$OPENMDAO_WORKDIR`` if set, else a per-user folder
    in the system's temporary directory (never the user's current directory)."""
    import os
    import tempfile
    env = os.environ.get("OPENMDAO_WORKDIR")
    if env:
        return env
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return os.path.join(tempfile.gettempdir(), f"mdo_ascent-openmdao-{uid}")


def default_comm():
    """The communicator of a problem the package builds when the caller gives none: None (OpenMDAO's choice,
    MPI.COMM_WORLD) when the process was started by an MPI launcher with several processes, else OpenMDAO's
    ``FakeComm``.

    An ``om.Problem`` without a communicator imports mpi4py whenever it is installed, and importing it starts
    MPI: a single process (the ``[mpi]`` extra installed, no ``mpiexec``) was then an MPI process, and
    `plots.render.fork_safe` rightly refused to fork in it, so the figures and the dropped stages ran one
    after the other. OpenMDAO's ``under_mpi`` tells a launch from its environment without importing mpi4py."""
    from openmdao.utils.mpi import FakeComm, under_mpi
    return None if under_mpi() else FakeComm()


def new_problem(name, cls=None, **kwargs):
    """An om.Problem (or `cls`) with a `unique_problem_name`, reports off and `openmdao_work_dir`. On rank 0 of
    a ``python -m mpi4py.futures`` launch (the other ranks evaluate aero samples, `user_sources.mpi_pool`)
    the default communicator is MPI.COMM_SELF: the problem lives on that rank alone; outside an MPI launch it
    is `default_comm`'s (MPI is not started)."""
    if kwargs.get("comm") is None:
        from ..mpi_env import mpi_launch          # not the surrogates package: SMT would cost 0.85 s here
        if mpi_launch() == "futures":
            from mpi4py import MPI
            kwargs["comm"] = MPI.COMM_SELF
        else:
            kwargs["comm"] = default_comm()
    return (cls or om.Problem)(name=unique_problem_name(name), reports=False, work_dir=openmdao_work_dir(),
                               **kwargs)


def std_off_where_unread(problem):
    """`surrogates.kriging_aero.unread_std_off` on a set-up problem: no Kriging variance where nothing reads
    CD_std or CL_std. Without importing the surrogates (SMT, 0.7 s): if they are not imported, no
    `KrigingAeroComp` is in the model."""
    import sys
    kriging_aero = sys.modules.get("mdo_ascent.surrogates.kriging_aero")
    return [] if kriging_aero is None else kriging_aero.unread_std_off(problem)


class AscentProblem(om.Problem):
    """The om.Problem `build_problem` returns: ``setup()`` also writes the automatic initial guess
    (`set_initial_guess`) when none has been set, so a problem built with ``setup=False`` (to add an outer
    model first) runs as it is after ``prob.setup()``."""

    def setup(self, *args, **kwargs):
        out = super().setup(*args, **kwargs)
        std_off_where_unread(self)      # nothing reads the Kriging s' in the trajectory: not computed (NaN)
        meta = getattr(self, "_mdo_ascent", None)
        if meta is not None and meta.get("guess") is None:
            set_initial_guess(self, meta["mission"])
        return out

def build_problem(mission, *, num_segments=None, setup=True, name=None, aero_factory=None, driver=True,
                  wind=None, sizing=False, objective=True, comm=None):
    """The `om.Problem` of `mission`: a Dymos trajectory with one phase per mission phase.

    num_segments overrides ``mission.grid.num_segments`` (per-phase values in ``mission.grid.segments``
    still apply, scaled by the same factor). With ``setup`` the problem is set up and holds the automatic
    initial guess. ``aero_factory(num_nodes)`` replaces the aerodynamics (Kriging surfaces); ``wind`` (a
    `WindProfile`) replaces the mission's wind table when physics.wind is on.
    The problem's ``name`` defaults to ``<mission>_<n>seg`` (``_2``, ``_3``, ... when the process has built one
    of that name already: `unique_problem_name`); OpenMDAO's ``<name>_out`` folder, if any, goes to
    `openmdao_work_dir`, never the current directory.

    With ``setup=False`` the returned `AscentProblem` writes the automatic guess in its own ``setup()``: add an
    outer model, call ``prob.setup()`` and it runs as it is (docs/user-guide.md, "Your own vehicle").

    Stability criteria (``mission.constraints.stability``, seed eq. 4): the phase's ODE computes dC_L/dt
    (``AscentODE(stability_rates=True)``), a `StabilityComp` named ``stability_<phase>`` (``_<j>`` when a
    phase has several) after the trajectory takes the phase's timeseries, and ``W <= w_max`` is a
    constraint at every node of the phase.

    ``sizing=True`` (for an outer vehicle-sizing model; default False) turns the mass and burn-time numbers
    of the mission into connectable inputs of the model (promoted top-level names; default values from
    the mission, `sizing_inputs` lists them):

    * ``sizing:liftoff_mass`` (kg): the initial mass of the first phase (Dymos ``input_initial``);
    * ``sizing:drop_mass:<phase>`` (kg), for every phase whose start drops an engine and whose dropped mass
      is a constant of the mission ('drop' and 'dry' links of `plan_phases`): the link m_end(a) - m_start(b) = drop becomes
      the constraint ``mass_drop_<phase>.gap = m_end(a) - m_start(b) - drop = 0``;
    * ``sizing:initial_mass:<phase>`` (kg), for a phase whose mass after the drop is known ('fixed' link:
      the upper stages' loaded mass): its initial mass (``input_initial``);
    * ``sizing:duration:<phase>`` (s), for every fixed-duration burn (a burn time set by its propellant,
      ``input_duration``); the start times of the phases after it become design variables with time
      linkage constraints.

    ``objective=False`` leaves the objective out (maximum final mass by default), for an outer model that
    brings its own (``prob.model.add_objective``): the payload recipe of docs/user-guide.md, with
    `final_mass_source` for the final mass.

    Free-duration burns stay design variables within the mission's bounds. The totals of the objective and
    constraints with respect to these inputs are exact (analytic), so an outer model (propellant loads ->
    masses and burn times) can be connected to them.

    ``comm``: the problem's communicator (None: OpenMDAO's default, MPI.COMM_WORLD under MPI, whose Problem
    constructor broadcasts the problem's name: a problem of one rank among several needs MPI.COMM_SELF).
    """
    grid = mission.grid
    nseg_base = grid.num_segments if num_segments is None else int(num_segments)
    factor = nseg_base / grid.num_segments
    plans = plan_phases(mission)
    sc = scales(mission, plans)
    cons = mission.constraints
    wind = wind_profile(mission) if wind is None else wind
    stab = stability_criteria(mission, plans)

    prob = new_problem(name or _problem_name(mission, nseg_base), cls=AscentProblem, comm=comm)
    traj = dm.Trajectory()
    prob.model.add_subsystem(TRAJ, traj)
    r0, v0, u0 = launch_state(mission)
    n = len(plans)
    phases = {}

    for k, plan in enumerate(plans):
        last = k == n - 1
        nseg = mission.grid.segments.get(plan.name)
        nseg = max(1, int(round(nseg * factor))) if nseg is not None else nseg_base
        phase = dm.Phase(ode_class=AscentODE,
                         ode_init_kwargs=ode_kwargs(mission, plan, orbit=last, aero_factory=aero_factory,
                                                    wind=wind),
                         transcription=make_transcription(grid, nseg))
        traj.add_phase(plan.pid, phase)
        phases[plan.pid] = phase
        if sizing:
            # the connected initial values are feed-forward (StateIndependentsComp sets them in its
            # solve_nonlinear): no Newton solver on the phase, the model's DirectSolver does the derivatives
            phase.options["auto_solvers"] = False

        t_kw = dict(units="s")         # refs only where the time is a design variable (Dymos warns otherwise)
        if plan.t_fixed and not (sizing and _sized_time(plans, k)):
            t_kw.update(fix_initial=True, initial_val=plan.t_start)
        else:
            t_kw.update(fix_initial=False, initial_bounds=(0.0, 10.0 * sum(p.dur_max for p in plans)),
                        initial_ref=sc["t"])
        if sizing and _sized_duration(plan):
            t_kw.update(fix_duration=False, input_duration=True)
        elif plan.fixed:
            t_kw.update(fix_duration=True, duration_val=plan.duration)
        else:
            t_kw.update(fix_duration=False, duration_bounds=(plan.dur_min, plan.dur_max), duration_ref=sc["t"])
        phase.set_time_options(**t_kw)

        first = k == 0
        phase.add_state("r", shape=(3,), units="m", rate_source="r_dot", targets=["r"], fix_initial=first,
                        ref=sc["r"], defect_ref=sc["r"])
        phase.add_state("v", shape=(3,), units="m/s", rate_source="v_dot", targets=["v"], fix_initial=first,
                        ref=sc["v"], defect_ref=sc["v"])
        m_given = first or plan.mass_link == "fixed"
        phase.add_state("m", units="kg", rate_source="m_dot", targets=["m"],
                        fix_initial=m_given and not sizing, input_initial=m_given and sizing,
                        ref=plan.m_start, defect_ref=plan.m_start, lower=0.1 * mission.vehicle.payload_mass,
                        upper=1.5 * plan.m_start)
        phase.add_state("u", shape=(3,), units=None, rate_source="u_dot", targets=["u"], fix_initial=False,
                        ref=1.0, defect_ref=1.0, lower=-1.5, upper=1.5)
        phase.add_control("w", shape=(3,), units="1/s", targets=["w"], opt=True, ref=sc["w"],
                          lower=-100.0 * sc["w"], upper=100.0 * sc["w"], continuity=True,
                          rate_continuity=False)

        if first and vertical_liftoff(mission):
            # u0 = local vertical: two components fixed, the third follows from |u| = 1 (fixing all three
            # would leave the path constraint |u| = 1 at the first node with an empty Jacobian row)
            keep = [j for j in range(3) if j != int(np.argmax(np.abs(u0)))]
            phase.add_boundary_constraint("u", loc="initial", indices=keep, equals=u0[keep], ref=1.0)
        # path constraints (seed sec. II.D)
        phase.add_path_constraint("u_norm", equals=1.0, ref=1.0)
        if cons.min_altitude is not None:
            lower = cons.min_altitude
            if mission.launch.altitude <= lower + 1.0 and first:
                lower = mission.launch.altitude - 10.0        # the fixed lift-off point sits on the bound
            phase.add_path_constraint("h", lower=lower, ref=1.0e4)
        for var, lim, units in (("a_axial", cons.max_axial_accel, "m/s**2"),
                                ("a_lateral", cons.max_lateral_accel, "m/s**2"),
                                ("q", cons.max_q, "Pa"), ("q_alpha", cons.max_q_alpha, "Pa*rad"),
                                ("heat_flux", cons.max_heat_flux, "W/m**2")):
            if lim is not None:
                phase.add_path_constraint(var, upper=lim, ref=lim, units=units)
        if plan.name in cons.burnout_alpha_max:
            phase.add_boundary_constraint("alpha", loc="final", upper=cons.burnout_alpha_max[plan.name],
                                          ref=1.0)
        if cons.w_zero_at_burnout and plan.kind == "burn":
            phase.add_boundary_constraint("w", loc="final", equals=np.zeros(3), ref=sc["w"])

        for out in TIMESERIES_OUTPUTS:
            phase.add_timeseries_output(out)
        if plan.name in stab:
            for out in STABILITY_TIMESERIES_OUTPUTS:
                phase.add_timeseries_output(out)
        if last:
            for out in ("a", "e", "i", "raan", "argp", "ta", "r_mag", "v_mag", "fpa"):
                phase.add_timeseries_output(out)
            _add_terminal_constraints(phase, mission, sc)
            if objective:
                phase.add_objective("m", loc="final", ref=sc["objective"])

    # links (seed eqs. 2)
    for a, b in zip(plans[:-1], plans[1:]):
        for var, ref in (("r", sc["r"]), ("v", sc["v"]), ("u", 1.0)):
            traj.add_linkage_constraint(a.pid, b.pid, var, var, ref=ref)
        if b.mass_link in ("drop", "dry"):
            drop = b.drop_mass if b.mass_link == "drop" else b.drop_dry
            if sizing and _drops_mass(mission, b):
                _add_sized_drop(prob, a, b, drop, sc, final_index(phases[a.pid]))
            else:
                traj.add_linkage_constraint(a.pid, b.pid, "m", "m", ref=sc["drop"], equals=drop)
        if not b.t_fixed or (sizing and _sized_time(plans, plans.index(b))):
            # (with sizing, a start time after an input duration is a design variable linked by this
            # constraint: a connected link, Dymos input_initial, gave zero derivatives across the phases)
            traj.add_linkage_constraint(a.pid, b.pid, "time", "time", ref=sc["t"])
    if sizing:
        _promote_sizing_inputs(prob, plans, mission)

    stability = _add_stability(prob, plans, phases, mission, stab)
    # One sparse LU of the assembled model Jacobian per linearisation, then one triangular solve per color:
    # measured 3-4x faster totals than LinearRunOnce's block Gauss-Seidel sweeps (seed, 4 segments, 40
    # iterations: 3.2 s instead of 10.0 s of totals).
    prob.model.options["assembled_jac_type"] = "csc"
    prob.model.linear_solver = FeedForwardDirectSolver()

    if driver:
        # W rows are dense over the phase (fwd coloring: every column of the phase its own color) and a free
        # duration is a dense column (rev: every row its own color): only a bidirectional coloring is cheap.
        # The driver's 'fast' coloring finds one (dense rows in reverse, the rest forward; seed, 6 segments:
        # 45 solves, 0.8 s) where OpenMDAO's (53 solves) took 3.2 s.
        prob.driver = _make_driver(mission)

    if setup:
        prob.setup(check=False)
        set_initial_guess(prob, mission)
    prob._mdo_ascent = {"mission": mission, "plans": plans, "scales": sc, "r0": r0, "v0": v0, "u0": u0,
                        "objective_ref": sc["objective"],
                        "final_mass": (f"{TRAJ}.{plans[-1].pid}.timeseries.m", final_index(phases[plans[-1].pid])),
                        "aero_factory": aero_factory, "wind": wind, "stability": stability, "sizing": bool(sizing)}
    return prob


#: IPOPT settings of the trajectory (mission.optimizer.options override them). With L-BFGS the optimum is
#: found early and the dual infeasibility then stalls, noisy, for hundreds of iterations (measured-notes);
#: the 'acceptable' exit is therefore: the driver-scaled constraints satisfied to 10 tol (1e-5: 65 m in
#: radius, 6e-4 deg in inclination), complementarity 1e-4, and the objective changing by less than 1e-6
#: (relative; 0.01 kg on 1e4 kg) over 5 consecutive iterations, whatever the dual infeasibility.
#: Measured: the seed two-stage vehicle (10 segments) stops after 358 iterations at 9921.985 kg with
#: 185.0000 km, e 2e-14, where the default criteria ran 500 iterations without stopping. 5 rather than 10
#: consecutive iterations, measured over ensembles of 8 runs (the guess perturbed by 1e-7, relative: the
#: iteration count is chaotic, single runs prove nothing): mean iterations Delta III 5 seg 141 vs 176,
#: 10 seg 123 vs 170, seed 6 seg 127 vs 242 (one of the 8 runs with 10 hit max_iter 500); final masses in
#: the same spread (Delta III 5 seg 7529.671-7529.677 vs 7529.675-7529.678 kg; seed 9911.71-9912.47 vs
#: 9910.73-9912.46 kg).
TRAJECTORY_IPOPT = {
    "acceptable_tol": 1e10,
    "acceptable_dual_inf_tol": 1e10,
    "acceptable_obj_change_tol": 1e-6,
    "acceptable_iter": 5,
    "acceptable_compl_inf_tol": 1e-4,
}

def _make_driver(mission):
    opt = mission.optimizer
    name = opt.name.lower()
    if name == "ipopt":
        settings = dict(TRAJECTORY_IPOPT)
        settings.update({"max_iter": int(opt.max_iter), "tol": float(opt.tol), "print_level": int(opt.print_level),
                         "acceptable_constr_viol_tol": 10.0 * float(opt.tol)})
        settings.update(opt.options)
        hessian = settings.pop("hessian", opt.hessian or "limited-memory")   # a driver option, not an IPOPT one
        drv = make_driver("ipopt", opt_settings=settings, hessian=hessian)
        drv.options["print_results"] = opt.print_level > 0
        return drv
    if name == "slsqp":
        return make_driver("slsqp", maxiter=int(opt.max_iter), tol=float(opt.tol), disp=opt.print_level > 0)
    return make_driver(opt.name, opt_settings=dict(opt.options))
