"""Gravitational acceleration g(r) of seed eq. (1): spherical (point mass) or with the J2 zonal term.

Spherical:  g = -mu r / |r|^3.
J2 (Vallado, Fundamentals of Astrodynamics and Applications, eq. 8-30; Curtis, Orbital Mechanics, eq. 12.30):
    a_J2 = -(3/2) J2 mu R_e^2 / |r|^5 * [x (1 - 5 z^2/|r|^2), y (1 - 5 z^2/|r|^2), z (3 - 5 z^2/|r|^2)]
which is the gradient of the potential -mu J2 R_e^2 / |r|^3 * P2(z/|r|) (WGS 84 oblateness, seed Sec. II).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo_ascent import constants as C
from mdo_ascent.components.geometry import block_diag_pattern
from mdo_ascent.cs_math import norm

GRAVITY_MODELS = ("spherical", "j2")

# J2 term written as a_J2 = -k r (.) c, with k = 3/2 J2 mu R_e^2 and
# c_i = a_i / |r|^5 - 5 z^2 / |r|^7, a = (1, 1, 3).
_J2_A = np.array([1.0, 1.0, 3.0])


def _check_model(model):
    if model not in GRAVITY_MODELS:
        raise ValueError(f"option 'model' must be one of {GRAVITY_MODELS}, got {model!r}")


def gravity_accel(r, model="spherical", mu=C.WGS84_MU, radius=C.WGS84_A, j2=C.WGS84_J2):
    """Gravitational acceleration (..., 3) in m/s**2 at ECI positions r (..., 3) in m. Complex-step safe.

    model: 'spherical' (point mass) or 'j2' (point mass plus the J2 zonal term, Vallado eq. 8-30);
    radius is the equatorial radius R_e that scales J2.
    """
    _check_model(model)
    r = np.asarray(r)
    rmag = norm(r)[..., None]
    g = -mu * r / rmag**3
    if model == "j2":
        z2 = r[..., 2:3] ** 2
        c = _J2_A / rmag**5 - 5.0 * z2 / rmag**7
        g = g - 1.5 * j2 * mu * radius**2 * r * c
    return g


def gravity_jacobian(r, model="spherical", mu=C.WGS84_MU, radius=C.WGS84_A, j2=C.WGS84_J2):
    """d g_i / d r_j of ``gravity_accel``, shape (..., 3, 3)."""
    _check_model(model)
    r = np.asarray(r)
    rmag = norm(r)[..., None, None]
    ri = r[..., :, None]
    rj = r[..., None, :]
    eye = np.eye(3)
    jac = -mu * (eye / rmag**3 - 3.0 * ri * rj / rmag**5)
    if model == "j2":
        z = r[..., 2][..., None, None]
        ez = np.array([0.0, 0.0, 1.0])
        a = _J2_A[:, None]
        c = a / rmag**5 - 5.0 * z * z / rmag**7                                  # (..., 3, 1)
        dc = (-5.0 * a / rmag**7 + 35.0 * z * z / rmag**9) * rj - 10.0 * z * ez / rmag**7  # (..., 3, 3)
        jac = jac - 1.5 * j2 * mu * radius**2 * (eye * c + ri * dc)
    return jac


class GravityComp(om.ExplicitComponent):
    """Gravitational acceleration g(r) of seed eq. (1): spherical, or spherical plus the WGS 84 J2 term
    (seed Sec. II; Vallado eq. 8-30). A thin wrapper of ``gravity_accel``."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("model", types=str, default="spherical",
                             desc="gravity model: 'spherical' (point mass) or 'j2' (with the J2 zonal term)")
        self.options.declare("mu", types=(int, float), default=C.WGS84_MU,
                             desc="gravitational parameter, m**3/s**2")
        self.options.declare("radius", types=(int, float), default=C.WGS84_A,
                             desc="equatorial radius R_e scaling J2, m")
        self.options.declare("j2", types=(int, float), default=C.WGS84_J2,
                             desc="second zonal harmonic J2 (used when model='j2')")

    def _physics(self):
        o = self.options
        return dict(model=o["model"], mu=o["mu"], radius=o["radius"], j2=o["j2"])

    def setup(self):
        _check_model(self.options["model"])
        for name in ("mu", "radius"):
            if not self.options[name] > 0.0:
                raise ValueError(f"option '{name}' must be positive, got {self.options[name]!r}")
        nn = self.options["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_output("g", shape=(nn, 3), units="m/s**2", desc="gravitational acceleration, ECI")
        rows, cols = block_diag_pattern(nn, 3, 3)
        self.declare_partials("g", "r", rows=rows, cols=cols)

    def compute(self, inputs, outputs):
        outputs["g"] = gravity_accel(inputs["r"], **self._physics())

    def compute_partials(self, inputs, partials):
        partials["g", "r"] = gravity_jacobian(inputs["r"], **self._physics()).ravel()
