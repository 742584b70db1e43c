"""One function call in a forked child process while this process goes on (`start`), with the serial call as
the fallback wherever a fork is not possible or the child fails.

Used where two independent pieces of work would otherwise run one after the other on a machine with more
than one core: the dropped stages' propagation beside the explicit simulation (`trajectory.dropped`), the
wind surfaces' fit beside the aero surfaces' (`adaptive.ladder`), C_L's kernel tuning beside C_D's
(`surrogates.kriging_aero`). The child inherits everything in memory (nothing is pickled on the way in); its
result comes back pickled through a pipe. `start_waiting` is the same for work in two parts, the second of which
needs something this process has only later (a message, pickled on the way): the final problem of a coarse EIF
loop built beside the loop, solved once the loop's answer is sent (`adaptive.final`). A child that raises or dies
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

    def __init__(self, fn, args, kwargs, proc=None, conn=None):
        self._call = (fn, args, kwargs)
        self._proc, self._conn = proc, conn
        self.forked = proc is not None          # whether a child was started

    def result(self):
        """The call's value: the child's, or (no child, or the child raised or died) the call made here."""
        if self._proc is not None:
            try:
                ok, value = self._conn.recv()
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
            _stop(self._proc, self._conn)
            self._proc = self._conn = None


def _stop(proc, conn):
    if proc.is_alive():
        proc.kill()
    proc.join()
    conn.close()


def _fork(target, *args):
    """A started child running ``target(conn, *args)`` and this process' end of the pipe (both ways) to it."""
    ctx = multiprocessing.get_context("fork")
    for stream in (sys.stdout, sys.stderr):         # the child must not write the parent's buffered text again
        stream.flush()
    here, there = ctx.Pipe(duplex=True)
    with warnings.catch_warnings():                 # Python >= 3.12 warns on any fork of a process with threads
        warnings.simplefilter("ignore", DeprecationWarning)
        proc = ctx.Process(target=target, args=(there, *args), daemon=True)
        proc.start()
    there.close()
    return proc, here


def _reply(conn, compute):
    """In the child: send (True, compute()), or (False, None) if it raises or its value does not pickle (the
    parent then makes the call itself and raises its own error)."""
    try:
        value = (True, compute())
    except BaseException:  # noqa: BLE001 - see above
        value = (False, None)
    try:
        conn.send(value)
    except Exception:  # noqa: BLE001 - a value that does not pickle
        conn.send((False, None))
    finally:
        conn.close()


def _child(conn, fn, args, kwargs):
    _reply(conn, lambda: fn(*args, **kwargs))


def start(fn, *args, **kwargs):
    """Start ``fn(*args, **kwargs)`` in a forked child where that is possible (`fork_safe`, two or more cores:
    `default_workers`) and return the `Forked` whose `result` gives its value; elsewhere the call is made by
    `result` itself."""
    if not fork_safe() or default_workers() < 2:
        return Forked(fn, args, kwargs)
    return Forked(fn, args, kwargs, *_fork(_child, fn, args, kwargs))


class Waiting:
    """``finish(prepare(*args), message)``, its first part running in a forked child from `start_waiting` on, its
    second once `send` gives it the message (`result` waits for its value); without a child both in `result`."""

    def __init__(self, prepare, finish, args, proc=None, conn=None):
        self._calls = (prepare, finish, args)
        self._proc, self._conn = proc, conn
        self._message, self._sent = None, False
        self.forked = proc is not None          # whether a child was started
        self.from_child = False                 # whether `result` gave the child's value

    def send(self, message):
        """Give the second part its message (the child starts on it at once); `result` then waits for its value."""
        self._message, self._sent = message, True
        if self._proc is not None:
            try:
                self._conn.send(message)
            except OSError:                     # the child is gone: `result` makes the calls here
                self.close()

    def result(self, message=None):
        """The value of ``finish(prepare(*args), message)`` (``message``: the one `send` gave, if it was called):
        the child's, or (no child, or the child raised or died) both calls made here."""
        if not self._sent:
            self.send(message)
        if self._proc is not None:
            try:
                ok, value = self._conn.recv()
            except (EOFError, OSError):         # the child died (or ended early: its part failed)
                ok, value = False, None
            self.close()
            if ok:
                self.from_child = True
                return value
        prepare, finish, args = self._calls
        return finish(prepare(*args), self._message)

    def close(self):
        """Stop the child if it still runs (a caller that no longer wants the result)."""
        if self._proc is not None:
            _stop(self._proc, self._conn)
            self._proc = self._conn = None


def _waiting_child(conn, prepare, finish, args):
    _reply(conn, lambda: finish(prepare(*args), conn.recv()))      # the message read once prepare is done


def start_waiting(prepare, finish, *args):
    """Start ``prepare(*args)`` in a forked child where that is possible (as `start`); the child then waits for the
    message `Waiting.send` (or `Waiting.result`) gives it and returns ``finish(prepared, message)``. Elsewhere, or if
    the child fails, both calls are made by `result` itself (the same value where both parts are deterministic)."""
    if not fork_safe() or default_workers() < 2:
        return Waiting(prepare, finish, args)
    return Waiting(prepare, finish, args, *_fork(_waiting_child, prepare, finish, args))
