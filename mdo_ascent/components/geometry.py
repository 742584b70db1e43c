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


def _quotient_hessian(f, df, d2f, g, dg, d2g):
    """Hessian of f_i / g for vector f (..., 3) and scalar g, given their first ((..., 3, 3) and (..., 3))
    and second ((..., 3, 3, 3) and (..., 3, 3)) derivatives; returns [..., i, j, k] = d2(f_i/g)/dr_j dr_k."""
    g_ = g[..., None, None, None]
    t = d2f / g_
    t = t - (df[..., :, :, None] * dg[..., None, None, :] + df[..., :, None, :] * dg[..., None, :, None]) / g_**2
    t = t - f[..., :, None, None] * d2g[..., None, :, :] / g_**2
    return t + 2.0 * f[..., :, None, None] * dg[..., None, :, None] * dg[..., None, None, :] / g_**3


def local_frame_hessian(r, pole_eps=1.0):
    """Second derivatives of the east and north vectors of ``local_frame``, each (..., 3, 3, 3) with
    [..., i, j, k] = d2 e_i / dr_j dr_k (symmetric in j, k). Contracted with a velocity v over k they give
    d/dr of the rate d e_i/dt = (de_i/dr) v along a trajectory."""
    r = np.asarray(r)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    zero = np.zeros_like(x)
    rmag = norm(r)
    rho = np.sqrt(x * x + y * y + pole_eps * pole_eps)
    shape = x.shape
    P = np.broadcast_to(np.diag([1.0, 1.0, 0.0]), shape + (3, 3))       # d2(rho^2/2)/dr^2
    drho = np.stack([x, y, zero], axis=-1) / rho[..., None]
    d2rho = (P - drho[..., :, None] * drho[..., None, :]) / rho[..., None, None]
    # east = e / rho, e = (-y, x, 0) linear in r
    e = np.stack([-y, x, zero], axis=-1)
    de = np.broadcast_to(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), shape + (3, 3))
    d2e = np.zeros(shape + (3, 3, 3))
    h_east = _quotient_hessian(e, de, d2e, rho, drho, d2rho)
    # north = n / (|r| rho), n = (-x z, -y z, x^2 + y^2) quadratic in r
    n = np.stack([-x * z, -y * z, x * x + y * y], axis=-1)
    dn = np.stack([np.stack([-z, zero, -x], -1),
                   np.stack([zero, -z, -y], -1),
                   np.stack([2.0 * x, 2.0 * y, zero], -1)], axis=-2)
    d2n = np.zeros(shape + (3, 3, 3))
    d2n[..., 0, 0, 2] = d2n[..., 0, 2, 0] = -1.0
    d2n[..., 1, 1, 2] = d2n[..., 1, 2, 1] = -1.0
    d2n[..., 2, 0, 0] = d2n[..., 2, 1, 1] = 2.0
    rhat = r / rmag[..., None]
    d2rmag = (np.eye(3) - rhat[..., :, None] * rhat[..., None, :]) / rmag[..., None, None]
    den = rmag * rho
    dden = rho[..., None] * rhat + rmag[..., None] * drho
    d2den = (rho[..., None, None] * d2rmag + rhat[..., :, None] * drho[..., None, :]
             + drho[..., :, None] * rhat[..., None, :] + rmag[..., None, None] * d2rho)
    h_north = _quotient_hessian(n, dn, d2n, den, dden, d2den)
    return h_east, h_north


def altitude_rate(r, v):
    """dh/dt = r_hat . v for h = |r| - R_e, r and v of shape (..., 3). Complex-step safe."""
    return np.sum(r * v, axis=-1) / norm(r)


class AltitudeComp(om.ExplicitComponent):
    """Altitude above the reference sphere, h = |r| - R_e (the spherical-planet altitude of the seed paper,
    argument of the atmosphere and wind models, Sec. III.B-C).

    With ``output_rate`` also its time derivative along the trajectory, h_dot = r_hat . v (input ``v``), which
    the atmosphere and wind rates need for the dC_L/dt of the stability criterion (seed eq. 4).
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("radius", types=(int, float), default=C.WGS84_A,
                             check_valid=_check_positive, desc="radius of the reference sphere R_e, m")
        self.options.declare("output_rate", types=bool, default=False,
                             desc="also take input v and output h_dot = r_hat . v (for dC_L/dt, seed eq. 4)")

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_output("h", shape=(nn,), units="m", desc="altitude above the reference sphere, |r| - R_e")
        rows, cols = block_diag_pattern(nn, 1, 3)
        self.declare_partials("h", "r", rows=rows, cols=cols)
        if self.options["output_rate"]:
            self.add_input("v", shape=(nn, 3), units="m/s", desc="ECI velocity")
            self.add_output("h_dot", shape=(nn,), units="m/s", desc="altitude rate dh/dt = r_hat . v")
            self.declare_partials("h_dot", ["r", "v"], rows=rows, cols=cols)

    def compute(self, inputs, outputs):
        outputs["h"] = altitude(inputs["r"], self.options["radius"])
        if self.options["output_rate"]:
            outputs["h_dot"] = altitude_rate(inputs["r"], inputs["v"])

    def compute_partials(self, inputs, partials):
        r = inputs["r"]
        rmag = norm(r)
        rhat = r / rmag[:, None]
        partials["h", "r"] = rhat.ravel()
        if self.options["output_rate"]:
            v = inputs["v"]
            hdot = np.sum(rhat * v, axis=1)
            partials["h_dot", "v"] = rhat.ravel()
            partials["h_dot", "r"] = ((v - rhat * hdot[:, None]) / rmag[:, None]).ravel()


def _check_positive(name, value):
    if not value > 0.0:
        raise ValueError(f"option '{name}' must be positive, got {value!r}")


class VectorNormComp(om.ExplicitComponent):
    """Euclidean norm |x| = sqrt(x . x) of an (nn, 3) vector at each node.

    The ascent ODE uses it for |u|, the norm of the thrust-direction pseudostate, constrained to 1 along the
    path (seed sec. II.D: "the normalization of the orientation vector u is also treated as a path
    constraint"). At x = 0 the norm is 0 and its (undefined) partials are set to 0.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("vec_name", types=str, default="u", desc="name of the (nn, 3) input vector")
        self.options.declare("norm_name", types=str, default="u_norm", desc="name of the (nn,) output norm")
        self.options.declare("units", types=str, default=None, allow_none=True,
                             desc="units of the vector and of its norm (None: unitless)")

    def setup(self):
        o = self.options
        if o["vec_name"] == o["norm_name"]:
            raise ValueError(f"VectorNormComp options 'vec_name' and 'norm_name' must differ, "
                             f"got {o['vec_name']!r} for both")
        nn = o["num_nodes"]
        self.add_input(o["vec_name"], shape=(nn, 3), units=o["units"], desc="vector at each node")
        self.add_output(o["norm_name"], shape=(nn,), units=o["units"], desc="Euclidean norm of the vector")
        rows, cols = block_diag_pattern(nn, 1, 3)
        self.declare_partials(o["norm_name"], o["vec_name"], rows=rows, cols=cols)

    def compute(self, inputs, outputs):
        outputs[self.options["norm_name"]] = norm(inputs[self.options["vec_name"]])

    def compute_partials(self, inputs, partials):
        o = self.options
        x = inputs[o["vec_name"]]
        n = norm(x)
        safe = np.where(np.real(n) > 0.0, n, 1.0)
        partials[o["norm_name"], o["vec_name"]] = (x / safe[:, None]).ravel()
