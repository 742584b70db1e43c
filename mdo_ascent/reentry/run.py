"""Running a reentry problem (`run_problem`) and the solve on the mesh sequence (`solve`)."""
from __future__ import annotations

import time as _time

from .extract import _unreachable_solution, extract_solution
from .geometry import unreachable_terminal
from .guess import set_initial_guess
from .problem import build_problem

def run_problem(prob):
    """run_driver, returning (converged, iterations, message, seconds); never raises on a failed solve."""
    t0 = _time.perf_counter()
    try:
        prob.run_driver()
        drv = prob.driver
        failed = bool(getattr(drv, "fail", False)) if hasattr(drv, "fail") else not drv.result.success
        msg = getattr(drv, "ipopt_message", "") or str(getattr(getattr(drv, "result", None), "exit_status", ""))
        iters = int(getattr(drv, "ipopt_iterations", 0) or getattr(getattr(drv, "result", None), "iter_count", 0) or 0)
    except Exception as err:  # a model evaluation failure ends in a report, not a traceback
        failed, msg, iters = True, f"{type(err).__name__}: {err}", 0
    return (not failed), iters, msg, _time.perf_counter() - t0


def solve(mission, *, progress=None, guess=None, grids=None, name=None, keep_problem=False, aero_factory=None):
    """Solve a reentry mission on the mesh sequence ``[grid.num_segments] + grid.refine`` (or `grids`),
    each grid warm started from the previous one; returns a `Solution` (figures of merit in ``extra``).
    ``aero_factory``: see `build_problem`."""
    say = progress or (lambda msg: None)
    reason = unreachable_terminal(mission)
    if reason is not None:
        say(f"terminal condition unreachable: {reason}")
        return _unreachable_solution(mission, reason)
    grids = list(grids) if grids is not None else [mission.grid.num_segments] + list(mission.grid.refine)
    t_start = _time.perf_counter()
    history, sol, prev, total = [], None, guess, 0
    for j, nseg in enumerate(grids):
        prob = build_problem(mission, num_segments=nseg, name=f"{name}_{nseg}" if name else None,
                             aero_factory=aero_factory)
        if prev is not None:
            set_initial_guess(prob, mission, prev)
        say(f"grid {j + 1}/{len(grids)}: {nseg} segments, {'warm' if prev is not None else 'automatic'} guess")
        ok, iters, msg, secs = run_problem(prob)
        total += iters
        sol = extract_solution(prob, mission, converged=ok, nlp_iterations=iters, wall_time=secs, message=msg)
        history.append({"num_segments": nseg, "iterations": iters, "seconds": secs, "converged": ok,
                        "final_time_s": sol.final_time, "crossrange_deg": sol.extra["crossrange_deg"],
                        "message": msg})
        say(f"grid {nseg}: {'converged' if ok else 'NOT converged'} in {iters} iterations, {secs:.1f} s, "
            f"t_f {sol.final_time:.2f} s, crossrange {sol.extra['crossrange_deg']:.4f} deg ({msg})")
        prob.cleanup()
        if keep_problem and (j == len(grids) - 1 or not ok):
            sol.extra["problem"] = prob         # for n2.html (the last grid solved); results.py does not write it
        if not ok:
            break
        prev = sol
    sol.nlp_iterations = total
    sol.extra["grid_history"] = history
    sol.wall_time = _time.perf_counter() - t_start
    return sol
