"""Explicit integration of the optimal controls (SciPy RK45) through every phase, compared with the
collocated trajectory: whether the grid resolves it (`grid_verdict`)."""
from __future__ import annotations

import time as _time

import numpy as np
import openmdao.api as om

from ..flight import segment_bounds
from ..odes import AscentODE
from .extract import terminal_summary
from .plan import launch_state, ode_kwargs, plan_phases, target_radius_speed, wind_profile
from .problem import new_problem, std_off_where_unread

def _flat(vec_data):
    """The flat array view of one variable in an OpenMDAO vector (a `_VecData`, or an array before 3.35)."""
    flat = vec_data if isinstance(vec_data, np.ndarray) else vec_data.flat
    if not isinstance(flat, np.ndarray) or flat.base is None:
        raise TypeError("not a view into the vector's data")
    return flat.reshape(-1)


class _ODEEval:
    """The AscentODE of one phase at a single node, as a plain function rhs(t, y).

    The model is never linearised, so its surrogates compute values only: the aero component's
    ``values_only`` option (`KrigingAeroComp`: no Hessian of the mean, no gradient of the variance; and no
    variance at all, option ``std``, when no input of the model reads CD_std or CL_std) and the
    wind profile's `values_only` view (`KrigingWindProfile`: no derivatives up to the third). The values are
    the optimisation's, to round-off (tests/test_trajectory.py); fewer CPU seconds per right-hand side on
    the seed's top level (measured in docs/drivers.md)."""

    def __init__(self, mission, plan, aero_factory, wind, name, comm=None):
        p = new_problem(name, comm=comm)
        if hasattr(wind, "values_only"):
            wind = wind.values_only()
        kw = ode_kwargs(mission, plan, aero_factory=aero_factory, wind=wind, stability_rates=False)
        kw.pop("orbit")
        p.model.add_subsystem("ode", AscentODE(num_nodes=1, loads=False, **kw), promotes=["*"])
        p.setup(check=False)
        p.final_setup()
        for comp in p.model.system_iter(recurse=True):
            if "values_only" in comp.options:
                comp.options["values_only"] = True
        std_off_where_unread(p)             # the rates never read the Kriging s' (NaN here)
        self.p = p
        self._run = p.model.run_solve_nonlinear
        self._views = self._vector_views()
        if self._views is not None:
            self._run = self._lean_run() or self._run

    def _lean_run(self):
        """The model's run as a flat list of its transfers and its components' ``compute`` calls, without
        OpenMDAO's per-system framework (recording contexts, residual zeroing, scaling contexts): a fifth to
        a quarter of a one-node right-hand side on the seed's top level (docs/drivers.md). Only for a model of explicit components under run-once solvers
        without scaling or discrete variables, and only if two test states give the same rates as
        ``run_solve_nonlinear`` to the bit; None otherwise (the framework's run is kept)."""
        from openmdao.solvers.nonlinear.nonlinear_runonce import NonlinearRunOnce
        steps = []

        def add(group):
            if not isinstance(group.nonlinear_solver, (NonlinearRunOnce, type(None))):
                return False
            for sub in group._subsystems_myproc:
                steps.append((group._transfer, sub.name))
                if isinstance(sub, om.Group):
                    if not add(sub):
                        return False
                elif (not isinstance(sub, om.ExplicitComponent) or sub._discrete_inputs or sub._discrete_outputs
                      or sub._has_output_scaling or sub._has_resid_scaling or sub._run_root_only()):
                    return False
                else:
                    steps.append((sub.compute, sub._inputs, sub._outputs))
            return True
        try:
            if not add(self.p.model) or self.p.model._has_input_scaling:
                return None
        except AttributeError:                  # another OpenMDAO's internals
            return None

        def run():
            for step in steps:
                if len(step) == 2:
                    step[0]("nonlinear", "fwd", step[1])
                else:
                    step[0](step[1], step[2])
        states = (np.array([6.4e6, 2.0e5, 1.0e5, 200.0, 400.0, 50.0, 2.0e4, 0.9, 0.3, 0.1]),
                  np.array([6.5e6, -1.0e5, 3.0e5, 2.0e3, 1.5e3, -30.0, 1.2e4, 0.2, 0.9, -0.2]))
        w = np.array([1e-3, -2e-3, 5e-4])
        for y in states:
            ref = self._call_views(y, w, self._views)
            self._run, framework = run, self._run
            lean = self._call_views(y, w, self._views)
            self._run = framework
            if not np.array_equal(ref, lean):
                return None
        return run

    _STATE = (("r", slice(0, 3), "m"), ("v", slice(3, 6), "m/s"), ("m", slice(6, 7), "kg"),
              ("u", slice(7, 10), None))
    _RATES = ("r_dot", "v_dot", "m_dot", "u_dot")

    def _vector_views(self):
        """Views into the model's output vector for the inputs (their auto-IVC sources, when in the units
        set_val would convert to) and the rates, checked against set_val / get_val once; None (set_val and
        get_val per call, a quarter slower) if any is not found or the check differs."""
        try:
            model = self.p.model
            views, meta = model._outputs._views, model._var_allprocs_abs2meta["output"]
            ins = []
            for name, _, units in self._STATE + (("w", None, "1/s"),):
                src = model.get_source(name)
                if meta[src]["units"] != units:
                    return None
                ins.append(_flat(views[src]))
            outs = []
            for name in self._RATES:
                hits = [k for k in views if k.rsplit(".", 1)[-1] == name]
                if len(hits) != 1:
                    return None
                outs.append(_flat(views[hits[0]]))
        except (AttributeError, KeyError, TypeError):
            return None
        y = np.array([7.0e6, 1.0e5, 2.0e5, 10.0, 7.5e3, 100.0, 1.0e4, 0.6, 0.7, 0.3])
        w = np.array([1e-3, -2e-3, 5e-4])
        ref = self._call_set_get(y, w)
        fast = self._call_views(y, w, (ins, outs))
        return (ins, outs) if np.array_equal(ref, fast) else None

    def __call__(self, y, w):
        if self._views is not None:
            return self._call_views(y, w, self._views)
        return self._call_set_get(y, w)

    def _call_views(self, y, w, views):
        ins, outs = views
        for (_, sl, _), view in zip(self._STATE, ins):
            view[:] = y[sl]
        ins[-1][:] = w
        self._run()
        return np.concatenate(outs)

    def _call_set_get(self, y, w):
        p = self.p
        p.set_val("r", y[0:3][None, :], units="m")
        p.set_val("v", y[3:6][None, :], units="m/s")
        p.set_val("m", y[6:7], units="kg")
        p.set_val("u", y[7:10][None, :])
        p.set_val("w", w[None, :], units="1/s")
        p.model.run_solve_nonlinear()
        return np.concatenate([p.get_val("r_dot")[0], p.get_val("v_dot")[0], p.get_val("m_dot"),
                               p.get_val("u_dot")[0]])


