"""Geometry of the ECI position: altitude above the reference sphere and the local east-north-up frame.

The seed paper measures altitude on a spherical planet, h = |r| - R_e (the argument of the atmosphere and
wind tables, Sec. III.B-C). The local frame is used to turn a horizontal wind given relative to the surface
into ECI coordinates (seed eq. 5, [T]_{E->ECI}).

Also home of ``block_diag_pattern``, the (rows, cols) sparsity of node-wise (nn, n_out) x (nn, n_in) blocks
shared by the vector components.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo_ascent import constants as C
from mdo_ascent.cs_math import norm


def block_diag_pattern(nn, n_out=3, n_in=3):
    """Sparsity of an output of shape (nn, n_out) depending node-wise on an input of shape (nn, n_in).

    Returns (rows, cols) in the order of a (nn, n_out, n_in) array flattened in C order, so a partial computed
    as ``jac[node, i, j]`` is assigned with ``partials[of, wrt] = jac.ravel()``. ``n_in=1`` (or ``n_out=1``)
    stands for a (nn,) scalar.
    """
    node = np.arange(nn)[:, None, None]
    i = np.arange(n_out)[None, :, None]
    j = np.arange(n_in)[None, None, :]
    rows = np.broadcast_to(node * n_out + i, (nn, n_out, n_in)).ravel()
    cols = np.broadcast_to(node * n_in + j, (nn, n_out, n_in)).ravel()
    return rows, cols


def altitude(r, radius=C.WGS84_A):
    """Altitude above the reference sphere, h = |r| - radius, for r of shape (..., 3). Complex-step safe."""
    return norm(r) - radius


def local_frame(r, pole_eps=1.0):
    """Unit east, north and up vectors (each (..., 3)) at ECI positions r (..., 3).

    up = r/|r|, east = z_hat x r / sqrt(x^2 + y^2 + pole_eps^2), north = up x east. The regularisation
    ``pole_eps`` (m) keeps the frame finite on the polar axis, where east and north are undefined (they
    shrink smoothly to zero within ~pole_eps of the axis); away from it the relative error is
    ~pole_eps^2 / (2 (x^2 + y^2)), i.e. 1e-14 one hundred kilometres from the axis. Complex-step safe.
    """
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    rmag = norm(r)
    rho = np.sqrt(x * x + y * y + pole_eps * pole_eps)
    zero = np.zeros_like(x)
    east = np.stack([-y, x, zero], axis=-1) / rho[..., None]
    north = np.stack([-x * z, -y * z, x * x + y * y], axis=-1) / (rmag * rho)[..., None]
    up = r / rmag[..., None]
    return east, north, up


def local_frame_jacobian(r, pole_eps=1.0):
    """Jacobians d(east)/dr and d(north)/dr of ``local_frame``, each of shape (..., 3, 3) ([..., i, j] =
    d e_i / d r_j). (The up vector is not needed by the components and is left out.)"""
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    rmag = norm(r)
    rho = np.sqrt(x * x + y * y + pole_eps * pole_eps)
    zero = np.zeros_like(x)
    one = np.ones_like(x)
    # east = e / rho, e = (-y, x, 0), d rho / dr = (x, y, 0) / rho
    e = np.stack([-y, x, zero], axis=-1)
    de = np.stack([np.stack([zero, -one, zero], -1),
                   np.stack([one, zero, zero], -1),
                   np.stack([zero, zero, zero], -1)], axis=-2)
    drho = np.stack([x, y, zero], axis=-1) / rho[..., None]
    d_east = de / rho[..., None, None] - e[..., :, None] * drho[..., None, :] / (rho * rho)[..., None, None]
    # north = n / (|r| rho), n = (-x z, -y z, x^2 + y^2)
    n = np.stack([-x * z, -y * z, x * x + y * y], axis=-1)
    dn = np.stack([np.stack([-z, zero, -x], -1),
                   np.stack([zero, -z, -y], -1),
                   np.stack([2.0 * x, 2.0 * y, zero], -1)], axis=-2)
    den = rmag * rho
    dden = rho[..., None] * r / rmag[..., None] + rmag[..., None] * drho
    d_north = dn / den[..., None, None] - n[..., :, None] * dden[..., None, :] / (den * den)[..., None, None]
    return d_east, d_north


class AltitudeComp(om.ExplicitComponent):
    """Altitude above the reference sphere, h = |r| - R_e (the spherical-planet altitude of the seed paper,
    argument of the atmosphere and wind models, Sec. III.B-C)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("radius", types=(int, float), default=C.WGS84_A,
                             check_valid=_check_positive, desc="radius of the reference sphere R_e, m")

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_output("h", shape=(nn,), units="m", desc="altitude above the reference sphere, |r| - R_e")
        rows, cols = block_diag_pattern(nn, 1, 3)
        self.declare_partials("h", "r", rows=rows, cols=cols)

    def compute(self, inputs, outputs):
        outputs["h"] = altitude(inputs["r"], self.options["radius"])

    def compute_partials(self, inputs, partials):
        r = inputs["r"]
        partials["h", "r"] = (r / norm(r)[:, None]).ravel()


def _check_positive(name, value):
    if not value > 0.0:
        raise ValueError(f"option '{name}' must be positive, got {value!r}")
