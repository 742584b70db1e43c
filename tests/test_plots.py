"""The figure sets (issue #13 item 4): the ascent set with limit lines and labelled phase boundaries, and the
reentry set."""
import math

import numpy as np
import pytest
from matplotlib.image import imread

from mdo_ascent import constraint_report as CR
from mdo_ascent import flight, plots
from mdo_ascent.mission import Planet

from .test_constraint_report import _seed_like
from .test_results import synthetic_solution

ASCENT = {"altitude.png", "velocity.png", "mass.png", "q_alpha.png", "mach_alpha.png", "controls.png",
          "loads.png", "ground_track.png", "altitude_downrange.png", "flight_angles.png", "steering.png"}


def _nonblank(paths):
    for p in paths:
        img = imread(p)
        assert img[..., :3].std() > 0.05, f"{p.name} looks blank"


def test_ascent_figures_and_their_limit_lines(tmp_path):
    m, sol = _seed_like()
    ts = sol.timeseries
    ts.update(flight.flight_quantities(ts, m.planet, m.launch))
    ts["W"] = np.full(ts["time"].size, np.nan)
    sol.extra["constraints"] = CR.constraint_table(m, ts, sol.terminal)
    sol.extra["dropped_stages"] = [{"name": "stage1", "impact_lat_deg": 40.0, "impact_lon_deg": -119.0}]
    paths = plots.plot_all(sol, tmp_path)
    assert {p.name for p in paths} == ASCENT                # W all NaN: no stability figure
    _nonblank(paths)
    ts["W"] = np.linspace(0.1, 0.5, ts["time"].size)
    sol.extra["stability"] = [{"phase": "stage1", "system": "stability_stage1", "tau_s": 2.0, "w_max": 1.0,
                               "max_W": 0.5, "t_max_W": 1.0}]
    sol.extra["constraints"] = CR.constraint_table(m, ts, sol.terminal, stability=sol.extra["stability"])
    assert "stability.png" in {p.name for p in plots.plot_all(sol, tmp_path / "b")}


def test_limit_line_at_the_constraint_limit():
    m, sol = _seed_like()
    sol.extra["constraints"] = CR.constraint_table(m, sol.timeseries, sol.terminal)
    fig, (ax,) = plots._figure()
    handle = plots._limit_line(ax, sol, "q*alpha")
    ys = [line.get_ydata()[0] for line in ax.get_lines()]
    assert math.isclose(ys[-1], 150.0, rel_tol=1e-12) and "150 kPa*deg" in handle.get_label()
    assert plots._limit_line(ax, sol, "no such constraint") is None


def test_phase_boundaries_are_labelled():
    sol = synthetic_solution()
    fig, (ax,) = plots._figure()
    runs = plots.phase_runs(sol.timeseries["phase"])
    plots._mark_boundaries(ax, runs, sol.timeseries["time"])
    assert [t.get_text() for t in ax.texts] == ["stage2"]


def test_reentry_runs_get_their_own_figures(tmp_path):
    n = 40
    t = np.linspace(0.0, 2000.0, n)
    planet = Planet()
    ts = {"time": t, "phase": np.array(["entry"] * n), "h": np.linspace(80e3, 25e3, n),
          "lat": np.radians(np.linspace(0.0, 30.0, n)), "lon": np.radians(np.linspace(-100.0, -60.0, n)),
          "alpha": np.radians(np.full(n, 40.0)), "bank": np.radians(np.linspace(-75.0, 0.0, n)),
          "airspeed": np.linspace(7800.0, 760.0, n), "q": np.linspace(100.0, 1.5e4, n),
          "heat_flux": 4e5 * np.sin(np.linspace(0.0, math.pi, n)), "load_factor": np.linspace(0.1, 2.0, n)}
    r = (planet.radius + ts["h"])[:, None] * np.stack([np.cos(ts["lat"]) * np.cos(ts["lon"]),
                                                       np.cos(ts["lat"]) * np.sin(ts["lon"]), np.sin(ts["lat"])], 1)
    ts["r"], ts["v"], ts["m"] = r, np.ones_like(r), np.full(n, 9e4)
    sol = synthetic_solution()
    sol.timeseries = ts
    sol.extra["limits"] = {"max_heat_flux_W_m2": 4e5, "max_q_Pa": None, "max_load_factor_g": 2.5}
    paths = plots.plot_all(sol, tmp_path)
    assert {p.name for p in paths} == {"ground_track.png", "altitude_velocity.png", "alpha_bank.png",
                                       "heating_loads.png", "altitude.png"}
    _nonblank(paths)


