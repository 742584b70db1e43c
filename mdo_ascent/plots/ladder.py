"""The multi-fidelity figures of a fidelity-ladder run (seed Figs. 1-7), drawn from an
``adaptive.LadderResult``: the aero response surfaces, the wind surfaces, the atmosphere models, the
Mach-alpha paths and EIF of every level, the adaptive iterations and the optimum trajectory. Their drawing tasks
(`tasks.ladder_tasks`, `tasks.surface_tasks`) live in `tasks`, which imports this module only to draw."""
from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from .base import (_STYLES, _by_phase, _colour, _figure, _grid_figure, _legend, _mark_boundaries, _outside_legends,
                   _save, _series, _title, airspeed, phase_runs)

#: Points of the (Mach, alpha) grid the aero surfaces are drawn on.
_SURFACE_GRID = (121, 81)


def surface_grid(surrogate):
    """(mach, alpha) meshgrids over the surrogate's sample box, the grid of `plot_aero_surface`."""
    (lo_m, hi_m), (lo_a, hi_a) = surrogate.bounds
    return np.meshgrid(np.linspace(lo_m, hi_m, _SURFACE_GRID[0]), np.linspace(lo_a, hi_a, _SURFACE_GRID[1]))


def plot_aero_surface(surrogate, coefficient, path, truth=None, initial=None, prediction=None):
    """Seed Figs. 1-2: the exact function (left, when ``truth(mach, alpha) -> (CD, CL)`` is given) and the
    Kriging response surface (right) of ``coefficient`` over the sample box, samples marked (initial
    design as dots, adaptive samples inside the box as crosses; those outside are listed in the title).
    prediction: ``surrogate.predict_values`` on `surface_grid` if already evaluated (the CD and CL figures share
    it; values only, no s': the figure draws neither derivatives nor the standard error)."""
    (lo_m, hi_m), (lo_a, hi_a) = surrogate.bounds
    mg, ag = surface_grid(surrogate)
    if prediction is None:
        prediction = surrogate.predict_values(mg.ravel(), ag.ravel(), std=False)
    pred = prediction[coefficient].reshape(mg.shape)
    k = 0 if coefficient == "CD" else 1
    panels = ([("exact (seed eq. %d)" % (13 + k), truth(mg, ag)[k])] if truth is not None else []) + \
        [("response surface", pred)]
    n0 = initial.n_samples if initial is not None else surrogate.n_samples
    x = surrogate.x
    inside = (x[:, 0] <= hi_m) & (x[:, 0] >= lo_m) & (x[:, 1] <= hi_a) & (x[:, 1] >= lo_a)
    n_out = int(np.sum(~inside))
    fig, axes = _grid_figure(1, len(panels), width=5.5 * len(panels) + 1.0, right_labels=True, suptitle=n_out > 0)
    levels = np.linspace(min(p.min() for _, p in panels), max(p.max() for _, p in panels), 21)
    for ax, (title, z) in zip(axes[0], panels):
        cs = ax.contourf(mg, np.degrees(ag), z, levels=levels, cmap="viridis")
        ax.plot(x[:n0, 0], np.degrees(x[:n0, 1]), "k.", markersize=4, label=f"{n0} initial samples")
        extra = np.arange(x.shape[0]) >= n0
        if np.any(extra & inside):
            ax.plot(x[extra & inside, 0], np.degrees(x[extra & inside, 1]), "rx", markersize=6,
                    label="adaptive samples")
        ax.set_xlabel("Mach number [-]")
        ax.set_ylabel("angle of attack [deg]")
        _title(ax, f"{coefficient}: {title}")
        ax.legend(loc="upper right", fontsize="small")
    fig.colorbar(cs, ax=axes[0].tolist(), label=coefficient)
    if n_out:
        fig.suptitle(f"{n_out} adaptive sample(s) outside the plotted box")
    return _save(fig, path)


def plot_aero_surfaces(surrogate, paths, truth=None, initial=None):
    """`plot_aero_surface` of C_D and C_L (``paths``: {coefficient: path}) from one prediction on the grid."""
    mg, ag = surface_grid(surrogate)
    prediction = surrogate.predict_values(mg.ravel(), ag.ravel(), std=False)
    return [plot_aero_surface(surrogate, c, p, truth=truth, initial=initial, prediction=prediction)
            for c, p in paths.items()]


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
    _title(axes[0][0], "wind speed")
    _title(axes[0][1], "wind direction (from)")
    return _save(fig, path)


def plot_atmosphere_profiles(mission, path, h_max=200e3):
    """Seed Fig. 4: density (log scale) and temperature vs altitude, MSIS (the mission's [msis] day and
    launch site) against the exponential model of [atmosphere]."""
    from ..components.atmosphere import exponential_atmosphere, msis_profile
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
    _title(ax, "density")
    ax = axes[0][1]
    ax.plot(T_m, h * 1e-3, label="MSIS")
    ax.plot(T_e, h * 1e-3, "--", label="exponential (isothermal)")
    ax.set_xlabel("temperature [K]")
    _title(ax, "temperature")
    for ax in axes[0]:
        ax.set_ylabel("altitude [km]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def plot_mach_alpha_levels(ladder, path, mach_max=None, zoom=None):
    """Seed Fig. 5: the Mach-alpha path of every level over the sampled box, with the samples (x up to
    `mach_max`). zoom: ``(path, mach_max)`` of a second file of the same figure with x up to that Mach
    number; returns both paths then."""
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
    _title(ax, "Mach-alpha paths of the fidelity levels")
    out = _save(fig, path)
    if zoom is None:
        return out
    ax.set_xlim(0.0, zoom[1])           # the same figure again, zoomed: built once, saved twice
    return [out, _save(fig, zoom[0])]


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
    legends = []
    for ax, c in zip(axes, ("CD", "CL")):
        ax.set_ylabel(f"EIF(-q, s') of {c}")
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            legends.append(ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small"))  # hides no curve
    _outside_legends(fig, axes, legends)
    _title(axes[0], "EIF along the flight, initial (unadapted) surfaces", loc="left")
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
    legends = []
    for ax, c in zip(axes, ("CD", "CL")):
        ax.set_ylabel(f"EIF of {c}")
        ax.grid(True, alpha=0.3)
        legends.append(ax.legend(handles=[Line2D([], [], marker="x", color="tab:red", linestyle="none",
                                                 label="sample taken")],
                                 loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small"))
    sm = None
    if hist:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize
        sm = ScalarMappable(norm=Normalize(0, max(len(hist) - 1, 1)), cmap=cmap)
    _outside_legends(fig, axes, legends, colorbar=sm, label="adaptive iteration")
    _title(axes[0], "adaptive sampling: EIF per iteration (colour: iteration), x: samples", loc="left")
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_trajectory_summary(solution, path):
    """Seed Fig. 7: airspeed, thrust-direction components, altitude, and q with alpha, in one figure."""
    ts = solution.timeseries
    t = _series(ts, "time")
    runs = phase_runs(ts["phase"])
    fig, axes = _grid_figure(2, 2, height=3.6, right_labels=True, suptitle=True, row_labels=True)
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


def _atmosphere(mission, path):
    try:
        return [plot_atmosphere_profiles(mission, path)]
    except Exception:          # pragma: no cover - pymsis unavailable: skip the figure, keep the run
        return []
