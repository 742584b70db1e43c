"""Results of one run on disk: summary.json, timeseries.csv, plots/, n2.html and report.html, written atomically.

``write_results`` builds the whole directory under a temporary sibling name and swaps it in with
renames, so a run that fails (or is interrupted) while writing leaves the previous results untouched
and no half-written directory behind. Only an absent or empty directory or an earlier result of this tool
(marker ``.mdo-ascent-result``) is ever replaced: outdir.py.

Layout of ``DIR``::

    summary.json      converged, final mass/time, terminal orbit, simulate error, phases, ...
    timeseries.csv    one row per node, phases concatenated; the header carries the units; ``segment`` and
                      ``node`` (within the phase) tell the two rows of a node shared by two segments apart;
                      an ascent's columns `CSV_COLUMNS`, a reentry's `REENTRY_CSV_COLUMNS`
    plots/*.png       see plots/ (the package)
    n2.html           OpenMDAO N2 diagram of the problem (when a problem is given)
    report.html       one self-contained page: summary, constraints, events, dropped stages, every figure,
                      the mission file, versions (report.py)
    aero_samples.csv  a fidelity-ladder run: every aero sample, initial design and EIF (checkpoint.py)
    .mdo-ascent-result  the marker: tool, version, mission, time, pid, the files written (outdir.py)
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import warnings
from pathlib import Path

import numpy as np

from . import __version__, outdir
from .checkpoint import AERO_SAMPLES, write_aero_samples
from .constants import G0
from .flight import airspeed, segment_and_node
from .report import REPORT, write_report

SUMMARY = "summary.json"
TIMESERIES = "timeseries.csv"
PLOTS = "plots"
N2 = "n2.html"

TERMINAL_KEYS = ("altitude_km", "a_km", "e", "i_deg", "raan_deg", "argp_deg")
_EXTRA_PASSTHROUGH = ("constraints", "events", "dropped_stages", "levels", "eif_history", "nlp_iterations_ladder", "solved_level",
                      # reentry runs (mdo_ascent.reentry.extract_solution)
                      "crossrange_deg", "crossrange_km", "downrange_km", "max_heat_flux", "heat_load",
                      "final_latitude_deg", "final_longitude_deg", "max_q_kPa", "max_load_factor_g")
_EXTRA_SKIP = ("problem", "solved_physics")  # live objects a caller may park in Solution.extra; in mission_details


# --- JSON ------------------------------------------------------------------------------------

def to_jsonable(x):
    """Recursively convert to JSON-ready Python: NumPy scalars/arrays, dataclasses, paths; NaN/inf -> None."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return to_jsonable(dataclasses.asdict(x))
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (complex, np.complexfloating)):
        return to_jsonable(x.real) if x.imag == 0 else str(x)
    if isinstance(x, (float, np.floating)):
        f = float(x)
        return f if math.isfinite(f) else None
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return repr(x)


def _phase_dict(p):
    get = p.get if isinstance(p, dict) else lambda k: getattr(p, k)
    return {"name": get("name"), "t_start_s": get("t_start"), "t_end_s": get("t_end"),
            "m_start_kg": get("m_start"), "m_end_kg": get("m_end")}


def _mission_dict(mission, solution=None):
    """The mission's identity; ``physics`` is that of the solve that produced the answer (a ladder's last
    level, ``extra['solved_physics']``), ``file_physics`` the file's [physics] when that differs."""
    solved = (solution.extra.get("solved_physics") if solution is not None else None) or mission.physics
    out = {"file": mission.source, "type": mission.type, "description": mission.description,
           "optimizer": mission.optimizer.name, "physics": solved, "grid": mission.grid}
    if to_jsonable(solved) != to_jsonable(mission.physics):
        out["file_physics"] = mission.physics
    return out


def summary_dict(solution, mission=None):
    """The content of summary.json (already JSON-ready)."""
    terminal = {k: solution.terminal.get(k) for k in TERMINAL_KEYS}
    terminal.update({k: v for k, v in solution.terminal.items() if k not in terminal})
    out = {
        "mission": solution.mission,
        "converged": bool(solution.converged),
        "message": solution.message,
        "final_mass_kg": solution.final_mass,
        "final_time_s": solution.final_time,
        "nlp_iterations": solution.nlp_iterations,
        "wall_time_s": solution.wall_time,
        "terminal": terminal,
        "simulate_terminal_error": solution.simulate_terminal_error,
        "phases": [_phase_dict(p) for p in solution.phases],
    }
    if solution.infeasibility is not None:
        out["infeasibility"] = solution.infeasibility
    extra = dict(solution.extra)
    for key in _EXTRA_PASSTHROUGH:
        if key in extra:
            out[key] = extra.pop(key)
    extra = {k: v for k, v in extra.items() if k not in _EXTRA_SKIP}
    if extra:
        out["extra"] = extra
    if mission is not None:
        out["mission_details"] = _mission_dict(mission, solution)
    out["mdo_ascent_version"] = __version__
    return to_jsonable(out)