def test_eif_figures_draw(tmp_path):
    from types import SimpleNamespace as NS
    t = np.linspace(0.0, 200.0, 50)

    def path(k):
        return NS(dense_time=t, dense_eif={"CD": np.exp(-t / 50) * (k + 1), "CL": np.exp(-t / 80) * (k + 1)})
    hist = [NS(path=path(j), new_samples=[{"time_s": 50.0, "eif_CD": 0.1, "eif_CL": 0.2}]) for j in range(4)]
    lad = NS(eif_history=hist, levels=[NS(initial_eif=path(k), level=NS(name=f"level {k}")) for k in range(5)])
    _nonblank([plots.plot_eif_history(lad, tmp_path / "h.png"), plots.plot_eif_levels(lad, tmp_path / "l.png")])


# --- drawn in worker processes (plots.render) ------------------------------------------------------

def _names(paths):
    return [p.name for p in paths]


def test_workers_draw_the_same_figures_as_this_process(tmp_path):
    sol = synthetic_solution()
    serial = plots.plot_all(sol, tmp_path / "serial", workers=1)
    forked = plots.plot_all(sol, tmp_path / "forked", workers=2)
    assert _names(forked) == _names(serial) == [f for _, f, _ in plots.FIGURES]      # same files, same order
    assert all(p.parent == tmp_path / "forked" for p in forked)
    _nonblank(forked)


def test_a_figure_a_worker_fails_on_is_drawn_again_here(tmp_path, monkeypatch):
    import os
    parent = os.getpid()
    real = plots.plot_mass

    def fails_in_workers(solution, path):
        if os.getpid() != parent:
            raise RuntimeError("worker lost its font")
        return real(solution, path)
    monkeypatch.setattr(plots, "FIGURES", tuple((fails_in_workers if f is real else f, n, k)
                                                for f, n, k in plots.FIGURES))
    paths = plots.plot_all(synthetic_solution(), tmp_path, workers=2)
    assert "mass.png" in _names(paths)
    _nonblank([p for p in paths if p.name == "mass.png"])

    def always_fails(solution, path):
        raise RuntimeError("disk full")
    monkeypatch.setattr(plots, "FIGURES", ((always_fails, "mass.png", ("m",)),) + plots.FIGURES[:2])
    with pytest.raises(RuntimeError, match="disk full"):            # raised here, with its own traceback
        plots.plot_all(synthetic_solution(), tmp_path / "b", workers=2)


def test_a_job_started_early_draws_the_left_out_figure_from_the_later_data(tmp_path, monkeypatch):
    sol = synthetic_solution()
    job = plots.start_figures(sol, workers=2, exclude=("ground_track.png",))
    assert "ground_track.png" not in {n for names, _ in job.tasks for n in names}
    sol.extra["dropped_stages"] = [{"name": "stage1", "impact_lat_deg": 0.5, "impact_lon_deg": 3.0}]
    seen = []
    real = plots.plot_ground_track

    def ground_track(solution, path):
        seen.append(solution.extra["dropped_stages"])
        return real(solution, path)
    monkeypatch.setattr(plots, "FIGURES", tuple((ground_track if f is real else f, n, k) for f, n, k in plots.FIGURES))
    paths = plots.plot_all(sol, tmp_path / "plots", job=job)
    assert _names(paths) == [f for _, f, _ in plots.FIGURES]
    assert all(p.is_file() for p in paths) and seen and seen[0][0]["name"] == "stage1"
    assert not job.directory.exists()                       # its temporary folder is gone


def test_closing_a_job_stops_its_workers(tmp_path):
    job = plots.start_figures(synthetic_solution(), directory=tmp_path, workers=2)
    procs = [p for p, _ in job._children]
    assert len(procs) == (2 if plots.render.fork_safe() else 0)
    job.close()
    assert not any(p.is_alive() for p in procs)