def _segment_polynomials(t, x):
    """Per segment (t0, t1, interpolant): the Lagrange polynomial through the segment's nodes, i.e. the
    control of the collocation itself (a spline across segments would not be: w is continuous at segment
    boundaries but its rate is not, and the spline's integral then differs from the collocation's
    quadrature; seed case, 10 segments: 2 km and 36 m/s at stage-1 burnout instead of 1.2 m and 0.03 m/s)."""
    from scipy.interpolate import BarycentricInterpolator
    out = []
    for a, b in segment_bounds(t):
        ts, xs = np.asarray(t[a:b], float), np.asarray(x[a:b], float)
        if b - a == 1 or ts[-1] - ts[0] <= 0.0:
            continue
        out.append((ts[0], ts[-1], BarycentricInterpolator(ts, xs, axis=0)))
    return out


#: whether a segment's integration starts with the previous segment's step (`simulate_solution`)
FIRST_STEP_FROM_PREVIOUS = True


#: SciPy integrator and relative tolerance of `simulate_solution` (DOP853 at 1e-9 until 24 Dec 2026, then at
#: 1e-7; RK45 at 1e-8, then at 1e-7). The right-hand side is smooth only to a few orders (the Kriging surfaces'
#: saturation, spline atmospheres, wind bands), each transcription segment is integrated on its own, and an
#: 8th-order step costs 12 evaluations: RK45 (6 per step) needs fewer and is at least as accurate. Against
#: DOP853 at 1e-12 (`bench/simulate.py`, 24 Dec 2026): the seed main job's answer (10 segments, Kriging aero and
#: wind) 811 right-hand sides at RK45 1e-7 (1045 at 1e-8), its terminal position error 109.93 m against the
#: reference's 110.05 m (threshold 656 m: the integration moves the measured error by a tenth of a percent);
#: Delta III 336 evaluations (390), 5.19 m against 5.22 m. The launch window's check (`SIM_CHECK_RTOL`) uses
#: the same tolerance.
SIMULATION_METHOD = "RK45"
SIMULATION_RTOL = 1e-7


