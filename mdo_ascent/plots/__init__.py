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
multi-fidelity figures), ``render`` (drawing them in worker processes: `start_figures`, `FigureJob`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .ascent import (plot_alpha_bank, plot_altitude, plot_altitude_downrange, plot_altitude_velocity,
                     plot_controls, plot_entry_loads, plot_flight_angles, plot_ground_track, plot_loads,
                     plot_mach_alpha, plot_mass, plot_q_alpha, plot_stability, plot_steering, plot_velocity)
from .base import (_by_phase, _colour, _constraint, _figure, _grid_figure, _legend, _limit_line,  # noqa: F401
                   _mark_boundaries, _phase_xy_figure, _save, _series, _time_figure, airspeed, phase_runs)
from .ladder import (ladder_tasks, plot_aero_surface, plot_aero_surfaces, plot_atmosphere_profiles,  # noqa: F401
                     plot_eif_history, plot_eif_levels, plot_ladder, plot_mach_alpha_levels,
                     plot_trajectory_summary, plot_wind_surfaces, surface_tasks)
from .render import FigureJob, start_background, start_tasks  # noqa: F401

# figure function -> (file name, timeseries keys it needs; a tuple inside means "any of")
ENTRY_FIGURES = (
    (plot_ground_track, "ground_track.png", ("lat", "lon")),
    (plot_altitude_velocity, "altitude_velocity.png", ("h",)),
    (plot_alpha_bank, "alpha_bank.png", ("alpha", "bank")),
    (plot_entry_loads, "heating_loads.png", ("q",)),
    (plot_altitude, "altitude.png", ("h",)),
)

FIGURES = (
    (plot_altitude, "altitude.png", ("h",)),
    (plot_velocity, "velocity.png", ("v",)),
    (plot_mass, "mass.png", ("m",)),
    (plot_q_alpha, "q_alpha.png", ("q", "alpha")),
    (plot_mach_alpha, "mach_alpha.png", ("mach", "alpha")),
    (plot_controls, "controls.png", (("u", "w"),)),
    (plot_loads, "loads.png", ("a_axial", "q")),
    (plot_stability, "stability.png", ("W",)),
    (plot_ground_track, "ground_track.png", ("lat_deg", "lon_deg")),
    (plot_altitude_downrange, "altitude_downrange.png", ("downrange_km", "h")),
    (plot_flight_angles, "flight_angles.png", ("fpa_inertial_deg", "heading_inertial_deg")),
    (plot_steering, "steering.png", ("thrust_pitch_deg", "thrust_yaw_deg")),
)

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
    figures = ENTRY_FIGURES if _is_entry(ts) else FIGURES
    out = [((fname,), lambda d, func=func, fname=fname: [func(solution, d / fname)])
           for func, fname, needs in figures if all(_has(ts, n) for n in needs)]
    ladder = getattr(solution, "figure_data", None)
    if ladder is not None:
        out += ladder_tasks(ladder)
    return out


def start_figures(solution, *, directory=None, workers=None, tasks=None, exclude=(), adopt=()):
    """Start drawing the figures of `solution` (`figure_tasks`, or the given ``tasks``) in worker processes and
    return the `FigureJob` (`render.start_tasks`: ``exclude``, ``directory``, ``workers`` and ``adopt``, the jobs
    of `start_background` whose figures it collects, are its)."""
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
