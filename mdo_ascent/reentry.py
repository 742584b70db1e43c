"""Reentry: an unpowered point mass gliding through the atmosphere, angle of attack and bank as controls.

``build_problem(mission)`` turns a `mission.ReentryMission` (``type = "reentry"``, docs/reentry.md) into an
`om.Problem` with one Dymos phase, in one of two formulations (``[model] states``):

* ``"spherical"`` (the default): ODE `ReentrySphericalODE`, states h, lon, lat, v, gamma, psi (Betts' /
  Vinh's equations, `components.entry.SphericalGlideEOMComp`), terminal altitude, speed and flight-path
  angle fixed as final state values, the interpolated `automatic_guess`; solves Betts' shuttle with IPOPT's
  limited-memory Hessian in seconds;
* ``"eci"``: the ODE below, states r, v, terminal boundary constraints, the flown `simulated_guess`; needs
  the exact Hessian (`ECI_IPOPT_OPTIONS`), about 50x slower; kept for J2 gravity.

ECI formulation:

* ODE `ReentryODE`: the ascent's components where they apply (AltitudeComp, the atmosphere, GravityComp,
  WindComp for the co-rotating air omega x r, RelativeAirflowComp for v_rel, airspeed, q, Mach and the
  drag direction) plus those of `components.entry` (BankLiftComp, PolynomialAeroComp, BettsHeatingComp,
  LoadFactorComp, RangeComp, GlideEOMComp);
* states r, v (ECI; constant mass, a parameter), controls alpha and bank; t0 = 0, free duration;
* initial state fixed from the entry interface (altitude, relative speed, flight-path angle, heading,
  latitude, longitude); terminal altitude, relative speed and relative flight-path angle as boundary
  equalities; path constraints on heat flux, q, load factor and altitude;
* objective: maximise the final crossrange, downrange or latitude, or minimise the heat load
  (integral of the heat flux, an extra state).

``solve(mission)`` runs the mesh sequence (``grid.num_segments`` then ``grid.refine``, each warm started
from the last) and returns a `solution.Solution` whose ``extra`` carries crossrange_deg, downrange_km,
max_heat_flux (W/m**2 and BTU/ft**2/s), heat_load and the terminal state. A terminal condition a glide
cannot reach (more specific energy than at entry) is reported without running the NLP.
"""
from __future__ import annotations

import math
import time as _time

import numpy as np
import openmdao.api as om
import dymos as dm
from openmdao.utils.units import unit_conversion

from .components.airflow import RelativeAirflowComp
from .components.atmosphere import ExponentialAtmosphereComp, MSISAtmosphereComp
from .components.entry import (AirdataComp, BankLiftComp, BettsHeatingComp, GlideEOMComp,
                               GreatCircleRangeComp, LoadFactorComp, PolynomialAeroComp, RangeComp,
                               SphericalGlideEOMComp, polynomial_aero)
from .components.geometry import AltitudeComp
from .components.gravity import GravityComp
from .components.wind import WindComp
from .drivers.ipopt import make_driver
from .drivers.linear import FeedForwardDirectSolver
from .mission import REENTRY_PHASE, ReentryMission
from .solution import PhaseSummary, Solution
from .trajectory import make_transcription

TRAJ = "traj"
PHASE = REENTRY_PHASE

#: ODE outputs added to the timeseries (states r, v and controls alpha, bank come by themselves).
TIMESERIES_OUTPUTS = ("h", "airspeed", "fpa_rel", "q", "mach", "rho", "CL", "CD", "heat_flux", "load_factor",
                      "crossrange", "downrange", "lat", "lon", "v_rel")

#: the same for the spherical formulation (states h, lon, lat, v, gamma, psi come by themselves).
SPHERICAL_TIMESERIES_OUTPUTS = ("q", "mach", "rho", "CL", "CD", "heat_flux", "load_factor", "crossrange",
                                "downrange")

BTU_FT2_S = "Btu/ft**2/s"
_W_PER_BTU_FT2_S = unit_conversion(BTU_FT2_S, "W/m**2")[0]


# ----------------------------------------------------------------------------------------------------------
# ODE
def _declare_ode_options(options):
    """The options shared by both reentry ODEs (ECI and spherical states)."""
    options.declare("num_nodes", types=int, desc="number of nodes")
    options.declare("mission", types=ReentryMission, desc="the reentry mission (planet, physics, vehicle)")
    options.declare("aero_factory", default=None, allow_none=True, recordable=False,
                    desc="callable(num_nodes) -> component with inputs mach, alpha (rad) and outputs "
                         "CD, CL (e.g. adaptive.kriging_aero_factory); None: the vehicle's polynomials")


