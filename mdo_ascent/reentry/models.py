"""What both reentry formulations share: the ODE options, the atmosphere, the aero (the vehicle's polynomials
or an ``aero_factory``), the heating and load factor, the aero surfaces' sample box and truth, and the names
of the one phase."""
from __future__ import annotations

import math

import numpy as np
import openmdao.api as om
from openmdao.utils.units import unit_conversion

from ..components.atmosphere import ExponentialAtmosphereComp, MSISAtmosphereComp
from ..components.entry import BettsHeatingComp, LoadFactorComp, PolynomialAeroComp, polynomial_aero
from ..mission import REENTRY_PHASE, ReentryMission
from ..trajectory.problem import new_problem

TRAJ = "traj"
PHASE = REENTRY_PHASE

BTU_FT2_S = "Btu/ft**2/s"
_W_PER_BTU_FT2_S = unit_conversion(BTU_FT2_S, "W/m**2")[0]

def _declare_ode_options(options):
    """The options shared by both reentry ODEs (ECI and spherical states)."""
    options.declare("num_nodes", types=int, desc="number of nodes")
    options.declare("mission", types=ReentryMission, desc="the reentry mission (planet, physics, vehicle)")
    options.declare("aero_factory", default=None, allow_none=True, recordable=False,
                    desc="callable(num_nodes) -> component with inputs mach, alpha (rad) and outputs "
                         "CD, CL (e.g. adaptive.kriging_aero_factory); None: the vehicle's polynomials")

def _atmosphere_comp(ms, nn):
    ph = ms.physics
    if ph.atmosphere == "exponential":
        at = ms.atmosphere
        return ExponentialAtmosphereComp(num_nodes=nn, rho0=at.rho0, p0=at.p0, scale_height=at.scale_height)
    if ph.atmosphere == "msis":
        e, mo = ms.entry, ms.msis
        return MSISAtmosphereComp(num_nodes=nn, latitude_deg=math.degrees(e.latitude),
                                  longitude_deg=math.degrees(e.longitude), date=mo.date, f107=mo.f107,
                                  f107a=mo.f107a, ap=mo.ap)
    raise ValueError(f"physics.atmosphere must be 'exponential' or 'msis', got {ph.atmosphere!r}")

def _add_aero(ode, mission, nn, aero_factory):
    """The aero subsystem: the vehicle's C_L(alpha), C_D(alpha) polynomials, or ``aero_factory(nn)`` (inputs
    mach and alpha, outputs CD and CL, e.g. a `KrigingAeroComp`); its other outputs stay unpromoted."""
    veh = mission.vehicle
    if aero_factory is None:
        ode.add_subsystem("aero", PolynomialAeroComp(num_nodes=nn, cl_coeffs=veh.cl_coeffs, cd_coeffs=veh.cd_coeffs),
                          promotes_inputs=["alpha"], promotes_outputs=["CL", "CD"])
    else:
        ode.add_subsystem("aero", aero_factory(nn), promotes_inputs=["mach", "alpha"], promotes_outputs=["CL", "CD"])

def _add_heating_and_loads(ode, mission, nn, airspeed):
    """Betts' heating (with a heating model, `has_heating`) and the load factor of either ODE; ``airspeed``:
    the heating's airspeed input as the ODE promotes it ("airspeed", or ("airspeed", "v"))."""
    ht, veh = mission.heating, mission.vehicle
    if has_heating(mission):
        ode.add_subsystem("heating", BettsHeatingComp(num_nodes=nn, qa_coeffs=ht.qa_coeffs, qr_coeff=ht.qr_coeff,
                                                      v_exponent=ht.v_exponent, v_ref=ht.v_ref_ft_s),
                          promotes_inputs=["rho", airspeed, "alpha"], promotes_outputs=["heat_flux"])
    ode.add_subsystem("loads", LoadFactorComp(num_nodes=nn, reference_area=veh.reference_area),
                      promotes_inputs=["CD", "CL", "q", "m"], promotes_outputs=["load_factor"])

#: default sample box of the shuttle's aero surfaces (`aero_bounds`): Mach from 0 to this factor times the
#: entry Mach number, alpha from 0 to 45 deg (clipped to the control bounds); Betts' optimum flies
#: alpha ~ 17-42 deg between Mach ~ 28 and ~ 2.5.
AERO_MACH_FACTOR = 1.05
AERO_ALPHA_MAX_DEG = 45.0


def aero_bounds(mission, alpha_max_deg=AERO_ALPHA_MAX_DEG, mach_factor=AERO_MACH_FACTOR):
    """The (Mach, alpha rad) sample box of the reentry's aero surfaces: ((0, mach_factor * M_entry),
    (max(0, alpha_min), min(alpha_max_deg, alpha_max))), M_entry from the entry speed and the speed of
    sound of the mission's atmosphere at the entry altitude."""
    p = new_problem(f"reentry_sos_{id(mission)}")
    p.model.add_subsystem("atm", _atmosphere_comp(mission, 1), promotes=["*"])
    p.setup(check=False)
    p.set_val("h", mission.entry.altitude, units="m")
    p.run_model()
    m_entry = mission.entry.speed / float(p.get_val("sos", units="m/s")[0])
    ctl = mission.controls
    a_lo = max(0.0, ctl.alpha_min)
    a_hi = min(math.radians(alpha_max_deg), ctl.alpha_max)
    return ((0.0, mach_factor * m_entry), (a_lo, a_hi))


def polynomial_truth(mission):
    """``fn(mach, alpha rad) -> (CD, CL)``: the vehicle's polynomials (`components.entry.polynomial_aero`,
    the coefficients of the mission), Mach-independent."""
    cl_c, cd_c = list(mission.vehicle.cl_coeffs), list(mission.vehicle.cd_coeffs)

    def truth(mach, alpha):
        mach = np.asarray(mach, float)
        cl, cd = polynomial_aero(np.asarray(alpha, float) / (math.pi / 180.0), cl_c, cd_c)
        return np.broadcast_to(cd, mach.shape).copy(), np.broadcast_to(cl, mach.shape).copy()
    return truth


def polynomial_aero_source(mission):
    """The shuttle's aero "data source": a `CallableAeroSource` of `polynomial_truth` (counts evaluations);
    its ``truth`` attribute lets `adaptive.adaptive_sampling` report the surfaces' errors along the path."""
    from ..surrogates import CallableAeroSource
    fn = polynomial_truth(mission)
    src = CallableAeroSource(fn)
    src.truth = fn
    return src


def has_heating(mission):
    ht = mission.heating
    return ht.qa_coeffs is not None and None not in (ht.qr_coeff, ht.v_exponent, ht.v_ref_ft_s)

def is_spherical(mission):
    return getattr(mission, "states", "spherical") == "spherical"

def _phase(prob):
    return prob.model._get_subsystem(f"{TRAJ}.phases.{PHASE}")

def _get(prob, var, units=None):
    return prob.get_val(f"{TRAJ}.{PHASE}.timeseries.{var}", units=units)
