"""The solve on an adaptive level's own grid after its coarse EIF loop (`LevelPlan.coarse_loop`): the level's
answer, warm from the loop's last optimum with the final surfaces.

Its problem is built while the loop runs (`start`): a forked child builds and sets up the level's problem on
its own grid (`forked.start_waiting`; 0.5-0.8 s of OpenMDAO and Dymos set-up, off the critical path on the
second core, which the loop leaves idle) and waits; after the loop, `solve` sends it the final surfaces and the
loop's last optimum, and the child writes the guess, solves and sends the `Solution` back. Where no child can be
forked, or it fails, the same calls are made here after the loop: the same numbers either way (the problem is
built, set up, then given the guess in both). A caller that keeps the problem (`run_ladder` ``keep_problem``:
the command's n2.html) gets the same problem built here while the child solves, holding the answer.
"""
from __future__ import annotations

import time as _time

from .. import forked, trajectory as T
from .eif_path import _truth_of, path_eif_along, surrogate_quality
from .levels import build_level_problem
from .sampling import EIFIteration, _optimum_text
from .sources import kriging_aero_factory

#: IPOPT options of the solve after a coarse EIF loop unless the mission sets them: L-BFGS's low-rank update by
#: an extended augmented system instead of Sherman-Morrison, for a solve of ~100 iterations from a point that is
#: not near its optimum (docs/drivers.md).
FINAL_IPOPT = {"limited_memory_aug_solver": "extended"}


def start(mission, level, surrogate, wind, plan, options, name):
    """As the coarse loop begins: the final problem built beside it (a `forked.Waiting` for `solve`)."""
    return forked.start_waiting(_build, _solve, mission, level, surrogate, wind, plan, options, name)


def _build(mission, level, surrogate, wind, plan, options, name):
    """The level's problem on its own grid, set up (the automatic guess in it until `_solve` writes the warm one),
    with `FINAL_IPOPT` and ``options``: (problem, its surrogate, mission)."""
    prob = build_level_problem(mission, num_segments=plan.final_grid, aero_factory=kriging_aero_factory(surrogate),
                               wind=wind if level.wind else None, name=name)
    settings = getattr(prob.driver, "opt_settings", None)
    if settings is not None:
        settings.update({k: v for k, v in FINAL_IPOPT.items() if k not in mission.optimizer.options})
        settings.update(options or {})
    prob.final_setup()
    return prob, surrogate, mission


def _solve(built, message):
    """Solve the built problem with ``message`` = (the final surfaces' state, the loop's last optimum): (Solution,
    converged, iterations, IPOPT's message, seconds)."""
    prob, surrogate, mission = built
    state, guess = message
    if state is not None:                   # in the child: the surfaces of the loop's end
        surrogate.__dict__.update(state)
    T.set_initial_guess(prob, mission, guess)
    ok, it, msg, secs = T.run_problem(prob)
    sol = T.extract_solution(prob, mission, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
    prob.cleanup()
    return sol, ok, it, msg, secs


def _holding(prob, mission, sol):
    """``prob`` (built and set up as the child's) holding the answer ``sol``: its values written as a guess (on
    the same grid: the node values themselves), the model run once, cleaned up."""
    T.set_initial_guess(prob, mission, sol)
    prob.run_model()
    prob.cleanup()
    return prob


def solve(mission, level, surrogate, source, wind, guess, plan, options, name, say, iteration, built=None,
          keep=False, meanwhile=None):
    """The final solve, warm from the loop's last optimum ``guess`` with the final surfaces, in the child of
    ``built`` (`start`) or here: (Solution, EIFIteration of that optimum: no sample added, ``stop`` says what, the
    cleaned-up problem that holds the answer: the solved one when solved here; with ``keep``, when the child
    solved, the same problem built here meanwhile and given the answer (`_holding`); else None). ``meanwhile``: a
    call made here once the child has its message (so while it solves), or before the solve made here."""
    t0 = _time.perf_counter()
    say(f"final solve on {plan.final_grid} segments (the EIF loop ran on {plan.grid}), "
        f"{surrogate.n_samples} samples")
    if built is not None and built.forked:
        # the child's surrogate is the loop's starting one: it gets this one's state (and if the child fails,
        # `Waiting.result` makes both calls here, where that state is the surrogate's own)
        built.send((dict(surrogate.__dict__), guess))
        if meanwhile is not None:
            meanwhile()
        # meanwhile the same problem here, for whoever keeps it (n2.html): given the answer once it comes
        copy = _build(mission, level, surrogate, wind, plan, options, name)[0] if keep else None
        sol, ok, it, msg, secs = built.result()
        prob = _holding(copy, mission, sol) if copy is not None else None
    else:
        if meanwhile is not None:
            meanwhile()
        here = _build(mission, level, surrogate, wind, plan, options, name)
        sol, ok, it, msg, secs = _solve(here, (None, guess))
        prob = here[0]
    say(f"final solve: {'converged' if ok else 'NOT converged'} in {it} iterations, {secs:.1f} s, "
        f"{_optimum_text(sol)} ({_time.perf_counter() - t0:.1f} s after the loop"
        f"{', its problem built beside it' if built is not None and built.from_child else ', with the build'})")
    path = path_eif_along(sol, surrogate)
    rec = EIFIteration(iteration, surrogate.n_samples, float(sol.final_mass), bool(sol.converged), int(it),
                       float(secs), path.max_eif(), [], 0, surrogate_quality(surrogate, path, _truth_of(source)),
                       stop=f"final solve on the level's grid ({plan.final_grid} segments per phase)",
                       num_segments=plan.final_grid, path=path, solution=sol)
    return sol, rec, prob
