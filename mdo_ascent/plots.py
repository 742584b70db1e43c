"""Figures of one solved trajectory: PNG files, drawn off-screen.

Figures are built on ``matplotlib.figure.Figure`` with an explicit Agg canvas, never through
``pyplot``: no window opens, no global backend is switched, and nothing leaks between calls.
Every figure shows time (or Mach) on x, colours the curves by phase and marks the phase (stage)
boundaries. ``plot_all`` draws the figures whose data the solution's timeseries holds.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .cs_math import norm

_PHASE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                  "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
_STYLES = ("-", "--", ":", "-.")
_DPI = 120


# --- timeseries access ------------------------------------------------------------------------

def phase_runs(phase):
    """Contiguous runs of equal phase names: ``[(name, start, stop), ...]`` with ``phase[start:stop]``."""
    names = np.asarray(phase).astype(str)
    if names.size == 0:
        return []
    cuts = np.flatnonzero(names[1:] != names[:-1]) + 1
    starts = np.concatenate(([0], cuts))
    stops = np.concatenate((cuts, [names.size]))
    return [(names[a], int(a), int(b)) for a, b in zip(starts, stops)]


def airspeed(ts):
    """Airspeed (m/s) from the timeseries: ``airspeed`` if present, else the norm of ``v_rel``."""
    if "airspeed" in ts:
        return np.asarray(ts["airspeed"], dtype=float)
    return norm(np.asarray(ts["v_rel"], dtype=float))


def _series(ts, key, scale=1.0):
    return np.asarray(ts[key], dtype=float) * scale


# --- small drawing helpers (shared by every figure) --------------------------------------------

def _figure(nrows=1, height=4.0):
    fig = Figure(figsize=(8.0, height * nrows), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _colour(k):
    return _PHASE_COLOURS[k % len(_PHASE_COLOURS)]


def _by_phase(ax, runs, x, y, style="-", marker=None):
    """Draw y(x) one phase at a time, each phase in its own colour."""
    for k, (_, a, b) in enumerate(runs):
        ax.plot(x[a:b], y[a:b], linestyle=style, marker=marker, markersize=3, color=_colour(k))


def _mark_boundaries(ax, runs, t):
    """Dotted vertical line at the start of every phase after the first."""
    for _, a, _ in runs[1:]:
        ax.axvline(t[a], color="0.4", linestyle=":", linewidth=1.0)


def _legend(ax, runs, quantities=()):
    """Legend: one colour per phase, plus one line style per plotted quantity (if several)."""
    handles = [Line2D([], [], color=_colour(k), linewidth=2.5, label=name)
               for k, (name, _, _) in enumerate(runs)]
    if len(quantities) > 1:
        handles += [Line2D([], [], color="black", linestyle=_STYLES[j % len(_STYLES)], label=q)
                    for j, q in enumerate(quantities)]
    ax.legend(handles=handles, loc="best", fontsize="small")


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def _time_figure(solution, path, title, panels):
    """A figure with one panel per entry of `panels` = [(ylabel, [(quantity, y), ...]), ...] vs time."""
    ts = solution.timeseries
    t = _series(ts, "time")
    runs = phase_runs(ts["phase"])
    fig, axes = _figure(len(panels))
    for ax, (ylabel, curves) in zip(axes, panels):
        for j, (_, y) in enumerate(curves):
            _by_phase(ax, runs, t, y, style=_STYLES[j % len(_STYLES)])
        _mark_boundaries(ax, runs, t)
        _legend(ax, runs, [q for q, _ in curves])
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{solution.mission}: {title}")
    return _save(fig, path)


# --- one function per figure -------------------------------------------------------------------

def plot_altitude(solution, path):
    """Altitude above the reference sphere vs time."""
    h = _series(solution.timeseries, "h", 1e-3)
    return _time_figure(solution, path, "altitude", [("altitude [km]", [("altitude", h)])])


def plot_velocity(solution, path):
    """Inertial speed |v| and airspeed |v_rel| vs time."""
    ts = solution.timeseries
    curves = [("inertial speed", norm(_series(ts, "v")))]
    if "airspeed" in ts or "v_rel" in ts:
        curves.append(("airspeed", airspeed(ts)))
    return _time_figure(solution, path, "velocity", [("speed [m/s]", curves)])


def plot_mass(solution, path):
    """Vehicle mass vs time (drops at the stage boundaries show the jettisoned dry masses)."""
    m = _series(solution.timeseries, "m", 1e-3)
    return _time_figure(solution, path, "mass", [("mass [t]", [("mass", m)])])


def plot_controls(solution, path):
    """Thrust-direction components u (ECI) and control components w = du/dt vs time."""
    ts = solution.timeseries
    panels = [(f"{key} ({label}) [{unit}]", [(f"{key}_{c}", _series(ts, key)[:, j]) for j, c in enumerate("xyz")])
              for key, label, unit in (("u", "thrust direction", "-"), ("w", "control du/dt", "1/s"))
              if key in ts]
    return _time_figure(solution, path, "thrust direction and control", panels)


def plot_q_alpha(solution, path):
    """Dynamic pressure (left axis) and angle of attack (right axis) vs time."""
    ts = solution.timeseries
    t = _series(ts, "time")
    runs = phase_runs(ts["phase"])
    fig, (ax,) = _figure()
    _by_phase(ax, runs, t, _series(ts, "q", 1e-3), style=_STYLES[0])
    ax.set_ylabel("dynamic pressure q [kPa]")
    ax2 = ax.twinx()
    _by_phase(ax2, runs, t, np.degrees(_series(ts, "alpha")), style=_STYLES[1])
    ax2.set_ylabel("angle of attack alpha [deg]")
    _mark_boundaries(ax, runs, t)
    _legend(ax, runs, ["q (left)", "alpha (right)"])
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{solution.mission}: dynamic pressure and angle of attack")
    return _save(fig, path)


def plot_mach_alpha(solution, path):
    """The flown path in the (Mach, alpha) plane; circles mark each phase's first node."""
    ts = solution.timeseries
    runs = phase_runs(ts["phase"])
    mach = _series(ts, "mach")
    alpha = np.degrees(_series(ts, "alpha"))
    fig, (ax,) = _figure()
    _by_phase(ax, runs, mach, alpha, marker=".")
    for k, (_, a, _) in enumerate(runs):
        ax.plot(mach[a], alpha[a], "o", color=_colour(k), markersize=8, markeredgecolor="black")
    _legend(ax, runs)
    ax.set_xlabel("Mach number [-]")
    ax.set_ylabel("angle of attack alpha [deg]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{solution.mission}: Mach-alpha path")
    return _save(fig, path)


# figure function -> (file name, timeseries keys it needs; a tuple inside means "any of")
FIGURES = (
    (plot_altitude, "altitude.png", ("h",)),
    (plot_velocity, "velocity.png", ("v",)),
    (plot_mass, "mass.png", ("m",)),
    (plot_q_alpha, "q_alpha.png", ("q", "alpha")),
    (plot_mach_alpha, "mach_alpha.png", ("mach", "alpha")),
    (plot_controls, "controls.png", (("u", "w"),)),
)


def _has(ts, need):
    return any(k in ts for k in need) if isinstance(need, tuple) else need in ts


def plot_all(solution, plots_dir):
    """Draw every figure whose data are in ``solution.timeseries`` into `plots_dir`; return the paths.

    The timeseries needs ``time`` and ``phase``; a figure whose other keys are missing is skipped.
    """
    ts = solution.timeseries
    if "time" not in ts or "phase" not in ts or len(ts["time"]) == 0:
        return []
    plots_dir = Path(plots_dir)
    return [func(solution, plots_dir / fname) for func, fname, needs in FIGURES
            if all(_has(ts, n) for n in needs)]