class ReentryODE(om.Group):
    """Unpowered 3-DOF entry dynamics in ECI with alpha and bank as inputs (see the module docstring).

    Promoted inputs: r, v, m, alpha, bank, time. Outputs: h, rho, g, v_air, v_rel, airspeed, q, mach, d,
    l, fpa_rel, CL, CD, heat_flux (when a heating model is given), load_factor, downrange, crossrange, lat,
    lon, r_dot, v_dot (tagged state rates).
    """

    def initialize(self):
        _declare_ode_options(self.options)

    def setup(self):
        nn = self.options["num_nodes"]
        ms = self.options["mission"]
        pl, ph, veh = ms.planet, ms.physics, ms.vehicle
        if ph.gravity not in ("spherical", "j2"):
            raise ValueError(f"ReentryODE: physics.gravity must be 'spherical' or 'j2', got {ph.gravity!r}")
        self.add_subsystem("altitude", AltitudeComp(num_nodes=nn, radius=pl.radius),
                           promotes_inputs=["r"], promotes_outputs=["h"])
        self.add_subsystem("atmosphere", _atmosphere_comp(ms, nn), promotes_inputs=["h"],
                           promotes_outputs=["rho", "sos"])
        self.add_subsystem("gravity", GravityComp(num_nodes=nn, model=ph.gravity, mu=pl.mu, radius=pl.radius,
                                                  j2=pl.j2),
                           promotes_inputs=["r"], promotes_outputs=["g"])
        self.add_subsystem("air", WindComp(num_nodes=nn, profile=None, omega=pl.omega),
                           promotes_inputs=["r", "h"], promotes_outputs=["v_air"])
        # RelativeAirflowComp's u-dependent outputs (alpha, l) are not used: alpha is a control and the lift
        # direction comes from the bank angle. Its input u is left at its default (unconnected).
        self.add_subsystem("airflow", RelativeAirflowComp(num_nodes=nn),
                           promotes_inputs=["v", "v_air", "rho", "sos"],
                           promotes_outputs=["v_rel", "airspeed", "q", "mach", "d"])
        self.add_subsystem("lift", BankLiftComp(num_nodes=nn), promotes_inputs=["r", "v_rel", "bank"],
                           promotes_outputs=["l", "fpa_rel"])
        _add_aero(self, ms, nn, self.options["aero_factory"])
        ht = ms.heating
        if ht.qa_coeffs is not None and None not in (ht.qr_coeff, ht.v_exponent, ht.v_ref_ft_s):
            self.add_subsystem("heating", BettsHeatingComp(num_nodes=nn, qa_coeffs=ht.qa_coeffs, qr_coeff=ht.qr_coeff,
                                                           v_exponent=ht.v_exponent, v_ref=ht.v_ref_ft_s),
                               promotes_inputs=["rho", "airspeed", "alpha"], promotes_outputs=["heat_flux"])
        self.add_subsystem("loads", LoadFactorComp(num_nodes=nn, reference_area=veh.reference_area),
                           promotes_inputs=["CD", "CL", "q", "m"], promotes_outputs=["load_factor"])
        r0, v0 = entry_state(ms)
        self.add_subsystem("range", RangeComp(num_nodes=nn, r0=r0, heading0=_heading_vector(ms), omega=pl.omega),
                           promotes_inputs=["r", "time"],
                           promotes_outputs=["downrange", "crossrange", "lat", "lon"])
        self.add_subsystem("eom", GlideEOMComp(num_nodes=nn, reference_area=veh.reference_area),
                           promotes_inputs=["v", "m", "CD", "CL", "q", "d", "l", "g"],
                           promotes_outputs=["r_dot", "v_dot"])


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


#: states of the spherical formulation: name -> (units, rate source)
SPHERICAL_STATES = {"h": ("m", "h_dot"), "lon": ("rad", "lon_dot"), "lat": ("rad", "lat_dot"),
                    "v": ("m/s", "v_dot"), "gamma": ("rad", "gamma_dot"), "psi": ("rad", "psi_dot")}


class ReentrySphericalODE(om.Group):
    """Unpowered 3-DOF entry dynamics in Earth-fixed spherical states (``[model] states = "spherical"``):
    altitude h, longitude lon, latitude lat, relative speed v, flight-path angle gamma and heading psi
    (`components.entry.SphericalGlideEOMComp`: Betts' equations, plus Vinh's rotation terms when the planet
    rotates), alpha and bank as inputs. Spherical (inverse-square) gravity only; no wind, so the airspeed is
    v. Outputs: rho, sos, q, mach, CL, CD, heat_flux (with a heating model), load_factor, downrange,
    crossrange and the six state rates h_dot, lon_dot, lat_dot, v_dot, gamma_dot, psi_dot.
    """

    def initialize(self):
        _declare_ode_options(self.options)

    def setup(self):
        nn = self.options["num_nodes"]
        ms = self.options["mission"]
        pl, veh, e = ms.planet, ms.vehicle, ms.entry
        if ms.physics.gravity != "spherical":
            raise ValueError("ReentrySphericalODE: physics.gravity must be 'spherical' with [model] states = "
                             f"'spherical' (got {ms.physics.gravity!r}; use states = 'eci' for J2)")
        self.add_subsystem("atmosphere", _atmosphere_comp(ms, nn), promotes_inputs=["h"],
                           promotes_outputs=["rho", "sos"])
        self.add_subsystem("airdata", AirdataComp(num_nodes=nn), promotes_inputs=["rho", "v", "sos"],
                           promotes_outputs=["q", "mach"])
        _add_aero(self, ms, nn, self.options["aero_factory"])
        ht = ms.heating
        if has_heating(ms):
            self.add_subsystem("heating", BettsHeatingComp(num_nodes=nn, qa_coeffs=ht.qa_coeffs, qr_coeff=ht.qr_coeff,
                                                           v_exponent=ht.v_exponent, v_ref=ht.v_ref_ft_s),
                               promotes_inputs=["rho", ("airspeed", "v"), "alpha"], promotes_outputs=["heat_flux"])
        self.add_subsystem("loads", LoadFactorComp(num_nodes=nn, reference_area=veh.reference_area),
                           promotes_inputs=["CD", "CL", "q", "m"], promotes_outputs=["load_factor"])
        self.add_subsystem("range", GreatCircleRangeComp(num_nodes=nn, lat0=e.latitude, lon0=e.longitude,
                                                         heading0=e.heading),
                           promotes_inputs=["lat", "lon"], promotes_outputs=["downrange", "crossrange"])
        self.add_subsystem("eom", SphericalGlideEOMComp(num_nodes=nn, reference_area=veh.reference_area,
                                                        radius=pl.radius, mu=pl.mu, omega=pl.omega),
                           promotes_inputs=["h", "v", "gamma", "psi", "lat", "q", "CL", "CD", "bank", "m"],
                           promotes_outputs=list(SPHERICAL_STATES[k][1] for k in SPHERICAL_STATES))
        self.set_input_defaults("h", val=np.full(nn, e.altitude), units="m")
        self.set_input_defaults("v", val=np.full(nn, e.speed), units="m/s")


def _add_aero(ode, mission, nn, aero_factory):
    """The aero subsystem: the vehicle's C_L(alpha), C_D(alpha) polynomials, or ``aero_factory(nn)`` (inputs
    mach and alpha, outputs CD and CL, e.g. a `KrigingAeroComp`); its other outputs stay unpromoted."""
    veh = mission.vehicle
    if aero_factory is None:
        ode.add_subsystem("aero", PolynomialAeroComp(num_nodes=nn, cl_coeffs=veh.cl_coeffs, cd_coeffs=veh.cd_coeffs),
                          promotes_inputs=["alpha"], promotes_outputs=["CL", "CD"])
    else:
        ode.add_subsystem("aero", aero_factory(nn), promotes_inputs=["mach", "alpha"], promotes_outputs=["CL", "CD"])


