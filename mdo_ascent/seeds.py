"""The one seam for the random seeds the package hands to SMT: Latin-hypercube designs
(`surrogates.sampling.lhs_samples`, hence the mission's ``[surrogates.aero] seed``) and the Kriging
likelihood multistarts (`surrogates.kriging.fit_kriging`: its random start and LHS starts).

`OFFSET` is added to every such integer seed. It is 0 in normal use, so results are reproducible for a given
seed. The test suite's ``--perturb N`` option sets it with `offset` (together with
`guess.perturbed_automatic_guess`), to show that no test depends on where one seed's sampling or multistart
happens to land.
"""
from __future__ import annotations

import contextlib

import numpy as np

#: Added to every integer seed passed to SMT (0: the seeds as given).
OFFSET = 0


def shifted(seed):
    """``seed + OFFSET`` for an integer seed; None (fresh entropy) and a numpy Generator are passed through."""
    if seed is None or isinstance(seed, np.random.Generator):
        return seed
    return int(seed) + OFFSET


@contextlib.contextmanager
def offset(k):
    """While the block runs, every integer seed the package passes to SMT is shifted by ``k``."""
    global OFFSET
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ValueError(f"seed offset must be an integer >= 0, got {k!r}")
    previous = OFFSET
    OFFSET = int(k)
    try:
        yield
    finally:
        OFFSET = previous