_NICENESS_SCRIPT = """
import os, sys
from pathlib import Path
from mdo_ascent.plots import render
out = Path(sys.argv[1])
def task(d):
    p = d / f"nice_{os.getpid()}"
    p.write_text(str(os.getpriority(os.PRIO_PROCESS, 0)))
    return [p]
job = render.FigureJob([((f"f{i}.png",), task) for i in range(6)], out, workers=2)
for proc, _ in job._children:            # the workers draw every task; this process draws none
    proc.join()
print(os.getpid(), os.getpriority(os.PRIO_PROCESS, 0), len(job._children))
"""


def test_workers_yield_the_cores_to_the_critical_path(tmp_path):
    """A figure worker runs WORKER_NICE below its parent's priority (the simulation, the dropped stages and the
    ladder go first; the figures take what they leave). In a fresh interpreter: pytest-xdist's workers have
    threads, where no job forks."""
    import subprocess
    import sys
    res = subprocess.run([sys.executable, "-c", _NICENESS_SCRIPT, str(tmp_path)], capture_output=True, text=True,
                         check=True)
    parent, prio, workers = (int(v) for v in res.stdout.split())
    if workers == 0 and not sys.platform.startswith("linux"):
        pytest.skip("no forked figure workers on this platform (render.fork_safe)")
    assert workers == 2
    reports = list(tmp_path.glob("nice_*"))
    assert reports and all(int(p.name[5:]) != parent for p in reports)
    assert {int(p.read_text()) for p in reports} == {min(prio + plots.render.WORKER_NICE, 19)}


def _drawn_figure(monkeypatch, func, sol, tmp_path):
    """The matplotlib Figure `func` draws (its _save intercepted)."""
    from mdo_ascent.plots import ascent, base
    got = {}
    for module in (ascent, base):
        monkeypatch.setattr(module, "_save", lambda fig, path: got.__setitem__("fig", fig))
    func(sol, tmp_path / "x.png")
    return got["fig"]


def _red(line):
    return line.get_color() == "red"


def test_burnout_alpha_and_minimum_altitude_limits_are_drawn(monkeypatch, tmp_path):
    """The seed's burnout alpha <= 5 deg (stage1) is a red triangle at stage1's last node and 5 deg on the
    alpha axes (q-alpha and steering figures); its minimum altitude (0 km) a red line on the altitude figure."""
    m, sol = _seed_like()
    ts = sol.timeseries
    ts.update(flight.flight_quantities(ts, m.planet, m.launch))
    sol.extra["constraints"] = CR.constraint_table(m, ts, sol.terminal)
    t_burnout = ts["time"][np.flatnonzero(ts["phase"] == "stage1")[-1]]
    for func, axis in ((plots.plot_q_alpha, 1), (plots.plot_steering, 2)):
        fig = _drawn_figure(monkeypatch, func, sol, tmp_path)
        marks = [ln for ln in fig.axes[axis].get_lines() if _red(ln) and ln.get_marker() == "v"]
        assert len(marks) == 1, func.__name__
        assert marks[0].get_xdata()[0] == t_burnout and marks[0].get_ydata()[0] == pytest.approx(5.0)
        texts = [t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().get_texts()]
        assert "burnout alpha (stage1) limit 5 deg" in texts
    ax = _drawn_figure(monkeypatch, plots.plot_altitude, sol, tmp_path).axes[0]
    lines = [ln for ln in ax.get_lines() if _red(ln) and ln.get_linestyle() == "--"]
    assert len(lines) == 1 and lines[0].get_ydata()[0] == pytest.approx(m.constraints.min_altitude / 1e3)
    # without the constraint entries: no limit drawn
    sol.extra["constraints"] = []
    ax = _drawn_figure(monkeypatch, plots.plot_altitude, sol, tmp_path).axes[0]
    assert not [ln for ln in ax.get_lines() if _red(ln)]