#: default sample box of the shuttle's aero surfaces (`aero_bounds`): Mach from 0 to this factor times the
#: entry Mach number, alpha from 0 to 45 deg (clipped to the control bounds); Betts' optimum flies
#: alpha ~ 17-42 deg between Mach ~ 28 and ~ 2.5.
AERO_MACH_FACTOR = 1.05
AERO_ALPHA_MAX_DEG = 45.0


def aero_bounds(mission, alpha_max_deg=AERO_ALPHA_MAX_DEG, mach_factor=AERO_MACH_FACTOR):
    """The (Mach, alpha rad) sample box of the reentry's aero surfaces: ((0, mach_factor * M_entry),
    (max(0, alpha_min), min(alpha_max_deg, alpha_max))), M_entry from the entry speed and the speed of
    sound of the mission's atmosphere at the entry altitude."""
    p = om.Problem(name=f"reentry_sos_{id(mission)}", reports=False)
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
    from .surrogates import CallableAeroSource
    fn = polynomial_truth(mission)
    src = CallableAeroSource(fn)
    src.truth = fn
    return src


def has_heating(mission):
    ht = mission.heating
    return ht.qa_coeffs is not None and None not in (ht.qr_coeff, ht.v_exponent, ht.v_ref_ft_s)


# ----------------------------------------------------------------------------------------------------------
# entry state and geometry
def _enu(lat, lon):
    east = np.array([-math.sin(lon), math.cos(lon), 0.0])
    north = np.array([-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)])
    up = np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
    return east, north, up


def _heading_vector(mission):
    e = mission.entry
    east, north, _ = _enu(e.latitude, e.longitude)
    return math.sin(e.heading) * east + math.cos(e.heading) * north


def entry_state(mission):
    """ECI (r0, v0) at t = 0 from the entry interface: the relative velocity (speed, flight-path angle,
    heading) plus the surface rotation omega x r0."""
    e, pl = mission.entry, mission.planet
    _, _, up = _enu(e.latitude, e.longitude)
    r0 = (pl.radius + e.altitude) * up
    v_rel = e.speed * (math.cos(e.flight_path_angle) * _heading_vector(mission) + math.sin(e.flight_path_angle) * up)
    return r0, v_rel + np.cross([0.0, 0.0, pl.omega], r0)


def _rot_z(angle, x):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * x[:, 0] - s * x[:, 1], s * x[:, 0] + c * x[:, 1], x[:, 2]], axis=1)


def eci_to_spherical(mission, t, r, v):
    """Earth-fixed spherical states (h, lon, lat, v, gamma, psi; a dict of (n,) arrays, SI and rad) of ECI
    positions and velocities (n, 3) at times t (s): the Earth-fixed frame is ECI rotated by -omega t; v, gamma
    and psi are those of the velocity relative to the surface. Longitude and heading are unwrapped."""
    pl = mission.planet
    t, r, v = np.asarray(t, float), np.asarray(r, float), np.asarray(v, float)
    rel = v - np.cross(np.array([0.0, 0.0, pl.omega]), r)
    r_ef, v_ef = _rot_z(-pl.omega * t, r), _rot_z(-pl.omega * t, rel)
    rm = np.sqrt(np.sum(r_ef * r_ef, axis=1))
    lat = np.arcsin(r_ef[:, 2] / rm)
    lon = np.unwrap(np.arctan2(r_ef[:, 1], r_ef[:, 0]))
    east = np.stack([-np.sin(lon), np.cos(lon), 0.0 * lon], axis=1)
    north = np.stack([-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)], axis=1)
    vm = np.sqrt(np.sum(v_ef * v_ef, axis=1))
    gamma = np.arcsin(np.sum(v_ef * r_ef, axis=1) / (rm * vm))
    psi = np.unwrap(np.arctan2(np.sum(v_ef * east, axis=1), np.sum(v_ef * north, axis=1)))
    return {"h": rm - pl.radius, "lon": lon, "lat": lat, "v": vm, "gamma": gamma, "psi": psi}


def spherical_to_eci(mission, t, h, lon, lat, v, gamma, psi):
    """ECI (r, v) (n, 3) of Earth-fixed spherical states at times t (the inverse of `eci_to_spherical`)."""
    pl = mission.planet
    t = np.asarray(t, float)
    cl, sl, cn, sn = np.cos(lat), np.sin(lat), np.cos(lon), np.sin(lon)
    up = np.stack([cl * cn, cl * sn, sl], axis=1)
    east = np.stack([-sn, cn, 0.0 * cn], axis=1)
    north = np.stack([-sl * cn, -sl * sn, cl], axis=1)
    v_ef = (np.asarray(v)[:, None] * (np.cos(gamma)[:, None] * (np.sin(psi)[:, None] * east
                                                                + np.cos(psi)[:, None] * north)
                                      + np.sin(gamma)[:, None] * up))
    r = _rot_z(pl.omega * t, (pl.radius + np.asarray(h))[:, None] * up)
    return r, _rot_z(pl.omega * t, v_ef) + np.cross(np.array([0.0, 0.0, pl.omega]), r)


def specific_energy(mission, altitude, speed):
    """Specific mechanical energy v**2/2 - mu/r (J/kg) at an altitude and speed (spherical gravity)."""
    r = mission.planet.radius + altitude
    return 0.5 * speed * speed - mission.planet.mu / r


