"""The fidelity ladder's figures as drawing tasks ``[(file names, draw(plots_dir) -> [paths])]`` (`render`'s jobs
draw them): their names here, their drawing in `ladder` (matplotlib), imported by a task when it draws. So a
process can start the figures whose data are final while the ladder runs (`surface_tasks`,
`render.start_background`: the forked worker imports the plotting modules, this process need not) and a task
list costs nothing to build."""
from __future__ import annotations

from pathlib import Path


def _ladder():
    from . import ladder
    return ladder


def _surface_task(surrogate, suffix, truth=None, initial=None):
    """The task drawing C_D and C_L of `surrogate` into aero_CD{suffix}.png and aero_CL{suffix}.png."""
    names = {c: f"aero_{c}{suffix}.png" for c in ("CD", "CL")}
    return (tuple(names.values()), lambda d: _ladder().plot_aero_surfaces(
        surrogate, {c: d / n for c, n in names.items()}, truth=truth, initial=initial))


def _wind_task(wind):
    return (("wind.png",), lambda d: [_ladder().plot_wind_surfaces(wind, d / "wind.png")])


def _atmosphere_task(mission):
    return (("atmosphere.png",), lambda d: _ladder()._atmosphere(mission, d / "atmosphere.png"))


def surface_tasks(stage, surrogate, initial, wind, truth, mission=None):
    """The ladder figures whose data are final at ``stage`` of `adaptive.run_ladder` (its ``on_surfaces``
    hook): ``"fitted"``: the initial aero surfaces, the wind surfaces and the atmosphere (``mission``);
    ``"final"``: the final aero surfaces. The same tasks, by name and drawing, as `ladder_tasks` makes of the
    answer (a figure the answer does not show, such as the initial surfaces of a run that added no sample,
    is simply not collected)."""
    if stage == "fitted":
        out = [_surface_task(initial, "_initial", truth)] if initial is not None else []
        if wind is not None:
            out.append(_wind_task(wind))
        if mission is not None:
            out.append(_atmosphere_task(mission))
        return out
    if stage == "final":
        return [_surface_task(surrogate, "", truth, initial)] if surrogate is not None else []
    raise ValueError(f"surface_tasks: unknown stage {stage!r}")


def ladder_tasks(ladder):
    """The ladder's figures as drawing tasks ``[(file names, draw(plots_dir) -> [paths])]``, in `plot_ladder`'s
    order; a task may write several files (C_D and C_L from one prediction, a figure and its zoom)."""
    out = []
    s = ladder.surrogate
    if s is not None:
        truth, initial = getattr(ladder, "truth", None), ladder.initial_surrogate
        out.append(_surface_task(s, "", truth, initial))
        if initial is not None and initial.n_samples != s.n_samples:
            out.append(_surface_task(initial, "_initial", truth))
    if ladder.wind is not None:
        out.append(_wind_task(ladder.wind))
    mission = getattr(ladder, "mission", None)
    if mission is not None:
        out.append(_atmosphere_task(mission))
    out.append((("mach_alpha_levels.png", "mach_alpha_levels_zoom.png"), lambda d: _ladder().plot_mach_alpha_levels(
        ladder, d / "mach_alpha_levels.png", zoom=(d / "mach_alpha_levels_zoom.png", 4.0))))
    if any(lv.initial_eif is not None for lv in ladder.levels):
        out.append((("eif_levels.png",), lambda d: [_ladder().plot_eif_levels(ladder, d / "eif_levels.png")]))
    if ladder.eif_history:
        out.append((("eif_history.png",), lambda d: [_ladder().plot_eif_history(ladder, d / "eif_history.png")]))
    out.append((("trajectory.png",), lambda d: [_ladder().plot_trajectory_summary(ladder.solution,
                                                                                    d / "trajectory.png")]))
    return out


def plot_ladder(ladder, plots_dir):
    """The multi-fidelity figures of an ``adaptive.LadderResult`` into `plots_dir`; returns the paths."""
    plots_dir = Path(plots_dir)
    return [p for _, draw in ladder_tasks(ladder) for p in draw(plots_dir)]
