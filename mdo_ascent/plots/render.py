"""Drawing the figures in worker processes, overlapped with whatever the caller does meanwhile.

`start_tasks` (behind `plots.start_figures`) forks one worker per core (Linux, outside MPI): each child inherits the solution as it is in
memory (nothing is pickled), takes the next figure from a shared counter, writes its PNG files into the job's
folder and reports their names over a pipe. `FigureJob.collect` draws any figure the job does not hold (left
out when it started, or one a worker failed on: drawn again here, so its error is raised with its own
traceback), waits for the workers and moves their files into the results folder. The figures are the same
whichever process draws them. Elsewhere (one core, macOS, Windows, under MPI) the job draws every figure in
`collect`, in this process. This process, once done with its own work, takes figures from the counter too.
"""
from __future__ import annotations

import multiprocessing
import shutil
import signal
import sys
import tempfile
import warnings
from pathlib import Path

from ..forked import WORKER_NICE, default_workers, fork_safe, lower_priority  # noqa: F401 - forked.py

#: Figures drawn first by the workers (the slowest: contour grids and the multi-panel figures), so the last
#: figure to finish is a small one.
_FIRST = ("aero_CD.png", "aero_CD_initial.png", "eif_history.png", "eif_levels.png", "trajectory.png",
          "controls.png", "loads.png", "steering.png", "flight_angles.png")


def start_tasks(tasks, *, directory=None, workers=None, exclude=(), adopt=()):
    """Start drawing `tasks` (``[(file names, draw(plots_dir) -> [paths])]``, `plots.figure_tasks`;
    ``exclude``: file names left for `FigureJob.collect` to draw, e.g. a figure whose data are still being
    computed) and return the `FigureJob`. directory: where the workers write (default: a temporary folder the
    job removes). workers: processes (default `default_workers`; 1 or 0: drawn in `collect`). adopt: jobs
    started earlier (`start_background`) whose figures this job's `collect` takes instead of drawing them;
    their names are left out of this job's own tasks, and this job closes them."""
    adopt = [job for job in adopt if job is not None]          # (start_background's None: nothing to adopt)
    adopted = {names for job in adopt for names, _ in job.tasks}
    tasks = [t for t in tasks if not set(t[0]) & set(exclude) and t[0] not in adopted]
    return FigureJob(tasks, directory, default_workers() if workers is None else workers, adopt=adopt)


def start_background(tasks):
    """Start drawing `tasks` in one forked worker while this process goes on with other work (e.g. the ladder's
    figures whose data are final while the ladder still runs: `plots.surface_tasks`), for a later job to
    `adopt`; None where that would not overlap anything (one core, or no fork: see `FigureJob`)."""
    if not tasks or default_workers() < 2 or not fork_safe():
        return None
    return FigureJob(tasks, None, 1, background=True)


