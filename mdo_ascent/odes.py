"""The ascent ODE: the components of `mdo_ascent.components` assembled for one physics choice.

`AscentODE` is the one ODE class of every fidelity level (seed eqs. 1): the physics options pick the
gravity (spherical / J2), atmosphere (exponential / MSIS), wind (on / off), thrust model (eq. 10 on / off)
and aerodynamics (constant C_D / analytic eqs. 13-14 / any component made by ``aero_factory``). States
r, v, m, u; control w = du/dt.

Data flow (promoted names, see docs/architecture.md):

    r -> h (AltitudeComp) -> rho, p, T, sos (atmosphere)
    r -> g (GravityComp);  r, h -> v_air (WindComp)
    v, v_air, u, rho, sos -> v_rel, airspeed, q, mach, d, l, alpha (RelativeAirflowComp)
    mach, alpha -> CD, CL (aero);  p -> thrust, mdot (ThrustComp; zeros in a coast)
    ... -> r_dot, v_dot, m_dot, u_dot (EOMComp, tagged for Dymos)
    ... -> a_axial, a_lateral, q_alpha, heat_flux (LoadsComp);  u -> u_norm (|u|, path constraint)
    r, v -> a, e, i, raan, argp, ta, h_vec, e_vec, r_mag, v_mag, fpa, energy (OrbitalElementsComp,
            only with ``orbit=True``, i.e. in the last phase, for the terminal conditions)

With ``stability_rates=True`` (the phases carrying the wind-shear criterion, seed eq. 4) the rate outputs of
the upstream components are switched on and `LiftRateComp` is added:

    r, v -> h_dot (AltitudeComp);  h_dot -> sos_dot (atmosphere);  r, h, v, h_dot -> v_air_dot (WindComp)
    mach, alpha -> CL_mach, CL_alpha (aero);
    v_rel, v_air_dot, v_dot, u, w, sos, sos_dot, CL_mach, CL_alpha -> mach_dot, alpha_dot, CL_dot
    (LiftRateComp)

The pulse integral W itself couples the nodes of a phase and lives outside the ODE
(`trajectory.build_problem` adds a `StabilityComp` per criterion).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from .components.aero import AnalyticAeroComp, ConstantAeroComp
from .components.airflow import RelativeAirflowComp
from .components.atmosphere import ExponentialAtmosphereComp, MSISAtmosphereComp
from .components.eom import EOMComp
from .components.geometry import AltitudeComp, VectorNormComp
from .components.gravity import GravityComp
from .components.loads import LoadsComp
from .components.orbit import OrbitalElementsComp
from .components.propulsion import ThrustComp
from .components.stability import LiftRateComp
from .components.wind import WindComp
from .mission import ExponentialAtmosphere, LaunchSite, MsisOptions, Physics, Planet

_GRAVITY = ("spherical", "j2")
_ATMOSPHERE = ("exponential", "msis")
_AERO = ("constant", "analytic", "kriging", "source")    # kriging, source: aero_factory


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"AscentODE: option '{name}' must be one of {choices}, got {value!r}")


class AscentODE(om.Group):
    """3-DOF launch-vehicle ascent in ECI (seed eqs. 1) for one physics choice, vectorised over nodes.

    One class for every fidelity level: the options below select the models. ``engine`` is the phase's
    equivalent engine (`components.propulsion.combine_engines`), None in a coast (thrust = mdot = 0).
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("physics", types=Physics, default=None, allow_none=True,
                             desc="mission.Physics: the model choices (None: Physics() defaults)")
        self.options.declare("planet", types=Planet, default=None, allow_none=True,
                             desc="mission.Planet: mu, radius, omega, j2 (None: WGS 84)")
        self.options.declare("engine", default=None, allow_none=True,
                             desc="equivalent engine of the phase (attributes thrust, p_design, exit_area, "
                                  "isp_vac, as propulsion.combine_engines returns); None: coast")
        self.options.declare("reference_area", types=(int, float), desc="aerodynamic reference area S, m**2")
        self.options.declare("cd", types=(int, float), default=0.5,
                             desc="drag coefficient for physics.aero == 'constant'")
        self.options.declare("nose_radius", types=(int, float), default=1.0,
                             desc="nose radius for the stagnation-point heat flux, m")
        self.options.declare("atmosphere", types=ExponentialAtmosphere, default=None, allow_none=True,
                             desc="mission.ExponentialAtmosphere, for physics.atmosphere == 'exponential'")
        self.options.declare("msis", types=MsisOptions, default=None, allow_none=True,
                             desc="mission.MsisOptions, for physics.atmosphere == 'msis'")
        self.options.declare("launch", types=LaunchSite, default=None, allow_none=True,
                             desc="mission.LaunchSite: where the MSIS profile is taken")
        self.options.declare("wind_profile", default=None, allow_none=True,
                             desc="WindProfile used when physics.wind is True (None: no wind)")
        self.options.declare("aero_factory", default=None, allow_none=True,
                             desc="callable(num_nodes) -> component with inputs mach, alpha and outputs CD, "
                                  "CL; overrides physics.aero (required for 'kriging')")
        self.options.declare("orbit", types=bool, default=False,
                             desc="add OrbitalElementsComp (terminal conditions of the last phase)")
        self.options.declare("loads", types=bool, default=True,
                             desc="add LoadsComp (a_axial, a_lateral, q_alpha, heat_flux)")
        self.options.declare("stability_rates", types=bool, default=False,
                             desc="output h_dot, sos_dot, v_air_dot, CL_mach, CL_alpha and add LiftRateComp "
                                  "(mach_dot, alpha_dot, CL_dot) for the stability criterion, seed eq. 4; the "
                                  "aero_factory component must then output CL_mach and CL_alpha")

    def setup(self):
        o = self.options
        nn = o["num_nodes"]
        phys = o["physics"] or Physics()
        planet = o["planet"] or Planet()
        _check_choice("physics.gravity", phys.gravity, _GRAVITY)
        _check_choice("physics.atmosphere", phys.atmosphere, _ATMOSPHERE)
        _check_choice("physics.aero", phys.aero, _AERO)
        if phys.aero in ("kriging", "source") and o["aero_factory"] is None:
            raise ValueError(f"AscentODE: physics.aero == {phys.aero!r} needs option 'aero_factory'")

        rates = o["stability_rates"]
        self.add_subsystem("geometry", AltitudeComp(num_nodes=nn, radius=planet.radius, output_rate=rates),
                           promotes_inputs=["r", "v"] if rates else ["r"],
                           promotes_outputs=["h", "h_dot"] if rates else ["h"])

        if phys.atmosphere == "exponential":
            ea = o["atmosphere"] or ExponentialAtmosphere()
            atmos = ExponentialAtmosphereComp(num_nodes=nn, rho0=ea.rho0, p0=ea.p0,
                                              scale_height=ea.scale_height,
                                              r_gas=ea.p0 / (ea.rho0 * ea.temperature), output_rate=rates)
        else:
            ms = o["msis"] or MsisOptions()
            site = o["launch"]
            if site is None:
                raise ValueError("AscentODE: option 'launch' is needed for physics.atmosphere == 'msis'")
            atmos = MSISAtmosphereComp(num_nodes=nn, latitude_deg=float(np.degrees(site.latitude)),
                                       longitude_deg=float(np.degrees(site.longitude)), date=ms.date,
                                       f107=ms.f107, f107a=ms.f107a, ap=ms.ap, output_rate=rates)
        self.add_subsystem("atmosphere", atmos, promotes_inputs=["h", "h_dot"] if rates else ["h"],
                           promotes_outputs=["rho", "p", "T", "sos"] + (["sos_dot"] if rates else []))

        self.add_subsystem("gravity", GravityComp(num_nodes=nn, model=phys.gravity, mu=planet.mu,
                                                  radius=planet.radius, j2=planet.j2),
                           promotes_inputs=["r"], promotes_outputs=["g"])

        profile = o["wind_profile"] if phys.wind else None
        self.add_subsystem("wind", WindComp(num_nodes=nn, profile=profile, omega=planet.omega, output_rate=rates),
                           promotes_inputs=["r", "h"] + (["v", "h_dot"] if rates else []),
                           promotes_outputs=["v_air"] + (["v_air_dot"] if rates else []))

        self.add_subsystem("airflow", RelativeAirflowComp(num_nodes=nn),
                           promotes_inputs=["v", "v_air", "u", "rho", "sos"],
                           promotes_outputs=["v_rel", "airspeed", "q", "mach", "d", "l", "alpha"])

        if o["aero_factory"] is not None:
            aero = o["aero_factory"](nn)
        elif phys.aero == "constant":
            aero = ConstantAeroComp(num_nodes=nn, cd=o["cd"], output_cl_derivatives=rates)
        else:
            aero = AnalyticAeroComp(num_nodes=nn, output_cl_derivatives=rates)
        self.add_subsystem("aero", aero, promotes_inputs=["mach", "alpha"],
                           promotes_outputs=["CD", "CL"] + (["CL_mach", "CL_alpha"] if rates else []))

        eng = o["engine"]
        if eng is None or eng.thrust == 0.0:
            prop = ThrustComp(num_nodes=nn)                     # coast: thrust = mdot = 0
        else:
            prop = ThrustComp(num_nodes=nn, thrust_design=float(eng.thrust), p_design=float(eng.p_design),
                              exit_area=float(eng.exit_area), isp_vac=float(eng.isp_vac),
                              thrust_at_altitude=bool(phys.thrust_at_altitude))
        self.add_subsystem("propulsion", prop, promotes_inputs=["p"], promotes_outputs=["thrust", "mdot"])

        S = float(o["reference_area"])
        self.add_subsystem("eom", EOMComp(num_nodes=nn, reference_area=S),
                           promotes_inputs=["v", "u", "w", "m", "thrust", "mdot", "CD", "CL", "q", "d", "l",
                                            "g"],
                           promotes_outputs=["r_dot", "v_dot", "m_dot", "u_dot"])

        if o["loads"]:
            self.add_subsystem("loads", LoadsComp(num_nodes=nn, reference_area=S,
                                                  nose_radius=float(o["nose_radius"])),
                               promotes_inputs=["thrust", "CD", "CL", "q", "m", "u", "d", "l", "alpha", "rho",
                                                "airspeed"],
                               promotes_outputs=["a_axial", "a_lateral", "q_alpha", "heat_flux"])

        if rates:
            self.add_subsystem("lift_rate", LiftRateComp(num_nodes=nn),
                               promotes_inputs=["v_rel", "v_air_dot", "v_dot", "u", "w", "sos", "sos_dot",
                                                "CL_mach", "CL_alpha"],
                               promotes_outputs=["mach_dot", "alpha_dot", "CL_dot"])

        self.add_subsystem("u_norm", VectorNormComp(num_nodes=nn), promotes_inputs=["u"],
                           promotes_outputs=["u_norm"])

        if o["orbit"]:
            self.add_subsystem("orbit", OrbitalElementsComp(num_nodes=nn, mu=planet.mu),
                               promotes_inputs=["r", "v"],
                               promotes_outputs=["a", "e", "i", "raan", "argp", "ta", "r_mag", "v_mag", "fpa",
                                                 "energy", "h_vec", "e_vec"])

        # one default per promoted state input (several components read them): a point on the equator
        r0 = np.tile([planet.radius, 0.0, 0.0], (nn, 1))
        self.set_input_defaults("r", val=r0, units="m")
        self.set_input_defaults("v", val=np.tile([0.0, planet.omega * planet.radius, 0.0], (nn, 1)),
                                units="m/s")
        self.set_input_defaults("u", val=np.tile([1.0, 0.0, 0.0], (nn, 1)), units=None)
        self.set_input_defaults("m", val=np.ones(nn), units="kg")
