"""The mission: vehicle, launch site, target orbit, constraints, physics choices, grid, optimizer.

The dataclasses below are the contract between the mission file and everything downstream. They hold
SI units only (m, s, kg, N, Pa, rad); the TOML file uses unit-suffixed keys (``_km``, ``_deg``, ...) and
`load_mission` converts. Downstream code never sees the TOML.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from . import constants as C


class MissionError(ValueError):
    """A bad or missing value in a mission file. The message names the key and the expected range."""


@dataclass
class Planet:
    mu: float = C.WGS84_MU              # m^3/s^2
    radius: float = C.WGS84_A           # m, reference sphere for altitude
    omega: float = C.WGS84_OMEGA        # rad/s, rotation rate (0 for a non-rotating planet)
    j2: float = C.WGS84_J2              # -, used when physics.gravity == "j2"


@dataclass
class Physics:
    gravity: str = "spherical"          # "spherical" | "j2"
    atmosphere: str = "exponential"     # "exponential" | "msis"
    wind: bool = False                  # wind profile on/off (air co-rotates with the planet either way)
    thrust_at_altitude: bool = True     # seed eq. 10 on/off (off: thrust = design thrust)
    aero: str = "analytic"              # "constant" (C_D only) | "analytic" (seed eqs. 13-14) | "kriging"


@dataclass
class ExponentialAtmosphere:
    rho0: float = C.RHO_SL              # kg/m^3
    p0: float = C.P_SL                  # Pa
    scale_height: float = 7300.0        # m (seed: 7.3 km; Delta III: 7.2 km)
    temperature: float = C.T_SL         # K, isothermal (consistent with one scale height)


@dataclass
class MsisOptions:
    date: str = "2007-04-23T12:00:00"   # ISO date-time (UTC) of the launch
    f107: float = 150.0                 # sfu, previous day's F10.7
    f107a: float = 150.0                # sfu, 81-day mean
    ap: float = 4.0                     # daily Ap


@dataclass
class WindOptions:
    file: Optional[str] = None          # CSV: altitude_km, speed_m_s, direction_deg; None: shipped profile
    direction_convention: str = "from"  # "from" (meteorological) | "towards"


@dataclass
class LaunchSite:
    latitude: float                     # rad, geocentric on the reference sphere
    longitude: float                    # rad; ECI x axis is the Greenwich meridian at t = 0
    altitude: float = 0.0               # m above the reference sphere


@dataclass
class Target:
    kind: str                           # "elements" | "circular"
    a: Optional[float] = None           # m
    e: Optional[float] = None           # -
    i: Optional[float] = None           # rad
    raan: Optional[float] = None        # rad
    argp: Optional[float] = None        # rad
    altitude: Optional[float] = None    # m, for kind == "circular"


@dataclass
class Engine:
    """Something that burns propellant and is dropped: a stage, or a group of identical strap-ons."""
    name: str
    propellant_mass: float              # kg
    dry_mass: float                     # kg, jettisoned when listed in a phase's `drop`
    thrust: float                       # N, design thrust F_d at pressure p_design
    isp_vac: float                      # s, vacuum specific impulse (mass flow = F_vac / (g0 I_sp))
    p_design: float = 0.0               # Pa, ambient pressure of the design thrust (0: vacuum thrust)
    exit_area: float = 0.0              # m^2, total nozzle exit area (0: thrust independent of pressure)

    @property
    def thrust_vac(self) -> float:
        return self.thrust + self.exit_area * self.p_design

    @property
    def mdot(self) -> float:
        return self.thrust_vac / (C.G0 * self.isp_vac)


@dataclass
class Phase:
    name: str
    kind: str = "burn"                  # "burn" | "coast"
    engines: list = field(default_factory=list)    # names of Engines burning in this phase
    drop: list = field(default_factory=list)       # names of Engines whose dry mass drops at phase start
    duration: Optional[float] = None    # s, fixed duration; None: free
    duration_min: Optional[float] = None  # s, bounds when free
    duration_max: Optional[float] = None  # s; for a burn, defaults to propellant depletion


@dataclass
class Vehicle:
    reference_area: float               # m^2
    payload_mass: float                 # kg (payload + fairing, everything left at burnout)
    engines: dict                       # name -> Engine, in file order
    cd: float = 0.5                     # -, for physics.aero == "constant"
    nose_radius: float = 1.0            # m, for the stagnation-point heat flux

    @property
    def gross_mass(self) -> float:
        return self.payload_mass + sum(e.propellant_mass + e.dry_mass for e in self.engines.values())


@dataclass
class Stability:
    """Seed eq. 4: W(t, tau) <= w_max over one phase."""
    phase: str
    tau: float                          # s, pulse duration
    delta_max: float                    # rad, max control deflection
    lcp_over_lg: float                  # -, l_CP / l_G
    w_max: float = 1.0


@dataclass
class Constraints:
    max_axial_accel: Optional[float] = None     # m/s^2
    max_lateral_accel: Optional[float] = None   # m/s^2
    max_q: Optional[float] = None               # Pa
    max_q_alpha: Optional[float] = None         # Pa*rad
    max_heat_flux: Optional[float] = None       # W/m^2
    burnout_alpha_max: dict = field(default_factory=dict)  # phase name -> rad
    w_zero_at_burnout: bool = False
    min_altitude: Optional[float] = 0.0         # m, path constraint h >= this (None: off)
    stability: list = field(default_factory=list)          # [Stability]


@dataclass
class Grid:
    transcription: str = "radau"        # "radau" | "gauss-lobatto" | "birkhoff"
    num_segments: int = 10              # per phase (per-phase override in `segments`)
    order: int = 3
    segments: dict = field(default_factory=dict)  # phase name -> num_segments
    refine: list = field(default_factory=list)    # mesh sequence: further num_segments, warm started


@dataclass
class Optimizer:
    name: str = "ipopt"                 # "ipopt" | "slsqp" | "pyoptsparse:SNOPT" | "pyoptsparse:IPOPT"
    max_iter: int = 500
    tol: float = 1e-6
    print_level: int = 0
    options: dict = field(default_factory=dict)   # passed to driver.opt_settings


@dataclass
class Mission:
    name: str
    launch: LaunchSite
    target: Target
    vehicle: Vehicle
    phases: list                        # [Phase], in flight order
    type: str = "ascent"                # "ascent" | "reentry"
    description: str = ""
    planet: Planet = field(default_factory=Planet)
    physics: Physics = field(default_factory=Physics)
    atmosphere: ExponentialAtmosphere = field(default_factory=ExponentialAtmosphere)
    msis: MsisOptions = field(default_factory=MsisOptions)
    wind: WindOptions = field(default_factory=WindOptions)
    constraints: Constraints = field(default_factory=Constraints)
    grid: Grid = field(default_factory=Grid)
    optimizer: Optimizer = field(default_factory=Optimizer)
    source: Optional[str] = None        # path of the file it was loaded from
