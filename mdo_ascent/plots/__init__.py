"""Figures of one solved trajectory: PNG files, drawn off-screen.

Figures are built on ``matplotlib.figure.Figure`` with an explicit Agg canvas, never through
``pyplot``: no window opens, no global backend is switched, and nothing leaks between calls.
Every time figure colours the curves by phase, marks and names the phase (stage) boundaries and draws a red
dashed line at the limit of every constrained quantity (summary.json ``constraints``). ``plot_all`` draws
the figures whose data the solution's timeseries holds: the ascent set (`FIGURES`: altitude, velocity, mass,
q and alpha, Mach-alpha, controls, loads, W, ground track with the dropped stages' impact points, altitude
vs downrange, flight-path angle and heading, steering angles) or, for a reentry run, `ENTRY_FIGURES` (ground
track, altitude-velocity, alpha and bank, heat flux, q and load factor against their limits, altitude), and
a fidelity-ladder run's figures (`plot_ladder`).

Modules: ``base`` (helpers and the two figure templates), ``ascent`` (the trajectory figures), ``ladder`` (the
multi-fidelity figures), ``tasks`` (the multi-fidelity figures as drawing tasks), ``render`` (drawing them in worker
processes: `start_figures`, `FigureJob`). Their names are this package's too, imported at first use: the package,
``render`` and ``tasks`` import no matplotlib.
"""
from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np

#: The names this package gives from its modules, imported at first use (`__getattr__`): importing the package,
#: `render` (the worker processes) or `tasks` (the ladder's drawing tasks) imports no matplotlib, so a process
#: can start figure workers and let them import the plotting modules (`cli.run`, the ladder's surfaces).
_FROM = {
    "ascent": ("plot_alpha_bank", "plot_altitude", "plot_altitude_downrange", "plot_altitude_velocity",
               "plot_controls", "plot_entry_loads", "plot_flight_angles", "plot_ground_track", "plot_loads",
               "plot_mach_alpha", "plot_mass", "plot_q_alpha", "plot_stability", "plot_steering", "plot_velocity"),
    "base": ("_by_phase", "_colour", "_constraint", "_figure", "_grid_figure", "_legend", "_limit_line",
             "_mark_boundaries", "_phase_xy_figure", "_save", "_series", "_time_figure", "airspeed", "phase_runs"),
    "ladder": ("plot_aero_surface", "plot_aero_surfaces", "plot_atmosphere_profiles", "plot_eif_history",
               "plot_eif_levels", "plot_mach_alpha_levels", "plot_trajectory_summary", "plot_wind_surfaces"),
    "tasks": ("ladder_tasks", "plot_ladder", "surface_tasks"),
    "render": ("FigureJob", "start_background", "start_tasks"),
}
_WHERE = {name: module for module, names in _FROM.items() for name in names}
_MODULES = ("ascent", "base", "ladder", "render", "tasks")


def __getattr__(name):
    """A name of `_FROM` (imported from its module, then kept here), a module of the package, or the figure tables
    `FIGURES` and `ENTRY_FIGURES` (built at first use from `ascent`)."""
    if name in _MODULES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in ("FIGURES", "ENTRY_FIGURES"):
        for key, table in _tables().items():     # (a table a caller has set already stays)
            globals().setdefault(key, table)
        return globals()[name]
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE) | set(_MODULES) | {"FIGURES", "ENTRY_FIGURES"})


def _table(name):
    """The figure table `name` as this module holds it now (a caller may have replaced it), built if not yet."""
    return globals()[name] if name in globals() else __getattr__(name)


