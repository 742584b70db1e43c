"""Expected improvement function, seed eq. (12), evaluated along a flight path.

    EIF = s'/sqrt(2 pi) * ( z * integral_{-inf}^{z} exp(-x^2/2) dx + exp(-z^2/2) ),  z = (f_min - f') / s'
        = s' * ( z Phi(z) + phi(z) )

with Phi and phi the standard normal CDF and PDF. For adaptive aero sampling the seed uses f = -q_inf:
regions of high dynamic pressure AND large predicted error s' of the aero surrogate get the next sample.
q_inf has units (Pa) and s' of C_D or C_L has none, so `path_eif` normalises the dynamic pressure by its
maximum along the path, f = -q / q_max, which makes z dimensionless and EIF comparable between iterations.
"""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr

_INV_SQRT_2PI = 1.0 / np.sqrt(2.0 * np.pi)


def expected_improvement(f, s, f_min):
    """EIF of seed eq. 12 for predicted values `f`, predicted standard errors `s` and the current best `f_min`.

    Where s = 0 the limit max(f_min - f, 0) is returned (no uncertainty: improvement is certain or nil).
    """
    f = np.asarray(f, dtype=float)
    s = np.asarray(s, dtype=float)
    if np.any(s < 0.0):
        raise ValueError("expected_improvement: standard errors s must be >= 0")
    gain = f_min - f
    out = np.maximum(gain, 0.0)
    pos = s > 0.0
    z = np.where(pos, gain / np.where(pos, s, 1.0), 0.0)
    ei = s * (z * ndtr(z) + _INV_SQRT_2PI * np.exp(-0.5 * z * z))
    return np.where(pos, ei, out)


def path_eif(q, s):
    """EIF(-q, s') at every node of a flight path: f = -q/q_max, f_min = -1 (the path's maximum q).

    Returns an array like `q`. `s` is the surrogate's standard error at each node's (M, alpha).
    """
    q = np.asarray(q, dtype=float)
    qmax = float(np.max(q))
    if not qmax > 0.0:
        raise ValueError("path_eif: the path has no dynamic pressure (max q <= 0)")
    return expected_improvement(-q / qmax, s, -1.0)