def unreachable_terminal(mission):
    """A reason (text) why the terminal conditions cannot be reached by a glide, or None.

    Drag only removes energy: the terminal relative specific energy v**2/2 - mu/r cannot exceed the entry's
    (exact without rotation; with rotation the centrifugal term changes it by at most omega**2 R**2 / 2,
    about 0.11 MJ/kg for the Earth, which is allowed for).
    """
    tm, e, pl = mission.terminal, mission.entry, mission.planet
    if tm.altitude is None and tm.speed is None:
        return None
    e0 = specific_energy(mission, e.altitude, e.speed)
    h_f = tm.altitude if tm.altitude is not None else 0.0
    v_f = tm.speed if tm.speed is not None else 0.0
    e_f = specific_energy(mission, h_f, v_f)
    slack = 0.5 * (pl.omega * (pl.radius + max(e.altitude, h_f))) ** 2
    if e_f > e0 + slack:
        return (f"the terminal state (altitude {h_f / 1e3:.3f} km, speed {v_f:.1f} m/s) has a specific energy "
                f"{(e_f - e0) / 1e6:.3f} MJ/kg above the entry state's (altitude {e.altitude / 1e3:.3f} km, "
                f"speed {e.speed:.1f} m/s): an unpowered glide only loses energy")
    return None


# ----------------------------------------------------------------------------------------------------------
# scaling and building
def is_spherical(mission):
    return getattr(mission, "states", "spherical") == "spherical"


def scales(mission):
    """Scaling references (SI). ECI: r, v refs and defect refs. Spherical (as Dymos' shuttle example, in
    SI): altitude ref0/ref the terminal and entry altitudes with a defect ref of 1/300 of the entry altitude
    (about 1000 ft for the shuttle), speed ref0/ref the terminal and entry speeds, angles 1 rad, duration ref
    a tenth of the guessed duration, objective ref 0.01 rad."""
    e, tm = mission.entry, mission.terminal
    if is_spherical(mission):
        h_lo = tm.altitude if tm.altitude is not None and tm.altitude < e.altitude else 0.0
        v_lo = tm.speed if tm.speed is not None and tm.speed < e.speed else 0.0
        return {"h0": h_lo, "h": e.altitude, "h_defect": e.altitude / 300.0, "v0": v_lo, "v": e.speed,
                "t": mission.time.duration_guess / 10.0, "objective": 0.01}
    return {"r": mission.planet.radius, "v": 10.0 ** math.floor(math.log10(e.speed)),
            "t": 10.0 ** math.floor(math.log10(mission.time.duration_guess)),
            "r_defect": 1.0e4, "v_defect": 10.0}


def _add_spherical_states(phase, mission, sc):
    """States h, lon, lat, v, gamma, psi: initial values fixed at the entry, the terminal altitude, speed and
    flight-path angle fixed at the end when given (Dymos fix_final: no boundary constraint needed)."""
    tm = mission.terminal
    final = {"h": tm.altitude, "v": tm.speed, "gamma": tm.flight_path_angle}
    lim = 89.0 * math.pi / 180.0
    opts = {"h": dict(ref0=sc["h0"], ref=sc["h"], defect_ref=sc["h_defect"], lower=0.0),
            "v": dict(ref0=sc["v0"], ref=sc["v"], lower=0.05 * min(mission.entry.speed, tm.speed or math.inf)),
            "gamma": dict(lower=-lim, upper=lim), "lat": dict(lower=-lim, upper=lim), "lon": {}, "psi": {}}
    for name, (units, rate) in SPHERICAL_STATES.items():
        phase.add_state(name, units=units, rate_source=rate, targets=[name],
                        fix_initial=True, fix_final=final.get(name) is not None, **opts[name])


#: IPOPT options used for ``states = "eci"`` when the file gives none (docs/reentry.md: with IPOPT's L-BFGS
#: Hessian the ECI formulation never converged; the exact Hessian with a monotone barrier does).
ECI_IPOPT_OPTIONS = {"hessian": "fd-colored", "mu_strategy": "monotone", "mu_init": 0.01}

_OBJECTIVE_REFS = {"crossrange": -1.0, "downrange": -1.0, "latitude": -1.0}   # rad: maximise


def _make_driver(mission):
    opt = mission.optimizer
    if opt.name.lower() == "ipopt":
        settings = {"max_iter": int(opt.max_iter), "tol": float(opt.tol), "print_level": int(opt.print_level)}
        if not is_spherical(mission) and not opt.options:
            settings.update(ECI_IPOPT_OPTIONS)     # measured: L-BFGS does not converge in ECI states
        settings.update(opt.options)
        hessian = settings.pop("hessian", None)        # a driver option, not an IPOPT one
        drv = make_driver("ipopt", opt_settings=settings)
        if hessian is not None:
            drv.options["hessian"] = hessian
        drv.options["print_results"] = opt.print_level > 0
        return drv
    if opt.name.lower() == "slsqp":
        return make_driver("slsqp", maxiter=int(opt.max_iter), tol=float(opt.tol), disp=opt.print_level > 0)
    return make_driver(opt.name, opt_settings=dict(opt.options))