def simulate_solution(mission, sol, *, aero_factory=None, wind=None, rtol=SIMULATION_RTOL, atol=None, comm=None):
    """Integrate the optimal controls explicitly (SciPy's `SIMULATION_METHOD`) from the launch state through
    every phase, applying the mass drops between phases; compare with the collocated trajectory.

    The control w is interpolated per transcription segment by the Lagrange polynomial through the
    segment's nodes (`_segment_polynomials`) and each segment is integrated on its own, so the only
    difference from the collocation is its discretisation error.

    Returns a dict: position_m, velocity_m_s, mass_kg (terminal errors), per-phase errors, integrated
    terminal elements, the number of right-hand-side evaluations and the verdict (`grid_verdict`). comm: of the
    one-node ODE problems (MPI.COMM_SELF under MPI; None: OpenMDAO's default, COMM_WORLD there).
    """
    from scipy.integrate import solve_ivp

    plans = plan_phases(mission)
    wind = wind_profile(mission) if wind is None else wind
    ts = sol.timeseries
    r0, v0, _ = launch_state(mission)
    y = np.concatenate([r0, v0, [mission.vehicle.gross_mass], np.asarray(ts["u"])[0]])
    per_phase = []
    nfev = 0
    if atol is None:
        atol = np.array([1e-3] * 3 + [1e-6] * 3 + [1e-6] + [1e-10] * 3)
    for k, plan in enumerate(plans):
        sel = np.asarray(ts["phase"]) == plan.name
        t_all = np.asarray(ts["time"])[sel]
        if k > 0:
            y = y.copy()
            y[6] -= sol.phases[k - 1].m_end - sol.phases[k].m_start   # the drop of the solution
        f = _ODEEval(mission, plan, aero_factory, wind, name=f"sim_{plan.pid}_{k}", comm=comm)
        step = None         # each segment starts with the step the previous one ended with (no new step search)
        for t0, t1, w_of_t in _segment_polynomials(t_all, np.asarray(ts["w"])[sel]):
            res = solve_ivp(lambda tt, yy, f=f, w_of_t=w_of_t: f(yy, np.asarray(w_of_t(tt))), (t0, t1), y,
                            method=SIMULATION_METHOD, rtol=rtol, atol=atol,
                            **({} if step is None or not FIRST_STEP_FROM_PREVIOUS else
                               {"first_step": min(step, t1 - t0)}))
            nfev += res.nfev
            y = res.y[:, -1]
            if res.t.size > 2:          # the last step may be cut short by the segment's end: the one before
                step = float(res.t[-2] - res.t[-3])
        ref = np.concatenate([np.asarray(ts[key])[sel][-1].ravel() for key in ("r", "v", "m", "u")])
        err = y - ref
        per_phase.append({"phase": plan.name, "position_m": float(np.sqrt(err[0:3] @ err[0:3])),
                          "velocity_m_s": float(np.sqrt(err[3:6] @ err[3:6])), "mass_kg": float(abs(err[6]))})
    last = per_phase[-1]
    out = {"position_m": last["position_m"], "velocity_m_s": last["velocity_m_s"], "mass_kg": last["mass_kg"],
           "terminal": terminal_summary(mission, y[0:3], y[3:6]), "phases": per_phase, "nfev": int(nfev),
           "method": f"scipy {SIMULATION_METHOD} per transcription segment (control: the segment's Lagrange "
                     "polynomial), chained through the phases from the launch state"}
    out.update(grid_verdict(mission, out))
    return out


#: Relative terminal error of the explicit simulation below which the grid is called adequate: the position
#: error over the target radius and the velocity error over the orbital speed (1e-4: 656 m and 0.78 m/s
#: for a 185 km circular orbit).
SIMULATION_REL_TOL = 1e-4


def grid_verdict(mission, sim, rel_tol=SIMULATION_REL_TOL):
    """{'adequate': bool, 'threshold_position_m', 'threshold_velocity_m_s', 'rel_tol'}: whether the explicit
    simulation's terminal errors are below rel_tol times the target radius and speed."""
    rad, speed = target_radius_speed(mission)
    tol_r, tol_v = rel_tol * rad, rel_tol * speed
    ok = bool(sim["position_m"] <= tol_r and sim["velocity_m_s"] <= tol_v)
    return {"adequate": ok, "threshold_position_m": tol_r, "threshold_velocity_m_s": tol_v, "rel_tol": rel_tol}

def attach_simulation(mission, sol, *, aero_factory=None, wind=None, say=None):
    """Simulate `sol`'s controls (`simulate_solution`) and fill ``sol.simulate_terminal_error`` (terminal
    errors, verdict ``adequate`` and its thresholds) and ``sol.extra['simulation']``; a failure is reported
    there (key ``error``), never raised."""
    try:
        (say or (lambda msg: None))("simulating the optimal controls")
        t_sim = _time.perf_counter()
        sim = simulate_solution(mission, sol, aero_factory=aero_factory, wind=wind)
        sim["seconds"] = _time.perf_counter() - t_sim
        sol.simulate_terminal_error = {k: sim[k] for k in ("position_m", "velocity_m_s", "mass_kg", "adequate",
                                                           "threshold_position_m", "threshold_velocity_m_s",
                                                           "rel_tol")}
        sol.extra["simulation"] = sim
    except Exception as err:  # pragma: no cover - a report, not a traceback
        sol.simulate_terminal_error = {"error": f"{type(err).__name__}: {err}"}
    return sol
