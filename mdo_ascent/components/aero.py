"""Aerodynamic coefficients CD(M, alpha), CL(M, alpha).

* `seed_cd`, `seed_cl`: the seed paper's analytic model, Eqs. 13-14 (alpha in radians):

      CD = cos(alpha) (0.4750 M^2 - 0.7127 M + 0.3049) / (M^2 - 1.914 M + 1.042)                  (13)
      CL = 80 sin(alpha) (49.50 M^2 + 0.1317 M + 46.08) / (M^3 + 593.9 M^2 - 528.6 M + 962.1)      (14)

  `seed_cd_partials`, `seed_cl_partials` return (value, d/dM, d/dalpha); `seed_cd_second_partials`,
  `seed_cl_second_partials` return (d2/dM2, d2/dM dalpha, d2/dalpha2). All are vectorised and
  complex-step safe; the first are also the "truth" data source of the response-surface (Kriging) work.

  Limits (checked in the tests): as M -> 0, CD -> 0.3049/1.042 cos(alpha) and CL -> 80 * 46.08/962.1
  sin(alpha); as M -> inf, CD -> 0.4750 cos(alpha), while CL ~ 80 * 49.50 sin(alpha) / M -> 0+ (the paper
  says "finite, positive limits"; for CL the limit is finite but zero, because the denominator is cubic
  and the numerator quadratic). Both denominators are positive for M >= 0 (the CD one has no real roots,
  the CL one has its minimum, about 845, near M = 0.445). The formulas are used verbatim for alpha in
  (90, 180] deg, where cos(alpha) < 0 gives CD < 0.

* `AnalyticAeroComp`: thin wrapper of Eqs. 13-14, diagonal partials.
* `ConstantAeroComp`: CD, CL constant options (the Delta III benchmark: CD = 0.5, CL = 0).

Both components take option ``output_cl_derivatives`` (default False): then they also output ``CL_mach``
(dC_L/dM, -) and ``CL_alpha`` (dC_L/dalpha, 1/rad), the inputs of ``stability.LiftRateComp`` (dC_L/dt for
seed eq. 4); their partials are the second derivatives of Eq. 14 (zero, and not declared, for the constant
model).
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


def _rational(mach, num, den, second=False):
    """N(M)/D(M) and its derivative with respect to M (and, with `second`, its second derivative)."""
    n, d = np.polyval(num, mach), np.polyval(den, mach)
    dn, dd = np.polyval(np.polyder(num), mach), np.polyval(np.polyder(den), mach)
    r, dr = n / d, (dn * d - n * dd) / (d * d)
    if not second:
        return r, dr
    d2n, d2d = np.polyval(np.polyder(num, 2), mach), np.polyval(np.polyder(den, 2), mach)
    # (N/D)'' = (N'' - 2 r' D' - r D'') / D
    return r, dr, (d2n - 2.0 * dr * dd - r * d2d) / d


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


def seed_cd_second_partials(mach, alpha):
    """Second derivatives of seed Eq. 13: returns (d2CD/dM2, d2CD/dM dalpha, d2CD/dalpha2)."""
    r, dr, d2r = _rational(np.asarray(mach), _CD_NUM, _CD_DEN, second=True)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return ca * d2r, -sa * dr, -ca * r


def seed_cl_second_partials(mach, alpha):
    """Second derivatives of seed Eq. 14: returns (d2CL/dM2, d2CL/dM dalpha, d2CL/dalpha2).

    These are the partials of (CL_mach, CL_alpha) = (dCL/dM, dCL/dalpha) in M and alpha.
    """
    r, dr, d2r = _rational(np.asarray(mach), _CL_NUM, _CL_DEN, second=True)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return _CL_GAIN * sa * d2r, _CL_GAIN * ca * dr, -_CL_GAIN * sa * r


def seed_cd(mach, alpha):
    """Seed Eq. 13 drag coefficient CD(M, alpha), alpha in rad; vectorised, complex-step safe."""
    return seed_cd_partials(mach, alpha)[0]


def seed_cl(mach, alpha):
    """Seed Eq. 14 lift coefficient CL(M, alpha), alpha in rad; vectorised, complex-step safe."""
    return seed_cl_partials(mach, alpha)[0]


def _declare_common_options(comp):
    comp.options.declare("num_nodes", types=int, desc="number of nodes")
    comp.options.declare("output_cl_derivatives", types=bool, default=False,
                         desc="also output CL_mach = dCL/dM and CL_alpha = dCL/dalpha (for dC_L/dt, seed eq. 4)")


def _aero_io(comp):
    nn = comp.options["num_nodes"]
    comp.add_input("mach", shape=(nn,), units=None, desc="Mach number")
    comp.add_input("alpha", shape=(nn,), units="rad", desc="angle of attack")
    comp.add_output("CD", shape=(nn,), units=None, desc="drag coefficient")
    comp.add_output("CL", shape=(nn,), units=None, desc="lift coefficient")
    if comp.options["output_cl_derivatives"]:
        comp.add_output("CL_mach", shape=(nn,), units=None, desc="dC_L/dM, partial of CL in the Mach number")
        comp.add_output("CL_alpha", shape=(nn,), units="1/rad", desc="dC_L/dalpha, partial of CL in alpha")
    return nn


class AnalyticAeroComp(om.ExplicitComponent):
    """CD and CL from the seed paper's analytic model, Eqs. 13-14 (see `seed_cd`, `seed_cl`).

    With ``output_cl_derivatives`` also CL_mach and CL_alpha (first partials of Eq. 14), whose partials
    are `seed_cl_second_partials`.
    """

    def initialize(self):
        _declare_common_options(self)

    def setup(self):
        nn = _aero_io(self)
        ar = np.arange(nn)
        outs = ("CD", "CL", "CL_mach", "CL_alpha") if self.options["output_cl_derivatives"] else ("CD", "CL")
        for of in outs:
            for wrt in ("mach", "alpha"):
                self.declare_partials(of, wrt, rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["CD"] = seed_cd(inputs["mach"], inputs["alpha"])
        cl, cl_m, cl_a = seed_cl_partials(inputs["mach"], inputs["alpha"])
        outputs["CL"] = cl
        if self.options["output_cl_derivatives"]:
            outputs["CL_mach"] = cl_m
            outputs["CL_alpha"] = cl_a

    def compute_partials(self, inputs, partials):
        for of, fun in (("CD", seed_cd_partials), ("CL", seed_cl_partials)):
            _, d_dm, d_da = fun(inputs["mach"], inputs["alpha"])
            partials[of, "mach"] = d_dm
            partials[of, "alpha"] = d_da
        if self.options["output_cl_derivatives"]:
            d_mm, d_ma, d_aa = seed_cl_second_partials(inputs["mach"], inputs["alpha"])
            partials["CL_mach", "mach"] = d_mm
            partials["CL_mach", "alpha"] = d_ma
            partials["CL_alpha", "mach"] = d_ma
            partials["CL_alpha", "alpha"] = d_aa


def _finite(name, value):
    if not math.isfinite(value):
        raise ValueError(f"option '{name}' must be finite, got {value!r}")


class ConstantAeroComp(om.ExplicitComponent):
    """Constant CD and CL (options), independent of mach and alpha: no partials are declared.

    With ``output_cl_derivatives`` also CL_mach = CL_alpha = 0 (no partials).
    """

    def initialize(self):
        _declare_common_options(self)
        self.options.declare("cd", types=(int, float), default=0.5, check_valid=_finite,
                             desc="constant drag coefficient")
        self.options.declare("cl", types=(int, float), default=0.0, check_valid=_finite,
                             desc="constant lift coefficient")

    def setup(self):
        _aero_io(self)

    def compute(self, inputs, outputs):
        outputs["CD"] = self.options["cd"]
        outputs["CL"] = self.options["cl"]
        if self.options["output_cl_derivatives"]:
            outputs["CL_mach"] = 0.0
            outputs["CL_alpha"] = 0.0