def build_problem(mission, *, num_segments=None, setup=True, name=None, driver=True, aero_factory=None):
    """The `om.Problem` of a reentry mission (one Dymos phase; see the module docstring). ``aero_factory``
    (callable(num_nodes) -> component with inputs mach, alpha rad and outputs CD, CL, e.g.
    `adaptive.kriging_aero_factory`) replaces the vehicle's polynomials (None)."""
    nseg = mission.grid.segments.get(PHASE, mission.grid.num_segments) if num_segments is None else int(num_segments)
    sc = scales(mission)
    cons, ctl, tm = mission.constraints, mission.controls, mission.terminal
    heat = has_heating(mission)
    if cons.max_heat_flux is not None and not heat:
        raise ValueError("constraints.max_heat_flux needs a heating model ([heating] coefficients)")
    if mission.objective.kind == "heat_load" and not heat:
        raise ValueError("objective heat_load needs a heating model ([heating] coefficients)")

    pname = name or f"reentry_{mission.name}_{nseg}seg_{int(_time.time() * 1e3) % 100000}"
    prob = om.Problem(name=pname, reports=False)
    traj = prob.model.add_subsystem(TRAJ, dm.Trajectory())
    spherical = is_spherical(mission)
    phase = dm.Phase(ode_class=ReentrySphericalODE if spherical else ReentryODE, ode_init_kwargs={"mission": mission, "aero_factory": aero_factory},
                     transcription=make_transcription(mission.grid, nseg))
    traj.add_phase(PHASE, phase)
    phase.set_time_options(fix_initial=True, initial_val=0.0, units="s", duration_ref=sc["t"],
                           duration_bounds=(mission.time.duration_min, mission.time.duration_max),
                           targets=[] if spherical else ["time"])
    if spherical:
        _add_spherical_states(phase, mission, sc)
    else:
        phase.add_state("r", shape=(3,), units="m", rate_source="r_dot", targets=["r"], fix_initial=True,
                        ref=sc["r"], defect_ref=sc["r_defect"])
        phase.add_state("v", shape=(3,), units="m/s", rate_source="v_dot", targets=["v"], fix_initial=True,
                        ref=sc["v"], defect_ref=sc["v_defect"])
    if mission.objective.kind == "heat_load":
        q_ref = 1.0e6 * sc["t"] / 10.0
        phase.add_state("heat_load", units="J/m**2", rate_source="heat_flux", fix_initial=True,
                        ref=q_ref, defect_ref=q_ref)
    phase.add_control("alpha", units="rad", targets=["alpha"], lower=ctl.alpha_min, upper=ctl.alpha_max,
                      ref=1.0, continuity=True, rate_continuity=True)
    phase.add_control("bank", units="rad", targets=["bank"], lower=ctl.bank_min, upper=ctl.bank_max,
                      ref=1.0, continuity=True, rate_continuity=True)
    phase.add_parameter("m", units="kg", val=mission.vehicle.mass, opt=False, targets=["m"], static_target=False)

    if not spherical:          # spherical: the terminal states are fixed (fix_final), see _add_spherical_states
        if tm.altitude is not None:
            phase.add_boundary_constraint("h", loc="final", equals=tm.altitude, units="m", ref=1.0e4)
        if tm.speed is not None:
            phase.add_boundary_constraint("airspeed", loc="final", equals=tm.speed, units="m/s", ref=1.0e3)
        if tm.flight_path_angle is not None:
            phase.add_boundary_constraint("fpa_rel", loc="final", equals=tm.flight_path_angle, units="rad", ref=0.1)

    if cons.max_heat_flux is not None:
        lim = cons.max_heat_flux / _W_PER_BTU_FT2_S
        phase.add_path_constraint("heat_flux", upper=lim, units=BTU_FT2_S, ref=lim)
    if cons.max_q is not None:
        phase.add_path_constraint("q", upper=cons.max_q, units="Pa", ref=cons.max_q)
    if cons.max_load_factor is not None:
        phase.add_path_constraint("load_factor", upper=cons.max_load_factor, ref=cons.max_load_factor)
    if cons.min_altitude is not None:
        phase.add_path_constraint("h", lower=cons.min_altitude, units="m", ref=1.0e4)

    for out in (SPHERICAL_TIMESERIES_OUTPUTS if spherical else TIMESERIES_OUTPUTS):
        if out == "heat_flux" and not heat:
            continue
        phase.add_timeseries_output(out)

    kind = mission.objective.kind
    if kind == "heat_load":
        phase.add_objective("heat_load", loc="final", ref=q_ref)
    else:
        phase.add_objective(kind if kind != "latitude" else "lat", loc="final",
                            ref=_OBJECTIVE_REFS[kind] * (sc["objective"] if spherical else 1.0))

    if driver:
        prob.driver = _make_driver(mission)
    prob.model.linear_solver = FeedForwardDirectSolver()
    if setup:
        prob.setup(check=False)
        set_initial_guess(prob, mission)
    prob._mdo_ascent = {"mission": mission, "scales": sc}
    return prob


def _phase(prob):
    return prob.model._get_subsystem(f"{TRAJ}.phases.{PHASE}")


# ----------------------------------------------------------------------------------------------------------
# initial guess
def automatic_guess(mission, n=201):
    """A timeseries dict (time, r, v, alpha, bank) of a plausible glide: altitude, speed and flight-path angle
    linear from entry to terminal values; the ground track from the entry point along the entry great circle
    to the guessed downrange, bending to the guessed crossrange. Radius and angles are interpolated, never
    Cartesian components, so the guess stays above ground."""
    e, tm, pl, g = mission.entry, mission.terminal, mission.planet, mission.guess
    T = mission.time.duration_guess
    tau = np.linspace(0.0, 1.0, n)
    h_f = tm.altitude if tm.altitude is not None else 0.3 * e.altitude
    v_f = tm.speed if tm.speed is not None else 0.1 * e.speed
    gam_f = tm.flight_path_angle if tm.flight_path_angle is not None else e.flight_path_angle
    h = e.altitude + (h_f - e.altitude) * tau
    V = e.speed + (v_f - e.speed) * tau
    gam = e.flight_path_angle + (gam_f - e.flight_path_angle) * tau
    rad = pl.radius + h
    sigma_f = g.downrange if g.downrange is not None else 0.5 * (e.speed + v_f) * T / pl.radius
    sigma = sigma_f * tau
    chi = g.crossrange * tau ** 2 * (3.0 - 2.0 * tau)      # smooth step: starts along the entry heading
    r0, _ = entry_state(mission)
    e1 = r0 / np.sqrt(r0 @ r0)
    e2 = _heading_vector(mission)
    e3 = np.cross(e1, e2)
    up = (np.cos(chi)[:, None] * (np.cos(sigma)[:, None] * e1 + np.sin(sigma)[:, None] * e2)
          + np.sin(chi)[:, None] * e3)
    track = np.gradient(up, tau, axis=0)
    track -= np.sum(track * up, axis=1)[:, None] * up
    track /= np.sqrt(np.sum(track * track, axis=1))[:, None]
    r_ef = rad[:, None] * up
    v_ef = V[:, None] * (np.cos(gam)[:, None] * track + np.sin(gam)[:, None] * up)
    t = T * tau
    c, s = np.cos(pl.omega * t), np.sin(pl.omega * t)

    def rot(x):                                            # Earth-fixed -> ECI, Rz(+omega t)
        return np.stack([c * x[:, 0] - s * x[:, 1], s * x[:, 0] + c * x[:, 1], x[:, 2]], axis=1)

    r = rot(r_ef)
    v = rot(v_ef) + np.cross(np.array([0.0, 0.0, pl.omega]), r)
    return {"time": t, "r": r, "v": v, "alpha": g.alpha[0] + (g.alpha[1] - g.alpha[0]) * tau,
            "bank": g.bank[0] + (g.bank[1] - g.bank[0]) * tau}


