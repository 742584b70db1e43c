"""Running a problem (`run_problem`) and the solve: the mesh sequence (``mission.grid.num_segments`` then each
of ``mission.grid.refine``, each warm started from the last), the explicit simulation of the optimal controls
and the dropped stages."""
from __future__ import annotations

import time as _time

from .dropped import attach_simulation_and_dropped_stages
from .extract import extract_solution, ideal_delta_v
from .guess import set_initial_guess
from .problem import build_problem

def run_problem(prob):
    """run_driver, returning (converged, iterations, message, seconds); never raises on a failed solve."""
    t0 = _time.perf_counter()
    try:
        failed = prob.run_driver()
        drv = prob.driver
        failed = bool(getattr(drv, "fail", failed if isinstance(failed, bool) else not drv.result.success))
        msg = getattr(drv, "ipopt_message", "") or str(getattr(drv.result, "exit_status", ""))
        iters = int(getattr(drv, "ipopt_iterations", 0) or getattr(drv.result, "iter_count", 0) or 0)
    except Exception as err:  # a model evaluation failure must end in a report, not a traceback
        failed, msg, iters = True, f"{type(err).__name__}: {err}", 0
        try:
            prob.run_model()
        except Exception:
            pass
    return (not failed), iters, msg, _time.perf_counter() - t0


def objective_value(prob, scaled):
    """{'objective_value', 'objective_units', 'objective_name'}: a driver-scaled objective value (as IPOPT
    reports it) in the mission's units: the final mass in kg (scaled = m_f / ref, `scales`)."""
    meta = getattr(prob, "_mdo_ascent", None)
    if meta is None or scaled is None or not meta.get("objective_ref"):
        return {}
    return {"objective_value": float(scaled) * meta["objective_ref"], "objective_units": "kg",
            "objective_name": "final mass"}


def solve(mission, *, progress=None, guess=None, aero_factory=None, simulate=True, grids=None, name=None,
          wind=None, keep_problem=False, iteration_progress=None, before_simulation=None):
    """Solve `mission`: build, guess, optimise on each grid of the mesh sequence, simulate, extract.

    grids: list of segments per phase (default ``[mission.grid.num_segments] + mission.grid.refine``); each
    grid after the first is warm started from the solution on the previous one. guess: optional warm start
    (a `Solution` or its timeseries) for the first grid. progress: optional callable(str). wind: a
    `WindProfile` in place of the mission's table (physics.wind on). iteration_progress: optional
    callable(dict) the IPOPT driver calls every 10 iterations (keys iteration, objective, infeasibility,
    dual_infeasibility, mu, stage, and the objective in kg: objective_value, objective_units, objective_name,
    `objective_value`). before_simulation: optional callable(Solution) called with the converged answer just
    before its explicit simulation (`mdo-ascent run` starts drawing the figures there). keep_problem: park the last grid's (cleaned-up) om.Problem in
    ``solution.extra["problem"]`` (the CLI draws n2.html from it instead of building one more).

    ``simulate_terminal_error`` holds the explicit simulation's terminal errors and the plain verdict
    ``adequate`` (position and velocity errors below ``rel_tol`` times the target radius and speed, the
    thresholds given): whether the grid resolves the trajectory.
    """
    say = progress or (lambda msg: None)
    grids = list(grids) if grids is not None else [mission.grid.num_segments] + list(mission.grid.refine)
    t_start = _time.perf_counter()
    dv_ideal, dv_needed = ideal_delta_v(mission)
    if dv_ideal < dv_needed:
        # not even an ideal burn of all the propellant reaches the orbital speed: no NLP to solve
        say(f"ideal delta-v {dv_ideal:.0f} m/s < {dv_needed:.0f} m/s needed: insufficient performance")
        prob = build_problem(mission, num_segments=grids[0], setup=True,
                             name=f"{name}_{grids[0]}" if name else None, aero_factory=aero_factory, wind=wind)
        prob.run_model()
        msg = (f"insufficient performance: ideal delta-v {dv_ideal:.1f} m/s is below the {dv_needed:.1f} m/s "
               f"needed (orbital speed minus the launch site's rotation); not optimised")
        sol = extract_solution(prob, mission, converged=False, nlp_iterations=0,
                               wall_time=_time.perf_counter() - t_start, message=msg)
        sol.infeasibility["where"] = "initial guess (no optimisation)"
        prob.cleanup()
        return sol
    history = []
    sol = None
    prev = guess
    total_iter = 0
    for j, nseg in enumerate(grids):
        pname = f"{name}_{nseg}" if name else None
        t_build = _time.perf_counter()
        prob = build_problem(mission, num_segments=nseg, setup=True, name=pname, aero_factory=aero_factory,
                             wind=wind)
        if prev is not None:
            set_initial_guess(prob, mission, prev)
        t_build = _time.perf_counter() - t_build
        say(f"grid {j + 1}/{len(grids)}: {nseg} segments per phase, {'warm' if prev is not None else 'automatic'}"
            f" guess")
        if iteration_progress is not None and "progress" in getattr(prob.driver, "options", {}):
            prob.driver.options["progress"] = lambda info, nseg=nseg, prob=prob: iteration_progress(
                {**info, **objective_value(prob, info.get("objective")), "stage": f"{nseg} seg"})
        ok, iters, msg, secs = run_problem(prob)
        total_iter += iters
        sol = extract_solution(prob, mission, converged=ok, nlp_iterations=iters, wall_time=secs, message=msg)
        timings = dict(getattr(prob.driver, "timings", None) or {})
        history.append({"num_segments": nseg, "iterations": iters, "seconds": secs, "converged": ok,
                        "final_mass": sol.final_mass, "message": msg, "build_seconds": t_build,
                        # driver: 'coloring' (sparsity + coloring), 'solve' (IPOPT incl. model and totals),
                        # 'model', 'totals'
                        "driver_timings": {k: float(v) for k, v in timings.items()}})
        say(f"grid {nseg}: {'converged' if ok else 'NOT converged'} in {iters} iterations, {secs:.1f} s, "
            f"final mass {sol.final_mass:.3f} kg ({msg})")
        prob.cleanup()
        if keep_problem and (j == len(grids) - 1 or not ok):
            sol.extra["problem"] = prob         # for n2.html; results.py does not serialise it
        if not ok:
            break
        prev = sol
    sol.nlp_iterations = total_iter
    sol.extra["grid_history"] = history
    sol.extra["problem_name"] = prob._name if hasattr(prob, "_name") else None
    if simulate and sol.converged:
        if before_simulation is not None:
            before_simulation(sol)
        attach_simulation_and_dropped_stages(mission, sol, aero_factory=aero_factory, wind=wind, say=say)
    sol.wall_time = _time.perf_counter() - t_start
    return sol