def test_a_later_job_adopts_a_background_jobs_figures(tmp_path, monkeypatch):
    """`start_background` draws tasks in one forked worker while this process works; the answer's job adopts
    them (leaves them out of its own tasks, moves their files in), draws here a figure the worker failed on,
    and closes the background job."""
    import os
    parent = os.getpid()
    sol = synthetic_solution()
    tasks = plots.figure_tasks(sol)
    early_names = {("mass.png",), ("velocity.png",)}

    def fails_in_workers(d):
        if os.getpid() != parent:
            raise RuntimeError("worker lost its font")
        return [plots.plot_velocity(sol, d / "velocity.png")]
    early = [t for t in tasks if t[0] == ("mass.png",)] + [(("velocity.png",), fails_in_workers)]
    monkeypatch.setattr(plots.render, "default_workers", lambda: 2)
    monkeypatch.setattr(plots.render, "fork_safe", lambda: True)     # whatever an earlier test's om.Problem did
    bg = plots.start_background(early)
    assert bg is not None and len(bg._children) == 1
    job = plots.start_figures(sol, workers=2, adopt=[bg])
    assert not {names for names, _ in job.tasks} & early_names          # not drawn twice
    with job:
        paths = job.collect(tmp_path / "plots", tasks)
    assert _names(paths) == [f for _, f, _ in plots.FIGURES]
    _nonblank(paths)
    assert not bg.directory.exists() and not job.directory.exists()     # both closed with the job
    monkeypatch.setattr(plots.render, "default_workers", lambda: 1)
    assert plots.start_background(early) is None                        # one core: nothing to overlap


def test_eif_figures_fit_their_outside_legends_and_colour_bar(tmp_path, monkeypatch):
    """The EIF figures of a ladder (fixed margins, the legends outside the axes measured once: `_outside_legends`)
    on made-up histories: every legend lies right of its axes and inside the figure, left of the colour bar,
    whose labels end inside the figure; a longer level name widens the margin instead of leaving the figure."""
    from types import SimpleNamespace

    from mdo_ascent.plots import ladder as L
    figures = {}
    real_save = L._save

    def keep(fig, path):
        figures[path.name] = fig
        return real_save(fig, path)
    monkeypatch.setattr(L, "_save", keep)
    t = np.linspace(0.0, 450.0, 200)

    def path(scale):
        return SimpleNamespace(dense_time=t, dense_eif={"CD": scale * np.exp(-t / 100.0), "CL": scale * np.sin(t) ** 2})
    hist = [SimpleNamespace(path=path(10.0 ** -j), new_samples=[{"time_s": 100.0 + j, "eif_CD": 0.1, "eif_CL": 0.2}])
            for j in range(6)]
    names = ("4 + J2, thrust at altitude, stability, q-alpha", "5 + EIF adaptive aero sampling, with a name much "
             "longer than any shipped level's")
    ladder = SimpleNamespace(eif_history=hist, levels=[SimpleNamespace(initial_eif=path(1.0 + k),
                                                                      level=SimpleNamespace(name=n))
                                                      for k, n in enumerate(names)])
    L.plot_eif_history(ladder, tmp_path / "eif_history.png")
    L.plot_eif_levels(ladder, tmp_path / "eif_levels.png")
    _nonblank([tmp_path / "eif_history.png", tmp_path / "eif_levels.png"])
    for name, fig in figures.items():
        r = fig.canvas.get_renderer()
        width = fig.bbox.width
        panels = [ax for ax in fig.axes if ax.get_legend() is not None]
        bars = [ax for ax in fig.axes if ax.get_legend() is None]
        assert len(panels) == 2 and len(bars) == (1 if name == "eif_history.png" else 0), name
        for ax in panels:
            leg, box = ax.get_legend().get_window_extent(r), ax.get_window_extent(r)
            assert box.x1 < leg.x0 and leg.x1 <= width, name
            assert ax.get_tightbbox(r).x0 >= 0.0, name          # the tick and axis labels inside the figure
            for bar in bars:
                assert leg.x1 < bar.get_window_extent(r).x0, name
        for bar in bars:
            assert bar.get_tightbbox(r).x1 <= width, name        # the colour bar's tick labels and label


def test_the_package_imports_no_matplotlib_until_a_figure_needs_it():
    """`mdo_ascent.plots` imports its modules at first use: the package, `render` (the workers) and `tasks` (the
    ladder's drawing tasks, built before any draw) import no matplotlib, so a process can start workers that import
    it; the first figure table or plotting function asked for imports it."""
    import subprocess
    import sys
    code = ("import sys\nfrom mdo_ascent import plots\nfrom mdo_ascent.plots import render, tasks\n"
            "t = tasks.surface_tasks('fitted', None, None, None, None)\n"
            "before = 'matplotlib' in sys.modules\n"
            "print(before, len(t), len(plots.FIGURES), 'matplotlib' in sys.modules, plots.plot_altitude.__module__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "0", "12", "True", "mdo_ascent.plots.ascent"]
