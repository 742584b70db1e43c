"""Shared partial-derivative assertions for the component tests."""
import numpy as np
from numpy.testing import assert_allclose
from openmdao.utils.assert_utils import assert_check_partials

# Absolute floor for Jacobians that are analytically zero and carry only round-off: a_lateral / thrust
# (thrust acts along u, so it has no lateral part) comes out at ~1e-16 m/s**2/N, the complex-step value of an
# undeclared pair (RangeComp's lat / time) at ~1e-21. The smallest physical partial in the package is
# dW/dthrust ~ 5e-8 1/N (StabilityComp), so the floor cannot hide a real error.
ROUND_OFF = 1e-15


def assert_partials_scaled(cpd, rtol=1e-9, zero_atol=ROUND_OFF):
    """Each Jacobian against complex step, relative to its own largest entry: assert_check_partials'
    elementwise atol alone would pass any error in the tiny SI-scaled partials (1/m, 1/(m/s)).

    An undeclared pair (no analytic Jacobian: the component says it is zero) must have a complex-step
    Jacobian below `zero_atol`; every Jacobian is compared to atol = max(rtol * its largest entry, zero_atol).
    """
    assert_check_partials(cpd, atol=1e-8, rtol=1e-8)
    for comp, data in cpd.items():
        for key, d in data.items():
            fd = d["J_fd"]
            fwd = d.get("J_fwd", np.zeros_like(fd))
            scale = max(np.max(np.abs(fd)), np.max(np.abs(fwd)))
            assert_allclose(fwd, fd, rtol=rtol, atol=max(rtol * scale, zero_atol), err_msg=f"{comp} {key}")
