"""Propulsion: thrust at altitude (seed eq. 10) and propellant mass flow.

Seed eq. 10, the one-dimensional gas-dynamic thrust at ambient pressure p:

    F(p) = F_d + A_e (p_d - p)

with F_d the design thrust at the design ambient pressure p_d and A_e the nozzle exit area. The vacuum thrust
is F_vac = F_d + A_e p_d. The propellant mass flow is that of the engine, independent of the ambient pressure:

    mdot = F_vac / (g0 I_sp,vac)

`combine_engines` reduces several engines burning together (core + strap-ons) to the one equivalent engine
with exactly the same F(p) and the same total mass flow.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Optional

import numpy as np
import openmdao.api as om

from .. import constants as C


class EquivalentEngine(NamedTuple):
    """Design data of one engine (or of several combined); attribute names match `mission.Engine`."""
    thrust: float                 # N, design thrust F_d at p_design
    p_design: float               # Pa
    exit_area: float              # m**2
    isp_vac: Optional[float]      # s, vacuum specific impulse (None when nothing burns)


def thrust_at_pressure(p, thrust_design, p_design, exit_area):
    """Seed eq. 10: F(p) = F_d + A_e (p_d - p), N. `p` may be an array (Pa)."""
    return thrust_design + exit_area * (p_design - p)


def vacuum_thrust(thrust_design, p_design, exit_area):
    """F_vac = F_d + A_e p_d, N."""
    return thrust_design + exit_area * p_design


def mass_flow(thrust_design, p_design, exit_area, isp_vac):
    """Propellant mass flow F_vac / (g0 I_sp,vac), kg/s; 0 when the vacuum thrust is 0."""
    f_vac = vacuum_thrust(thrust_design, p_design, exit_area)
    if f_vac == 0.0:
        return 0.0
    return f_vac / (C.G0 * isp_vac)


def _check_engine(thrust_design, p_design, exit_area, isp_vac, where="ThrustComp"):
    """Raise ValueError naming the bad option; accepts a coast (everything 0, isp_vac None)."""
    for name, val in (("thrust_design", thrust_design), ("p_design", p_design), ("exit_area", exit_area)):
        if not (math.isfinite(val) and val >= 0.0):
            raise ValueError(f"{where}: option '{name}' must be finite and >= 0, got {val!r}")
    if thrust_design == 0.0:
        if exit_area * p_design != 0.0:
            raise ValueError(f"{where}: option 'thrust_design' is 0 (a coast) but exit_area * p_design = "
                             f"{exit_area * p_design!r} N would still give thrust; set exit_area or "
                             f"p_design to 0")
        if isp_vac is not None and not (math.isfinite(isp_vac) and isp_vac > 0.0):
            raise ValueError(f"{where}: option 'isp_vac' must be None or finite and > 0, got {isp_vac!r}")
        return
    if isp_vac is None or not (math.isfinite(isp_vac) and isp_vac > 0.0):
        raise ValueError(f"{where}: option 'isp_vac' must be finite and > 0 when thrust_design > 0, "
                         f"got {isp_vac!r}")


def combine_engines(engines):
    """The single engine equivalent to `engines` burning together.

    Each engine has attributes ``thrust`` (F_d, N), ``p_design`` (Pa), ``exit_area`` (m**2) and ``isp_vac``
    (s), as `mission.Engine`. The result gives exactly the same F(p) for every p and the same total mdot:

        A_e = sum A_e,k,  p_d = sum(A_e,k p_d,k) / A_e (0 if A_e = 0),  F_d = sum F_d,k,
        I_sp = F_vac / (g0 mdot),  F_vac = sum F_vac,k,  mdot = sum mdot_k.

    An empty list (a coast) gives ``EquivalentEngine(0, 0, 0, None)``.
    """
    engines = list(engines)
    if not engines:
        return EquivalentEngine(0.0, 0.0, 0.0, None)
    f_d = a_e = a_p = f_vac = mdot = 0.0
    for k, eng in enumerate(engines):
        name = getattr(eng, "name", f"engines[{k}]")
        _check_engine(eng.thrust, eng.p_design, eng.exit_area, eng.isp_vac, where=f"combine_engines({name})")
        f_d += eng.thrust
        a_e += eng.exit_area
        a_p += eng.exit_area * eng.p_design
        f_vac += vacuum_thrust(eng.thrust, eng.p_design, eng.exit_area)
        mdot += mass_flow(eng.thrust, eng.p_design, eng.exit_area, eng.isp_vac)
    p_d = a_p / a_e if a_e > 0.0 else 0.0
    isp = f_vac / (C.G0 * mdot) if mdot > 0.0 else None
    return EquivalentEngine(f_d, p_d, a_e, isp)


class ThrustComp(om.ExplicitComponent):
    """Thrust magnitude at the ambient pressure (seed eq. 10) and propellant mass flow.

    thrust = F_d + A_e (p_d - p)   (``thrust_at_altitude=True``)
    thrust = F_d                   (``thrust_at_altitude=False``: the low-fidelity model)
    mdot   = (F_d + A_e p_d) / (g0 I_sp,vac), constant, in both cases.

    A coast uses ``thrust_design=0`` (and exit_area or p_design 0): thrust = mdot = 0. Both partials are
    constant (d thrust/d p = -A_e) and declared once with ``val=``; mdot depends on nothing.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("thrust_design", types=(int, float), default=0.0,
                             desc="design thrust F_d at ambient pressure p_design, N (0: coast)")
        self.options.declare("p_design", types=(int, float), default=0.0,
                             desc="ambient pressure p_d of the design thrust, Pa (0: F_d is vacuum thrust)")
        self.options.declare("exit_area", types=(int, float), default=0.0,
                             desc="total nozzle exit area A_e, m**2 (0: thrust independent of pressure)")
        self.options.declare("isp_vac", types=(int, float), default=None, allow_none=True,
                             desc="vacuum specific impulse, s (required > 0 when thrust_design > 0)")
        self.options.declare("thrust_at_altitude", types=bool, default=True,
                             desc="seed eq. 10 on; False: thrust = thrust_design at every pressure")

    def setup(self):
        nn = self.options["num_nodes"]
        if nn < 1:
            raise ValueError(f"ThrustComp: option 'num_nodes' must be >= 1, got {nn}")
        opt = self.options
        _check_engine(float(opt["thrust_design"]), float(opt["p_design"]), float(opt["exit_area"]),
                      None if opt["isp_vac"] is None else float(opt["isp_vac"]))

        self.add_input("p", val=np.zeros(nn), units="Pa", desc="ambient pressure")
        self.add_output("thrust", val=np.zeros(nn), units="N", desc="thrust magnitude (seed eq. 10)")
        self.add_output("mdot", val=np.zeros(nn), units="kg/s",
                        desc="propellant mass flow, >= 0 (independent of ambient pressure)")

        if opt["thrust_at_altitude"] and opt["exit_area"] > 0.0 and opt["thrust_design"] > 0.0:
            ar = np.arange(nn)
            self.declare_partials("thrust", "p", rows=ar, cols=ar, val=-float(opt["exit_area"]))

    def compute(self, inputs, outputs):
        opt = self.options
        f_d, p_d, a_e = float(opt["thrust_design"]), float(opt["p_design"]), float(opt["exit_area"])
        if f_d == 0.0:                       # coast
            outputs["thrust"] = 0.0
            outputs["mdot"] = 0.0
            return
        if opt["thrust_at_altitude"]:
            outputs["thrust"] = thrust_at_pressure(inputs["p"], f_d, p_d, a_e)
        else:
            outputs["thrust"] = f_d
        outputs["mdot"] = mass_flow(f_d, p_d, a_e, float(opt["isp_vac"]))
