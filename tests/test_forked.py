"""`mdo_ascent.forked`: a call in a forked child, with the serial call as the fallback."""
import os
import sys
import time
from pathlib import Path

import pytest

from mdo_ascent import forked

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks only on Linux")


@pytest.fixture
def two_cores(monkeypatch):
    """Two cores and a process that may fork, whatever an earlier test in this worker did: a test's own
    ``om.Problem()`` imports mpi4py, which starts MPI, and `forked.fork_safe` then says no (rightly, for a real
    MPI rank; a single process whose children never call MPI forks safely)."""
    monkeypatch.setattr(forked, "default_workers", lambda: 2)
    monkeypatch.setattr(forked, "fork_safe", lambda: True)


def _pid_and(x):
    return os.getpid(), x * 2


def test_the_child_makes_the_call_and_returns_its_value(two_cores):
    job = forked.start(_pid_and, 21)
    assert job.forked
    pid, value = job.result()
    assert value == 42 and pid != os.getpid()


def test_one_core_makes_the_call_here(monkeypatch):
    monkeypatch.setattr(forked, "default_workers", lambda: 1)
    job = forked.start(_pid_and, 1)
    assert not job.forked and job.result() == (os.getpid(), 2)


def test_a_child_that_raises_or_dies_is_replaced_by_the_call_here(two_cores):
    parent = os.getpid()

    def raises_in_the_child():
        if os.getpid() != parent:
            raise RuntimeError("child only")
        return "parent"

    def dies_in_the_child():
        if os.getpid() != parent:
            os._exit(3)
        return "parent"

    def raises_everywhere():
        raise ValueError("bad wind file")
    assert forked.start(raises_in_the_child).result() == "parent"
    assert forked.start(dies_in_the_child).result() == "parent"
    with pytest.raises(ValueError, match="bad wind file"):      # the serial call's error, raised here
        forked.start(raises_everywhere).result()


def test_close_stops_a_running_child(two_cores):
    job = forked.start(time.sleep, 60)
    proc = job._proc
    t = time.perf_counter()
    job.close()
    assert not proc.is_alive() and time.perf_counter() - t < 10


def test_the_wind_surfaces_fitted_in_children_are_the_serial_fit(two_cores, monkeypatch):
    """What the ladder starts (`adaptive.sources.start_wind_model`: the speed's and the direction's SCVR tunings in
    a forked child each, `KrigingWindProfile.start`) comes back, pickled, as the same surfaces: the same chosen
    kernels, speed and direction (and derivatives) as the fit made here, in the placeholder object the job held
    from its start; on one core the same calls are made by `result`, with the same surfaces again."""
    import numpy as np

    from mdo_ascent.adaptive.sources import start_wind_model, wind_model
    from mdo_ascent.mission import load_mission
    from mdo_ascent import blas
    m = load_mission(Path(__file__).resolve().parents[1] / "problems" / "seed_two_stage.toml")
    h = np.linspace(0.0, 30e3, 41)
    with blas.threads(1):               # as in the ladder (two OpenBLAS threads make the small solves crawl)
        here = wind_model(m)
        job = start_wind_model(m)
        assert job.forked and len(job.job._jobs) == 2 and all(j.forked for j in job.job._jobs.values())
        placeholder = job.profile               # what a problem may hold meanwhile: empty until the result
        assert not placeholder.__dict__
        fits = [job.result()]
        assert fits[0][0] is placeholder
        monkeypatch.setattr(forked, "default_workers", lambda: 1)
        job = start_wind_model(m)
        assert not job.forked
        fits.append(job.result())
    for child, secs in fits:
        assert secs > 0.0
        chosen = [{k: (c.poly, c.corr, c.theta_bounds, c.theta, c.max_abs_scvr) for k, c in
                   ((k, r.chosen) for k, r in fit.tuning.items())} for fit in (child, here)]
        assert chosen[0] == chosen[1] and set(chosen[0]) == {"speed", "direction"}
        for name in ("speed", "dspeed_dh", "d2speed_dh2", "direction", "ddirection_dh", "d2direction_dh2",
                     "speed_std", "direction_std"):
            np.testing.assert_array_equal(getattr(child, name)(h), getattr(here, name)(h), err_msg=name)


def _prepare(x):
    return {"pid": os.getpid(), "x": x}


def _finish(prepared, message):
    return prepared["pid"], os.getpid(), prepared["x"] + message


def test_start_waiting_prepares_in_the_child_and_finishes_with_the_message(two_cores):
    """`forked.start_waiting`: the first part runs in the child at once, the second there once `result` sends the
    message; the value comes back; one core: both parts here, the same value."""
    job = forked.start_waiting(_prepare, _finish, 40)
    assert job.forked and not job.from_child
    pid_prepare, pid_finish, value = job.result(2)
    assert value == 42 and pid_prepare == pid_finish != os.getpid() and job.from_child


def test_start_waiting_on_one_core_or_after_a_failed_child_makes_both_calls_here(two_cores, monkeypatch):
    parent = os.getpid()

    def prepare_dies(x):
        if os.getpid() != parent:
            os._exit(3)
        return _prepare(x)

    def finish_raises(prepared, message):
        if os.getpid() != parent:
            raise RuntimeError("child only")
        return _finish(prepared, message)

    for prepare, finish in ((prepare_dies, _finish), (_prepare, finish_raises)):
        job = forked.start_waiting(prepare, finish, 1)
        assert job.forked
        assert job.result(2) == (parent, parent, 3) and not job.from_child
    monkeypatch.setattr(forked, "default_workers", lambda: 1)
    job = forked.start_waiting(_prepare, _finish, 1)
    assert not job.forked and job.result(2) == (parent, parent, 3)
    job = forked.start_waiting(_prepare, _finish, 1)
    job.close()                                     # nothing to stop: no child
