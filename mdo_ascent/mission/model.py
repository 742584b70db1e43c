"""The mission dataclasses: the contract between the mission file and everything downstream.

They hold SI units only (m, s, kg, N, Pa, rad); the TOML file uses unit-suffixed keys (``_km``, ``_deg``, ...)
and the loader converts. Downstream code never sees the TOML. Ascent (`Mission`) and reentry
(`ReentryMission`, docs/reentry.md) share `Planet`, `Physics`, `ExponentialAtmosphere`, `MsisOptions`, `Grid`
and `Optimizer`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from .. import constants as C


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
    count: int = 1                      # -, identical units in the group (informative: the values above
                                        #    are totals for the group; the file gives them per unit)

    @property
    def thrust_vac(self) -> float:
        return self.thrust + self.exit_area * self.p_design

    @property
    def mdot(self) -> float:
        return self.thrust_vac / (C.G0 * self.isp_vac)

    @property
    def burn_time(self) -> float:
        """s, time to burn all the propellant at the constant mass flow `mdot`."""
        return self.propellant_mass / self.mdot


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
    vertical_liftoff: bool = True               # u(t0) along the local vertical (seed II.C)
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
    hessian: Optional[str] = None       # IpoptDriver's 'hessian' (None: the mission type's default)
    options: dict = field(default_factory=dict)   # passed to driver.opt_settings


@dataclass
class AeroSurrogateOptions:
    """Initial aerodynamic response surfaces (seed Sec. VI.A): a Latin hypercube of the data source."""
    source: str = "analytic"            # "analytic" (seed eqs. 13-14) | "file" (a CSV of samples, `file`)
                                        # | "python" (`function`) | "command" (`command`, one run per sample)
    file: Optional[str] = None          # CSV mach,alpha_deg,CD,CL (source = "file": the tabulated runs)
    function: Optional[str] = None      # "package.module:callable" (source = "python")
    command: Optional[list] = None      # program and arguments, no shell (source = "command")
    timeout_s: float = 3600.0           # per run of `command` (then killed; one retry)
    initial_samples: int = 50           # LHS points
    mach_min: float = 0.0               # -, sample box
    mach_max: float = 3.0
    alpha_min: float = 0.0              # rad
    alpha_max: float = 10.0 * C.DEG     # rad
    seed: int = 0                       # LHS and Kriging-fit seed (reproducible design)
    tune: bool = True                   # choose the kernel per coefficient by the max |SCVR| (seed eq. 11)
    poly: str = "constant"              # kernel when tune = false
    corr: str = "squar_exp"


@dataclass
class WindSurrogateOptions:
    """The wind model when physics.wind is on: 1-D Kriging surfaces (seed Sec. VI.B) or the table."""
    model: str = "kriging"              # "kriging" | "table"
    tune: bool = True


@dataclass
class Surrogates:
    aero: AeroSurrogateOptions = field(default_factory=AeroSurrogateOptions)
    wind: WindSurrogateOptions = field(default_factory=WindSurrogateOptions)


@dataclass
class AdaptiveOptions:
    """EIF(-q, s') adaptive aero sampling along the optimal path (seed Sec. IV, VI.D)."""
    budget: int = 20                    # expensive samples added in all
    batch: int = 1                      # samples added per outer iteration
    eif_tol: float = 1e-6               # stop when the path's max EIF (normalised, see adaptive.py) is below
    min_distance: float = 0.01          # reject candidates closer than this to a sample (box-scaled units)
    retune: bool = False                # re-choose the kernels by SCVR after every refit
    loop_segments: int = 0              # segments per phase of the ladder's EIF loop (0: the level's grid)
    workers: int = 1                    # expensive samples of one batch run at once (python/command sources)
    min_q_fraction: float = 0.0         # no sample where q < this fraction of the path's max q
    criterion: str = "sensitivity"      # "sensitivity" (|dJ/dC| s', docs/method.md) | "eif" (seed eq. 12)


@dataclass
class FidelityLevel:
    """One rung of the fidelity ladder (seed Sec. V): the physics and which constraints are imposed.

    Constraints not named here (axial acceleration, burnout alpha, ...) come from [constraints] at every
    level; ``q_alpha`` and ``stability`` switch constraints.max_q_alpha and constraints.stability on."""
    name: str
    gravity: str = "spherical"
    atmosphere: str = "exponential"
    wind: bool = False
    thrust_at_altitude: bool = False
    aero: str = "kriging"               # "kriging" (the surrogates) | "analytic" | "constant"
                                        # | "source" (the [surrogates.aero] source's exact functions)
    q_alpha: bool = False
    stability: bool = False
    adaptive: bool = False              # EIF adaptive aero sampling ([adaptive]) after the first optimum
    num_segments: Optional[int] = None  # None: grid.num_segments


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
    surrogates: Surrogates = field(default_factory=Surrogates)
    adaptive: AdaptiveOptions = field(default_factory=AdaptiveOptions)
    ladder: list = field(default_factory=list)     # [FidelityLevel], low to high fidelity
    source: Optional[str] = None        # path of the file it was loaded from

    @property
    def phase_names(self) -> list:
        return [p.name for p in self.phases]

    def phase(self, name: str) -> Phase:
        """The Phase called `name` (KeyError naming the known phases otherwise)."""
        return self.phases[self.phase_index(name)]

    def phase_index(self, name: str) -> int:
        for k, p in enumerate(self.phases):
            if p.name == name:
                return k
        raise KeyError(f"no phase {name!r}; phases are {self.phase_names}")

    def engine(self, name: str) -> Engine:
        """The Engine called `name` (KeyError naming the known engines otherwise)."""
        try:
            return self.vehicle.engines[name]
        except KeyError:
            raise KeyError(f"no engine {name!r}; engines are {list(self.vehicle.engines)}") from None

    @property
    def burn_phases(self) -> list:
        return [p for p in self.phases if p.kind == "burn"]

REENTRY_OBJECTIVES = ("crossrange", "downrange", "latitude", "heat_load")
REENTRY_STATES = ("spherical", "eci")    # [model] states: the reentry ODE's state variables
REENTRY_PHASE = "entry"             # the one phase of a reentry (name used by [grid] segments)


@dataclass
class EntryState:
    """Entry interface at t = 0, relative to the (rotating) planet's surface."""
    altitude: float                     # m above the reference sphere
    speed: float                        # m/s, speed relative to the planet's surface (air without wind)
    flight_path_angle: float            # rad, of the relative velocity (< 0: descending)
    heading: float                      # rad, azimuth of the relative velocity from north towards east
    latitude: float = 0.0               # rad, geocentric
    longitude: float = 0.0              # rad; ECI x axis is the meridian 0 at t = 0


@dataclass
class TerminalState:
    """Terminal conditions (equalities); None: free."""
    altitude: Optional[float] = None            # m
    speed: Optional[float] = None               # m/s, relative speed
    flight_path_angle: Optional[float] = None   # rad, relative


@dataclass
class EntryVehicle:
    mass: float                         # kg, constant (unpowered)
    reference_area: float               # m^2
    cl_coeffs: list                     # C_L = sum c_k alpha**k, alpha in deg
    cd_coeffs: list                     # C_D = sum c_k alpha**k, alpha in deg


@dataclass
class EntryHeating:
    """Betts' heat flux q = q_a(alpha) q_r(rho, v), BTU/ft^2/s with rho in slug/ft^3, v in ft/s."""
    model: str = "betts"
    qa_coeffs: Optional[list] = None    # q_a = sum c_k alpha**k, alpha in deg
    qr_coeff: Optional[float] = None    # q_r = qr_coeff sqrt(rho) (v / v_ref)**v_exponent
    v_exponent: Optional[float] = None
    v_ref_ft_s: Optional[float] = None  # ft/s (the model's own units)


@dataclass
class EntryControls:
    alpha_min: float = -90.0 * C.DEG    # rad
    alpha_max: float = 90.0 * C.DEG
    bank_min: float = -90.0 * C.DEG     # rad; bank > 0 turns right
    bank_max: float = 90.0 * C.DEG


@dataclass
class EntryObjective:
    kind: str = "crossrange"            # maximise crossrange | downrange | latitude; minimise heat_load


@dataclass
class EntryConstraints:
    max_heat_flux: Optional[float] = None       # W/m^2 (Betts' model)
    max_q: Optional[float] = None               # Pa
    max_load_factor: Optional[float] = None     # g0 (aerodynamic, |L + D| / (m g0))
    min_altitude: Optional[float] = None        # m, path constraint


@dataclass
class EntryTime:
    duration_min: float = 10.0          # s
    duration_max: float = 1.0e4         # s
    duration_guess: float = 2000.0      # s


@dataclass
class EntryGuess:
    alpha: list = field(default_factory=lambda: [17.4 * C.DEG, 17.4 * C.DEG])   # rad, start/end
    bank: list = field(default_factory=lambda: [-75.0 * C.DEG, 0.0])            # rad, start/end
    crossrange: float = 0.0                     # rad, final crossrange of the guessed ground track
    downrange: Optional[float] = None           # rad; None: mean speed x duration / radius


@dataclass
class ReentryMission:
    name: str
    entry: EntryState
    terminal: TerminalState
    vehicle: EntryVehicle
    heating: EntryHeating = field(default_factory=EntryHeating)
    type: str = "reentry"
    description: str = ""
    planet: Planet = field(default_factory=Planet)
    physics: Physics = field(default_factory=Physics)
    atmosphere: ExponentialAtmosphere = field(default_factory=ExponentialAtmosphere)
    msis: MsisOptions = field(default_factory=MsisOptions)
    controls: EntryControls = field(default_factory=EntryControls)
    objective: EntryObjective = field(default_factory=EntryObjective)
    constraints: EntryConstraints = field(default_factory=EntryConstraints)
    time: EntryTime = field(default_factory=EntryTime)
    guess: EntryGuess = field(default_factory=EntryGuess)
    grid: Grid = field(default_factory=Grid)
    optimizer: Optimizer = field(default_factory=Optimizer)
    source: Optional[str] = None
    states: str = "spherical"           # [model] states: "spherical" (h, lon, lat, v, gamma, psi) | "eci" (r, v)

    @property
    def phase_names(self) -> list:
        return [REENTRY_PHASE]
