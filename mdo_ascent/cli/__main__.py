"""``python -m mdo_ascent.cli``: the mdo-ascent command (as ``python -m mdo_ascent``)."""

from . import console_main

if __name__ == "__main__":      # not when mpi4py.futures' worker ranks import it (docs/method.md, "Under MPI")
    console_main()
