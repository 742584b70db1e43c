"""One function call in a forked child process while this process goes on (`start`), with the serial call as
the fallback wherever a fork is not possible or the child fails.

Used where two independent pieces of work would otherwise run one after the other on a machine with more
than one core: the dropped stages' propagation beside the explicit simulation (`trajectory.dropped`), the
wind surfaces' fit beside the aero surfaces' (`adaptive.ladder`). The child inherits everything in memory
(nothing is pickled on the way in); its result comes back pickled through a pipe. A child that raises or dies
is not an error here: `Forked.result` then calls the function in this process, so the result, or the
exception with its own traceback, is the serial call's.

`fork_safe` and `default_workers` say where forking is allowed: Linux (macOS' system libraries are not
fork-safe), not an MPI rank (a forked rank is undefined behaviour), more than one core.
"""
from __future__ import annotations

import multiprocessing
import os
import sys
import warnings


#: how much a forked helper that only fills idle cores (a figure worker, the figure server) lowers its
#: scheduling priority (``os.nice``): the work on the critical path (the ladder, the explicit simulation, the
#: dropped stages) keeps its core
WORKER_NICE = 10


def lower_priority():
    """This process at `WORKER_NICE` below its parent's priority (where ``os.nice`` exists)."""
    try:
        os.nice(WORKER_NICE)
    except (AttributeError, OSError):       # pragma: no cover - no nice here: the same work, later
        pass


def fork_safe():
    """Whether this process may fork workers: Linux (macOS' system libraries are not fork-safe), and not an
    MPI rank (a forked rank is undefined behaviour)."""
    if not sys.platform.startswith("linux") or "fork" not in multiprocessing.get_all_start_methods():
        return False
    mpi = sys.modules.get("mpi4py.MPI")
    return not (mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized())


def default_workers():
    """Worker processes a job uses: the cores this process may run on, 1 where it may not fork."""
    return len(os.sched_getaffinity(0)) if fork_safe() else 1


class Forked:
    """A call of ``fn(*args, **kwargs)`` running in a forked child (`start`), or deferred to `result` when no
    child was started."""

    def __init__(self, fn, args, kwargs, proc=None, recv=None):
        self._call = (fn, args, kwargs)
        self._proc, self._recv = proc, recv
        self.forked = proc is not None          # whether a child was started

    def result(self):
        """The call's value: the child's, or (no child, or the child raised or died) the call made here."""
        if self._proc is not None:
            try:
                ok, value = self._recv.recv()
            except (EOFError, OSError):         # the child died
                ok, value = False, None
            self.close()
            if ok:
                return value
        fn, args, kwargs = self._call
        return fn(*args, **kwargs)

    def close(self):
        """Stop the child if it still runs (a caller that no longer wants the result)."""
        if self._proc is not None:
            if self._proc.is_alive():
                self._proc.kill()
            self._proc.join()
            self._recv.close()
            self._proc = self._recv = None


def _child(send, fn, args, kwargs):
    try:
        value = (True, fn(*args, **kwargs))
    except BaseException:  # noqa: BLE001 - the parent makes the call itself and raises its own error
        value = (False, None)
    try:
        send.send(value)
    except Exception:  # noqa: BLE001 - a result that does not pickle: the parent makes the call
        send.send((False, None))
    finally:
        send.close()


def start(fn, *args, **kwargs):
    """Start ``fn(*args, **kwargs)`` in a forked child where that is possible (`fork_safe`, two or more cores:
    `default_workers`) and return the `Forked` whose `result` gives its value; elsewhere the call is made by
    `result` itself."""
    if not fork_safe() or default_workers() < 2:
        return Forked(fn, args, kwargs)
    ctx = multiprocessing.get_context("fork")
    for stream in (sys.stdout, sys.stderr):         # the child must not write the parent's buffered text again
        stream.flush()
    recv, send = ctx.Pipe(duplex=False)
    with warnings.catch_warnings():                 # Python >= 3.12 warns on any fork of a process with threads
        warnings.simplefilter("ignore", DeprecationWarning)
        proc = ctx.Process(target=_child, args=(send, fn, args, kwargs), daemon=True)
        proc.start()
    send.close()
    return Forked(fn, args, kwargs, proc, recv)
