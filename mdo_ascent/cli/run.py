"""``mdo-ascent run MISSION.toml``: optimise one mission and write its results folder.

A mission with ``[[ladder]]`` levels runs the fidelity ladder (``adaptive.run_ladder``: each level warm
started from the previous one, EIF adaptive sampling at the adaptive levels) unless ``--levels none``;
``--levels 1,2`` picks levels. summary.json then has ``levels`` and ``eif_history``.

Exit codes (`errors.ExitCode`): OK when the optimisation converged; BAD_INPUT for a mission file that cannot be
used (one line on stderr naming the key), an output location that cannot be used or whose replacement would lose
files that are not an earlier result (outdir.py), both before any solve, or a vehicle that cannot fly the mission
("insufficient performance": verdict, best constraint violation, worst constraint); FAILED when the run failed
otherwise (the results are still written); SIGINT / SIGTERM when interrupted (the previous results untouched).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import sys
import traceback
from pathlib import Path

from ..errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK
from ._common import CommandError, _err, _load_error, _one_line, _positive_int, _say, default_out_dir
from .formatting import format_infeasibility, format_levels, format_summary, print_progress

NAME = "run"
OPTIMIZERS = ("ipopt", "slsqp", "pyoptsparse:SNOPT", "pyoptsparse:IPOPT")
INSUFFICIENT = "insufficient performance"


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


def add_parser(sub):
    """The ``run`` subcommand on an argparse subparsers object (`cli.build_parser`)."""
    run = sub.add_parser(NAME, help="optimise the trajectory of one mission file",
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
    run.add_argument("--every-level", action="store_true",
                     help="fidelity ladder: every level in order, each warm started from the one before (the "
                          "seed paper's ladder); default: the top non-adaptive level is solved first from the "
                          "guess (the probe), and the levels below it run and start it only if the probe does not "
                          "converge (summary.json and the levels table say which)")
    run.add_argument("--drop-levels", action="store_true", help=argparse.SUPPRESS)    # the default since 24 Dec 2026
    run.add_argument("--no-n2", action="store_true", help="do not write the n2.html diagram")
    run.add_argument("-q", "--quiet", action="store_true", help="no per-iteration progress lines")
    run.set_defaults(func=cmd_run)
    return run


def _apply_overrides(mission, args):
    from ..mission import check_run_options
    if args.optimizer is not None:
        mission = dataclasses.replace(
            mission, optimizer=dataclasses.replace(mission.optimizer, name=args.optimizer))
    check_run_options(mission, levels=getattr(args, "levels", None), segments=args.segments)
    if args.segments is not None:
        mission = dataclasses.replace(
            mission, grid=dataclasses.replace(mission.grid, num_segments=args.segments, segments={}, refine=[]))
    return mission


def _n2_problem(solution, mission, args):
    """The problem for n2.html: one parked in solution.extra['problem'], else a freshly set-up one."""
    if args.no_n2:
        return None
    problem = solution.extra.get("problem")
    if problem is not None:
        return problem
    try:
        if getattr(mission, "type", "ascent") == "reentry":
            from ..reentry import build_problem
        else:
            from ..trajectory import build_problem
        return build_problem(mission, name=f"{default_out_dir(mission.name).name}_n2")
    except Exception as err:  # noqa: BLE001 - the diagram must not cost the run's results
        _err(f"warning: no n2 diagram ({type(err).__name__}: {_one_line(err)})")
        return None


def _check_out(args, out_dir, ladder):
    """The output location (and a ladder's DIR.progress) before solving (outdir.py); CommandError if unusable."""
    from ..outdir import check_out_dir, check_progress_dir, read_marker
    try:                # what recover did (a restored result, removed leftovers) is said even with --quiet
        out = check_out_dir(out_dir, mission_file=args.mission, say=_say(False))
        if ladder:
            check_progress_dir(out.with_name(out.name + ".progress"))
    except OSError as err:              # OutDirError, or cleaning up after a killed run failed
        raise CommandError(f"error: --out: {_one_line(err)}" if args.out else f"error: {_one_line(err)}") from None
    args.out_dir, args.out_existed = out_dir, out.exists()      # for the message of an interrupt (main)
    args.marker_before = read_marker(out)
    args.progress_dir = out_dir.with_name(out_dir.name + ".progress") if ladder else None


def _ladder_source(mission, args, progress_dir):
    """The aero source of a ladder run: the mission's, or with --resume the samples a failed run left."""
    from .. import adaptive, checkpoint
    cached = progress_dir / checkpoint.AERO_SAMPLES
    try:                # a python / command source runs only with --allow-code (or a trusted folder)
        source = adaptive.aero_source(mission, allow_code=getattr(args, "allow_code", False),
                                      run_root=adaptive.aero_runs_dir(progress_dir))
    except ValueError as err:           # user_sources.CodeNotAllowed, or a function that cannot be imported
        raise CommandError(f"error: {_one_line(err)}") from None
    if getattr(args, "resume", False):
        if not cached.is_file():
            raise CommandError(f"error: --resume: no {cached} (no failed ladder run to resume)")
        from ..surrogates import CachedAeroSource
        source = CachedAeroSource(source, cached)
        _say(args.quiet)(f"resuming: {source.table.mach.size} aero samples of the failed run from {cached}")
    elif cached.is_file():          # never overwrite samples a failed run paid for
        raise CommandError(f"error: {progress_dir}/ holds the aero samples of a failed run: --resume reuses them "
                           "(only new points are evaluated); delete that directory to start afresh")
    return source


class _EarlyFigures:
    """The `before_simulation` hook of the solve: start drawing the answer's figures in worker processes
    (`plots.start_figures`) while this process simulates it and a child propagates the dropped stages; the
    figures of the simulation's records (`plots.AFTER_SIMULATION`) are left for `write_results`. ``job`` is the
    `FigureJob` (None until the hook ran); `close` stops it if it was never handed to `write_results`.
    With a ``server`` (`figure_server.FigureServer`, forked when a single solve starts) the job is the server's
    (`figure_server.ServedFigures`) and this process never imports the plotting modules.

    In a ladder run it is also the ladder's ``on_surfaces`` hook (`surfaces`): the surface, wind and
    atmosphere figures are drawn by a background worker (`plots.start_background`) as soon as their data are
    final, on the core the ladder leaves idle, and the answer's job adopts them. The first one (the initial
    surfaces, before the probe) imports no matplotlib here: its worker does; the second one (the final surfaces,
    while the ladder's final solve runs in a child) imports the plotting modules here for the answer's figures."""

    def __init__(self, server=None):
        self.job = None
        self.background = []
        self.server = server

    def __call__(self, solution):
        if self.server is not None:
            self.job = self.server.figures(solution)
            return
        from ..plots import AFTER_SIMULATION, start_figures
        self.job = start_figures(solution, exclude=AFTER_SIMULATION, adopt=self.background)
        self.background = []                # the job closes them now

    def surfaces(self, stage, surrogate, initial, wind, truth, mission=None):
        from .. import plots
        from ..plots.render import start_background     # (neither imports matplotlib: the worker does)
        from ..plots.tasks import surface_tasks
        if stage == "final":        # the ladder's final solve runs meanwhile: the answer's figures' modules now,
            plots.FIGURES, plots.ladder     # here and so in the worker forked next (`plots.__getattr__`)
        job = start_background(surface_tasks(stage, surrogate, initial, wind, truth, mission))
        if job is not None:
            self.background.append(job)

    def close(self):
        if self.job is not None:
            self.job.close()
        for job in self.background:
            job.close()
        self.background = []
        if self.server is not None:
            self.server.close()
            self.server = None


def _solve_ladder(mission, args, levels, progress_dir, figures=None):
    from .. import adaptive, checkpoint
    try:
        adaptive.select_levels(mission, levels)
    except ValueError as err:
        raise CommandError(f"error: --levels: {_one_line(err)}") from None
    source = _ladder_source(mission, args, progress_dir)
    try:
        return adaptive.run_ladder(mission, levels=levels, num_segments=args.segments, progress=_say(args.quiet),
                                   checkpoint=progress_dir, source=source,
                                   drop_levels=not getattr(args, "every_level", False),
                                   keep_problem=not args.no_n2,
                                   before_simulation=figures,
                                   on_surfaces=None if figures is None else functools.partial(
                                       figures.surfaces, mission=mission)).solution
    except Exception:
        _err(f"the ladder stopped: its levels, EIF history and aero samples so far are in "
             f"{progress_dir}/ ({checkpoint.PROGRESS}, {checkpoint.AERO_SAMPLES})")
        raise


def _solve(mission, args, levels, progress_dir, figures=None):
    """The Solution of the ladder (progress_dir given), a reentry or an ascent. figures: the solve's
    `before_simulation` hook (`_EarlyFigures`; not for a reentry)."""
    if progress_dir is not None:
        return _solve_ladder(mission, args, levels, progress_dir, figures)
    if getattr(mission, "type", "ascent") == "reentry":
        from .. import reentry
        return reentry.solve(mission, progress=_say(args.quiet), keep_problem=not args.no_n2)
    from .. import trajectory             # after the mission check: a bad file fails fast
    return trajectory.solve(mission, progress=None if args.quiet else print_progress,
                            iteration_progress=None if args.quiet else print_progress,
                            keep_problem=not args.no_n2, before_simulation=figures)


def _write(solution, out_dir, mission, args, figures=None):
    from ..outdir import OutDirError
    from ..results import write_results
    try:
        return write_results(solution, out_dir, mission=mission, problem=_n2_problem(solution, mission, args),
                             figures=figures)
    except OutDirError as err:              # the folder changed during the solve
        raise CommandError(f"error: {_one_line(err)}; the solution was not written", EXIT_FAILED) from None
    except Exception as err:  # noqa: BLE001
        raise CommandError(f"error: cannot write the results to {out_dir}: {type(err).__name__}: {_one_line(err)}",
                           EXIT_FAILED) from None


def _verdict(solution):
    """The exit code of a written solution (with the infeasibility report on stderr when there is one)."""
    if solution.converged:
        return EXIT_OK
    report = solution.infeasibility or {}
    if report:
        print(format_infeasibility(report), file=sys.stderr)
    if report.get("verdict") == INSUFFICIENT:
        return EXIT_BAD_INPUT
    _err(f"the optimisation did not converge: {solution.message or 'no message'}")
    return EXIT_FAILED


def cmd_run(args):
    from ..mission import load_mission
    from ..outdir import remove_progress_dir
    from ..results import read_summary

    try:
        mission = _apply_overrides(load_mission(args.mission), args)
    except Exception as err:  # noqa: BLE001 - bad input: one line, exit 2, nothing started
        raise CommandError(_load_error(args.mission, err)) from None
    out_dir = Path(args.out) if args.out else default_out_dir(mission.name)
    levels = getattr(args, "levels", None)
    ladder = bool(getattr(mission, "ladder", None)) and levels != []
    _check_out(args, out_dir, ladder)           # before any solve: one line, exit 2
    if getattr(args, "resume", False) and not ladder:
        raise CommandError("error: --resume: only a fidelity-ladder run (the mission's [[ladder]]) leaves samples "
                           "to resume")
    print(f"mdo-ascent: {mission.name}: optimizer {mission.optimizer.name}, "
          f"{mission.grid.num_segments} segments per phase"
          + (f", fidelity ladder ({'all' if levels is None else len(levels)} of {len(mission.ladder)} levels)"
             if ladder else ""), flush=True)
    progress_dir = out_dir.with_name(out_dir.name + ".progress") if ladder else None
    # one BLAS thread for the solve and the outputs, as the ladder already runs: the Kriging predictor's and the
    # simulation's many small solves ran 7x slower per right-hand side with OpenBLAS's 2 threads (docs/drivers.md)
    # (blas.threads imports scipy.linalg first, so the limit reaches SciPy's own OpenBLAS too)
    from .. import blas
    early = _EarlyFigures()         # the figures are drawn while the answer is simulated
    with blas.threads(1):
        try:
            if progress_dir is None:        # one solve: a forked process imports the plotting code meanwhile
                from ..figure_server import FigureServer
                early.server = FigureServer.start()
            try:
                solution = _solve(mission, args, levels, progress_dir, early)
            except CommandError:
                raise
            except Exception:  # noqa: BLE001 - report and exit 1, as a command should
                traceback.print_exc()
                _err("the optimisation raised an error; no results written")
                return EXIT_FAILED
            job, early.job = early.job, None        # write_results takes it over (and closes it)
            if job is None and early.server is not None:    # no hook ran (a reentry, an unconverged solve)
                job = early.server.figures(solution)
            out = _write(solution, out_dir, mission, args, job)
        finally:
            early.close()
    if progress_dir is not None:
        remove_progress_dir(progress_dir)     # all of it is in the results now (only its own files go)
    summary = read_summary(out)
    print(format_summary(summary, out))
    if format_levels(summary):
        print(format_levels(summary))
    return _verdict(solution)
