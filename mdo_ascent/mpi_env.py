"""Which MPI launch this process is part of (`mpi_launch`), read from what is imported: no MPI import here, so
asking costs nothing where MPI is not used (`trajectory.new_problem` asks for every problem)."""
from __future__ import annotations

import sys


def mpi_launch():
    """None when this process is not one of several MPI ranks; "futures" on rank 0 of a ``python -m
    mpi4py.futures`` launch (the other ranks are its shared pool of workers); "plain" under any other
    multi-rank launch (every rank runs the program)."""
    mpi = sys.modules.get("mpi4py.MPI")          # imported by the mpi4py.futures launcher, never here
    if mpi is None or mpi.COMM_WORLD.Get_size() < 2:
        return None
    core = sys.modules.get("mpi4py.futures._core")
    # mpi4py 4.x: ``python -m mpi4py.futures`` sets the shared pool (SharedPoolCtx) for the whole run; no
    # public accessor of it exists (tests/surrogates/test_user_sources_mpi.py fails if that changes)
    return "futures" if core is not None and getattr(core, "SharedPool", None) is not None else "plain"
