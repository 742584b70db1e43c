"""``python -m mdo_ascent``: the mdo-ascent command."""
from .cli import console_main

if __name__ == "__main__":      # not when mpi4py.futures' worker ranks import it (docs/method.md, "Under MPI")
    console_main()
