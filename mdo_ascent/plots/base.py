"""The drawing helpers every figure shares: timeseries access, the off-screen figure, phase colours, phase
boundaries, limit lines, legends, and the two figure templates (`_time_figure`: panels against time;
`_phase_xy_figure`: one phase-coloured curve y(x))."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..flight import airspeed  # noqa: F401 - plots.airspeed, as before

_PHASE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                  "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
_STYLES = ("-", "--", ":", "-.")
_DPI = 120
_WIDTH = 8.0
#: zlib level of the PNG files: 3 encodes in two thirds of the time of PIL's default 6, files ~15 % larger.
_PNG_COMPRESSION = 3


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


def _series(ts, key, scale=1.0):
    return np.asarray(ts[key], dtype=float) * scale


def _deg(ts, key):
    return np.degrees(_series(ts, key))


def _latlon(ts):
    if "lat_deg" in ts:
        return _series(ts, "lat_deg"), _series(ts, "lon_deg")
    return _deg(ts, "lat"), _deg(ts, "lon")         # reentry: rad


# --- the figure -----------------------------------------------------------------------------------

#: Margins of the figures in inches: room for the tick labels and axis labels (left, bottom), the titles (top;
#: ``suptitle``: a figure title above them), a twin axis' or a colour bar's labels (``right_labels``), between
#: stacked panels sharing x (``gap``), between rows that each carry x labels (``row_gap``) and between columns
#: (``column_gap``). Fixed margins instead of matplotlib's constrained layout, which measures every text of the
#: figure in an extra draw (about half of a figure's cost).
_MARGIN_IN = {"left": 0.95, "right": 0.25, "right_labels": 0.95, "top": 0.42, "suptitle": 0.3, "bottom": 0.55,
              "gap": 0.2, "row_gap": 0.75, "column_gap": 0.95}


def _margins(width, height, nrows, ncols, *, right_labels=False, suptitle=False, row_labels=False):
    """The subplot parameters (``gridspec_kw``) of `_MARGIN_IN` for a figure of that size and grid."""
    m = _MARGIN_IN
    right = m["right_labels"] if right_labels else m["right"]
    top = m["top"] + (m["suptitle"] if suptitle else 0.0)
    gap = m["row_gap"] if row_labels else m["gap"]
    panel_h = (height - top - m["bottom"] - gap * (nrows - 1)) / nrows
    panel_w = (width - m["left"] - right - m["column_gap"] * (ncols - 1)) / ncols
    return {"left": m["left"] / width, "right": 1.0 - right / width, "bottom": m["bottom"] / height,
            "top": 1.0 - top / height, "hspace": gap / panel_h, "wspace": m["column_gap"] / panel_w}


def _new_figure(width, height):
    fig = Figure(figsize=(width, height), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def _figure(nrows=1, height=4.0, *, twin=False):
    """An off-screen figure of `nrows` stacked panels sharing x, with fixed margins (``twin``: room for a
    right-hand axis; a legend outside the axes: `_outside_legends`)."""
    h = height * nrows
    fig = _new_figure(_WIDTH, h)
    grid = _margins(_WIDTH, h, nrows, 1, right_labels=twin)
    return fig, list(fig.subplots(nrows, 1, sharex=True, squeeze=False, gridspec_kw=grid)[:, 0])


#: A colour bar at the right edge of a figure (`_outside_legends`): its width and the room for its tick labels
#: and label, inches.
_COLORBAR_IN = {"width": 0.18, "labels": 0.85, "gap": 0.2}


def _outside_legends(fig, axes, legends, colorbar=None, label=None):
    """Make room at the right of a fixed-margin figure (`_figure`) for `legends` placed just outside its
    `axes` (``bbox_to_anchor=(1.01, 1.0)``) and, when given, a colour bar of the ScalarMappable `colorbar`
    (with `label`) at the right edge. The legends are measured once, their own texts only (matplotlib's
    constrained layout measures every text of the figure in an extra draw: most of such a figure's cost)."""
    renderer = fig.canvas.get_renderer()
    width = fig.get_size_inches()[0]
    grid = axes[0].get_gridspec()
    legend_in = max((leg.get_window_extent(renderer).width / fig.dpi for leg in legends), default=0.0)
    bar = _COLORBAR_IN["gap"] + _COLORBAR_IN["width"] + _COLORBAR_IN["labels"] if colorbar is not None else 0.0
    axes_in = width * (1.0 - grid.left) - _MARGIN_IN["right"] - legend_in - bar
    grid.update(right=1.0 - (_MARGIN_IN["right"] + 0.01 * axes_in + legend_in + bar) / width)
    for ax in axes:         # (GridSpec.update moves the axes of pyplot's figures only)
        ax.set_position(ax.get_subplotspec().get_position(fig))
    if colorbar is not None:
        left = 1.0 - (_MARGIN_IN["right"] + _COLORBAR_IN["width"] + _COLORBAR_IN["labels"]) / width
        cax = fig.add_axes((left, grid.bottom, _COLORBAR_IN["width"] / width, grid.top - grid.bottom))
        fig.colorbar(colorbar, cax=cax, label=label)


def _grid_figure(nrows, ncols, width=11.0, height=4.2, **margins):
    """An off-screen figure of nrows x ncols panels with fixed margins (`_margins` keywords: right_labels,
    suptitle, row_labels)."""
    h = height * nrows
    fig = _new_figure(width, h)
    return fig, fig.subplots(nrows, ncols, squeeze=False, gridspec_kw=_margins(width, h, nrows, ncols, **margins))


def _title(ax, text, loc="center"):
    """The axes' title at its default place (y = 1 given: matplotlib then skips measuring the axes for a
    title position that only top tick labels would change); ``loc="left"`` above axes narrowed by an outside
    legend (`_outside_legends`), where a centred title could leave the figure."""
    ax.set_title(text, y=1.0, loc=loc)


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, pil_kwargs={"compress_level": _PNG_COMPRESSION})
    return path


