"""The ``mdo-ascent`` command (also ``python -m mdo_ascent``): a thin layer over mission, trajectory, results.

A mission with ``[[ladder]]`` levels runs the fidelity ladder (``adaptive.run_ladder``: each level warm
started from the previous one, EIF adaptive sampling at the adaptive levels) unless ``--levels none``;
``--levels 1,2`` picks levels. summary.json then has ``levels`` and ``eif_history``.

Exit codes of ``mdo-ascent run``:

* 0: the optimisation converged;
* 2: the mission file is bad (one line on stderr naming the key), or the vehicle cannot fly the
  mission ("insufficient performance": verdict, best constraint violation, worst constraint);
* 1: the run failed otherwise (optimizer failure without an infeasibility verdict); results are
  still written.
* 2 also, before any solve, for an output location that cannot be used or whose replacement would lose
  files that are not an earlier result (outdir.py);
* 130 / 143: interrupted by SIGINT / SIGTERM (one line; the previous results are untouched).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import re
import sys
import traceback
from pathlib import Path

from .constraint_report import format_constraints

OPTIMIZERS = ("ipopt", "slsqp", "pyoptsparse:SNOPT", "pyoptsparse:IPOPT")
INSUFFICIENT = "insufficient performance"
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _err(msg):
    print(f"mdo-ascent: {msg}", file=sys.stderr)


def _one_line(text):
    return " ".join(str(text).split())


def _positive_int(text):
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return n


def default_out_dir(mission_name):
    """results/<mission name>/ with characters unsafe in a file name replaced by '_'; when that changes the
    name (or the name itself ends like such a suffix), ``-`` and 8 hex digits of the SHA-256 of the exact name
    follow, so distinct names never share a folder: ``results/seed_two_stage``, ``results/Delta_III_GTO-<hash>``."""
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", mission_name).strip("._") or "mission"
    if safe != mission_name or re.search(r"-[0-9a-f]{8}$", safe):
        safe += "-" + hashlib.sha256(mission_name.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return Path("results") / safe


# --- progress ---------------------------------------------------------------------------------

def _fmt(x):
    try:
        return f"{float(x):.6e}"
    except (TypeError, ValueError):
        return "-" if x is None else str(x)


def print_progress(*args, **kwargs):
    """Progress callback for trajectory.solve: one line per iteration.

    Accepts either one mapping (keys ``iteration``, ``objective``, ``infeasibility``, optional
    ``stage``/``message`` and ``objective_value``/``objective_units``/``objective_name``: the objective in
    the mission's units, printed instead of the driver-scaled one), keyword arguments with those names, or positional
    ``(iteration, objective, infeasibility)``.
    """
    if len(args) == 1 and isinstance(args[0], str) and not kwargs:
        print(f"  {args[0]}", flush=True)
        return
    if len(args) == 1 and isinstance(args[0], dict):
        info = dict(args[0])
    else:
        info = dict(zip(("iteration", "objective", "infeasibility"), args))
    info.update(kwargs)
    if "message" in info and "iteration" not in info:
        print(f"  {info['message']}", flush=True)
        return
    stage = f"[{info['stage']}] " if info.get("stage") is not None else ""
    if info.get("objective_value") is not None:       # the objective in the mission's units (final mass, kg)
        obj = (f"{info.get('objective_name', 'objective')} {float(info['objective_value']):.3f} "
               f"{info.get('objective_units', '')}".rstrip())
    else:
        obj = f"objective {_fmt(info.get('objective'))} (scaled)"
    print(f"  {stage}iter {info.get('iteration', '-'):>5}  {obj}"
          f"  infeasibility {_fmt(info.get('infeasibility'))}", flush=True)


# --- reports ----------------------------------------------------------------------------------

def _num(x, fmt):
    return "n/a" if x is None else format(x, fmt)


def format_summary(summary, out_dir):
    """Short human summary of summary.json content."""
    t = summary.get("terminal") or {}
    s = summary.get("simulate_terminal_error") or {}
    if "crossrange_deg" in summary:                 # a reentry run (mdo_ascent.reentry)
        return _format_reentry_summary(summary, out_dir)
    levels = summary.get("levels") or []
    iterations = f"{summary.get('nlp_iterations')} NLP iterations"
    if len(levels) > 1:                 # a ladder: the last level's count, the ladder's, the ladder's wall time
        total = summary.get("nlp_iterations_ladder", sum(lv.get("nlp_iterations", 0) for lv in levels))
        iterations += f" in the last level, {total} in the ladder"
    lines = [
        f"mission      {summary['mission']}: {'converged' if summary['converged'] else 'NOT converged'}"
        + (f" ({summary['message']})" if summary.get("message") else ""),
        f"final mass   {_num(summary.get('final_mass_kg'), '.1f')} kg",
        f"final time   {_num(summary.get('final_time_s'), '.2f')} s"
        f"   ({iterations}, {_num(summary.get('wall_time_s'), '.1f')} s wall)",
        f"orbit        h {_num(t.get('altitude_km'), '.2f')} km, a {_num(t.get('a_km'), '.2f')} km,"
        f" e {_num(t.get('e'), '.5f')}, i {_num(t.get('i_deg'), '.3f')} deg,"
        f" RAAN {_num(t.get('raan_deg'), '.3f')} deg, argp {_num(t.get('argp_deg'), '.3f')} deg",
    ]
    if s:
        lines.append(_format_simulation(s))
    cons = format_constraints(summary.get("constraints") or [])
    if cons:
        lines.append(cons)
    lines.append(f"results in   {out_dir}")
    return "\n".join(lines)


def _format_simulation(s):
    """The explicit simulation's terminal errors in m, m/s, kg and the grid verdict in words."""
    if "error" in s:
        return f"simulation   failed: {s['error']}"
    text = (f"simulation   terminal error {_num(s.get('position_m'), '.3g')} m, {_num(s.get('velocity_m_s'), '.3g')} m/s,"
            f" {_num(s.get('mass_kg'), '.3g')} kg")
    if "adequate" in s:
        text += (f": grid {'adequate' if s['adequate'] else 'NOT adequate'} (thresholds "
                 f"{_num(s.get('threshold_position_m'), '.3g')} m, {_num(s.get('threshold_velocity_m_s'), '.3g')} m/s)")
    return text


def _format_reentry_summary(summary, out_dir):
    t = summary.get("terminal") or {}
    qmax = summary.get("max_heat_flux") or {}
    return "\n".join([
        f"mission      {summary['mission']}: {'converged' if summary['converged'] else 'NOT converged'}"
        + (f" ({summary['message']})" if summary.get("message") else ""),
        f"final time   {_num(summary.get('final_time_s'), '.2f')} s"
        f"   ({summary.get('nlp_iterations')} NLP iterations, {_num(summary.get('wall_time_s'), '.1f')} s wall)",
        f"range        crossrange {_num(summary.get('crossrange_deg'), '.4f')} deg"
        f" ({_num(summary.get('crossrange_km'), '.1f')} km), downrange {_num(summary.get('downrange_km'), '.1f')} km",
        f"heating      max heat flux {_num(qmax.get('BTU/ft**2/s'), '.3f')} BTU/ft^2/s"
        f" ({_num(None if qmax.get('W/m**2') is None else qmax['W/m**2'] / 1e3, '.1f')} kW/m^2)",
        f"terminal     h {_num(t.get('altitude_km'), '.3f')} km, v {_num(t.get('speed_m_s'), '.1f')} m/s,"
        f" fpa {_num(t.get('fpa_deg'), '.3f')} deg",
        f"results in   {out_dir}"])


def format_levels(summary):
    """One line per fidelity level of a ladder run (summary.json ``levels``), or "" without a ladder."""
    levels = summary.get("levels") or []
    if not levels:
        return ""
    lines = [f"{'level':52s} {'seg':>6s} {'final mass kg':>14s} {'conv':>5s} {'NLP it':>7s} {'wall s':>8s} "
             f"{'aero':>5s}"]
    for lv in levels:
        seg = (f"{lv['loop_segments']}->{lv.get('num_segments')}" if lv.get("loop_segments")
               else str(lv.get("num_segments") or "-"))
        lines.append(f"{str(lv.get('name'))[:52]:52s} {seg:>6s} {_num(lv.get('final_mass_kg'), '14.3f')} "
                     f"{'yes' if lv.get('converged') else 'NO':>5s} {lv.get('nlp_iterations', 0):7d} "
                     f"{_num(lv.get('wall_time_s'), '8.1f')} {lv.get('n_aero_samples', 0):5d}"
                     + (f"   ({lv['note']})" if lv.get("note") else ""))
    hist = summary.get("eif_history") or []
    added = sum(len(h.get("new_samples") or []) for h in hist)
    if hist:
        cycles = sum(1 for h in hist if h.get("new_samples"))
        stops = [h["stop"] for h in hist if h.get("stop")]
        lines.append(f"EIF adaptive sampling: {added} samples in {cycles} iterations; "
                     f"stop: {'; then '.join(stops) or '-'}")
    return "\n".join(lines)


def parse_levels(text):
    """--levels: 'all' (None), 'none' (no ladder: the mission's [physics] once), or a comma-separated
    list of 1-based level numbers and/or level names."""
    text = (text or "all").strip()
    if text.lower() == "all":
        return None
    if text.lower() == "none":
        return []
    out = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        out.append(int(item) if item.isdigit() else item)
    if not out:
        raise argparse.ArgumentTypeError(f"expected level numbers or names, got {text!r}")
    return out


def format_infeasibility(report):
    """The 'cannot fly this mission' report."""
    lines = [f"verdict: {report.get('verdict')}",
             f"best constraint violation reached: {_fmt(report.get('max_violation'))}",
             f"worst constraint: {report.get('worst_constraint')}"]
    for d in report.get("details") or []:
        lines.append(f"  {d}")
    return "\n".join(lines)


# --- run --------------------------------------------------------------------------------------

def _apply_overrides(mission, args):
    from .mission import check_run_options
    if args.optimizer is not None:
        mission = dataclasses.replace(
            mission, optimizer=dataclasses.replace(mission.optimizer, name=args.optimizer))
    check_run_options(mission, levels=getattr(args, "levels", None), segments=args.segments)
    if args.segments is not None:
        mission = dataclasses.replace(
            mission, grid=dataclasses.replace(mission.grid, num_segments=args.segments, segments={}, refine=[]))
    return mission


def _load_error(path, err):
    """The one line (exit 2) for a mission file that cannot be used: a MissionError, or anything else that
    reading it raised (never a traceback)."""
    from .mission import MissionError
    if isinstance(err, (MissionError, OSError)):
        msg = _one_line(err)
    else:
        msg = f"cannot read the mission file ({type(err).__name__}: {_one_line(err)})"
    return f"error: {msg}" if str(path) in msg else f"error: {path}: {msg}"


def _n2_problem(solution, mission, args):
    """The problem for n2.html: one parked in solution.extra['problem'], else a freshly set-up one."""
    if args.no_n2:
        return None
    problem = solution.extra.get("problem")
    if problem is not None:
        return problem
    try:
        if getattr(mission, "type", "ascent") == "reentry":
            from .reentry import build_problem
        else:
            from .trajectory import build_problem
        return build_problem(mission, name=f"{default_out_dir(mission.name).name}_n2")
    except Exception as err:  # noqa: BLE001 - the diagram must not cost the run's results
        _err(f"warning: no n2 diagram ({type(err).__name__}: {_one_line(err)})")
        return None


def _check_out(args, out_dir, ladder):
    """The output location (and a ladder's DIR.progress) before solving (outdir.py): False after one line."""
    from .outdir import check_out_dir, check_progress_dir, read_marker
    try:                # what recover did (a restored result, removed leftovers) is said even with --quiet
        out = check_out_dir(out_dir, mission_file=args.mission, say=lambda msg: print(f"  {msg}", flush=True))
        if ladder:
            check_progress_dir(out.with_name(out.name + ".progress"))
    except OSError as err:              # OutDirError, or cleaning up after a killed run failed
        _err(f"error: --out: {_one_line(err)}" if args.out else f"error: {_one_line(err)}")
        return False
    args.out_dir, args.out_existed = out_dir, out.exists()      # for the message of an interrupt (main)
    args.marker_before = read_marker(out)
    args.progress_dir = out_dir.with_name(out_dir.name + ".progress") if ladder else None
    return True


def _interrupted(args, exc):
    """The one line of an interrupted command."""
    import os
    from .outdir import interrupt_name, read_marker
    what = f"interrupted ({interrupt_name(exc)})"
    out = getattr(args, "out_dir", None)
    marker = read_marker(out) if out is not None else None
    if marker is not None and marker != args.marker_before and marker.get("pid") == os.getpid():
        return f"{what} after the results were written to {out}"       # the signal came after the swap
    if out is None:
        return f"{what}; nothing written"
    line = (f"{what}; the previous results in {out} are untouched" if getattr(args, "out_existed", False)
            else f"{what}; no results written to {out}")
    progress = getattr(args, "progress_dir", None)
    if progress is not None and any((Path(progress) / f).is_file() for f in ("aero_samples.csv",
                                                                               "ladder_progress.json")):
        line += f"; the ladder's progress so far is in {progress}/ (--resume reuses its aero samples)"
    return line


def cmd_run(args):
    from .mission import load_mission
    from .outdir import OutDirError, remove_progress_dir
    from .results import read_summary, write_results

    try:
        mission = _apply_overrides(load_mission(args.mission), args)
    except Exception as err:  # noqa: BLE001 - bad input: one line, exit 2, nothing started
        _err(_load_error(args.mission, err))
        return EXIT_BAD_INPUT
    from . import trajectory            # after the mission check: a bad file fails fast
    out_dir = Path(args.out) if args.out else default_out_dir(mission.name)

    levels = getattr(args, "levels", None)
    ladder = bool(getattr(mission, "ladder", None)) and levels != []
    progress_dir = None
    if not _check_out(args, out_dir, ladder):   # before any solve: one line, exit 2
        return EXIT_BAD_INPUT
    if getattr(args, "resume", False) and not ladder:
        _err("error: --resume: only a fidelity-ladder run (the mission's [[ladder]]) leaves samples to resume")
        return EXIT_BAD_INPUT
    print(f"mdo-ascent: {mission.name}: optimizer {mission.optimizer.name}, "
          f"{mission.grid.num_segments} segments per phase"
          + (f", fidelity ladder ({'all' if levels is None else len(levels)} of {len(mission.ladder)} levels)"
             if ladder else ""), flush=True)
    try:
        if ladder:
            from . import adaptive, checkpoint
            try:
                adaptive.select_levels(mission, levels)
            except ValueError as err:
                _err(f"error: --levels: {_one_line(err)}")
                return EXIT_BAD_INPUT
            say = (lambda msg: None) if args.quiet else (lambda msg: print(f"  {msg}", flush=True))
            progress_dir = out_dir.with_name(out_dir.name + ".progress")
            cached = progress_dir / checkpoint.AERO_SAMPLES
            try:                # a python / command source runs only with --allow-code (or a trusted folder)
                source = adaptive.aero_source(mission, allow_code=getattr(args, "allow_code", False),
                                              run_root=adaptive.aero_runs_dir(progress_dir))
            except ValueError as err:           # user_sources.CodeNotAllowed, or a function that cannot be imported
                _err(f"error: {_one_line(err)}")
                return EXIT_BAD_INPUT
            if getattr(args, "resume", False):
                if not cached.is_file():
                    _err(f"error: --resume: no {cached} (no failed ladder run to resume)")
                    return EXIT_BAD_INPUT
                from .surrogates import CachedAeroSource
                source = CachedAeroSource(source, cached)
                say(f"resuming: {source.table.mach.size} aero samples of the failed run from {cached}")
            elif cached.is_file():          # never overwrite samples a failed run paid for
                _err(f"error: {progress_dir}/ holds the aero samples of a failed run: --resume reuses them "
                     "(only new points are evaluated); delete that directory to start afresh")
                return EXIT_BAD_INPUT
            try:
                solution = adaptive.run_ladder(mission, levels=levels, num_segments=args.segments,
                                               progress=say, checkpoint=progress_dir, source=source).solution
            except Exception:
                _err(f"the ladder stopped: its levels, EIF history and aero samples so far are in "
                     f"{progress_dir}/ ({checkpoint.PROGRESS}, {checkpoint.AERO_SAMPLES})")
                raise
        elif getattr(mission, "type", "ascent") == "reentry":
            from . import reentry
            say = (lambda msg: None) if args.quiet else (lambda msg: print(f"  {msg}", flush=True))
            solution = reentry.solve(mission, progress=say)
        else:
            solution = trajectory.solve(mission, progress=None if args.quiet else print_progress,
                                        iteration_progress=None if args.quiet else print_progress,
                                        keep_problem=not args.no_n2)
    except Exception:  # noqa: BLE001 - report and exit 1, as a command should
        traceback.print_exc()
        _err("the optimisation raised an error; no results written")
        return EXIT_FAILED

    try:
        out = write_results(solution, out_dir, mission=mission, problem=_n2_problem(solution, mission, args))
    except OutDirError as err:              # the folder changed during the solve
        _err(f"error: {_one_line(err)}; the solution was not written")
        return EXIT_FAILED
    except Exception as err:  # noqa: BLE001
        _err(f"error: cannot write the results to {out_dir}: {type(err).__name__}: {_one_line(err)}")
        return EXIT_FAILED
    if progress_dir is not None:
        remove_progress_dir(progress_dir)     # all of it is in the results now (only its own files go)
    summary = read_summary(out)
    print(format_summary(summary, out))
    if format_levels(summary):
        print(format_levels(summary))
    if solution.converged:
        return EXIT_OK
    report = solution.infeasibility or {}
    if report.get("verdict") == INSUFFICIENT:
        print(format_infeasibility(report), file=sys.stderr)
        return EXIT_BAD_INPUT
    if report:
        print(format_infeasibility(report), file=sys.stderr)
    _err(f"the optimisation did not converge: {solution.message or 'no message'}")
    return EXIT_FAILED


# --- parser -----------------------------------------------------------------------------------

def build_parser():
    parser = argparse.ArgumentParser(
        prog="mdo-ascent", description="Multi-fidelity launch-vehicle trajectory optimization.")
    from . import __version__
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="optimise the trajectory of one mission file",
                         description="Optimise one mission and write summary.json, timeseries.csv, "
                                     "plots/ and n2.html into the results directory.")
    run.add_argument("mission", metavar="MISSION.toml", help="mission file")
    run.add_argument("--out", metavar="DIR", help="results directory (default: results/<mission name>/)")
    run.add_argument("--optimizer", choices=OPTIMIZERS, help="override the mission's optimizer")
    run.add_argument("--segments", type=_positive_int, metavar="N",
                     help="segments in every phase (replaces the mission's per-phase segments and "
                          "mesh-refinement sequence)")
    run.add_argument("--levels", type=parse_levels, default=None, metavar="LIST",
                     help="fidelity-ladder levels to run, e.g. '1,2,5' or level names (default: all "
                          "[[ladder]] levels of the mission; 'none': solve the mission's [physics] once)")
    run.add_argument("--resume", action="store_true",
                     help="after a failed fidelity-ladder run: take the aero samples it left in DIR.progress/ "
                          "instead of evaluating them again (only new points are evaluated)")
    run.add_argument("--allow-code", action="store_true",
                     help="run the aero code the mission file names ([surrogates.aero] source = \"python\" or "
                          "\"command\"); refused without it unless the file's folder is in MDO_ASCENT_TRUSTED_DIRS")
    run.add_argument("--no-n2", action="store_true", help="do not write the n2.html diagram")
    run.add_argument("-q", "--quiet", action="store_true", help="no per-iteration progress lines")
    run.set_defaults(func=cmd_run)
    from .launch_window import add_parser as _add_launch_window
    _add_launch_window(sub)          # mdo-ascent launch-window (launch_window.cmd_launch_window)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:           # --help, --version, usage errors
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    _quiet_dependency_warnings()
    from .outdir import Terminated, handle_sigterm, interrupt_exit_code
    try:
        with handle_sigterm():
            return args.func(args)
    except (KeyboardInterrupt, Terminated) as exc:
        _err(_interrupted(args, exc))
        return interrupt_exit_code(exc)


#: Warnings of the dependencies that say nothing about the user's run (OpenMDAO 3.45, Dymos 1.15): the
#: model-level DirectSolver always puts the whole model in the iteration (intended here), and Dymos imports
#: OpenMDAO's deprecated INF_BOUND.
_QUIET_WARNINGS = ("The top level group has a nonlinear solver that computes gradients",
                   "The INF_BOUND sentinel in OpenMDAO is deprecated")


def _quiet_dependency_warnings():
    import warnings
    for text in _QUIET_WARNINGS:
        warnings.filterwarnings("ignore", message=text)


if __name__ == "__main__":
    sys.exit(main())
