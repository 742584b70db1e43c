"""Shared partial-derivative assertions for the component tests."""
import numpy as np
from numpy.testing import assert_allclose
from openmdao.utils.assert_utils import assert_check_partials


def assert_partials_scaled(cpd, rtol=1e-9):
    """Each Jacobian against complex step, relative to its own largest entry: assert_check_partials'
    elementwise atol alone would pass any error in the tiny SI-scaled partials (1/m, 1/(m/s))."""
    assert_check_partials(cpd, atol=1e-8, rtol=1e-8)
    for comp, data in cpd.items():
        for key, d in data.items():
            fd = d["J_fd"]
            scale = max(np.max(np.abs(fd)), np.max(np.abs(d["J_fwd"])), 1e-300)
            assert_allclose(d["J_fwd"], fd, rtol=rtol, atol=rtol * scale, err_msg=f"{comp} {key}")
