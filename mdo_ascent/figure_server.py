"""The figures of a single solve drawn by a process forked when `mdo-ascent run` starts (`FigureServer`).

The plotting modules and matplotlib's figure machinery take a few tenths of a second to import and to draw a
first figure (fonts, mathtext). A process that solves one problem has the second core idle during the whole
solve, and the import is on its critical path only if this process does it. So the command forks the server
before it imports the trajectory code; the server imports `mdo_ascent.plots`, draws a small figure to warm its
caches, and waits. Then, over a pipe:

* ``early``: the converged answer (pickled, without its parked problem): the server starts drawing every
  figure that does not wait for the simulation (`plots.AFTER_SIMULATION`), in itself and in workers it forks
  (warm, like itself), into a folder of this process, while this process simulates and propagates;
* ``final``: the simulated answer: the rest is drawn, and the server replies with every figure's file name in
  `plots.plot_all`'s order.

This process never imports the plotting modules unless something fails: a server that died, raised, or
answered nothing makes `ServedFigures.write_plots` draw every figure here (`plots.plot_all`), so the files, or
the error with its own traceback, are the serial run's. Linux only, outside MPI, two cores or more
(`forked.fork_safe`, `forked.default_workers`); elsewhere `FigureServer.start` returns None and the command
draws as before.
"""
from __future__ import annotations

import atexit
import copy
import multiprocessing
import pickle
import shutil
import signal
import sys
import tempfile
import traceback
import warnings
from pathlib import Path

from .forked import default_workers, fork_safe, lower_priority

class FigureServer:
    """A forked process holding the plotting modules, drawing the figures of the solutions sent to it."""

    def __init__(self, proc, conn):
        self._proc, self._conn = proc, conn

    @classmethod
    def start(cls):
        """Fork the server (it imports the plotting modules meanwhile); None where it would overlap nothing (one
        core) or where this process may not fork."""
        if not fork_safe() or default_workers() < 2:
            return None
        ctx = multiprocessing.get_context("fork")
        for stream in (sys.stdout, sys.stderr):         # the child must not write the parent's buffered text again
            stream.flush()
        conn, child = ctx.Pipe()
        with warnings.catch_warnings():                 # Python >= 3.12 warns on any fork of a process with threads
            warnings.simplefilter("ignore", DeprecationWarning)
            # not a daemon: a daemon may not fork the figure workers. It ends when this process closes it, or
            # at the end of its pipe when this process is gone
            proc = ctx.Process(target=_serve, args=(child, conn), daemon=False)
            proc.start()
        child.close()
        server = cls(proc, conn)
        # before multiprocessing's own exit handler, which joins every non-daemon child: never wait on a server
        # this process forgot to close
        atexit.register(server.close)
        return server

    def figures(self, solution):
        """Start drawing the figures of `solution` that do not wait for its simulation: a `ServedFigures`."""
        return ServedFigures(self, solution)

    def send(self, message):
        """Send one message; False if the server is gone."""
        try:
            self._conn.send_bytes(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))
            return True
        except (OSError, ValueError, pickle.PicklingError, TypeError, AttributeError):
            return False

    def receive(self):
        """The server's next reply, or None if it is gone."""
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            return None

    def close(self):
        """Stop the server (and its workers, which die with it)."""
        if self._proc is None:
            return
        self.send(None)
        self._proc.join(timeout=2.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        self._conn.close()
        self._proc = None


class ServedFigures:
    """The figures of one solution drawn by a `FigureServer` (a context manager, like `plots.FigureJob`)."""

    def __init__(self, server, solution):
        self._server = server
        self.directory = Path(tempfile.mkdtemp(prefix="mdo-ascent-figures-"))
        self._ok = server.send(("early", _without_problem(solution), str(self.directory)))

    def write_plots(self, solution, plots_dir):
        """The paths of `solution`'s figures in `plots_dir`, in `plots.plot_all`'s order: the server's, moved
        there, or (the server gone or failed) all drawn here."""
        plots_dir = Path(plots_dir)
        reply = None
        if self._ok and self._server.send(("final", _without_problem(solution))):
            reply = self._server.receive()
        if isinstance(reply, tuple) and reply and reply[0] == "done":
            try:
                return self._move(reply[1], plots_dir)
            except OSError:             # a file not there: drawn here, as any figure the server did not give
                pass
        from .plots import plot_all
        return plot_all(solution, plots_dir)

    def _move(self, names, plots_dir):
        missing = [n for n in names if not (self.directory / n).is_file()]
        if missing:
            raise FileNotFoundError(f"figure server: {missing} not written")
        plots_dir.mkdir(parents=True, exist_ok=True)
        out = []
        for name in names:
            dst = plots_dir / name
            shutil.move(self.directory / name, dst)
            out.append(dst)
        return out

    def close(self):
        shutil.rmtree(self.directory, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _without_problem(solution):
    """A shallow copy of `solution` without the om.Problem parked in ``extra`` (for n2.html; it does not pickle
    and no figure reads it)."""
    if "problem" not in getattr(solution, "extra", {}):
        return solution
    out = copy.copy(solution)
    out.extra = {k: v for k, v in solution.extra.items() if k != "problem"}
    return out


def _warm_up(plots):
    """Draw one small figure with the texts every figure has (a title, labels, log-scale ticks) into memory:
    fonts, the mathtext parser and the Agg canvas are then ready, in the server and in the workers it forks."""
    import io
    plots.FIGURES, plots.ladder         # every plotting module now (the package imports them at first use)
    fig, (ax,) = plots._figure(1, height=2.0)
    ax.semilogy([0.0, 1.0], [1e-3, 1.0])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("EIF [-]")
    ax.set_title("warm-up")
    fig.savefig(io.BytesIO(), format="png")


def _serve(conn, parent_end):
    parent_end.close()          # this process's copy of the command's end: the pipe ends when the command does
    signal.signal(signal.SIGINT, signal.SIG_DFL)         # Ctrl-C or a SIGTERM ends the server quietly; the
    signal.signal(signal.SIGTERM, signal.SIG_DFL)        # command's own handlers run in the parent only
    lower_priority()
    from . import plots
    try:
        _warm_up(plots)
    except Exception:  # noqa: BLE001 - a warm-up that fails only costs the first figure its caches
        pass
    early, directory, failed = {}, None, None
    while True:
        try:
            message = pickle.loads(conn.recv_bytes())
        except (EOFError, OSError):
            break
        if message is None:
            break
        try:
            if message[0] == "early":
                _, solution, directory = message
                tasks = [t for t in plots.figure_tasks(solution) if not set(t[0]) & set(plots.AFTER_SIMULATION)]
                with plots.start_tasks(tasks, directory=directory) as job:
                    early = job.collect_tasks(directory, tasks)
            elif message[0] == "final":
                if failed is not None:          # said once the parent asks; it then draws everything itself
                    conn.send(("failed", failed))
                    continue
                _, solution = message
                names = []
                for key, draw in plots.figure_tasks(solution):
                    paths = early[key] if key in early else draw(Path(directory))
                    names += [Path(p).name for p in paths]
                conn.send(("done", names))
        except Exception:  # noqa: BLE001 - the parent draws everything itself and raises the error there
            failed = traceback.format_exc()
            if message[0] == "final":
                try:
                    conn.send(("failed", failed))
                except (OSError, ValueError):
                    break
