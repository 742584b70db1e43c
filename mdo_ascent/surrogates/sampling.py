"""Initial designs of experiments: Latin hypercube samples (seed Sec. IV and VI.A).

The seed samples the aerodynamic data "via Latin Hypercube over the range 0 < alpha < 10 deg and
0 < M < 3.0" with 50 points. `lhs_samples` wraps SMT's ``LHS`` with the 'ese' criterion (enhanced stochastic
evolutionary optimisation of the maximin / phi_p space-filling measure, Jin et al. 2005): of SMT's criteria it
gives the best-spread design (on 50 x 2 points the smallest scaled pairwise distance is about 0.10, against
0.03-0.04 for 'center' and 'maximin'), for about 0.15 s. Kriging conditions better on well-spread
points. The design is reproducible: the same ``seed`` gives the same points (shifted by `seeds.OFFSET`,
0 unless the test suite perturbs it).
"""
from __future__ import annotations

import numpy as np
from smt.sampling_methods import LHS

from mdo_ascent import constants as C
from mdo_ascent import seeds

AERO_INITIAL_SAMPLES = 50
"""Seed Sec. VI.A: 50 initial aerodynamic samples."""
AERO_BOUNDS = ((0.0, 3.0), (0.0, 10.0 * C.DEG))
"""Seed Sec. VI.A sample box: Mach in (0, 3), alpha in (0, 10 deg), alpha in rad."""
LHS_CRITERIA = ("ese", "maximin", "m", "center", "c", "centermaximin", "cm", "correlation", "corr")


def lhs_samples(n=AERO_INITIAL_SAMPLES, bounds=AERO_BOUNDS, seed=0, criterion="ese"):
    """A Latin hypercube of ``n`` points in the box ``bounds`` ((lo, hi) per dimension), shape (n, dim).

    Defaults: the seed's initial aero design, 50 points, columns (Mach, alpha in rad). Reproducible for a
    given integer ``seed``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"option 'n' must be an integer >= 2, got {n!r}")
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ValueError(f"option 'bounds' must be a sequence of (lower, upper) pairs, got {bounds!r}")
    if not (np.all(np.isfinite(b)) and np.all(b[:, 1] > b[:, 0])):
        raise ValueError(f"option 'bounds' needs finite lower < upper in every dimension, got {bounds!r}")
    if criterion not in LHS_CRITERIA:
        raise ValueError(f"option 'criterion' must be one of {LHS_CRITERIA}, got {criterion!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise ValueError(f"option 'seed' must be an integer or None, got {seed!r}")
    return LHS(xlimits=b, criterion=criterion, seed=seeds.shifted(seed))(int(n))