class _ODEEval:
    """The ReentryODE at a single node as a plain function of (t, r, v, alpha, bank)."""

    def __init__(self, mission, name):
        p = om.Problem(name=name, reports=False)
        p.model.add_subsystem("ode", ReentryODE(num_nodes=1, mission=mission), promotes=["*"])
        p.setup(check=False)
        p.set_val("m", [mission.vehicle.mass], units="kg")
        p.final_setup()
        self.p = p

    def __call__(self, t, y, alpha, bank, outputs=("r_dot", "v_dot")):
        p = self.p
        p.set_val("r", y[0:3][None, :], units="m")
        p.set_val("v", y[3:6][None, :], units="m/s")
        p.set_val("alpha", [alpha], units="rad")
        p.set_val("bank", [bank], units="rad")
        p.set_val("time", [t], units="s")
        p.model.run_solve_nonlinear()
        return np.concatenate([np.ravel(p.get_val(o)) for o in outputs])


def simulate_controls(mission, t_ctrl, alpha, bank, *, t_end, stop_at_terminal=False, rtol=1e-8, atol=None,
                      n_out=201, name=None):
    """Integrate the ReentryODE from the entry state with the controls interpolated (piecewise linear) from
    (t_ctrl, alpha, bank); SciPy DOP853. With ``stop_at_terminal`` the integration stops when the terminal
    speed, or the terminal altitude, is reached. Returns a timeseries dict (time, r, v, alpha, bank, h,
    airspeed) on `n_out` points and the SciPy result."""
    from scipy.integrate import solve_ivp

    f = _ODEEval(mission, name or f"reentry_sim_{id(mission)}_{int(_time.time() * 1e6) % 10**7}")
    t_ctrl, alpha, bank = (np.asarray(x, float) for x in (t_ctrl, alpha, bank))

    def ctrl(t):
        return float(np.interp(t, t_ctrl, alpha)), float(np.interp(t, t_ctrl, bank))

    def rhs(t, y):
        return f(t, y, *ctrl(t))

    tm = mission.terminal
    events = []
    if stop_at_terminal:
        rad = mission.planet.radius
        h_stop = tm.altitude if tm.altitude is not None else 0.0

        def hit_ground(t, y):
            return np.sqrt(y[0:3] @ y[0:3]) - rad - h_stop
        hit_ground.terminal = True
        events.append(hit_ground)
        if tm.speed is not None:
            def slow(t, y):
                return f(t, y, *ctrl(t), outputs=("airspeed",))[0] - tm.speed
            slow.terminal = True
            events.append(slow)
    if atol is None:
        atol = np.array([1e-3] * 3 + [1e-6] * 3)
    r0, v0 = entry_state(mission)
    res = solve_ivp(rhs, (0.0, float(t_end)), np.concatenate([r0, v0]), method="DOP853", rtol=rtol, atol=atol,
                    events=events or None, dense_output=True)
    t = np.linspace(0.0, float(res.t[-1]), n_out)
    y = res.sol(t)
    a, b = np.array([ctrl(tt) for tt in t]).T
    return {"time": t, "r": y[0:3].T, "v": y[3:6].T, "alpha": a, "bank": b}, res


def simulated_guess(mission, n=201):
    """The automatic guess: the glide flown with the guessed controls (alpha and bank linear in time over
    the guessed duration), from the entry state until the terminal speed or altitude is reached (at most
    ``time.duration_max``). Its defects are zero, and it usually ends near the terminal conditions; the
    duration guess becomes its flight time (within the duration bounds). Falls back to `automatic_guess`
    when the integration fails or ends too early."""
    g, tm = mission.guess, mission.time
    t_ctrl = [0.0, tm.duration_guess]
    try:
        ts, res = simulate_controls(mission, t_ctrl, g.alpha, g.bank, t_end=tm.duration_max, stop_at_terminal=True,
                                    rtol=1e-6, n_out=n)
    except Exception:  # noqa: BLE001 - the interpolated guess is the fallback
        return automatic_guess(mission, n)
    if not res.success or ts["time"][-1] < tm.duration_min:
        return automatic_guess(mission, n)
    return ts


def _set_spherical_states(phase, mission, ts, tt):
    """The spherical states of a timeseries (its own h, lon, lat, airspeed, fpa_rel, psi, or converted from
    its ECI r, v), with the entry values at the start and the fixed terminal values at the end."""
    if "psi" in ts:
        sph = {"h": ts["h"], "lon": ts["lon"], "lat": ts["lat"], "v": ts["airspeed"], "gamma": ts["fpa_rel"],
               "psi": ts["psi"]}
    else:
        sph = eci_to_spherical(mission, ts["time"], ts["r"], ts["v"])
    sph = {k: np.array(v, float) for k, v in sph.items()}
    e, tm = mission.entry, mission.terminal
    for k, v0 in (("h", e.altitude), ("lon", e.longitude), ("lat", e.latitude), ("v", e.speed),
                  ("gamma", e.flight_path_angle), ("psi", e.heading)):
        sph[k] += (v0 - sph[k][0]) if k in ("lon", "psi") else 0.0     # unwrapped angles: shift by 2 pi k
        sph[k][0] = v0
    for k, vf in (("h", tm.altitude), ("v", tm.speed), ("gamma", tm.flight_path_angle)):
        if vf is not None:
            sph[k][-1] = vf
    for k, (units, _) in SPHERICAL_STATES.items():
        phase.set_state_val(k, sph[k], time_vals=tt, units=units)


