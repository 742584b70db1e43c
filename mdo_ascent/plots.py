"""Figures of one solved trajectory: PNG files, drawn off-screen.

Figures are built on ``matplotlib.figure.Figure`` with an explicit Agg canvas, never through
``pyplot``: no window opens, no global backend is switched, and nothing leaks between calls.
Every time figure colours the curves by phase, marks and names the phase (stage) boundaries and draws a red
dashed line at the limit of every constrained quantity (summary.json ``constraints``). ``plot_all`` draws
the figures whose data the solution's timeseries holds: the ascent set (`FIGURES`: altitude, velocity, mass,
q and alpha, Mach-alpha, controls, loads, W, ground track with the dropped stages' impact points, altitude
vs downrange, flight-path angle and heading, steering angles) or, for a reentry run, `ENTRY_FIGURES` (ground
track, altitude-velocity, alpha and bank, heat flux, q and load factor against their limits, altitude).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib import colormaps
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from .constants import G0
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


def _mark_boundaries(ax, runs, t, label=True):
    """Dotted vertical line at the start of every phase after the first, labelled with the phase's name."""
    for name, a, _ in runs[1:]:
        ax.axvline(t[a], color="0.4", linestyle=":", linewidth=1.0)
        if label:
            ax.annotate(name, xy=(t[a], 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", rotation=90, va="top", ha="left", fontsize="x-small",
                        color="0.3")


_LIMIT_STYLE = dict(color="red", linestyle="--", linewidth=1.2)


def _constraint(solution, name):
    """The summary.json ``constraints`` entry called `name` (constraint_report), or None."""
    for e in solution.extra.get("constraints") or ():
        if e.get("name") == name:
            return e
    return None


def _limit_line(ax, solution, name, limit=None, units=""):
    """A red dashed line at the limit of constraint `name` (or at `limit` given in the axis' units); returns the
    legend handle, or None without a limit."""
    e = _constraint(solution, name)
    if e is not None:
        limit, units = e["limit"], e["units"]
    if limit is None:
        return None
    ax.axhline(limit, **_LIMIT_STYLE)
    return Line2D([], [], label=f"limit {limit:.4g} {units}".rstrip(), **_LIMIT_STYLE)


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


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def _time_figure(solution, path, title, panels):
    """A figure with one panel per entry of `panels` = [(ylabel, [(quantity, y), ...]), ...] vs time; a
    panel may carry a third item, the name of its constraint (constraint_report) or (limit, units): a red
    limit line."""
    ts = solution.timeseries
    t = _series(ts, "time")
    runs = phase_runs(ts["phase"])
    fig, axes = _figure(len(panels))
    for ax, panel in zip(axes, panels):
        ylabel, curves = panel[0], panel[1]
        for j, (_, y) in enumerate(curves):
            _by_phase(ax, runs, t, y, style=_STYLES[j % len(_STYLES)])
        _mark_boundaries(ax, runs, t)
        lim = panel[2] if len(panel) > 2 else None
        handle = (_limit_line(ax, solution, lim) if isinstance(lim, str)
                  else _limit_line(ax, solution, None, *lim) if lim is not None else None)
        _legend(ax, runs, [q for q, _ in curves], [handle])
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


def _deg(ts, key):
    return np.degrees(_series(ts, key))


def plot_loads(solution, path):
    """Axial load (g), q (kPa) and q*alpha (kPa*deg) vs time, each against its limit when constrained."""
    ts = solution.timeseries
    panels = [("axial acceleration [g]", [("a_axial", _series(ts, "a_axial", 1.0 / G0))], "axial acceleration")]
    if "a_lateral" in ts and _constraint(solution, "lateral acceleration") is not None:
        panels.append(("lateral acceleration [g]", [("a_lateral", _series(ts, "a_lateral", 1.0 / G0))],
                       "lateral acceleration"))
    panels.append(("dynamic pressure q [kPa]", [("q", _series(ts, "q", 1e-3))], "dynamic pressure"))
    if "q_alpha" in ts:
        panels.append(("q*alpha [kPa*deg]", [("q_alpha", np.degrees(_series(ts, "q_alpha")) * 1e-3)], "q*alpha"))
    return _time_figure(solution, path, "loads", panels)


def plot_stability(solution, path):
    """The stability criterion W (seed eq. 4) vs time against its limit."""
    ts = solution.timeseries
    names = [e["name"] for e in solution.extra.get("constraints") or () if e["name"].startswith("stability W")]
    return _time_figure(solution, path, "stability criterion W",
                        [("W [-]", [("W", _series(ts, "W"))], names[0] if names else None)])


def plot_flight_angles(solution, path):
    """Flight-path angle and heading, inertial and relative to the rotating planet, vs time."""
    ts = solution.timeseries
    return _time_figure(solution, path, "flight-path angle and heading", [
        ("flight-path angle [deg]", [("inertial", _series(ts, "fpa_inertial_deg")),
                                     ("relative", _series(ts, "fpa_relative_deg"))]),
        ("heading (from north) [deg]", [("inertial", _series(ts, "heading_inertial_deg")),
                                        ("relative", _series(ts, "heading_relative_deg"))])])


def plot_steering(solution, path):
    """Thrust pitch (above the local horizontal) and yaw (azimuth) and the angle of attack vs time."""
    ts = solution.timeseries
    fig_panels = [("thrust pitch [deg]", [("pitch", _series(ts, "thrust_pitch_deg"))]),
                  ("thrust yaw (azimuth) [deg]", [("yaw", _series(ts, "thrust_yaw_deg"))])]
    if "alpha" in ts:
        fig_panels.append(("angle of attack [deg]", [("alpha", _deg(ts, "alpha"))]))
    return _time_figure(solution, path, "steering", fig_panels)


def plot_ground_track(solution, path):
    """Latitude vs longitude of the sub-vehicle point (rotating planet), the launch site and the impact
    points of the dropped stages (summary.json ``dropped_stages``)."""
    ts = solution.timeseries
    lat, lon = _latlon(ts)
    runs = phase_runs(ts["phase"])
    fig, (ax,) = _figure()
    _by_phase(ax, runs, lon, lat)
    extra = [Line2D([], [], marker="^", color="black", linestyle="none", label="start")]
    ax.plot(lon[0], lat[0], "^", color="black", markersize=8)
    ax.plot(lon[-1], lat[-1], "o", color="black", markersize=6)
    extra.append(Line2D([], [], marker="o", color="black", linestyle="none", label="end"))
    drops = solution.extra.get("dropped_stages") or []
    for d in drops:
        if d.get("impact_lat_deg") is None:
            continue
        ax.plot(d["impact_lon_deg"], d["impact_lat_deg"], "x", color="red", markersize=9, markeredgewidth=2)
        ax.annotate(d["name"], (d["impact_lon_deg"], d["impact_lat_deg"]), xytext=(4, 4),
                    textcoords="offset points", fontsize="small", color="red")
    if drops:
        extra.append(Line2D([], [], marker="x", color="red", linestyle="none", label="stage impact"))
    _legend(ax, runs, extra=extra)
    ax.set_xlabel("longitude [deg]")
    ax.set_ylabel("latitude [deg]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{solution.mission}: ground track")
    return _save(fig, path)


def _latlon(ts):
    if "lat_deg" in ts:
        return _series(ts, "lat_deg"), _series(ts, "lon_deg")
    return _deg(ts, "lat"), _deg(ts, "lon")         # reentry: rad


def plot_altitude_downrange(solution, path):
    """Altitude vs downrange (great circle from the launch site)."""
    ts = solution.timeseries
    runs = phase_runs(ts["phase"])
    fig, (ax,) = _figure()
    _by_phase(ax, runs, _series(ts, "downrange_km"), _series(ts, "h", 1e-3))
    _legend(ax, runs)
    ax.set_xlabel("downrange [km]")
    ax.set_ylabel("altitude [km]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{solution.mission}: altitude vs downrange")
    return _save(fig, path)


# --- a reentry run (mdo_ascent.reentry) -----------------------------------------------------------

def _limit(solution, key):
    return (solution.extra.get("limits") or {}).get(key)


def plot_altitude_velocity(solution, path):
    """Altitude vs airspeed (the entry corridor view)."""
    ts = solution.timeseries
    runs = phase_runs(ts["phase"])
    fig, (ax,) = _figure()
    _by_phase(ax, runs, airspeed(ts), _series(ts, "h", 1e-3))
    _legend(ax, runs)
    ax.set_xlabel("airspeed [m/s]")
    ax.set_ylabel("altitude [km]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{solution.mission}: altitude vs velocity")
    return _save(fig, path)


def plot_alpha_bank(solution, path):
    """Angle of attack and bank angle vs time (the entry controls)."""
    ts = solution.timeseries
    return _time_figure(solution, path, "angle of attack and bank", [
        ("angle of attack [deg]", [("alpha", _deg(ts, "alpha"))]),
        ("bank angle [deg]", [("bank", _deg(ts, "bank"))])])


def plot_entry_loads(solution, path):
    """Heat flux, dynamic pressure and load factor vs time, each against its limit when constrained."""
    ts = solution.timeseries
    panels = []
    if "heat_flux" in ts:
        lim = _limit(solution, "max_heat_flux_W_m2")
        panels.append(("heat flux [kW/m**2]", [("heat flux", _series(ts, "heat_flux", 1e-3))],
                       (None if lim is None else lim * 1e-3, "kW/m**2")))
    lim = _limit(solution, "max_q_Pa")
    panels.append(("dynamic pressure q [kPa]", [("q", _series(ts, "q", 1e-3))],
                   (None if lim is None else lim * 1e-3, "kPa")))
    if "load_factor" in ts:
        panels.append(("load factor [g]", [("n", _series(ts, "load_factor"))],
                       (_limit(solution, "max_load_factor_g"), "g")))
    return _time_figure(solution, path, "heating and loads", panels)


def _is_entry(ts):
    return "bank" in ts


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


def _has(ts, need):
    if isinstance(need, tuple):
        return any(_has(ts, k) for k in need)
    if need not in ts:
        return False
    a = np.asarray(ts[need])
    return a.dtype.kind not in "fc" or bool(np.any(np.isfinite(a)))     # an all-NaN W: no figure


def plot_all(solution, plots_dir):
    """Draw every figure whose data are in ``solution.timeseries`` into `plots_dir`; return the paths.

    The timeseries needs ``time`` and ``phase``; a figure whose other keys are missing is skipped.
    A solution of the fidelity ladder (``adaptive.run_ladder``) carries ``solution.figure_data`` (an
    ``adaptive.LadderResult``, not a dataclass field): its figures (`plot_ladder`) are drawn too.
    """
    ts = solution.timeseries
    if "time" not in ts or "phase" not in ts or len(ts["time"]) == 0:
        return []
    plots_dir = Path(plots_dir)
    figures = ENTRY_FIGURES if _is_entry(ts) else FIGURES
    paths = [func(solution, plots_dir / fname) for func, fname, needs in figures
             if all(_has(ts, n) for n in needs)]
    ladder = getattr(solution, "figure_data", None)
    if ladder is not None:
        paths += plot_ladder(ladder, plots_dir)
    return paths


# --- the multi-fidelity figures (seed Figs. 1-7) --------------------------------------------------

def _grid_figure(nrows, ncols, width=11.0, height=4.2):
    fig = Figure(figsize=(width, height * nrows), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def plot_aero_surface(surrogate, coefficient, path, truth=None, initial=None):
    """Seed Figs. 1-2: the exact function (left, when ``truth(mach, alpha) -> (CD, CL)`` is given) and the
    Kriging response surface (right) of ``coefficient`` over the sample box, samples marked (initial
    design as dots, adaptive samples inside the box as crosses; those outside are listed in the title)."""
    (lo_m, hi_m), (lo_a, hi_a) = surrogate.bounds
    mg, ag = np.meshgrid(np.linspace(lo_m, hi_m, 121), np.linspace(lo_a, hi_a, 81))
    pred = surrogate.predict(mg.ravel(), ag.ravel())[coefficient][0].reshape(mg.shape)
    k = 0 if coefficient == "CD" else 1
    panels = ([("exact (seed eq. %d)" % (13 + k), truth(mg, ag)[k])] if truth is not None else []) + \
        [("response surface", pred)]
    fig, axes = _grid_figure(1, len(panels), width=5.5 * len(panels) + 1.0)
    levels = np.linspace(min(p.min() for _, p in panels), max(p.max() for _, p in panels), 21)
    n0 = initial.n_samples if initial is not None else surrogate.n_samples
    x = surrogate.x
    inside = (x[:, 0] <= hi_m) & (x[:, 0] >= lo_m) & (x[:, 1] <= hi_a) & (x[:, 1] >= lo_a)
    for ax, (title, z) in zip(axes[0], panels):
        cs = ax.contourf(mg, np.degrees(ag), z, levels=levels, cmap="viridis")
        ax.plot(x[:n0, 0], np.degrees(x[:n0, 1]), "k.", markersize=4, label=f"{n0} initial samples")
        extra = np.arange(x.shape[0]) >= n0
        if np.any(extra & inside):
            ax.plot(x[extra & inside, 0], np.degrees(x[extra & inside, 1]), "rx", markersize=6,
                    label="adaptive samples")
        ax.set_xlabel("Mach number [-]")
        ax.set_ylabel("angle of attack [deg]")
        ax.set_title(f"{coefficient}: {title}")
        ax.legend(loc="upper right", fontsize="small")
    fig.colorbar(cs, ax=axes[0].tolist(), label=coefficient)
    n_out = int(np.sum(~inside))
    if n_out:
        fig.suptitle(f"{n_out} adaptive sample(s) outside the plotted box")
    return _save(fig, path)


def plot_wind_surfaces(profile, path, h_max=25e3):
    """Seed Fig. 3: wind speed and direction vs altitude with the +/- 3 s' band of the 1-D Kriging
    surfaces (when the profile has ``speed_std``/``direction_std``) and the sounding's samples."""
    h = np.linspace(0.0, h_max, 1001)
    fig, axes = _grid_figure(1, 2)
    rows = (("speed", "wind speed [m/s]", 1.0, "speed_m_s"), ("direction", "wind direction [deg]",
                                                                  180.0 / np.pi, None))
    for ax, (name, label, scale, attr) in zip(axes[0], rows):
        mean = np.real(getattr(profile, name)(h)) * scale
        ax.plot(mean, h * 1e-3, color="tab:blue", label="Kriging mean" if hasattr(profile, "speed_std")
                else "profile")
        std_fn = getattr(profile, f"{name}_std", None)
        if std_fn is not None:
            sd = std_fn(h) * scale
            ax.fill_betweenx(h * 1e-3, mean - 3 * sd, mean + 3 * sd, color="tab:red", alpha=0.3,
                             label="+/- 3 s'")
        alt = getattr(profile, "alt_m", None)
        if alt is not None:
            data = profile.speed_m_s if name == "speed" else np.degrees(np.unwrap(np.radians(
                profile.direction_deg)))
            ax.plot(data, alt * 1e-3, "k.", markersize=3, label="sounding")
        ax.set_xlabel(label)
        ax.set_ylabel("altitude [km]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[0][0].set_title("wind speed")
    axes[0][1].set_title("wind direction (from)")
    return _save(fig, path)


def plot_atmosphere_profiles(mission, path, h_max=200e3):
    """Seed Fig. 4: density (log scale) and temperature vs altitude, MSIS (the mission's [msis] day and
    launch site) against the exponential model of [atmosphere]."""
    from .components.atmosphere import exponential_atmosphere, msis_profile
    h = np.linspace(0.0, h_max, 801)
    ea = mission.atmosphere
    rho_e, _, T_e, _ = exponential_atmosphere(h, rho0=ea.rho0, p0=ea.p0, scale_height=ea.scale_height,
                                              r_gas=ea.p0 / (ea.rho0 * ea.temperature))
    ms, site = mission.msis, mission.launch
    prof = msis_profile(float(np.degrees(site.latitude)), float(np.degrees(site.longitude)), ms.date,
                        f107=ms.f107, f107a=ms.f107a, ap=ms.ap, h_max=h_max)
    rho_m, _, T_m, _ = prof.evaluate(h)
    fig, axes = _grid_figure(1, 2)
    ax = axes[0][0]
    ax.semilogx(rho_m, h * 1e-3, label="MSIS")
    ax.semilogx(rho_e, h * 1e-3, "--", label=f"exponential, H = {ea.scale_height / 1e3:g} km")
    ax.set_xlabel("density [kg/m^3]")
    ax.set_title("density")
    ax = axes[0][1]
    ax.plot(T_m, h * 1e-3, label="MSIS")
    ax.plot(T_e, h * 1e-3, "--", label="exponential (isothermal)")
    ax.set_xlabel("temperature [K]")
    ax.set_title("temperature")
    for ax in axes[0]:
        ax.set_ylabel("altitude [km]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def plot_mach_alpha_levels(ladder, path, mach_max=None):
    """Seed Fig. 5: the Mach-alpha path of every level over the sampled box, with the samples."""
    fig, (ax,) = _figure()
    for k, lv in enumerate(ladder.levels):
        ts = lv.solution.timeseries
        ax.plot(_series(ts, "mach"), np.degrees(_series(ts, "alpha")), linestyle=_STYLES[k % len(_STYLES)],
                color=_colour(k), label=lv.level.name)
    s = ladder.surrogate
    if s is not None:
        (lo_m, hi_m), (lo_a, hi_a) = s.bounds
        ax.add_patch(Rectangle((lo_m, np.degrees(lo_a)), hi_m - lo_m, np.degrees(hi_a - lo_a), fill=False,
                               edgecolor="black", linewidth=1.5, label="initial sample box"))
        n0 = ladder.initial_surrogate.n_samples if ladder.initial_surrogate is not None else s.n_samples
        ax.plot(s.x[:n0, 0], np.degrees(s.x[:n0, 1]), "k.", markersize=3)
        if s.n_samples > n0:
            ax.plot(s.x[n0:, 0], np.degrees(s.x[n0:, 1]), "rx", markersize=7, label="adaptive samples")
    if mach_max is not None:
        ax.set_xlim(0.0, mach_max)
    ax.set_xlabel("Mach number [-]")
    ax.set_ylabel("angle of attack [deg]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title("Mach-alpha paths of the fidelity levels")
    return _save(fig, path)


def plot_eif_levels(ladder, path):
    """Seed Fig. 6: EIF(-q, s') of C_D and C_L along every level's optimum, on the ORIGINAL surfaces."""
    fig, axes = _figure(2, height=3.6)
    for k, lv in enumerate(ladder.levels):
        p = lv.initial_eif
        if p is None:
            continue
        for ax, c in zip(axes, ("CD", "CL")):
            ax.semilogy(p.dense_time, np.maximum(p.dense_eif[c], 1e-12), linestyle=_STYLES[k % len(_STYLES)],
                        color=_colour(k), label=lv.level.name)
    for ax, c in zip(axes, ("CD", "CL")):
        ax.set_ylabel(f"EIF(-q, s') of {c}")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")   # outside: hides no curve
    axes[0].set_title("EIF along the flight, initial (unadapted) surfaces")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_eif_history(ladder, path):
    """EIF along the flight at every adaptive iteration (current surfaces) and the samples taken."""
    hist = ladder.eif_history
    fig, axes = _figure(2, height=3.6)
    cmap = colormaps["viridis"]
    for j, it in enumerate(hist):
        p = it.path
        col = cmap(j / max(len(hist) - 1, 1))
        for ax, c in zip(axes, ("CD", "CL")):
            ax.semilogy(p.dense_time, np.maximum(p.dense_eif[c], 1e-12), color=col, linewidth=1.0)
            for smp in it.new_samples:
                ax.plot(smp["time_s"], max(smp[f"eif_{c}"], 1e-12), "x", color="tab:red")
    for ax, c in zip(axes, ("CD", "CL")):
        ax.set_ylabel(f"EIF of {c}")
        ax.grid(True, alpha=0.3)
        ax.legend(handles=[Line2D([], [], marker="x", color="tab:red", linestyle="none", label="sample taken")],
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    if hist:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        sm = ScalarMappable(norm=Normalize(0, max(len(hist) - 1, 1)), cmap=cmap)
        fig.colorbar(sm, ax=list(axes), label="adaptive iteration")
    axes[0].set_title("adaptive sampling: EIF per iteration (colour: iteration), x: samples")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_trajectory_summary(solution, path):
    """Seed Fig. 7: airspeed, thrust-direction components, altitude, and q with alpha, in one figure."""
    ts = solution.timeseries
    t = _series(ts, "time")
    runs = phase_runs(ts["phase"])
    fig, axes = _grid_figure(2, 2, height=3.6)
    ax = axes[0][0]
    _by_phase(ax, runs, t, airspeed(ts))
    ax.set_ylabel("airspeed |V_tot| [m/s]")
    ax = axes[0][1]
    u = _series(ts, "u")
    for j, c in enumerate("xyz"):
        _by_phase(ax, runs, t, u[:, j], style=_STYLES[j])
    ax.set_ylabel("thrust direction u (ECI) [-]")
    _legend(ax, runs, ["u_x", "u_y", "u_z"])
    ax = axes[1][0]
    _by_phase(ax, runs, t, _series(ts, "h", 1e-3))
    ax.set_ylabel("altitude [km]")
    ax = axes[1][1]
    _by_phase(ax, runs, t, _series(ts, "q", 1e-3))
    ax.set_ylabel("q [kPa]")
    ax2 = ax.twinx()
    _by_phase(ax2, runs, t, np.degrees(_series(ts, "alpha")), style="--")
    ax2.set_ylabel("alpha [deg] (dashed)")
    for row in axes:
        for a in row:
            _mark_boundaries(a, runs, t)
            a.grid(True, alpha=0.3)
            a.set_xlabel("time [s]")
    fig.suptitle(f"{solution.mission}: optimum trajectory")
    return _save(fig, path)


def plot_ladder(ladder, plots_dir):
    """The multi-fidelity figures of an ``adaptive.LadderResult`` into `plots_dir`; returns the paths."""
    plots_dir = Path(plots_dir)
    out = []
    s = ladder.surrogate
    if s is not None:
        truth = getattr(ladder, "truth", None)
        for c in ("CD", "CL"):
            out.append(plot_aero_surface(s, c, plots_dir / f"aero_{c}.png", truth=truth,
                                         initial=ladder.initial_surrogate))
            if ladder.initial_surrogate is not None and ladder.initial_surrogate.n_samples != s.n_samples:
                out.append(plot_aero_surface(ladder.initial_surrogate, c, plots_dir / f"aero_{c}_initial.png",
                                             truth=truth))
    if ladder.wind is not None:
        out.append(plot_wind_surfaces(ladder.wind, plots_dir / "wind.png"))
    mission = getattr(ladder, "mission", None)
    if mission is not None:
        try:
            out.append(plot_atmosphere_profiles(mission, plots_dir / "atmosphere.png"))
        except Exception:          # pragma: no cover - pymsis unavailable: skip the figure, keep the run
            pass
    out.append(plot_mach_alpha_levels(ladder, plots_dir / "mach_alpha_levels.png"))
    out.append(plot_mach_alpha_levels(ladder, plots_dir / "mach_alpha_levels_zoom.png", mach_max=4.0))
    if any(lv.initial_eif is not None for lv in ladder.levels):
        out.append(plot_eif_levels(ladder, plots_dir / "eif_levels.png"))
    if ladder.eif_history:
        out.append(plot_eif_history(ladder, plots_dir / "eif_history.png"))
    out.append(plot_trajectory_summary(ladder.solution, plots_dir / "trajectory.png"))
    return out
