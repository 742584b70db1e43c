"""The ``mdo-ascent`` command (also ``python -m mdo_ascent``): a thin layer over mission, trajectory, results.

One module per command, each with ``NAME``, ``add_parser(subparsers)`` and the function it sets as ``func``:
`run` (``mdo-ascent run``: one mission, its results folder), `launch_window` (``mdo-ascent launch-window``:
the day-of-launch wind ensemble) and `schema` (``mdo-ascent schema``: the mission file's JSON Schema);
`_common` and `formatting` hold what they share, `_imports` what the command does about its dependencies'
import-time costs in its own process. `main` maps every outcome to an exit code (`errors.ExitCode`: 0 success,
1 failed, 2 bad input, 3 / 4 launch-window NO-GO / NO VERDICT, 130 / 143 interrupted); the command modules
import the core, never the reverse.
"""
from __future__ import annotations

import sys

from ..errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, ExitCode
from . import launch_window, run, schema
from ._common import (CommandError, _err, _interrupted, _load_error, _one_line, _positive_int,  # noqa: F401
                      default_out_dir)
from .formatting import format_infeasibility, format_levels, format_summary, print_progress
from ._imports import (_ExecWithoutMatplotlib, _HiddenMatplotlib, _headless_matplotlib,  # noqa: F401
                       _jenn_on_first_use, _LoadOnUse, _modopt_driver_without_matplotlib, _no_report_plugins,
                       _quiet_dependency_warnings)
from .run import INSUFFICIENT, OPTIMIZERS, cmd_run, parse_levels

#: the commands: name -> module (``add_parser`` puts its subparser on the command line)
COMMANDS = {run.NAME: run, launch_window.NAME: launch_window, schema.NAME: schema}

__all__ = ["COMMANDS", "CommandError", "EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_OK", "ExitCode", "INSUFFICIENT",
           "OPTIMIZERS", "build_parser", "cmd_run", "default_out_dir", "format_infeasibility", "format_levels",
           "format_summary", "main", "console_main", "parse_levels", "print_progress"]


def build_parser():
    import argparse

    from .. import __version__
    parser = argparse.ArgumentParser(
        prog="mdo-ascent", description="Multi-fidelity launch-vehicle trajectory optimization.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS.values():
        module.add_parser(sub)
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
    _headless_matplotlib()
    _no_report_plugins()
    _modopt_driver_without_matplotlib()
    _jenn_on_first_use()
    from ..outdir import Terminated, handle_sigterm, interrupt_exit_code
    try:
        with handle_sigterm():
            return args.func(args)
    except CommandError as err:         # a command's one-line refusal
        _err(str(err))
        return err.code
    except (KeyboardInterrupt, Terminated) as exc:
        _err(_interrupted(args, exc))
        return interrupt_exit_code(exc)


def console_main():
    """The ``mdo-ascent`` console script and ``python -m mdo_ascent``: `main`, then the process ends without
    Python's teardown of its modules and objects (about 0.7 s after a run that imported OpenMDAO, Dymos, SciPy
    and matplotlib, measured on Delta III). Everything is written and closed by then: stdout and stderr are
    flushed and the atexit handlers (temporary folders, multiprocessing, logging) run first. Never call it
    from a process that has more to do; `main` returns instead."""
    import atexit
    import os
    code = main()
    if "mpi4py.MPI" in sys.modules:     # MPI: the launcher collects every rank's code at MPI's own finalisation
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):     # a closed or broken pipe: nothing more can be said
            pass
    os._exit(int(code or 0))