def read_summary(results_dir):
    """summary.json of a results directory, as a dict (nulls where the run had NaN)."""
    with open(Path(results_dir) / SUMMARY, encoding="utf-8") as f:
        return json.load(f)


# --- timeseries.csv --------------------------------------------------------------------------

def _vector(key, unit, names):
    return [(f"{n} [{unit}]", key, j) for j, n in enumerate(names)]


# (header, timeseries key, column of an (n,3) array or None); derived columns below
CSV_COLUMNS = (
    [("time [s]", "time", None), ("phase", "phase", None)]
    + _vector("r", "m", ("x", "y", "z"))
    + _vector("v", "m/s", ("vx", "vy", "vz"))
    + [("altitude [m]", "h", None), ("mass [kg]", "m", None), ("mach [-]", "mach", None),
       ("alpha [deg]", "alpha_deg", None), ("q [Pa]", "q", None), ("thrust [N]", "thrust", None)]
    + _vector("w", "1/s", ("wx", "wy", "wz"))
    + _vector("u", "-", ("ux", "uy", "uz"))
    + [("airspeed [m/s]", "airspeed", None)]
    # flight quantities (flight.py) and the model's own outputs
    + [("segment [-]", "segment", None), ("node [-]", "node", None),
       ("lat [deg]", "lat_deg", None), ("lon [deg]", "lon_deg", None), ("downrange [km]", "downrange_km", None),
       ("fpa_inertial [deg]", "fpa_inertial_deg", None), ("fpa_relative [deg]", "fpa_relative_deg", None),
       ("heading_inertial [deg]", "heading_inertial_deg", None),
       ("heading_relative [deg]", "heading_relative_deg", None),
       ("thrust_pitch [deg]", "thrust_pitch_deg", None), ("thrust_yaw [deg]", "thrust_yaw_deg", None),
       ("a_axial [g]", "a_axial_g", None), ("a_lateral [g]", "a_lateral_g", None),
       ("q_alpha [kPa*deg]", "q_alpha_kPa_deg", None), ("CD [-]", "CD", None), ("CL [-]", "CL", None),
       ("rho [kg/m**3]", "rho", None), ("p [Pa]", "p", None), ("heat_flux [W/m**2]", "heat_flux", None),
       ("W [-]", "W", None)]
)
#: a reentry run's columns (mdo_ascent.reentry: a timeseries with a bank angle): the ECI states, the flight
#: quantities (reentry.extract.flight_columns: downrange and crossrange along / across the entry heading's
#: great circle), the controls, the air data, heating and loads
REENTRY_CSV_COLUMNS = (
    [("time [s]", "time", None), ("phase", "phase", None), ("segment [-]", "segment", None),
     ("node [-]", "node", None)]
    + _vector("r", "m", ("x", "y", "z"))
    + _vector("v", "m/s", ("vx", "vy", "vz"))
    + [("altitude [m]", "h", None), ("mass [kg]", "m", None),
       ("lat [deg]", "lat_deg", None), ("lon [deg]", "lon_deg", None), ("downrange [km]", "downrange_km", None),
       ("crossrange [km]", "crossrange_km", None), ("airspeed [m/s]", "airspeed", None),
       ("fpa_inertial [deg]", "fpa_inertial_deg", None), ("fpa_relative [deg]", "fpa_relative_deg", None),
       ("heading_inertial [deg]", "heading_inertial_deg", None),
       ("heading_relative [deg]", "heading_relative_deg", None),
       ("alpha [deg]", "alpha_deg", None), ("bank [deg]", "bank_deg", None), ("mach [-]", "mach", None),
       ("q [Pa]", "q", None), ("rho [kg/m**3]", "rho", None), ("CD [-]", "CD", None), ("CL [-]", "CL", None),
       ("heat_flux [W/m**2]", "heat_flux", None), ("heat_load [J/m**2]", "heat_load", None),
       ("load_factor [g]", "load_factor", None)]
)
#: columns written as integers
_INT_COLUMNS = ("segment", "node")


