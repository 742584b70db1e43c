"""Aerodynamic coefficients CD(M, alpha), CL(M, alpha).

* `seed_cd`, `seed_cl`: the seed paper's analytic model, Eqs. 13-14 (alpha in radians):

      CD = cos(alpha) (0.4750 M^2 - 0.7127 M + 0.3049) / (M^2 - 1.914 M + 1.042)                  (13)
      CL = 80 sin(alpha) (49.50 M^2 + 0.1317 M + 46.08) / (M^3 + 593.9 M^2 - 528.6 M + 962.1)      (14)

  `seed_cd_partials`, `seed_cl_partials` return (value, d/dM, d/dalpha). All four are vectorised and
  complex-step safe; they are also the "truth" data source of the response-surface (Kriging) work.

  Limits (checked in the tests): as M -> 0, CD -> 0.3049/1.042 cos(alpha) and CL -> 80 * 46.08/962.1
  sin(alpha); as M -> inf, CD -> 0.4750 cos(alpha), while CL ~ 80 * 49.50 sin(alpha) / M -> 0+ (the paper
  says "finite, positive limits"; for CL the limit is finite but zero, because the denominator is cubic
  and the numerator quadratic). Both denominators are positive for M >= 0 (the CD one has no real roots,
  the CL one has its minimum, about 845, near M = 0.445). The formulas are used verbatim for alpha in
  (90, 180] deg, where cos(alpha) < 0 gives CD < 0.

* `AnalyticAeroComp`: thin wrapper of Eqs. 13-14, diagonal partials.
* `ConstantAeroComp`: CD, CL constant options (the Delta III benchmark: CD = 0.5, CL = 0).
"""
from __future__ import annotations

import math

import numpy as np
import openmdao.api as om

# Eq. 13 and Eq. 14 coefficients, highest power first (np.polyval order).
_CD_NUM = (0.4750, -0.7127, 0.3049)
_CD_DEN = (1.0, -1.914, 1.042)
_CL_GAIN = 80.0
_CL_NUM = (49.50, 0.1317, 46.08)
_CL_DEN = (1.0, 593.9, -528.6, 962.1)


def _rational(mach, num, den):
    """N(M)/D(M) and its derivative with respect to M."""
    n, d = np.polyval(num, mach), np.polyval(den, mach)
    dn, dd = np.polyval(np.polyder(num), mach), np.polyval(np.polyder(den), mach)
    return n / d, (dn * d - n * dd) / (d * d)


def seed_cd_partials(mach, alpha):
    """Seed Eq. 13: returns (CD, dCD/dM, dCD/dalpha); alpha in rad; arrays broadcast."""
    r, dr = _rational(np.asarray(mach), _CD_NUM, _CD_DEN)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return ca * r, ca * dr, -sa * r


def seed_cl_partials(mach, alpha):
    """Seed Eq. 14: returns (CL, dCL/dM, dCL/dalpha); alpha in rad; arrays broadcast."""
    r, dr = _rational(np.asarray(mach), _CL_NUM, _CL_DEN)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return _CL_GAIN * sa * r, _CL_GAIN * sa * dr, _CL_GAIN * ca * r


def seed_cd(mach, alpha):
    """Seed Eq. 13 drag coefficient CD(M, alpha), alpha in rad; vectorised, complex-step safe."""
    return seed_cd_partials(mach, alpha)[0]


def seed_cl(mach, alpha):
    """Seed Eq. 14 lift coefficient CL(M, alpha), alpha in rad; vectorised, complex-step safe."""
    return seed_cl_partials(mach, alpha)[0]


def _aero_io(comp):
    nn = comp.options["num_nodes"]
    comp.add_input("mach", shape=(nn,), units=None, desc="Mach number")
    comp.add_input("alpha", shape=(nn,), units="rad", desc="angle of attack")
    comp.add_output("CD", shape=(nn,), units=None, desc="drag coefficient")
    comp.add_output("CL", shape=(nn,), units=None, desc="lift coefficient")
    return nn


class AnalyticAeroComp(om.ExplicitComponent):
    """CD and CL from the seed paper's analytic model, Eqs. 13-14 (see `seed_cd`, `seed_cl`)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")

    def setup(self):
        nn = _aero_io(self)
        ar = np.arange(nn)
        for of in ("CD", "CL"):
            for wrt in ("mach", "alpha"):
                self.declare_partials(of, wrt, rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["CD"] = seed_cd(inputs["mach"], inputs["alpha"])
        outputs["CL"] = seed_cl(inputs["mach"], inputs["alpha"])

    def compute_partials(self, inputs, partials):
        for of, fun in (("CD", seed_cd_partials), ("CL", seed_cl_partials)):
            _, d_dm, d_da = fun(inputs["mach"], inputs["alpha"])
            partials[of, "mach"] = d_dm
            partials[of, "alpha"] = d_da


def _finite(name, value):
    if not math.isfinite(value):
        raise ValueError(f"option '{name}' must be finite, got {value!r}")


class ConstantAeroComp(om.ExplicitComponent):
    """Constant CD and CL (options), independent of mach and alpha: no partials are declared."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("cd", types=(int, float), default=0.5, check_valid=_finite,
                             desc="constant drag coefficient")
        self.options.declare("cl", types=(int, float), default=0.0, check_valid=_finite,
                             desc="constant lift coefficient")

    def setup(self):
        _aero_io(self)

    def compute(self, inputs, outputs):
        outputs["CD"] = self.options["cd"]
        outputs["CL"] = self.options["cl"]