class FigureJob:
    """Figures being drawn by worker processes (`start_figures`); a context manager (`close` at exit)."""

    def __init__(self, tasks, directory=None, workers=1, background=False, adopt=()):
        self.tasks = list(tasks)
        self._tmp = None if directory is not None else Path(tempfile.mkdtemp(prefix="mdo-ascent-figures-"))
        self.directory = Path(directory) if directory is not None else self._tmp
        self._children = []
        self._adopted = [job for job in adopt if job is not None]
        n = min(int(workers or 1), len(self.tasks))
        # a background job forks its one worker too: this process is busy with other work meanwhile
        if (n > 1 or (background and n == 1)) and fork_safe():
            self._start(n)

    def _start(self, n):
        ctx = multiprocessing.get_context("fork")
        self._counter = counter = ctx.Value("i", 0)
        self._order = order = sorted(range(len(self.tasks)),
                                     key=lambda i: (not set(self.tasks[i][0]) & set(_FIRST), i))
        self.directory.mkdir(parents=True, exist_ok=True)
        for stream in (sys.stdout, sys.stderr):         # a child must not write the parent's buffered text again
            stream.flush()
        with warnings.catch_warnings():      # Python >= 3.12 warns on any fork of a process with threads
            warnings.simplefilter("ignore", DeprecationWarning)
            for _ in range(n):
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_work, args=(self.tasks, order, counter, self.directory, send),
                                   daemon=True)
                proc.start()
                send.close()
                self._children.append((proc, recv))

    def _reports(self):
        """{task index: file names written} of the tasks the workers drew; waits for them."""
        done = {}
        for proc, recv in self._children:
            while True:
                try:
                    i, names = recv.recv()
                except (EOFError, OSError):
                    break
                if names is not None:
                    done[i] = names
            proc.join()
        return done

    def collect(self, plots_dir, tasks=None):
        """The paths of the figures of `tasks` (default: the job's) in `plots_dir`, in that order: the job's
        figures (moved there from the job's folder) and those it does not hold, drawn here meanwhile."""
        tasks = self.tasks if tasks is None else tasks
        out = self.collect_tasks(plots_dir, tasks)
        return [p for names, _ in tasks for p in out[names]]

    def collect_tasks(self, plots_dir, tasks=None):
        """`collect`, as {file names of a task: [its paths]}."""
        plots_dir = Path(plots_dir)
        tasks = self.tasks if tasks is None else tasks
        index = {t[0]: i for i, t in enumerate(self.tasks)}
        adopted = {t[0]: (job, i) for job in self._adopted for i, t in enumerate(job.tasks)}
        out = {}
        for names, draw in tasks:               # drawn here while the workers draw theirs
            if names not in adopted and (names not in index or not self._children):
                out[names] = draw(plots_dir)
        done = {}
        if self._children:                      # then this process takes figures of the job too
            for i in iter(lambda: _claim(self._counter, self._order), None):
                done[i] = [Path(p).name for p in self.tasks[i][1](self.directory)]
        done.update(self._reports())
        drawn = {id(job): job._reports() for job in self._adopted}     # done long ago, as a rule
        for names, draw in tasks:
            if names in adopted and names not in out:
                job, i = adopted[names]
                files = drawn[id(job)].get(i)
                # not drawn there (no worker, or it failed): drawn here, so an error is raised here
                out[names] = draw(plots_dir) if files is None else [job._move(n, plots_dir) for n in files]
        for names, draw in tasks:
            if names in out:
                continue
            i = index[names]
            if i not in done:                   # a worker failed on it (or died): draw it here
                out[names] = draw(plots_dir)
                continue
            out[names] = [self._move(name, plots_dir) for name in done[i]]
        return out

    def _move(self, name, plots_dir):
        src, dst = self.directory / name, plots_dir / name
        if src != dst:
            plots_dir.mkdir(parents=True, exist_ok=True)
            shutil.move(src, dst)
        return dst

    def close(self):
        """Stop any worker still drawing and remove the job's temporary folder (and those of the jobs it
        adopted)."""
        for job in self._adopted:
            job.close()
        self._adopted = []
        for proc, recv in self._children:
            if proc.is_alive():
                proc.kill()
            proc.join()
            recv.close()
        self._children = []
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _work(tasks, order, counter, directory, send):
    """A worker: draw the next unclaimed task until none is left; report (index, file names or None)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)         # Ctrl-C or a SIGTERM ends a worker, no handler of the
    signal.signal(signal.SIGTERM, signal.SIG_DFL)        # parent's runs here
    lower_priority()
    for i in iter(lambda: _claim(counter, order), None):
        try:
            names = [Path(p).name for p in tasks[i][1](directory)]
        except Exception:  # noqa: BLE001 - the parent draws it again and raises the error itself
            names = None
        send.send((i, names))
    send.close()


def _claim(counter, order):
    """The next task index of `order` nobody has taken (shared `counter`), or None when all are taken."""
    with counter.get_lock():
        k = counter.value
        counter.value += 1
    return order[k] if k < len(order) else None