def set_initial_guess(prob, mission, guess=None):
    """Write the automatic guess (`simulated_guess`), or a warm start (a `Solution` or its timeseries dict),
    into a set-up problem."""
    if guess is None:       # measured: the flown glide is the better start in ECI, the interpolation in spherical
        ts = automatic_guess(mission) if is_spherical(mission) else simulated_guess(mission)
    else:
        ts = guess.timeseries if isinstance(guess, Solution) else guess
    phase = _phase(prob)
    t = np.asarray(ts["time"], float)
    dur = float(np.clip(t[-1] - t[0], mission.time.duration_min, mission.time.duration_max))
    tt = (t - t[0]) * (dur / (t[-1] - t[0]))
    phase.set_time_val(initial=0.0, duration=dur, units="s")
    if is_spherical(mission):
        _set_spherical_states(phase, mission, ts, tt)
    else:
        r, v = np.array(ts["r"], float), np.array(ts["v"], float)
        r[0], v[0] = entry_state(mission)
        phase.set_state_val("r", r, time_vals=tt, units="m")
        phase.set_state_val("v", v, time_vals=tt, units="m/s")
    if mission.objective.kind == "heat_load":
        hl = np.asarray(ts["heat_load"], float) if "heat_load" in ts else np.zeros_like(tt)
        phase.set_state_val("heat_load", hl, time_vals=tt, units="J/m**2")
    phase.set_control_val("alpha", np.asarray(ts["alpha"], float), time_vals=tt, units="rad")
    phase.set_control_val("bank", np.asarray(ts["bank"], float), time_vals=tt, units="rad")


# ----------------------------------------------------------------------------------------------------------
# results
def _get(prob, var, units=None):
    return prob.get_val(f"{TRAJ}.{PHASE}.timeseries.{var}", units=units)


def _series_spherical(prob, mission):
    ts = {"time": _get(prob, "time", "s").ravel()}
    ts["phase"] = np.array([PHASE] * ts["time"].size, dtype=object)
    for var, units in (("h", "m"), ("lon", "rad"), ("lat", "rad"), ("psi", "rad"), ("alpha", "rad"), ("bank", "rad"),
                       ("q", "Pa"), ("mach", None), ("rho", "kg/m**3"), ("CL", None), ("CD", None),
                       ("load_factor", None), ("crossrange", "rad"), ("downrange", "rad")):
        ts[var] = _get(prob, var, units).ravel()
    ts["airspeed"] = _get(prob, "v", "m/s").ravel()
    ts["fpa_rel"] = _get(prob, "gamma", "rad").ravel()
    ts["r"], ts["v"] = spherical_to_eci(mission, ts["time"], ts["h"], ts["lon"], ts["lat"], ts["airspeed"],
                                        ts["fpa_rel"], ts["psi"])
    ts["v_rel"] = np.cross(np.array([0.0, 0.0, mission.planet.omega]), ts["r"]) - ts["v"]
    if has_heating(mission):
        ts["heat_flux"] = _get(prob, "heat_flux", "W/m**2").ravel()
    if mission.objective.kind == "heat_load":
        ts["heat_load"] = _get(prob, "heat_load", "J/m**2").ravel()
    ts["m"] = np.full(ts["time"].size, mission.vehicle.mass)
    return ts


def _series(prob, mission):
    if is_spherical(mission):
        return _series_spherical(prob, mission)
    ts = {"time": _get(prob, "time", "s").ravel()}
    ts["phase"] = np.array([PHASE] * ts["time"].size, dtype=object)
    for var, units in (("r", "m"), ("v", "m/s"), ("alpha", "rad"), ("bank", "rad"), ("v_rel", "m/s")):
        ts[var] = _get(prob, var, units)
    for var, units in (("h", "m"), ("airspeed", "m/s"), ("fpa_rel", "rad"), ("q", "Pa"), ("mach", None),
                       ("rho", "kg/m**3"), ("CL", None), ("CD", None), ("load_factor", None),
                       ("crossrange", "rad"), ("downrange", "rad"), ("lat", "rad"), ("lon", "rad")):
        ts[var] = _get(prob, var, units).ravel()
    if has_heating(mission):
        ts["heat_flux"] = _get(prob, "heat_flux", "W/m**2").ravel()
    if mission.objective.kind == "heat_load":
        ts["heat_load"] = _get(prob, "heat_load", "J/m**2").ravel()
    for var in ("r", "v", "v_rel"):
        ts[var] = ts[var].reshape(-1, 3)
    ts["m"] = np.full(ts["time"].size, mission.vehicle.mass)
    return ts


def _heat_load(ts):
    """Trapezoidal integral of the heat flux over the timeseries (J/m**2); nodes repeat at segment bounds,
    where dt = 0 adds nothing."""
    t, q = ts["time"], ts["heat_flux"]
    return float(np.sum(0.5 * (q[1:] + q[:-1]) * np.diff(t)))


def reentry_figures(ts, mission):
    """Figures of merit of a reentry timeseries (all JSON-ready floats)."""
    rad = mission.planet.radius
    out = {"final_time_s": float(ts["time"][-1]),
           "crossrange_deg": math.degrees(float(ts["crossrange"][-1])),
           "downrange_km": float(ts["downrange"][-1]) * rad / 1e3,
           "crossrange_km": float(ts["crossrange"][-1]) * rad / 1e3,
           "final_latitude_deg": math.degrees(float(ts["lat"][-1])),
           "final_longitude_deg": math.degrees(float(ts["lon"][-1])),
           "max_q_kPa": float(np.max(ts["q"])) / 1e3,
           "max_load_factor_g": float(np.max(ts["load_factor"]))}
    if "heat_flux" in ts:
        qmax = float(np.max(ts["heat_flux"]))
        out["max_heat_flux"] = {"W/m**2": qmax, "BTU/ft**2/s": qmax / _W_PER_BTU_FT2_S}
        out["heat_load"] = {"J/m**2": (float(ts["heat_load"][-1]) if "heat_load" in ts else _heat_load(ts))}
        out["heat_load"]["BTU/ft**2"] = out["heat_load"]["J/m**2"] / _W_PER_BTU_FT2_S
    return out


def terminal_summary(ts):
    return {"altitude_km": float(ts["h"][-1]) / 1e3, "speed_m_s": float(ts["airspeed"][-1]),
            "fpa_deg": math.degrees(float(ts["fpa_rel"][-1])), "lat_deg": math.degrees(float(ts["lat"][-1])),
            "lon_deg": math.degrees(float(ts["lon"][-1]))}