def csv_columns(ts):
    """The timeseries.csv columns of a timeseries: `REENTRY_CSV_COLUMNS` for a reentry run (a bank angle),
    `CSV_COLUMNS` otherwise."""
    return REENTRY_CSV_COLUMNS if "bank" in ts else CSV_COLUMNS


def _derived(ts):
    """Columns computed from the timeseries: alpha in degrees, airspeed from v_rel when not given, loads in g,
    q*alpha in kPa*deg, segment and node when the solution lacks them."""
    out = {}
    for key in ("alpha", "bank"):
        if key in ts:
            out[f"{key}_deg"] = np.degrees(np.asarray(ts[key], dtype=float))
    if "airspeed" in ts or "v_rel" in ts:
        out["airspeed"] = airspeed(ts)
    for key in ("a_axial", "a_lateral"):
        if key in ts:
            out[f"{key}_g"] = np.asarray(ts[key], dtype=float) / G0
    if "q_alpha" in ts:
        out["q_alpha_kPa_deg"] = np.degrees(np.asarray(ts["q_alpha"], dtype=float)) * 1e-3
    for key in ("lat", "lon"):              # a reentry run: geocentric angles in rad (reentry.py)
        if key in ts and f"{key}_deg" not in ts:
            out[f"{key}_deg"] = np.degrees(np.asarray(ts[key], dtype=float))
    if "segment" not in ts and "phase" in ts and "time" in ts:
        out["segment"], out["node"] = segment_and_node(ts["time"], ts["phase"])
    return out


def _column(ts, key, j, n):
    """One CSV column of length n (NaN when the timeseries lacks the key)."""
    if key not in ts:
        return np.full(n, np.nan)
    a = np.asarray(ts[key])
    if a.shape[0] != n:
        raise ValueError(f"timeseries[{key!r}] has {a.shape[0]} rows, timeseries['time'] has {n}")
    return a[:, j] if j is not None else a.reshape(n)


def write_timeseries_csv(solution, path):
    """One row per node; column headers name the units. Missing quantities are written as nan."""
    ts = dict(solution.timeseries)
    n = len(ts.get("time", ()))
    ts.update(_derived(ts))
    columns = csv_columns(ts)
    cols = [_column(ts, key, j, n) for _, key, j in columns]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([h for h, _, _ in columns])
        for i in range(n):
            w.writerow([str(c[i]) if key == "phase" else str(int(c[i])) if key in _INT_COLUMNS
                        else repr(float(c[i])) for c, (_, key, _) in zip(cols, columns)])
    return Path(path)


