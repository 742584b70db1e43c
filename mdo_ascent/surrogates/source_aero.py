"""``aero = "source"``: the aero data source itself as the aero model of a ladder level (issue #14, item 2).

A cheap source's exact functions (`aero_data.AeroDataSource.truth`: seed eqs. 13-14 for the analytic
source, the user's function for ``source = "python"``) drive the trajectory directly, so the optimum with
the exact aero can be compared with the surrogate's optimum on the same truth (`bench/adaptive.py`).

`SourceAeroComp` wraps a numpy callable ``fn(mach, alpha) -> (CD, CL)`` (alpha in rad), vectorised over
num_nodes, diagonal partials (declared rows = cols):

* the partials of CD and CL are by complex step through ``fn`` (step 1e-30: exact to rounding; ``fn``
  must be complex-step safe: numpy ufuncs, no ``abs``/``np.real``/comparisons on the inputs);
* with ``output_cl_derivatives``, CL_mach = dCL/dM and CL_alpha = dCL/dalpha (the stability criterion's
  inputs) are the same complex-step derivatives, and THEIR partials (second derivatives of CL) are
  central differences of the complex-step first derivatives, step ``fd_step`` relative (default 1e-5,
  absolute at least 1e-5): O(step^2) accurate, checked against check_partials in the tests.

A command source (one external run per sample) or a table of runs cannot be the aero model:
`source_aero_factory` raises ValueError, and the mission check refuses such a level.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

CS_STEP = 1e-30


def _pair(fn, mach, alpha):
    cd, cl = fn(mach, alpha)
    shape = np.shape(mach)
    return np.broadcast_to(cd, shape), np.broadcast_to(cl, shape)


def cs_partials(fn, mach, alpha):
    """(CD, CL, dCD/dM, dCD/dalpha, dCL/dM, dCL/dalpha) of ``fn`` by complex step."""
    mach = np.asarray(mach, float)
    alpha = np.asarray(alpha, float)
    cd, cl = _pair(fn, mach, alpha)
    dm = _pair(fn, mach + 1j * CS_STEP, alpha.astype(complex))
    da = _pair(fn, mach.astype(complex), alpha + 1j * CS_STEP)
    return (np.real(cd).astype(float), np.real(cl).astype(float), np.imag(dm[0]) / CS_STEP,
            np.imag(da[0]) / CS_STEP, np.imag(dm[1]) / CS_STEP, np.imag(da[1]) / CS_STEP)


class SourceAeroComp(om.ExplicitComponent):
    """CD, CL (and CL_mach, CL_alpha) of a numpy callable ``function(mach, alpha) -> (CD, CL)`` (module
    docstring: complex-step partials, central differences for the second derivatives)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("function", recordable=False,
                             desc="callable (mach, alpha rad) -> (CD, CL), numpy, complex-step safe")
        self.options.declare("output_cl_derivatives", types=bool, default=False,
                             desc="also output CL_mach = dCL/dM and CL_alpha = dCL/dalpha (seed eq. 4)")
        self.options.declare("fd_step", types=float, default=1e-5,
                             desc="relative step of the central differences of the second derivatives")

    def setup(self):
        if not callable(self.options["function"]):
            raise ValueError(f"{self.msginfo}: option 'function' must be callable")
        nn = self.options["num_nodes"]
        self.add_input("mach", shape=(nn,), units=None, desc="Mach number")
        self.add_input("alpha", shape=(nn,), units="rad", desc="angle of attack")
        self.add_output("CD", shape=(nn,), units=None, desc="drag coefficient")
        self.add_output("CL", shape=(nn,), units=None, desc="lift coefficient")
        outs = ["CD", "CL"]
        if self.options["output_cl_derivatives"]:
            self.add_output("CL_mach", shape=(nn,), units=None, desc="dC_L/dM, partial of CL in the Mach number")
            self.add_output("CL_alpha", shape=(nn,), units="1/rad", desc="dC_L/dalpha, partial of CL in alpha")
            outs += ["CL_mach", "CL_alpha"]
        ar = np.arange(nn)
        for of in outs:
            for wrt in ("mach", "alpha"):
                self.declare_partials(of, wrt, rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        cd, cl, _, _, cl_m, cl_a = cs_partials(self.options["function"], inputs["mach"], inputs["alpha"])
        if not (np.all(np.isfinite(cd)) and np.all(np.isfinite(cl))):
            raise om.AnalysisError(f"{self.msginfo}: the aero function returned non-finite CD or CL")
        outputs["CD"], outputs["CL"] = cd, cl
        if self.options["output_cl_derivatives"]:
            outputs["CL_mach"], outputs["CL_alpha"] = cl_m, cl_a

    def compute_partials(self, inputs, partials):
        fn, m, a = self.options["function"], inputs["mach"], inputs["alpha"]
        _, _, cd_m, cd_a, cl_m, cl_a = cs_partials(fn, m, a)
        partials["CD", "mach"], partials["CD", "alpha"] = cd_m, cd_a
        partials["CL", "mach"], partials["CL", "alpha"] = cl_m, cl_a
        if self.options["output_cl_derivatives"]:
            s = self.options["fd_step"]
            hm = np.maximum(s * np.abs(m), 1e-5)
            ha = np.maximum(s * np.abs(a), 1e-5)
            p, q = cs_partials(fn, m + hm, a), cs_partials(fn, m - hm, a)
            partials["CL_mach", "mach"] = (p[4] - q[4]) / (2 * hm)
            partials["CL_alpha", "mach"] = (p[5] - q[5]) / (2 * hm)
            p, q = cs_partials(fn, m, a + ha), cs_partials(fn, m, a - ha)
            partials["CL_mach", "alpha"] = (p[4] - q[4]) / (2 * ha)
            partials["CL_alpha", "alpha"] = (p[5] - q[5]) / (2 * ha)


def source_aero_factory(source):
    """``aero_factory(num_nodes)`` of `trajectory.build_problem`: a `SourceAeroComp` on the source's exact
    functions (``source.truth``; ValueError for a source without them: a command, a table)."""
    fn = getattr(source, "truth", None)
    if fn is None:
        raise ValueError(f"aero = \"source\" needs a source with exact functions (analytic or python), "
                         f"not {type(getattr(source, 'inner', source)).__name__}")

    def factory(num_nodes):         # as KrigingAeroComp: CL_mach, CL_alpha always there (stability levels)
        return SourceAeroComp(num_nodes=num_nodes, function=fn, output_cl_derivatives=True)
    factory.function = fn
    return factory
