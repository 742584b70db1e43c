"""mdo_ascent: multi-fidelity launch-vehicle trajectory optimization on OpenMDAO and Dymos.

The entry points an OpenMDAO user needs:

    from mdo_ascent import load_mission, build_problem, solve
    mission = load_mission("problems/seed_two_stage.toml")
    prob = build_problem(mission)        # a set-up om.Problem with the automatic initial guess
    sol = solve(mission)                 # mesh sequencing, simulation, a Solution object
    write_results(sol, "results/seed", mission=mission)   # summary.json, timeseries.csv, plots/, report

``build_problem(mission, setup=False)`` returns a problem whose ``setup()`` writes the automatic guess, so
an outer model can be added first; docs/user-guide.md has the payload-as-design-variable recipe.
"""

__version__ = "0.1.0"

from .mission import Mission, MissionError, load_mission, mission_from_dict  # noqa: E402
from .solution import Solution  # noqa: E402


def __getattr__(name):
    # the trajectory pulls in Dymos: import it on first use so `import mdo_ascent` stays light
    if name in ("build_problem", "solve", "set_initial_guess", "extract_solution", "final_mass_source",
                "sizing_inputs"):
        from . import trajectory
        return getattr(trajectory, name)
    if name == "AscentODE":
        from .odes import AscentODE
        return AscentODE
    raise AttributeError(f"module 'mdo_ascent' has no attribute {name!r}")


def write_results(result, out_dir, *, mission=None, problem=None):
    """Write the standard outputs (summary.json, timeseries.csv, plots/, n2.html, report.html) of a script's run
    into `out_dir` (replaced atomically; only an empty folder or an earlier result is replaced).

    result: a `Solution` (from `solve`, `extract_solution` or the ladder), or a problem built by
    `build_problem` that has been run (its solution is extracted; its mission and the n2 diagram come with
    it). mission: the `Mission` (default: the problem's). Returns the results directory as a Path."""
    from . import results
    if hasattr(result, "model") and hasattr(result, "driver"):          # an om.Problem
        from . import trajectory
        meta = getattr(result, "_mdo_ascent", None) or {}
        mission = mission or meta.get("mission")
        if mission is None:
            raise ValueError("write_results: a problem not built by build_problem needs mission=")
        problem = problem or result
        result = trajectory.extract_solution(result, mission)
    return results.write_results(result, out_dir, mission=mission, problem=problem)


__all__ = ["AscentODE", "Mission", "MissionError", "Solution", "build_problem", "extract_solution",
           "final_mass_source", "load_mission", "mission_from_dict", "set_initial_guess", "sizing_inputs", "solve",
           "write_results"]
