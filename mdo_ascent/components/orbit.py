"""Orbital elements of an ECI state (r, v): the terminal conditions of an ascent (seed sec. II.C, Boundary Conditions).

Which outputs to constrain, by target
-------------------------------------
The classical elements are singular for the orbits launchers are most often sent to (circular,
equatorial), so the component also gives a set that is smooth everywhere except at r = 0 or h = 0:

* Elliptic, inclined target (a, e, i, RAAN, argp given): constrain ``h_vec`` (3 equalities: plane and
  semi-latus rectum) plus TWO components of ``e_vec``. Do not add the third: h . e = 0 holds identically,
  so the third component repeats the other five and makes the constraint Jacobian rank deficient
  (measured on Delta III). Drop the e_vec component along which |h_vec| is largest (e_z for a low-
  inclination orbit, e_x or e_y for a near-polar one). Alternatively a, e, i, raan, argp (5 equalities),
  which is fine while 0 < e, 0 < i < pi and the target is not near-circular.
* Circular target of radius R: ``r_mag`` = R, ``v_mag`` = sqrt(mu/R) (or ``energy`` = -mu/(2R)),
  ``fpa`` = 0, plus ``i`` (RAAN free). With a RAAN as well: ``h_vec`` (3) + ``r_mag`` + ``fpa``.
  Never constrain ``e`` = 0 (|e_vec| has no derivative at 0) nor ``argp``/``ta`` (undefined).
* Equatorial target (i = 0 or pi): never constrain ``raan`` (undefined) nor ``i`` (i = atan2(|h_xy|, h_z)
  has a kink at 0); constrain ``h_vec[:, 0]`` = ``h_vec[:, 1]`` = 0 and h_z instead.
* Polar target: ``i`` is smooth at pi/2; h_vec and e_vec are fine.

At the singular points the partials returned are finite subgradients (0 where a derivative does not
exist), not NaN, so an optimizer passing through one does not stop; but do not constrain those outputs.

All angles use atan2 forms (no arccos with sign fixes), so their partials are smooth wherever the angle is
defined:
    i    = atan2(sqrt(h_x^2 + h_y^2), h_z)                 in [0, pi]
    raan = atan2(h_x, -h_y)                                node vector n = z x h = (-h_y, h_x, 0)
    argp = atan2(e_z |h|, h_x e_y - h_y e_x)               (n x e) . h = e_z |h|^2 since h . e = 0
    ta   = atan2(|h| (r . v), |h|^2 - mu |r|)              e sin(ta), e cos(ta) times mu |r| / |h|
    fpa  = atan2(r . v, |h|)                               = asin(r . v / (|r| |v|))
raan, argp and ta are wrapped to [0, 2 pi).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from .. import constants as C
from ..cs_math import atan2

TWO_PI = 2.0 * np.pi

_SCALARS = {  # name: (units, desc, depends on r, depends on v)
    "a": ("m", "semi-major axis (negative for a hyperbola)", True, True),
    "e": (None, "eccentricity |e_vec|", True, True),
    "i": ("rad", "inclination, [0, pi]", True, True),
    "raan": ("rad", "right ascension of the ascending node, [0, 2 pi)", True, True),
    "argp": ("rad", "argument of periapsis, [0, 2 pi)", True, True),
    "ta": ("rad", "true anomaly, [0, 2 pi)", True, True),
    "r_mag": ("m", "radius |r|", True, False),
    "v_mag": ("m/s", "inertial speed |v|", False, True),
    "fpa": ("rad", "inertial flight-path angle above the local horizontal, [-pi/2, pi/2]", True, True),
    "energy": ("m**2/s**2", "specific orbital energy v^2/2 - mu/r", True, True),
}
_VECTORS = {
    "h_vec": ("m**2/s", "specific angular momentum r x v"),
    "e_vec": (None, "eccentricity vector (v x h)/mu - r/|r|"),
}


def _wrap(angle):
    """(-pi, pi] -> [0, 2 pi); complex-step safe (the shift is piecewise constant)."""
    return angle + TWO_PI * (np.real(angle) < 0.0)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _skew(a):
    """(nn, 3) -> (nn, 3, 3) with skew(a) @ b = a x b."""
    z = np.zeros_like(a[:, 0])
    return np.stack([np.stack([z, -a[:, 2], a[:, 1]], -1),
                     np.stack([a[:, 2], z, -a[:, 0]], -1),
                     np.stack([-a[:, 1], a[:, 0], z], -1)], axis=-2)


def _safe_inv(x):
    """1/x, and 0 where x == 0 (a finite subgradient at a singular point); real x only."""
    ok = x != 0.0
    return np.where(ok, 1.0 / np.where(ok, x, 1.0), 0.0)


def _datan2(y, x, dy, dx):
    """Derivative of atan2(y, x) given the derivatives dy, dx (nn, 6) of its arguments."""
    inv = _safe_inv(x * x + y * y)[:, None]
    return (x[:, None] * dy - y[:, None] * dx) * inv


def _orbit(r, v, mu, jac=False):
    """Values (dict) and, if `jac`, their derivatives wrt [r, v]: (nn, 6) for scalars, (nn, 3, 6) vectors."""
    rr, vv, rv = _dot(r, r), _dot(v, v), _dot(r, v)
    r_mag, v_mag = np.sqrt(rr), np.sqrt(vv)
    h = _cross(r, v)
    hh = _dot(h, h)
    h_mag = np.sqrt(hh)
    energy = 0.5 * vv - mu / r_mag
    e_vec = ((vv - mu / r_mag)[:, None] * r - rv[:, None] * v) / mu
    e = np.sqrt(_dot(e_vec, e_vec))
    hx, hy, hz = h[:, 0], h[:, 1], h[:, 2]
    ex, ey, ez = e_vec[:, 0], e_vec[:, 1], e_vec[:, 2]
    hxy = np.sqrt(hx * hx + hy * hy)
    y_w, x_w = ez * h_mag, hx * ey - hy * ex          # argp
    y_t, x_t = h_mag * rv, hh - mu * r_mag            # true anomaly
    val = {
        "a": -mu / (2.0 * energy), "e": e, "i": atan2(hxy, hz), "raan": _wrap(atan2(hx, -hy)),
        "argp": _wrap(atan2(y_w, x_w)), "ta": _wrap(atan2(y_t, x_t)), "p": hh / mu,
        "h_vec": h, "e_vec": e_vec, "r_mag": r_mag, "v_mag": v_mag, "fpa": atan2(rv, h_mag),
        "energy": energy,
    }
    if not jac:
        return val, None

    nn = r.shape[0]
    zero3 = np.zeros((nn, 3))
    eye = np.broadcast_to(np.eye(3), (nn, 3, 3))
    d_rmag = np.concatenate([r / r_mag[:, None], zero3], axis=1)
    d_vmag = np.concatenate([zero3, v * _safe_inv(v_mag)[:, None]], axis=1)
    d_rv = np.concatenate([v, r], axis=1)
    d_h = np.concatenate([-_skew(v), _skew(r)], axis=2)                       # (nn, 3, 6)
    d_hmag = np.einsum("ni,nij->nj", h, d_h) * _safe_inv(h_mag)[:, None]
    d_hh = 2.0 * np.einsum("ni,nij->nj", h, d_h)
    d_energy = np.concatenate([(mu / r_mag**3)[:, None] * r, v], axis=1)
    c = (vv - mu / r_mag)[:, None, None]
    de_dr = (c * eye + (mu / r_mag**3)[:, None, None] * np.einsum("ni,nj->nij", r, r)
             - np.einsum("ni,nj->nij", v, v)) / mu
    de_dv = (2.0 * np.einsum("ni,nj->nij", r, v) - rv[:, None, None] * eye
             - np.einsum("ni,nj->nij", v, r)) / mu
    d_evec = np.concatenate([de_dr, de_dv], axis=2)
    d_e = np.einsum("ni,nij->nj", e_vec, d_evec) * _safe_inv(e)[:, None]
    d_hx, d_hy, d_hz = d_h[:, 0], d_h[:, 1], d_h[:, 2]
    d_ex, d_ey, d_ez = d_evec[:, 0], d_evec[:, 1], d_evec[:, 2]
    d_hxy = (hx[:, None] * d_hx + hy[:, None] * d_hy) * _safe_inv(hxy)[:, None]
    d_yw = h_mag[:, None] * d_ez + ez[:, None] * d_hmag
    d_xw = ey[:, None] * d_hx + hx[:, None] * d_ey - ex[:, None] * d_hy - hy[:, None] * d_ex
    d_yt = rv[:, None] * d_hmag + h_mag[:, None] * d_rv
    d_xt = d_hh - mu * d_rmag
    der = {
        "a": (mu / (2.0 * energy**2))[:, None] * d_energy,
        "e": d_e,
        "i": _datan2(hxy, hz, d_hxy, d_hz),
        "raan": _datan2(hx, -hy, d_hx, -d_hy),
        "argp": _datan2(y_w, x_w, d_yw, d_xw),
        "ta": _datan2(y_t, x_t, d_yt, d_xt),
        "h_vec": d_h, "e_vec": d_evec, "r_mag": d_rmag, "v_mag": d_vmag,
        "fpa": _datan2(rv, h_mag, d_rv, d_hmag),
        "energy": d_energy,
    }
    return val, der


def elements_from_rv(r, v, mu=C.WGS84_MU):
    """Orbital elements of position r and velocity v, shape (3,) or (n, 3), in any consistent units.

    Returns a dict with a, e, i, raan, argp, ta, p (semi-latus rectum), h_vec, e_vec, r_mag, v_mag, fpa and
    energy; angles in rad, raan/argp/ta in [0, 2 pi). Scalars (and (3,) vectors) for a (3,) input.
    """
    r = np.asarray(r)
    v = np.asarray(v)
    single = r.ndim == 1
    val, _ = _orbit(np.atleast_2d(r), np.atleast_2d(v), mu)
    if single:
        return {k: x[0] for k, x in val.items()}
    return val


def rv_from_elements(a, e, i, raan, argp, ta, mu=C.WGS84_MU):
    """Position and velocity, shape (..., 3), of classical elements (arrays broadcast; angles in rad).

    p = a (1 - e^2) must be > 0 (ellipse: a > 0, e < 1; hyperbola: a < 0, e > 1).
    """
    a, e, i, raan, argp, ta = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                    for x in (a, e, i, raan, argp, ta)))
    p = a * (1.0 - e * e)
    if np.any(p <= 0.0):
        raise ValueError("rv_from_elements: p = a (1 - e^2) must be > 0 (a > 0 with e < 1, or a < 0 with e > 1)")
    cO, sO, ci, si, cw, sw = np.cos(raan), np.sin(raan), np.cos(i), np.sin(i), np.cos(argp), np.sin(argp)
    P = np.stack([cO * cw - sO * sw * ci, sO * cw + cO * sw * ci, sw * si], axis=-1)
    Q = np.stack([-cO * sw - sO * cw * ci, -sO * sw + cO * cw * ci, cw * si], axis=-1)
    cnu, snu = np.cos(ta), np.sin(ta)
    rad = p / (1.0 + e * cnu)
    k = np.sqrt(mu / p)
    r = (rad * cnu)[..., None] * P + (rad * snu)[..., None] * Q
    v = (-k * snu)[..., None] * P + (k * (e + cnu))[..., None] * Q
    return r, v


class OrbitalElementsComp(om.ExplicitComponent):
    """Orbital elements of the ECI state (r, v) at each node: the terminal conditions of seed sec. II.C.

    Classical elements a, e, i, raan, argp, ta (atan2 forms, correct in every quadrant), and the set that is
    well defined for circular, equatorial and polar targets: h_vec, e_vec, r_mag, v_mag, fpa, energy.
    Which to constrain for which target: elliptic inclined -> h_vec (3) + two components of e_vec (not
    three: h . e = 0 makes the set degenerate), or a, e, i, raan, argp; circular -> r_mag, v_mag (or
    energy), fpa = 0, i; equatorial -> not raan (nor i: use h_vec x, y); circular -> not argp (nor e, ta).
    See the module docstring. Analytic partials, block diagonal per node.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("mu", types=(int, float), default=C.WGS84_MU,
                             desc="gravitational parameter, m**3/s**2 (> 0)")

    def setup(self):
        nn = self.options["num_nodes"]
        if nn < 1:
            raise ValueError(f"OrbitalElementsComp: option 'num_nodes' must be >= 1, got {nn}")
        mu = self.options["mu"]
        if not (np.isfinite(mu) and mu > 0.0):
            raise ValueError(f"OrbitalElementsComp: option 'mu' must be finite and > 0, got {mu!r}")

        r0 = np.tile([C.WGS84_A, 0.0, 0.0], (nn, 1))
        v0 = np.tile([0.0, np.sqrt(C.WGS84_MU / C.WGS84_A), 0.0], (nn, 1))
        self.add_input("r", val=r0, units="m", desc="ECI position")
        self.add_input("v", val=v0, units="m/s", desc="ECI inertial velocity")
        for name, (units, desc, _, _) in _SCALARS.items():
            self.add_output(name, shape=(nn,), units=units, desc=desc)
        for name, (units, desc) in _VECTORS.items():
            self.add_output(name, shape=(nn, 3), units=units, desc=desc)

        node3 = np.arange(3 * nn)
        s_rows = np.repeat(np.arange(nn), 3)                     # scalar of node n wrt its 3 components
        blk = np.arange(nn)[:, None, None] * 3
        v_rows = (blk + np.arange(3)[None, :, None] + np.zeros((1, 1, 3), int)).ravel()
        v_cols = (blk + np.arange(3)[None, None, :] + np.zeros((1, 3, 1), int)).ravel()
        for name, (_, _, dep_r, dep_v) in _SCALARS.items():
            for wrt, dep in (("r", dep_r), ("v", dep_v)):
                if dep:
                    self.declare_partials(name, wrt, rows=s_rows, cols=node3)
        for name in _VECTORS:
            for wrt in ("r", "v"):
                self.declare_partials(name, wrt, rows=v_rows, cols=v_cols)

    def compute(self, inputs, outputs):
        val, _ = _orbit(inputs["r"], inputs["v"], self.options["mu"])
        for name in (*_SCALARS, *_VECTORS):
            outputs[name] = val[name]

    def compute_partials(self, inputs, partials):
        _, der = _orbit(inputs["r"], inputs["v"], self.options["mu"], jac=True)
        for name, (_, _, dep_r, dep_v) in _SCALARS.items():
            if dep_r:
                partials[name, "r"] = der[name][:, :3].ravel()
            if dep_v:
                partials[name, "v"] = der[name][:, 3:].ravel()
        for name in _VECTORS:
            partials[name, "r"] = der[name][:, :, :3].ravel()
            partials[name, "v"] = der[name][:, :, 3:].ravel()