def extract_solution(prob, mission, *, converged, nlp_iterations, wall_time=0.0, message=""):
    """A `Solution` of a run reentry problem; figures of merit in ``extra`` (see `reentry_figures`)."""
    ts = _series(prob, mission)
    m = mission.vehicle.mass
    sol = Solution(mission=mission.name, converged=bool(converged), final_mass=m,
                   final_time=float(ts["time"][-1]), nlp_iterations=int(nlp_iterations), wall_time=float(wall_time),
                   message=message, phases=[PhaseSummary(PHASE, float(ts["time"][0]), float(ts["time"][-1]), m, m)],
                   terminal=terminal_summary(ts), timeseries=ts)
    sol.extra.update(reentry_figures(ts, mission))
    cons = mission.constraints           # the limits the figures draw (plots.plot_entry_loads)
    sol.extra["limits"] = {"max_heat_flux_W_m2": cons.max_heat_flux, "max_q_Pa": cons.max_q,
                           "max_load_factor_g": cons.max_load_factor}
    if not converged:
        sol.infeasibility = infeasibility_report(prob, mission)
    return sol


def infeasibility_report(prob, mission):
    """Worst constraint violation and a verdict: 'insufficient performance' when the terminal conditions
    are violated at the end (or provably unreachable), 'not converged' otherwise."""
    details, worst, worst_scaled, worst_raw = [], "", 0.0, 0.0
    try:
        viol = prob.driver.get_constraint_values(driver_scaling=False, viol=True)
        meta = prob.driver._cons
        for name, val in viol.items():
            val = np.atleast_1d(np.asarray(val, float))
            if val.size == 0:
                continue
            raw = float(np.max(np.abs(val)))
            s = meta[name].get("scaler")
            s = float(np.max(np.atleast_1d(s))) if s is not None else 1.0
            if raw > 0.0:
                details.append({"constraint": name, "max_violation": raw, "scaled": raw * s})
            if raw * s > worst_scaled:
                worst, worst_scaled, worst_raw = name, raw * s, raw
    except Exception as err:  # pragma: no cover - a report, never a traceback
        details.append({"error": f"constraint values unavailable: {err}"})
    details.sort(key=lambda d: -d.get("scaled", 0.0))
    terminal_bad = any("final_boundary" in d.get("constraint", "") and d.get("scaled", 0.0) > 1e-4 for d in details)
    status = getattr(prob.driver, "ipopt_status", None)
    verdict = "insufficient performance" if terminal_bad and status in (2, 5) else "not converged"
    report = {"verdict": verdict, "max_violation": worst_raw, "max_violation_scaled": worst_scaled,
              "worst_constraint": worst, "details": details[:20]}
    if verdict == "insufficient performance":
        report["reason"] = ("the terminal conditions (altitude, speed, flight-path angle) are still violated "
                            "where the optimizer stopped: no glide within the control and time bounds reaches them")
    return report


def _unreachable_solution(mission, reason):
    ts = automatic_guess(mission, n=2)
    m = mission.vehicle.mass
    sol = Solution(mission=mission.name, converged=False, final_mass=m, final_time=float(ts["time"][-1]),
                   nlp_iterations=0, wall_time=0.0, message="not solved: terminal condition unreachable",
                   phases=[PhaseSummary(PHASE, 0.0, float(ts["time"][-1]), m, m)])
    sol.infeasibility = {"verdict": "insufficient performance", "reason": reason, "max_violation": None,
                         "worst_constraint": "terminal conditions (energy)", "details": []}
    return sol


def run_problem(prob):
    """run_driver, returning (converged, iterations, message, seconds); never raises on a failed solve."""
    t0 = _time.perf_counter()
    try:
        prob.run_driver()
        drv = prob.driver
        failed = bool(getattr(drv, "fail", False)) if hasattr(drv, "fail") else not drv.result.success
        msg = getattr(drv, "ipopt_message", "") or str(getattr(getattr(drv, "result", None), "exit_status", ""))
        iters = int(getattr(drv, "ipopt_iterations", 0) or getattr(getattr(drv, "result", None), "iter_count", 0) or 0)
    except Exception as err:  # a model evaluation failure ends in a report, not a traceback
        failed, msg, iters = True, f"{type(err).__name__}: {err}", 0
    return (not failed), iters, msg, _time.perf_counter() - t0


def solve(mission, *, progress=None, guess=None, grids=None, name=None, keep_problem=False, aero_factory=None):
    """Solve a reentry mission on the mesh sequence ``[grid.num_segments] + grid.refine`` (or `grids`),
    each grid warm started from the previous one; returns a `Solution` (figures of merit in ``extra``).
    ``aero_factory``: see `build_problem`."""
    say = progress or (lambda msg: None)
    reason = unreachable_terminal(mission)
    if reason is not None:
        say(f"terminal condition unreachable: {reason}")
        return _unreachable_solution(mission, reason)
    grids = list(grids) if grids is not None else [mission.grid.num_segments] + list(mission.grid.refine)
    t_start = _time.perf_counter()
    history, sol, prev, total = [], None, guess, 0
    for j, nseg in enumerate(grids):
        prob = build_problem(mission, num_segments=nseg, name=f"{name}_{nseg}" if name else None,
                             aero_factory=aero_factory)
        if prev is not None:
            set_initial_guess(prob, mission, prev)
        say(f"grid {j + 1}/{len(grids)}: {nseg} segments, {'warm' if prev is not None else 'automatic'} guess")
        ok, iters, msg, secs = run_problem(prob)
        total += iters
        sol = extract_solution(prob, mission, converged=ok, nlp_iterations=iters, wall_time=secs, message=msg)
        history.append({"num_segments": nseg, "iterations": iters, "seconds": secs, "converged": ok,
                        "final_time_s": sol.final_time, "crossrange_deg": sol.extra["crossrange_deg"],
                        "message": msg})
        say(f"grid {nseg}: {'converged' if ok else 'NOT converged'} in {iters} iterations, {secs:.1f} s, "
            f"t_f {sol.final_time:.2f} s, crossrange {sol.extra['crossrange_deg']:.4f} deg ({msg})")
        if keep_problem and j == len(grids) - 1:
            sol.extra["problem"] = prob
        else:
            prob.cleanup()
        if not ok:
            break
        prev = sol
    sol.nlp_iterations = total
    sol.extra["grid_history"] = history
    sol.wall_time = _time.perf_counter() - t_start
    return sol
