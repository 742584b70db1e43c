"""mdo_ascent: multi-fidelity launch-vehicle trajectory optimization on OpenMDAO and Dymos.

The entry points an OpenMDAO user needs:

    from mdo_ascent import load_mission, build_problem, solve
    mission = load_mission("problems/seed_two_stage.toml")
    prob = build_problem(mission)        # a set-up om.Problem with the automatic initial guess
    sol = solve(mission)                 # mesh sequencing, simulation, a Solution object
"""

__version__ = "0.1.0"

from .mission import Mission, MissionError, load_mission, mission_from_dict  # noqa: E402
from .solution import Solution  # noqa: E402


def __getattr__(name):
    # the trajectory pulls in Dymos: import it on first use so `import mdo_ascent` stays light
    if name in ("build_problem", "solve", "set_initial_guess", "extract_solution"):
        from . import trajectory
        return getattr(trajectory, name)
    if name == "AscentODE":
        from .odes import AscentODE
        return AscentODE
    raise AttributeError(f"module 'mdo_ascent' has no attribute {name!r}")


__all__ = ["AscentODE", "Mission", "MissionError", "Solution", "build_problem", "extract_solution",
           "load_mission", "mission_from_dict", "set_initial_guess", "solve"]