def _tables():
    """{"ENTRY_FIGURES", "FIGURES"}: figure function -> (file name, timeseries keys it needs; a tuple inside means
    "any of")."""
    from . import ascent as A
    return {
        "ENTRY_FIGURES": (
            (A.plot_ground_track, "ground_track.png", ("lat", "lon")),
            (A.plot_altitude_velocity, "altitude_velocity.png", ("h",)),
            (A.plot_alpha_bank, "alpha_bank.png", ("alpha", "bank")),
            (A.plot_entry_loads, "heating_loads.png", ("q",)),
            (A.plot_altitude, "altitude.png", ("h",)),
        ),
        "FIGURES": (
            (A.plot_altitude, "altitude.png", ("h",)),
            (A.plot_velocity, "velocity.png", ("v",)),
            (A.plot_mass, "mass.png", ("m",)),
            (A.plot_q_alpha, "q_alpha.png", ("q", "alpha")),
            (A.plot_mach_alpha, "mach_alpha.png", ("mach", "alpha")),
            (A.plot_controls, "controls.png", (("u", "w"),)),
            (A.plot_loads, "loads.png", ("a_axial", "q")),
            (A.plot_stability, "stability.png", ("W",)),
            (A.plot_ground_track, "ground_track.png", ("lat_deg", "lon_deg")),
            (A.plot_altitude_downrange, "altitude_downrange.png", ("downrange_km", "h")),
            (A.plot_flight_angles, "flight_angles.png", ("fpa_inertial_deg", "heading_inertial_deg")),
            (A.plot_steering, "steering.png", ("thrust_pitch_deg", "thrust_yaw_deg")),
        ),
    }


#: The figures that show what the explicit simulation or the dropped-stage propagation adds (the impact
#: points): a job started before them (`start_figures(..., exclude=AFTER_SIMULATION)`) leaves these for
#: `FigureJob.collect`, which draws them once the records are in.
AFTER_SIMULATION = ("ground_track.png",)


def _has(ts, need):
    if isinstance(need, tuple):
        return any(_has(ts, k) for k in need)
    if need not in ts:
        return False
    a = np.asarray(ts[need])
    return a.dtype.kind not in "fc" or bool(np.any(np.isfinite(a)))     # an all-NaN W: no figure


def _is_entry(ts):
    return "bank" in ts


def figure_tasks(solution):
    """Every figure `plot_all` draws for `solution`, as tasks ``[(file names, draw(plots_dir) -> [paths])]`` in
    the order of the paths it returns (the trajectory set, then a ladder's figures)."""
    ts = solution.timeseries
    if "time" not in ts or "phase" not in ts or len(ts["time"]) == 0:
        return []
    figures = _table("ENTRY_FIGURES") if _is_entry(ts) else _table("FIGURES")
    out = [((fname,), lambda d, func=func, fname=fname: [func(solution, d / fname)])
           for func, fname, needs in figures if all(_has(ts, n) for n in needs)]
    ladder = getattr(solution, "figure_data", None)
    if ladder is not None:
        from .tasks import ladder_tasks
        out += ladder_tasks(ladder)
    return out


def start_figures(solution, *, directory=None, workers=None, tasks=None, exclude=(), adopt=()):
    """Start drawing the figures of `solution` (`figure_tasks`, or the given ``tasks``) in worker processes and
    return the `FigureJob` (`render.start_tasks`: ``exclude``, ``directory``, ``workers`` and ``adopt``, the jobs
    of `start_background` whose figures it collects, are its)."""
    from .render import start_tasks
    return start_tasks(figure_tasks(solution) if tasks is None else tasks, directory=directory, workers=workers,
                       exclude=exclude, adopt=adopt)


def plot_all(solution, plots_dir, *, job=None, workers=None):
    """Draw every figure whose data are in ``solution.timeseries`` into `plots_dir`; return the paths.

    The timeseries needs ``time`` and ``phase``; a figure whose other keys are missing is skipped.
    A solution of the fidelity ladder (``adaptive.run_ladder``) carries ``solution.figure_data`` (an
    ``adaptive.LadderResult``, not a dataclass field): its figures (`plot_ladder`) are drawn too.

    The figures are drawn in worker processes when the machine has several cores (`start_figures`;
    ``workers``: how many, 1 or 0 draws them here). job: a `FigureJob` started earlier on the same solution
    (`start_figures`), whose figures are collected; a figure it left out is drawn now. Closed either way.
    """
    tasks = figure_tasks(solution)
    plots_dir = Path(plots_dir)
    if job is None:
        job = start_figures(solution, directory=plots_dir, workers=workers, tasks=tasks)
    with job:
        return job.collect(plots_dir, tasks)