def read_timeseries_csv(path):
    """timeseries.csv as {header: array} (phase as str, everything else float)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cols = list(zip(*body)) if body else [()] * len(header)
    return {h: np.array(c, dtype=str if h == "phase" else int if h.split(" ")[0] in _INT_COLUMNS else float)
            for h, c in zip(header, cols)}


def plot_all(solution, plots_dir, *, job=None):
    """The figures of `solution` in `plots_dir` (their paths, in `plots.plot_all`'s order): collected from `job`
    (a `figure_server.ServedFigures`: its ``write_plots``; a `plots.FigureJob`: `plots.plot_all` with it) or
    drawn. The plotting modules are imported here only: a process whose figures the figure server draws never
    imports them."""
    served = getattr(job, "write_plots", None)
    if served is not None:
        return served(solution, plots_dir)
    from .plots import plot_all as draw
    return draw(solution, plots_dir, job=job)


# --- the directory ---------------------------------------------------------------------------

def _write_n2(problem, path):
    """N2 diagram; a failure is a warning (returned as text), never a lost run."""
    import openmdao.api as om
    try:
        with warnings.catch_warnings():
            # the min/max of an all-NaN output (the Kriging s' a solved problem does not compute where nothing
            # reads it: kriging_aero.unread_std_off) is NaN in the diagram, which says so once per variable
            warnings.filterwarnings("ignore", message="All-NaN slice encountered")
            # OpenMDAO 3.45 spells it show_browser (not display_in_browser)
            om.n2(problem, outfile=str(path), show_browser=False, display_in_notebook=False)
        return None
    except Exception as err:  # noqa: BLE001 - the diagram is a nicety, the results are not
        msg = f"n2 diagram not written: {type(err).__name__}: {err}"
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
        return msg


def _write_contents(solution, d, mission, problem, figures=None):
    """Everything but the marker into `d`. The figures are drawn in worker processes (plots.start_figures, or
    the job `figures` the caller started: a `plots.FigureJob`, or a `figure_server.ServedFigures`, whose
    process imported the plotting modules instead of this one) while this process writes timeseries.csv, the
    aero samples and n2.html; `plot_all` collects them."""
    files = {"timeseries": TIMESERIES}
    if figures is None:
        from .plots import start_figures
        figures = start_figures(solution, directory=d / PLOTS)
    with figures as job:
        write_timeseries_csv(solution, d / TIMESERIES)
        ladder = solution.figure_data
        if getattr(ladder, "surrogate", None) is not None:       # a ladder run (adaptive.LadderResult)
            initial = getattr(ladder, "initial_surrogate", None)
            source = getattr(ladder, "source", None)
            write_aero_samples(ladder.surrogate, d / AERO_SAMPLES, initial.n_samples if initial is not None else 0,
                               source.unused() if hasattr(source, "unused") else None)
            files["aero_samples"] = AERO_SAMPLES
        if problem is not None:
            err = _write_n2(problem, d / N2)
            files["n2"] = N2 if err is None else None
            if err is not None:
                files["n2_error"] = err
        files["plots"] = [p.relative_to(d).as_posix() for p in plot_all(solution, d / PLOTS, job=job)]
    summary = summary_dict(solution, mission)
    files["report"] = REPORT
    summary["files"] = files
    write_report(d / REPORT, summary, [d / p for p in files["plots"]],
                 mission_file=getattr(mission, "source", None))
    with open(d / SUMMARY, "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=2, allow_nan=False)
        f.write("\n")


def _swap_in(tmp, out, carry=()):
    """Replace `out` by `tmp` with two renames; on failure put the old directory back. ``carry``: entries of
    the old directory that move into the new one (another command's results, outdir.carried_entries).
    SIGINT/SIGTERM are held back meanwhile, so a caught signal never leaves DIR missing (a SIGKILL between
    the renames leaves the old results in ``.NAME.old-<pid>-*``, which outdir.recover puts back)."""
    with outdir.signals_deferred():
        old = None
        if os.path.lexists(out):
            old = outdir.temp_path(out, "old")
            os.rename(out, old)
        try:
            os.rename(tmp, out)
        except BaseException:
            if old is not None:
                os.rename(old, out)
            raise
        if old is not None and old.is_symlink():
            old.unlink()                     # DIR was a link: drop the link, never the linked results
        elif old is not None:
            kept = False
            for name in carry:
                try:
                    if os.path.lexists(old / name) and not os.path.lexists(out / name):
                        os.rename(old / name, out / name)
                except OSError:
                    kept = True          # the old folder stays, outdir.recover carries it over next time
            if not kept:
                shutil.rmtree(old, ignore_errors=True)


def write_results(solution, out_dir, *, mission=None, problem=None, say=None, figures=None):
    """Write summary.json, timeseries.csv, plots/ (and n2.html if `problem` is given) into `out_dir`.

    figures: a `plots.FigureJob` the caller started on `solution` (`plots.start_figures`, e.g. right after the
    solve, overlapped with the simulation); its figures are collected, those it left out drawn, and it is
    closed. Without it the figures are drawn in worker processes while the other files are written.

    Atomic: everything goes into a hidden temporary sibling directory first, then replaces `out_dir`.
    If anything fails before the swap, the temporary directory is removed and an existing `out_dir`
    is left as it was. `out_dir` is replaced only when that loses nothing but an earlier result of this
    tool (`outdir.check_out_dir`; otherwise `outdir.OutDirError` and nothing is written); the marker
    ``.mdo-ascent-result`` is written with every result. Returns the results directory as a Path.
    """
    try:
        out = outdir.check_out_dir(out_dir, mission_file=getattr(mission, "source", None), say=say)
        carry = outdir.carried_entries(out) if out.is_dir() else []
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = outdir.temp_path(out, "tmp")
        tmp.mkdir()
    except BaseException:
        if figures is not None:
            figures.close()             # the caller's job stops with the write it was started for
        raise
    try:
        _write_contents(solution, tmp, mission, problem, figures)
        outdir.write_marker(tmp, outdir.RUN, mission_name=solution.mission,
                            mission_file=getattr(mission, "source", None))
        _swap_in(tmp, out, carry)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