# --- phases, limits, legends --------------------------------------------------------------------

def _colour(k):
    return _PHASE_COLOURS[k % len(_PHASE_COLOURS)]


def _by_phase(ax, runs, x, y, style="-", marker=None):
    """Draw y(x) one phase at a time, each phase in its own colour."""
    for k, (_, a, b) in enumerate(runs):
        ax.plot(x[a:b], y[a:b], linestyle=style, marker=marker, markersize=3, color=_colour(k))


def _mark_boundaries(ax, runs, t, label=True):
    """Dotted vertical line at the start of every phase after the first, labelled with the phase's name."""
    for name, a, _ in runs[1:]:
        ax.axvline(t[a], color="0.4", linestyle=":", linewidth=1.0)
        if label:
            ax.annotate(name, xy=(t[a], 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", rotation=90, va="top", ha="left", fontsize="x-small",
                        color="0.3")


_LIMIT_STYLE = dict(color="red", linestyle="--", linewidth=1.2)
#: a limit that holds at one node (a burnout angle of attack): a red triangle at (time, limit)
_POINT_LIMIT_STYLE = dict(color="red", marker="v", markersize=9, linestyle="none")


def _constraint(solution, name):
    """The summary.json ``constraints`` entry called `name` (constraint_report), or None."""
    for e in solution.extra.get("constraints") or ():
        if e.get("name") == name:
            return e
    return None


def _limit_line(ax, solution, name, limit=None, units=""):
    """A red dashed line at the limit of constraint `name` (or at `limit` given in the axis' units); a
    boundary constraint (``kind`` "boundary": a burnout alpha, held at one node) is a red triangle at its
    time and limit instead. Returns the legend handle, or None without a limit."""
    e = _constraint(solution, name)
    if e is not None:
        limit, units = e["limit"], e["units"]
    if limit is None:
        return None
    if e is not None and e.get("kind") == "boundary":
        ax.plot([e["t_s"]], [limit], **_POINT_LIMIT_STYLE)
        return Line2D([], [], label=f"{name} limit {limit:.4g} {units}".rstrip(), **_POINT_LIMIT_STYLE)
    ax.axhline(limit, **_LIMIT_STYLE)
    return Line2D([], [], label=f"limit {limit:.4g} {units}".rstrip(), **_LIMIT_STYLE)


def _limit_names(solution, prefix):
    """The names of the constraint entries whose name starts with `prefix` (e.g. every "burnout alpha")."""
    return [e["name"] for e in solution.extra.get("constraints") or () if e.get("name", "").startswith(prefix)]


def _limit_handles(ax, solution, lim):
    """The limit lines of a panel: `lim` a constraint name, a list of names, or (limit, units); handles."""
    if lim is None:
        return []
    if isinstance(lim, str):
        return [_limit_line(ax, solution, lim)]
    if isinstance(lim, list):
        return [_limit_line(ax, solution, name) for name in lim]
    return [_limit_line(ax, solution, None, *lim)]


def _legend(ax, runs, quantities=(), extra=()):
    """Legend: one colour per phase, plus one line style per plotted quantity (if several), plus `extra`
    handles (limits, markers)."""
    handles = [Line2D([], [], color=_colour(k), linewidth=2.5, label=name)
               for k, (name, _, _) in enumerate(runs)]
    if len(quantities) > 1:
        handles += [Line2D([], [], color="black", linestyle=_STYLES[j % len(_STYLES)], label=q)
                    for j, q in enumerate(quantities)]
    handles += [h for h in extra if h is not None]
    ax.legend(handles=handles, loc="best", fontsize="small")


# --- the two figure templates -------------------------------------------------------------------

def _time_figure(solution, path, title, panels):
    """A figure with one panel per entry of `panels` = [(ylabel, [(quantity, y), ...]), ...] vs time; a
    panel may carry a third item, the name of its constraint (constraint_report), a list of names, or
    (limit, units): a red limit line (a triangle for a burnout limit, `_limit_line`)."""
    ts = solution.timeseries
    t = _series(ts, "time")
    runs = phase_runs(ts["phase"])
    fig, axes = _figure(len(panels))
    for ax, panel in zip(axes, panels):
        ylabel, curves = panel[0], panel[1]
        for j, (_, y) in enumerate(curves):
            _by_phase(ax, runs, t, y, style=_STYLES[j % len(_STYLES)])
        _mark_boundaries(ax, runs, t)
        handles = _limit_handles(ax, solution, panel[2] if len(panel) > 2 else None)
        _legend(ax, runs, [q for q, _ in curves], handles)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    _title(axes[0], f"{solution.mission}: {title}")
    return _save(fig, path)


def _phase_xy_figure(solution, path, title, x, y, xlabel, ylabel, *, marker=None, decorate=None):
    """One panel: y(x) drawn phase by phase in the phase colours, a legend of the phases, axis labels, grid and
    the title. ``decorate(ax, runs)``, when given, draws more (markers, points) and returns extra legend
    handles."""
    runs = phase_runs(solution.timeseries["phase"])
    fig, (ax,) = _figure()
    _by_phase(ax, runs, x, y, marker=marker)
    extra = decorate(ax, runs) if decorate is not None else ()
    _legend(ax, runs, extra=extra)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    _title(ax, f"{solution.mission}: {title}")
    return _save(fig, path)
