"""The mission: vehicle, launch site, target orbit, constraints, physics choices, grid, optimizer.

The dataclasses below are the contract between the mission file and everything downstream. They hold
SI units only (m, s, kg, N, Pa, rad); the TOML file uses unit-suffixed keys (``_km``, ``_deg``, ...) and
`load_mission` converts. Downstream code never sees the TOML.

Public functions: `load_mission` (TOML file), `mission_from_dict` (the same layout as a dict),
`mission_to_dict` (the inverse: file layout, unit-suffixed keys, derived values made explicit) and
`propellant_schedule` (propellant and mass bounds at the start and end of every phase). The file
layout and every key are documented in docs/mission-file.md.
"""
from __future__ import annotations

import difflib
import math
import os
import re
import stat
from dataclasses import dataclass, field
from datetime import date as _date, datetime as _datetime
from typing import Optional

try:                                    # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:             # pragma: no cover - Python 3.10
    import tomli as _toml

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
    criterion: str = "eif"              # "eif" (seed eq. 12) | "sensitivity" (|dJ/dC| s', adaptive.py)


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


# ================================================================================================
# Propellant schedule
# ================================================================================================

@dataclass
class PhasePropellant:
    """Propellant left in each attached engine, and vehicle mass, at the start and end of one phase.

    Free-duration phases make these uncertain, so each quantity is a bound: ``*_max`` assumes every free
    phase so far is as short as allowed (``duration_min``, 0 if unset), ``*_min`` as long as allowed
    (``duration_max``). With fixed durations up to and including this phase, min == max.
    Dicts cover the engines attached during the phase (not yet dropped, drops at this phase's start
    already applied), in file order; propellant never goes below 0 (bounds are clipped).
    """
    phase: str
    duration_min: float                 # s, resolved (fixed: the duration; free: duration_min or 0)
    duration_max: float                 # s, resolved (fixed: the duration)
    start_max: dict                     # engine -> kg at phase start (after the drops)
    start_min: dict
    end_max: dict                       # engine -> kg at phase end
    end_min: dict
    mass_start_max: float               # kg, vehicle mass at phase start, after the drops
    mass_start_min: float
    mass_end_max: float                 # kg, vehicle mass at phase end
    mass_end_min: float

    @property
    def start(self) -> dict:
        """Propellant at phase start, kg (exact when all earlier durations are fixed)."""
        return self.start_max

    @property
    def mass_start(self) -> float:
        return self.mass_start_max

    @property
    def exact(self) -> bool:
        return self.duration_min == self.duration_max and self.start_min == self.start_max


def propellant_schedule(mission: Mission) -> list:
    """[PhasePropellant] in flight order for a loaded (validated, resolved) mission.

    Each engine burns at its constant `Engine.mdot` in the phases that list it. For the Delta III,
    stage 1 starts phase 2 with 95550 - 75.2 mdot kg and phase 3 with 95550 - 150.4 mdot kg.
    """
    return _schedule(mission, None)


_REL_TOL = 1e-6     # relative propellant tolerance for "burns more than it carries" (rounding of I_sp)


def _clip(x, tiny):
    return 0.0 if x <= tiny else x


def _schedule(mission, ctx, resolve=False):
    """Walk the phases, carrying propellant bounds. With `ctx` check the durations against the
    propellant carried (MissionError), and with `resolve` fill in burn phases' missing duration_max."""
    engines = mission.vehicle.engines
    hi = {n: e.propellant_mass for n, e in engines.items()}    # remaining, shortest free phases
    lo = dict(hi)                                               # remaining, longest free phases
    attached = list(engines)
    out = []
    for k, ph in enumerate(mission.phases):
        for n in ph.drop:
            attached.remove(n)
        if ph.duration is not None:
            dmin = dmax = ph.duration
        else:
            dmin = ph.duration_min or 0.0
            dmax = ph.duration_max
            if ph.kind == "burn":
                burnout = min(hi[n] / engines[n].mdot for n in ph.engines)
                first = min(ph.engines, key=lambda n: hi[n] / engines[n].mdot)
                if ctx is not None and burnout <= _REL_TOL * engines[first].burn_time:
                    ctx.fail(f"phases[{k}].engines", ph.engines,
                             f"engines with propellant left: {first!r} is empty at the start of "
                             f"phase {ph.name!r}")
                if dmax is None:
                    dmax = burnout
                    if resolve:
                        ph.duration_max = burnout
                elif ctx is not None and dmax > burnout * (1 + _REL_TOL):
                    ctx.fail(f"phases[{k}].duration_max_s", ph.duration_max,
                             f"a maximum duration in s no longer than the burnout of engine "
                             f"{first!r} ({burnout:.6g} s of propellant left at the start of phase "
                             f"{ph.name!r}); omit it to use the burnout time")
                if ctx is not None and dmin > burnout * (1 + _REL_TOL):
                    ctx.fail(f"phases[{k}].duration_min_s", ph.duration_min,
                             f"a minimum duration in s no longer than the burnout of engine "
                             f"{first!r} ({burnout:.6g} s of propellant left at the start of phase "
                             f"{ph.name!r})")
        start_hi = {n: hi[n] for n in attached}
        start_lo = {n: lo[n] for n in attached}
        for n in ph.engines:
            md = engines[n].mdot
            if ctx is not None and ph.duration is not None:
                left = hi[n] - md * dmin
                if left < -_REL_TOL * engines[n].propellant_mass:
                    ctx.fail(f"phases[{k}].duration_s", ph.duration,
                             f"a duration in s within the propellant of engine {n!r}: it has "
                             f"{max(hi[n], 0.0):.6g} kg left at the start of phase {ph.name!r}, "
                             f"enough for {max(hi[n], 0.0) / md:.6g} s at {md:.6g} kg/s, but this "
                             f"phase burns {md * dmin:.6g} kg")
            tiny = _REL_TOL * engines[n].propellant_mass      # rounding residue: depleted
            hi[n] = _clip(hi[n] - md * dmin, tiny)
            lo[n] = _clip(lo[n] - md * dmax, tiny)

        def mass(prop):
            return mission.vehicle.payload_mass + sum(engines[n].dry_mass + prop[n] for n in attached)

        end_hi = {n: hi[n] for n in attached}
        end_lo = {n: lo[n] for n in attached}
        out.append(PhasePropellant(ph.name, dmin, dmax, start_hi, start_lo, end_hi, end_lo,
                                   mass(start_hi), mass(start_lo), mass(end_hi), mass(end_lo)))
    return out


# ================================================================================================
# Loading and validation
# ================================================================================================

_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_MISSING = object()


def _fmt(x):
    return f"{x:g}" if isinstance(x, (int, float)) and not isinstance(x, bool) else repr(x)


def _short(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Ctx:
    """Carries the source path into every error message."""

    def __init__(self, source):
        self.source = source

    def _prefix(self):
        return f"{self.source}: " if self.source else "mission: "

    def fail(self, path, value, expected):
        raise MissionError(f"{self._prefix()}{path} = {_short(value)}: expected {expected}")

    def missing(self, path, expected):
        raise MissionError(f"{self._prefix()}{path}: missing; expected {expected}")

    def message(self, path, text):
        raise MissionError(f"{self._prefix()}{path}: {text}")

    def unknown(self, path, key, allowed, hint=""):
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
        where = f"{path}.{key}" if path else key
        mean = f" (did you mean {close[0]!r}?)" if close else ""
        self.message(where, f"unknown key{mean}{hint}; allowed: {', '.join(allowed)}")


@dataclass(frozen=True)
class _Key:
    """One TOML key: its dataclass attribute, type, SI scale factor and allowed range (file units)."""
    key: str
    attr: str
    kind: str                   # "float" | "int" | "str" | "bool" | "names" | "choice"
    what: str = ""              # "a mass in kg"
    scale: float = 1.0          # SI value = file value * scale
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    required: bool = False

    def expected(self):
        if self.kind == "choice":
            return f"{self.what}: one of " + ", ".join(repr(c) for c in self.choices)
        parts = [self.what] if self.what else []
        if self.lo is not None and self.hi is not None:
            parts.append(f"in {'(' if self.lo_open else '['}{_fmt(self.lo)}, "
                         f"{_fmt(self.hi)}{')' if self.hi_open else ']'}")
        elif self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {_fmt(self.lo)}")
        elif self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {_fmt(self.hi)}")
        return ", ".join(parts)


def _f(key, attr, what, scale=1.0, lo=None, hi=None, lo_open=False, hi_open=False, required=False):
    return _Key(key, attr, "float", what, scale, lo, hi, lo_open, hi_open, (), required)


def _i(key, attr, what, lo=None, hi=None, required=False):
    return _Key(key, attr, "int", what, 1.0, lo, hi, required=required)


def _s(key, attr, what, required=False):
    return _Key(key, attr, "str", what, required=required)


def _b(key, attr, what):
    return _Key(key, attr, "bool", what)


def _c(key, attr, what, choices, required=False):
    return _Key(key, attr, "choice", what, choices=tuple(choices), required=required)


def _n(key, attr, what):
    return _Key(key, attr, "names", what)


_KM, _DEG, _KPA = 1e3, C.DEG, 1e3

_MISSION_KEYS = (
    _s("name", "name", "a mission name (text)", required=True),
    _c("type", "type", "the mission type", ("ascent", "reentry")),
    _s("description", "description", "a description (text)"),
)
_PLANET_KEYS = (
    _f("mu_m3_s2", "mu", "a gravitational parameter in m^3/s^2", lo=0, lo_open=True),
    _f("radius_m", "radius", "a reference radius in m", lo=1e3, hi=1e9),
    _f("omega_rad_s", "omega", "a rotation rate in rad/s", lo=-1e-2, hi=1e-2),
    _f("j2", "j2", "a dimensionless J2", lo=-1.0, hi=1.0),
)
_PHYSICS_KEYS = (
    _c("gravity", "gravity", "the gravity model", ("spherical", "j2")),
    _c("atmosphere", "atmosphere", "the atmosphere model", ("exponential", "msis")),
    _b("wind", "wind", "true or false (wind profile on/off)"),
    _b("thrust_at_altitude", "thrust_at_altitude", "true or false (seed eq. 10 on/off)"),
    _c("aero", "aero", "the aerodynamics model", ("constant", "analytic", "kriging")),
)
_ATMOSPHERE_KEYS = (
    _f("rho0_kg_m3", "rho0", "a sea-level density in kg/m^3", lo=0, lo_open=True),
    _f("p0_Pa", "p0", "a sea-level pressure in Pa", lo=0, lo_open=True),
    _f("scale_height_m", "scale_height", "a scale height in m", lo=0, lo_open=True),
    _f("temperature_K", "temperature", "an isothermal temperature in K", lo=0, lo_open=True),
)
_MSIS_KEYS = (
    _s("date", "date", "an ISO 8601 UTC date-time such as \"2007-04-23T12:00:00\""),
    _f("f107_sfu", "f107", "the previous day's F10.7 in sfu", lo=0, hi=1000, lo_open=True),
    _f("f107a_sfu", "f107a", "the 81-day mean F10.7 in sfu", lo=0, hi=1000, lo_open=True),
    _f("ap", "ap", "the daily Ap index", lo=0, hi=400),
)
_WIND_KEYS = (
    _s("file", "file", "a CSV path (altitude_km, speed_m_s, direction_deg)"),
    _c("direction_convention", "direction_convention", "the wind-direction convention",
       ("from", "towards")),
)
_LAUNCH_KEYS = (
    _f("latitude_deg", "latitude", "a latitude in deg", _DEG, -90, 90, required=True),
    _f("longitude_deg", "longitude", "a longitude in deg (east positive)", _DEG, -180, 360,
       required=True),
    _f("altitude_m", "altitude", "an altitude in m above the reference sphere", lo=-1e3, hi=1e5),
)
_TARGET_KIND = _c("kind", "kind", "the target kind", ("elements", "circular"), required=True)
_TARGET_ELEMENT_KEYS = (
    _f("a_km", "a", "a semi-major axis in km", _KM, lo=0, lo_open=True, required=True),
    _f("e", "e", "an eccentricity", lo=0, hi=1, hi_open=True),
    _f("i_deg", "i", "an inclination in deg", _DEG, 0, 180),
    _f("raan_deg", "raan", "a right ascension of the ascending node in deg", _DEG, -360, 360),
    _f("argp_deg", "argp", "an argument of perigee in deg", _DEG, -360, 360),
)
_TARGET_CIRCULAR_KEYS = (
    _f("altitude_km", "altitude", "a circular-orbit altitude in km", _KM, lo=0, lo_open=True,
       required=True),
    _f("i_deg", "i", "an inclination in deg", _DEG, 0, 180, required=True),
    _f("raan_deg", "raan", "a right ascension of the ascending node in deg", _DEG, -360, 360),
)
_VEHICLE_KEYS = (
    _f("reference_area_m2", "reference_area", "an aerodynamic reference area in m^2", lo=0,
       lo_open=True, required=True),
    _f("payload_kg", "payload_mass", "a payload mass in kg (payload + fairing)", lo=0,
       required=True),
    _f("cd", "cd", "a constant drag coefficient", lo=0, hi=10, lo_open=True),
    _f("nose_radius_m", "nose_radius", "a nose radius in m", lo=0, hi=100, lo_open=True),
)
_ENGINE_KEYS = (
    _s("name", "name", "an engine name", required=True),
    _i("count", "count", "a number of identical units", lo=1, hi=100),
    _f("propellant_kg", "propellant_mass", "a propellant mass in kg (per unit, see count)", lo=0,
       lo_open=True, required=True),
    _f("dry_kg", "dry_mass", "a dry mass in kg (per unit, see count)", lo=0, required=True),
    _f("thrust_N", "thrust", "a design thrust in N (per unit, see count)", lo=0, lo_open=True,
       required=True),
    _f("isp_s", "isp_vac", "a vacuum specific impulse in s", lo=0, hi=1e4, lo_open=True,
       required=True),
    _f("p_design_Pa", "p_design", "the design ambient pressure in Pa", lo=0, hi=2e5),
    _f("exit_area_m2", "exit_area", "a nozzle exit area in m^2 (per unit, see count)", lo=0, hi=1e3),
)
_PHASE_KEYS = (
    _s("name", "name", "a phase name", required=True),
    _c("kind", "kind", "the phase kind", ("burn", "coast")),
    _n("engines", "engines", "a list of engine names, e.g. [\"stage1\"]"),
    _n("drop", "drop", "a list of engine names, e.g. [\"stage1\"]"),
    _f("duration_s", "duration", "a fixed duration in s", lo=0, lo_open=True),
    _f("duration_min_s", "duration_min", "a minimum duration in s", lo=0),
    _f("duration_max_s", "duration_max", "a maximum duration in s", lo=0, lo_open=True),
)
_CONSTRAINT_KEYS = (
    _f("max_axial_g", "max_axial_accel", "a sensed axial acceleration limit in g0", C.G0,
       lo=0, lo_open=True),
    _f("max_lateral_g", "max_lateral_accel", "a sensed lateral acceleration limit in g0", C.G0,
       lo=0, lo_open=True),
    _f("max_q_kPa", "max_q", "a dynamic-pressure limit in kPa", _KPA, lo=0, lo_open=True),
    _f("max_q_alpha_kPa_deg", "max_q_alpha", "a q*alpha limit in kPa*deg", _KPA * _DEG,
       lo=0, lo_open=True),
    _f("max_heat_flux_kW_m2", "max_heat_flux", "a stagnation heat-flux limit in kW/m^2", 1e3,
       lo=0, lo_open=True),
    _b("w_zero_at_burnout", "w_zero_at_burnout", "true or false (control rate zero at burnouts)"),
    _b("vertical_liftoff", "vertical_liftoff", "true or false (initial thrust direction along the local vertical)"),
)
_MIN_ALT = _f("min_altitude_m", "min_altitude", "a minimum altitude in m, or \"off\"", lo=-1e4,
              hi=1e6)
_BURNOUT_ALPHA = _f("", "", "an angle of attack in deg", _DEG, 0, 90)
_STABILITY_KEYS = (
    _s("phase", "phase", "a phase name", required=True),
    _f("tau_s", "tau", "a pulse duration in s", lo=0, lo_open=True, required=True),
    _f("delta_max_deg", "delta_max", "a maximum control deflection in deg", _DEG, 0, 90,
       lo_open=True, required=True),
    _f("lcp_over_lg", "lcp_over_lg", "a length ratio l_CP / l_G", lo=0, lo_open=True,
       required=True),
    _f("w_max", "w_max", "a stability-criterion limit", lo=0, lo_open=True),
)
_GRID_KEYS = (
    _c("transcription", "transcription", "the transcription", ("radau", "gauss-lobatto", "birkhoff")),
    _i("num_segments", "num_segments", "a number of segments per phase", lo=1, hi=1000),
    _i("order", "order", "a transcription order", lo=1, hi=50),
)
_SEGMENTS = _i("", "", "a number of segments", lo=1, hi=1000)
MAX_REFINE = 10                 # grids of a mesh sequence (grid.refine)
_OPTIMIZER_KEYS = (
    _c("name", "name", "the optimizer",
       ("ipopt", "slsqp", "pyoptsparse:SNOPT", "pyoptsparse:IPOPT")),
    _i("max_iter", "max_iter", "a maximum number of iterations", lo=1, hi=10 ** 7),
    _f("tol", "tol", "a convergence tolerance", lo=0, hi=1, lo_open=True),
    _i("print_level", "print_level", "a print level", lo=0, hi=12),
)
_AERO_SURROGATE_KEYS = (
    _c("source", "source", "the aero data source", ("analytic", "file", "python", "command")),
    _s("file", "file", "a CSV path (mach, alpha_deg, CD, CL)"),
    _s("function", "function", "a Python callable 'package.module:callable' (source = \"python\")"),
    _n("command", "command", "a list of strings: the program and its arguments (source = \"command\")"),
    _f("timeout_s", "timeout_s", "a time per command run in s", lo=0, lo_open=True),
    _i("initial_samples", "initial_samples", "a number of Latin-hypercube samples", lo=2, hi=100000),
    _f("mach_min", "mach_min", "a Mach number", lo=0, hi=100),
    _f("mach_max", "mach_max", "a Mach number", lo=0, hi=100, lo_open=True),
    _f("alpha_min_deg", "alpha_min", "an angle of attack in deg", _DEG, -180, 180),
    _f("alpha_max_deg", "alpha_max", "an angle of attack in deg", _DEG, -180, 180),
    _i("seed", "seed", "an integer random seed", lo=0, hi=2 ** 32 - 1),
    _b("tune", "tune", "true or false (kernel choice by the max |SCVR|)"),
    _c("poly", "poly", "the Kriging regression", ("constant", "linear", "quadratic")),
    _c("corr", "corr", "the Kriging correlation", ("squar_exp", "matern52", "matern32")),
)
_WIND_SURROGATE_KEYS = (
    _c("model", "model", "the wind model", ("kriging", "table")),
    _b("tune", "tune", "true or false (kernel choice by the max |SCVR|)"),
)
_ADAPTIVE_KEYS = (
    _i("budget", "budget", "a number of adaptive samples", lo=0, hi=100000),
    _i("batch", "batch", "a number of samples per iteration", lo=1, hi=1000),
    _f("eif_tol", "eif_tol", "an EIF tolerance", lo=0),
    _f("min_distance", "min_distance", "a distance in sample-box units", lo=0, hi=1),
    _b("retune", "retune", "true or false (re-choose the kernels after each refit)"),
    _i("loop_segments", "loop_segments", "a number of segments per phase (0: the level's grid)", lo=0, hi=1000),
    _i("workers", "workers", "a number of concurrent expensive samples", lo=1, hi=1024),
    _f("min_q_fraction", "min_q_fraction", "a fraction of the path's max dynamic pressure", lo=0, hi=1, hi_open=True),
    _c("criterion", "criterion", "the sampling criterion", ("eif", "sensitivity")),
)
_LEVEL_KEYS = (
    _s("name", "name", "a level name (text)", required=True),
    _c("gravity", "gravity", "the gravity model", ("spherical", "j2")),
    _c("atmosphere", "atmosphere", "the atmosphere model", ("exponential", "msis")),
    _b("wind", "wind", "true or false (wind profile on/off)"),
    _b("thrust_at_altitude", "thrust_at_altitude", "true or false (seed eq. 10 on/off)"),
    _c("aero", "aero", "the aerodynamics model", ("kriging", "analytic", "constant", "source")),
    _b("q_alpha", "q_alpha", "true or false (constraints.max_q_alpha_kPa_deg on/off)"),
    _b("stability", "stability", "true or false (constraints.stability on/off)"),
    _b("adaptive", "adaptive", "true or false (EIF adaptive aero sampling)"),
    _i("num_segments", "num_segments", "a number of segments per phase", lo=1, hi=1000),
)
_TOP_KEYS = ("mission", "planet", "physics", "atmosphere", "msis", "wind", "launch", "target",
             "vehicle", "phases", "constraints", "grid", "optimizer", "surrogates", "adaptive", "ladder")


def _finite(x):
    """True for a finite int or float; False for NaN, inf and an int too large for a float (10**400)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _join(path, key):
    return f"{path}.{key}" if path else key


def _value(ctx, path, value, k):
    """Check one value against its _Key; return it converted to SI."""
    if k.kind in ("float", "int"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            ctx.fail(path, value, f"a number: {k.expected()}")
        if k.kind == "int" and not isinstance(value, int):
            ctx.fail(path, value, f"an integer: {k.expected()}")
        if k.kind == "float" and not _finite(value):      # NaN, inf, an int beyond a float (10**400)
            ctx.fail(path, value, f"a finite number: {k.expected()}")
        low_bad = k.lo is not None and (value <= k.lo if k.lo_open else value < k.lo)
        high_bad = k.hi is not None and (value >= k.hi if k.hi_open else value > k.hi)
        if low_bad or high_bad:
            ctx.fail(path, value, k.expected())
        return int(value) if k.kind == "int" else float(value) * k.scale
    if k.kind == "bool":
        if not isinstance(value, bool):
            ctx.fail(path, value, k.what)
        return value
    if k.kind in ("str", "choice"):
        if not isinstance(value, str):
            ctx.fail(path, value, f"a string: {k.expected()}")
        if k.kind == "choice" and value not in k.choices:
            close = difflib.get_close_matches(value, k.choices, n=1, cutoff=0.5)
            mean = f" (did you mean {close[0]!r}?)" if close else ""
            ctx.fail(path, value, k.expected() + mean)
        return value
    if k.kind == "names":
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            ctx.fail(path, value, k.what)
        return list(value)
    raise AssertionError(k.kind)    # pragma: no cover


def _table(ctx, d, path, keys, extra=(), hint=None):
    """Read table `d` at `path` with `keys`: unknown keys rejected, returns {attr: SI value}."""
    if not isinstance(d, dict):
        ctx.fail(path, d, "a table")
    allowed = [k.key for k in keys] + list(extra)
    for key in d:
        if key not in allowed:
            ctx.unknown(path, key, allowed, hint(key) if hint else "")
    out = {}
    for k in keys:
        p = _join(path, k.key)
        if k.key in d:
            out[k.attr] = _value(ctx, p, d[k.key], k)
        elif k.required:
            ctx.missing(p, k.expected())
    return out


def _name(ctx, path, value, what):
    if not _NAME_RE.match(value):
        ctx.fail(path, value, f"{what}: a letter followed by letters, digits or underscores")
    return value


def _subtable(ctx, d, key, required=False, expected="a table"):
    if key not in d:
        if required:
            ctx.missing(key, expected)
        return {}
    if not isinstance(d[key], dict):
        ctx.fail(key, d[key], "a table [" + key + "]")
    return d[key]


def _array_of_tables(ctx, d, path, required=False, expected="an array of tables"):
    if path.split(".")[-1] not in d:
        if required:
            ctx.missing(path, expected)
        return []
    value = d[path.split(".")[-1]]
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        ctx.fail(path, value, expected)
    return value


#: Largest mission file read (bytes): a mission is a few kB; this refuses /dev/zero-like inputs early.
MAX_MISSION_BYTES = 4 * 2 ** 20
#: Deepest nesting of tables and arrays accepted (a mission needs 3: [[vehicle.engines]] values).
MAX_NESTING = 16
_BOM = b"\xef\xbb\xbf"


def read_mission_text(path, what="mission file"):
    """The text of a small UTF-8 file (a UTF-8 BOM is dropped). MissionError, one line naming the file,
    for a missing file, anything but a regular file (FIFO, device, directory: refused before reading),
    a file over MAX_MISSION_BYTES, and bytes that are not UTF-8 (with their offset and line)."""
    path = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise MissionError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise MissionError(f"{path}: a directory, not a {what}") from None
    except OSError as exc:
        raise MissionError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                    else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
            raise MissionError(f"{path}: {kind}, not a {what}; expected a regular TOML file")
        if st.st_size > MAX_MISSION_BYTES:
            raise MissionError(f"{path}: {st.st_size} bytes, larger than a {what} may be "
                               f"({MAX_MISSION_BYTES // 2 ** 20} MiB)")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(MAX_MISSION_BYTES + 1)
    except OSError as exc:
        raise MissionError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if len(data) > MAX_MISSION_BYTES:
        raise MissionError(f"{path}: larger than a {what} may be ({MAX_MISSION_BYTES // 2 ** 20} MiB)")
    if data.startswith(_BOM):
        data = data[len(_BOM):]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        hint = " (gzip-compressed data?)" if data[:2] == b"\x1f\x8b" else ""
        raise MissionError(f"{path}: not UTF-8 text{hint}: byte 0x{data[exc.start]:02x} at offset {exc.start} "
                           f"(line {line}); a {what} is TOML, which must be UTF-8") from None


def _parse_toml(path, text):
    try:
        data = _toml.loads(text)
    except _toml.TOMLDecodeError as exc:
        raise MissionError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise MissionError(f"{path}: line {_deep_line(text)}: arrays or inline tables nested too deeply to parse; "
                           f"a mission file needs at most 3 levels (limit {MAX_NESTING})") from None
    _check_nesting(_Ctx(path), data)
    return data


def _deep_line(text):
    """The line where brackets ([ {) first nest deeper than MAX_NESTING (a rough scan: ignores strings)."""
    depth, line = 0, 1
    for ch in text:
        if ch == "\n":
            line += 1
        elif ch in "[{":
            depth += 1
            if depth > MAX_NESTING:
                return line
        elif ch in "]}":
            depth -= 1
    return line


def _check_nesting(ctx, data):
    """MissionError naming the key path of the first value nested more than MAX_NESTING levels deep
    (iterative: no recursion on hostile input)."""
    stack = [(data, "", 0)]
    while stack:
        value, path, depth = stack.pop()
        if isinstance(value, (dict, list)):
            if depth > MAX_NESTING:
                where = path if len(path) <= 80 else path[:77] + "..."
                ctx.message(where or "(top level)", f"tables and arrays nested more than {MAX_NESTING} levels deep; "
                            "a mission file needs at most 3")
            items = value.items() if isinstance(value, dict) else enumerate(value)
            for k, v in items:
                if isinstance(v, (dict, list)):
                    sub = f"{path}[{k}]" if isinstance(value, list) else _join(path, str(k))
                    stack.append((v, sub, depth + 1))


def load_mission(path):
    """Read, validate and resolve a TOML mission file (MissionError naming the key on a bad value).

    Returns a `Mission` (ascent), or a `ReentryMission` when ``[mission] type = "reentry"``.
    """
    path = os.fspath(path)
    data = _read_toml(path)
    head = data.get("mission") if isinstance(data, dict) else None
    if isinstance(head, dict) and head.get("type") == "reentry":
        return reentry_mission_from_dict(data, source=path)     # docs/reentry.md
    return mission_from_dict(data, source=path)


def mission_from_dict(d: dict, source: Optional[str] = None) -> Mission:
    """Build a validated Mission from a dict in the mission-file layout (unit-suffixed keys).

    `source` names the file in error messages and resolves relative paths (wind.file) against its
    directory. Derived values are filled in: burn phases without a duration get duration_max = the
    burnout time of the propellant their engines have left; circular targets get a and e = 0.
    """
    ctx = _Ctx(source)
    if not isinstance(d, dict):
        ctx.fail("(top level)", d, "a table")
    _check_nesting(ctx, d)
    for key in d:
        if key not in _TOP_KEYS:
            ctx.unknown("", key, list(_TOP_KEYS))

    head = _table(ctx, _subtable(ctx, d, "mission", True, "a table [mission] with name = ..."),
                  "mission", _MISSION_KEYS)
    planet = Planet(**_table(ctx, _subtable(ctx, d, "planet"), "planet", _PLANET_KEYS))
    physics = Physics(**_table(ctx, _subtable(ctx, d, "physics"), "physics", _PHYSICS_KEYS))
    atmosphere = ExponentialAtmosphere(**_table(ctx, _subtable(ctx, d, "atmosphere"), "atmosphere",
                                                _ATMOSPHERE_KEYS))
    msis = _read_msis(ctx, _subtable(ctx, d, "msis"))
    wind = _read_wind(ctx, _subtable(ctx, d, "wind"), source)
    launch = LaunchSite(**_table(ctx, _subtable(ctx, d, "launch", True,
                                                "a table [launch] with latitude_deg, longitude_deg"),
                                 "launch", _LAUNCH_KEYS))
    vehicle = _read_vehicle(ctx, _subtable(ctx, d, "vehicle", True, "a table [vehicle]"),
                            head.get("type", "ascent"))
    phases = _read_phases(ctx, d, vehicle)
    names = [p.name for p in phases]
    target = _read_target(ctx, _subtable(ctx, d, "target", True,
                                         "a table [target] with kind = \"elements\" or \"circular\""),
                          planet)
    _check_reachable_inclination(ctx, target, launch)
    constraints = _read_constraints(ctx, _subtable(ctx, d, "constraints"), phases)
    grid = _read_grid(ctx, _subtable(ctx, d, "grid"), names)
    optimizer = _read_optimizer(ctx, _subtable(ctx, d, "optimizer"))
    surrogates = _read_surrogates(ctx, _subtable(ctx, d, "surrogates"), source)
    adaptive = AdaptiveOptions(**_table(ctx, _subtable(ctx, d, "adaptive"), "adaptive", _ADAPTIVE_KEYS))
    ladder = _read_ladder(ctx, d)
    for j, lv in enumerate(ladder):
        if lv.aero == "source" and surrogates.aero.source not in ("analytic", "python"):
            ctx.fail(f"ladder[{j}].aero", lv.aero, f"a model other than \"source\" with surrogates.aero.source = "
                     f"{surrogates.aero.source!r} (aero = \"source\" evaluates the source at every node and "
                     "iteration: an analytic or python source only)")

    mission = Mission(launch=launch, target=target, vehicle=vehicle, phases=phases, planet=planet,
                      physics=physics, atmosphere=atmosphere, msis=msis, wind=wind,
                      constraints=constraints, grid=grid, optimizer=optimizer, surrogates=surrogates,
                      adaptive=adaptive, ladder=ladder, source=source, **head)
    _check_sequence(ctx, mission)
    _schedule(mission, ctx, resolve=True)
    return mission


def _read_msis(ctx, d):
    d = dict(d)
    if isinstance(d.get("date"), (_datetime, _date)):    # a TOML date-time literal
        d["date"] = d["date"].isoformat()
    out = _table(ctx, d, "msis", _MSIS_KEYS)
    if "date" in out:
        try:
            _datetime.fromisoformat(out["date"].replace("Z", "+00:00"))
        except ValueError:
            ctx.fail("msis.date", out["date"], _MSIS_KEYS[0].what)
    return MsisOptions(**out)


#: Largest data file (wind sounding, aero table) a mission may name, bytes.
MAX_DATA_BYTES = 64 * 2 ** 20


def _load_wind_csv(path, convention):
    from .components.wind import TableWindProfile
    TableWindProfile.from_csv(path, convention=convention)


def _load_aero_csv(path):
    from .surrogates.aero_data import read_aero_csv
    mach, _, _, _ = read_aero_csv(path)
    if mach.size < 2:
        raise ValueError(f"{path}: at least 2 samples are needed, got {mach.size}")


def _data_file(ctx, key, raw, source, what, load):
    """The absolute path of the data file `raw` named at `key` (relative to the mission file), checked now:
    an existing regular file of at most MAX_DATA_BYTES that `load(path)` reads (its ValueError, naming the
    file and line, becomes the MissionError's text)."""
    f = raw
    if not os.path.isabs(f) and source:
        f = os.path.join(os.path.dirname(os.path.abspath(source)), f)
    try:
        st = os.stat(f)
    except FileNotFoundError:
        ctx.fail(key, raw, f"an existing CSV file (looked for {f})")
    except OSError as exc:
        ctx.fail(key, raw, f"a readable CSV file ({f}: {exc.strerror or exc})")
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO, device or socket"
        ctx.fail(key, raw, f"{what} (a regular file; {f} is {kind})")
    if st.st_size > MAX_DATA_BYTES:
        ctx.fail(key, raw, f"{what} of at most {MAX_DATA_BYTES // 2 ** 20} MiB ({f}: {st.st_size} bytes)")
    try:
        load(f)
    except (ValueError, OSError) as exc:        # UnicodeDecodeError is a ValueError
        msg = " ".join(str(exc).split())
        ctx.fail(key, raw, f"{what}: {msg if str(f) in msg else f'{f}: {msg}'}")
    return f


def _read_wind(ctx, d, source):
    out = _table(ctx, d, "wind", _WIND_KEYS)
    if out.get("file"):
        conv = out.get("direction_convention", "from")
        out["file"] = _data_file(ctx, "wind.file", out["file"], source,
                                 "a wind sounding CSV (altitude_km,speed_m_s,direction_deg)",
                                 lambda f: _load_wind_csv(f, conv))
    return WindOptions(**out)


def _read_vehicle(ctx, d, mission_type):
    out = _table(ctx, d, "vehicle", _VEHICLE_KEYS, extra=("engines",))
    need = mission_type == "ascent"
    expected = "an array of tables [[vehicle.engines]] (at least one engine for an ascent)"
    raw = _array_of_tables(ctx, d, "vehicle.engines", need, expected)
    if need and not raw:
        ctx.fail("vehicle.engines", raw, expected)
    engines = {}
    for j, e in enumerate(raw):
        path = f"vehicle.engines[{j}]"
        vals = _table(ctx, e, path, _ENGINE_KEYS)
        name = _name(ctx, path + ".name", vals["name"], "an engine name")
        if name in engines:
            ctx.fail(path + ".name", name, "a unique engine name (already used by an earlier engine)")
        n = vals.get("count", 1)
        for attr in ("propellant_mass", "dry_mass", "thrust", "exit_area"):
            if attr in vals:
                vals[attr] *= n
        engines[name] = Engine(**vals)
    return Vehicle(engines=engines, **out)


def _read_phases(ctx, d, vehicle):
    raw = _array_of_tables(ctx, d, "phases", True, "an array of tables [[phases]] (at least one)")
    if not raw:
        ctx.fail("phases", raw, "at least one [[phases]] table")
    phases, seen = [], set()
    known = list(vehicle.engines)
    for k, p in enumerate(raw):
        path = f"phases[{k}]"
        vals = _table(ctx, p, path, _PHASE_KEYS)
        name = _name(ctx, path + ".name", vals["name"], "a phase name")
        if name in seen:
            ctx.fail(path + ".name", name, "a unique phase name (already used by an earlier phase)")
        seen.add(name)
        ph = Phase(**vals)
        for key, names in (("engines", ph.engines), ("drop", ph.drop)):
            for n in names:
                if n not in vehicle.engines:
                    close = difflib.get_close_matches(n, known, n=1, cutoff=0.6)
                    mean = f" (did you mean {close[0]!r}?)" if close else ""
                    ctx.fail(f"{path}.{key}", names,
                             f"names of engines in [[vehicle.engines]]: {n!r} is not one{mean}; "
                             f"engines are {', '.join(known)}")
            if len(set(names)) != len(names):
                ctx.fail(f"{path}.{key}", names, "each engine listed once")
        if ph.kind == "burn" and not ph.engines:
            ctx.missing(path + ".engines", f"the engines burning in burn phase {name!r}, "
                        "e.g. engines = [\"stage1\"] (or kind = \"coast\")")
        if ph.kind == "coast" and ph.engines:
            ctx.fail(path + ".engines", ph.engines, f"no engines in coast phase {name!r} "
                     "(or kind = \"burn\")")
        if ph.duration is not None:
            for key in ("duration_min_s", "duration_max_s"):
                if key in p:
                    ctx.message(f"{path}.{key}", f"not allowed with duration_s (phase {name!r} "
                                "has a fixed duration); give duration_s or the bounds, not both")
        else:
            if ph.kind == "coast" and ph.duration_max is None:
                ctx.missing(path + ".duration_s", f"a duration in s for coast phase {name!r} "
                            "(or duration_max_s when free)")
            if (ph.duration_min is not None and ph.duration_max is not None
                    and ph.duration_min > ph.duration_max):
                ctx.fail(path + ".duration_min_s", p["duration_min_s"],
                         f"a minimum duration in s <= duration_max_s = {_fmt(p['duration_max_s'])}")
        phases.append(ph)
    return phases


def _check_sequence(ctx, mission):
    """Engines burn before they are dropped, are dropped once, and every engine burns somewhere."""
    dropped, burnt = {}, set()
    for k, ph in enumerate(mission.phases):
        for n in ph.drop:
            if n in dropped:
                ctx.fail(f"phases[{k}].drop", ph.drop,
                         f"engines not dropped before: {n!r} was dropped at the start of phase "
                         f"{dropped[n]!r}")
            if n not in burnt:
                ctx.fail(f"phases[{k}].drop", ph.drop,
                         f"engines that have burnt in an earlier phase: {n!r} has not")
            dropped[n] = ph.name
        for n in ph.engines:
            if n in dropped:
                ctx.fail(f"phases[{k}].engines", ph.engines,
                         f"engines still attached: {n!r} was dropped at the start of phase "
                         f"{dropped[n]!r}")
            burnt.add(n)
    for j, n in enumerate(mission.vehicle.engines):
        if n not in burnt:
            ctx.message(f"vehicle.engines[{j}]", f"engine {n!r} is not burnt in any phase "
                        "(list it in some phase's engines, or remove it)")
    if mission.type == "ascent" and not mission.burn_phases:
        ctx.message("phases", "an ascent needs at least one burn phase")


def _read_target(ctx, d, planet):
    if "kind" not in d:
        ctx.missing("target.kind", _TARGET_KIND.expected())
    kind = _value(ctx, "target.kind", d["kind"], _TARGET_KIND)
    keys = _TARGET_ELEMENT_KEYS if kind == "elements" else _TARGET_CIRCULAR_KEYS
    other = _TARGET_CIRCULAR_KEYS if kind == "elements" else _TARGET_ELEMENT_KEYS
    own = {k.key for k in keys}
    other_keys = {k.key for k in other} - own

    def hint(key):
        return f" for kind = {kind!r}" if key in other_keys else ""

    out = _table(ctx, d, "target", (_TARGET_KIND,) + keys, hint=hint)
    target = Target(**out)
    if kind == "circular":
        target.a = planet.radius + target.altitude
        target.e = 0.0
    else:
        rp = target.a * (1.0 - (target.e or 0.0))
        if rp <= planet.radius:
            ctx.fail("target.a_km", d["a_km"],
                     f"an orbit above the planet: the perigee radius a (1 - e) = {rp / _KM:.6g} km "
                     f"is inside the planet radius {planet.radius / _KM:.6g} km")
    return target


def _check_reachable_inclination(ctx, target, launch):
    """A direct ascent flies in a plane through the launch site: |lat| <= i <= 180 deg - |lat|."""
    if target.i is None:
        return
    lat = abs(launch.latitude)
    tol = 1e-9                                  # rad: i_deg = latitude_deg is reachable (due east)
    if not lat - tol <= target.i <= math.pi - lat + tol:
        ctx.fail("target.i_deg", float(f"{target.i / _DEG:.12g}"),          # as written (deg -> rad -> deg)
                 f"an inclination in [{lat / _DEG:.6g}, {180.0 - lat / _DEG:.6g}] deg: a direct ascent from "
                 f"launch.latitude_deg = {launch.latitude / _DEG:.6g} cannot reach an orbit inclined less than "
                 "the launch latitude (nor more than 180 deg minus it)")


def _read_constraints(ctx, d, phases):
    names = [p.name for p in phases]
    out = _table(ctx, d, "constraints", _CONSTRAINT_KEYS,
                 extra=("min_altitude_m", "burnout_alpha_max_deg", "stability"))
    if "min_altitude_m" in d:
        v = d["min_altitude_m"]
        out["min_altitude"] = None if v == "off" else _value(ctx, "constraints.min_altitude_m", v,
                                                            _MIN_ALT)
    alpha = {}
    if "burnout_alpha_max_deg" in d:
        table = d["burnout_alpha_max_deg"]
        if not isinstance(table, dict):
            ctx.fail("constraints.burnout_alpha_max_deg", table,
                     "a table of phase name = angle of attack in deg, e.g. { stage1 = 5.0 }")
        for ph_name, v in table.items():
            path = f"constraints.burnout_alpha_max_deg.{ph_name}"
            _phase_ref(ctx, path, ph_name, names)
            if phases[names.index(ph_name)].kind != "burn":
                ctx.message(path, f"phase {ph_name!r} is a coast; burnout constraints need a burn")
            alpha[ph_name] = _value(ctx, path, v, _BURNOUT_ALPHA)
    out["burnout_alpha_max"] = alpha
    stab = []
    for j, s in enumerate(_array_of_tables(ctx, d, "constraints.stability",
                                           expected="an array of tables [[constraints.stability]]")):
        path = f"constraints.stability[{j}]"
        vals = _table(ctx, s, path, _STABILITY_KEYS)
        _phase_ref(ctx, path + ".phase", vals["phase"], names)
        stab.append(Stability(**vals))
    out["stability"] = stab
    return Constraints(**out)


def _phase_ref(ctx, path, name, names):
    if name not in names:
        close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        mean = f" (did you mean {close[0]!r}?)" if close else ""
        ctx.fail(path, name, f"a phase name{mean}; phases are {', '.join(names)}")


def _read_grid(ctx, d, names):
    out = _table(ctx, d, "grid", _GRID_KEYS, extra=("segments", "refine"))
    grid = Grid(**out)
    if grid.transcription == "gauss-lobatto" and (grid.order < 3 or grid.order % 2 == 0):
        ctx.fail("grid.order", grid.order, "an odd order >= 3 for transcription = \"gauss-lobatto\"")
    if "segments" in d:
        if not isinstance(d["segments"], dict):
            ctx.fail("grid.segments", d["segments"],
                     "a table of phase name = number of segments, e.g. { coast = 3 }")
        for ph_name, v in d["segments"].items():
            path = f"grid.segments.{ph_name}"
            _phase_ref(ctx, path, ph_name, names)
            grid.segments[ph_name] = _value(ctx, path, v, _SEGMENTS)
    if "refine" in d:
        r = d["refine"]
        if not isinstance(r, list) or len(r) > MAX_REFINE:
            ctx.fail("grid.refine", r, f"a list of at most {MAX_REFINE} segment counts, e.g. [20, 40]")
        for j, x in enumerate(r):           # each as grid.num_segments: an integer in [1, 1000]
            if isinstance(x, bool) or not isinstance(x, int) or not 1 <= x:
                ctx.fail("grid.refine", r, "a list of segment counts >= 1, e.g. [20, 40]")
            _value(ctx, f"grid.refine[{j}]", x, _SEGMENTS)
        grid.refine = list(r)
    return grid


def _read_surrogates(ctx, d, source):
    if not isinstance(d, dict):
        ctx.fail("surrogates", d, "a table [surrogates]")
    for key in d:
        if key not in ("aero", "wind"):
            ctx.unknown("surrogates", key, ["aero", "wind"])
    for key in d:
        if not isinstance(d[key], dict):
            ctx.fail(f"surrogates.{key}", d[key], f"a table [surrogates.{key}]")
    out = _table(ctx, d.get("aero", {}), "surrogates.aero", _AERO_SURROGATE_KEYS)
    aero = AeroSurrogateOptions(**out)
    if aero.source == "file":
        if not aero.file:
            ctx.missing("surrogates.aero.file", "a CSV path (mach, alpha_deg, CD, CL) for source = \"file\"")
        aero.file = _data_file(ctx, "surrogates.aero.file", aero.file, source,
                               "an aero table CSV (mach,alpha_deg,CD,CL)", _load_aero_csv)
    _check_code_source(ctx, aero)
    if aero.mach_min >= aero.mach_max:
        ctx.fail("surrogates.aero.mach_min", aero.mach_min, "a Mach number < surrogates.aero.mach_max")
    if aero.alpha_min >= aero.alpha_max:
        ctx.fail("surrogates.aero.alpha_min_deg", aero.alpha_min / _DEG,
                 "an angle < surrogates.aero.alpha_max_deg")
    wind = WindSurrogateOptions(**_table(ctx, d.get("wind", {}), "surrogates.wind", _WIND_SURROGATE_KEYS))
    return Surrogates(aero=aero, wind=wind)


def _check_code_source(ctx, aero):
    """source = "python" / "command": the function spec or the argument list, checked without running or
    importing anything (surrogates.user_sources; whether it may run is the run's choice)."""
    from .surrogates.user_sources import check_command, parse_function_spec
    if aero.source == "python":
        if not aero.function:
            ctx.missing("surrogates.aero.function", "'package.module:callable' for source = \"python\"")
        try:
            parse_function_spec(aero.function)
        except ValueError as exc:
            ctx.fail("surrogates.aero.function", aero.function, str(exc).replace("expected ", "", 1))
    if aero.source == "command":
        if aero.command is None:
            ctx.missing("surrogates.aero.command", "a list of strings for source = \"command\", e.g. "
                        "[\"{python}\", \"cfd.py\", \"{mach}\", \"{alpha_deg}\", \"{run_dir}\"]")
        try:
            check_command(aero.command)
        except ValueError as exc:
            ctx.fail("surrogates.aero.command", aero.command, str(exc))


def _read_ladder(ctx, d):
    levels, seen = [], set()
    for j, raw in enumerate(_array_of_tables(ctx, d, "ladder", expected="an array of tables [[ladder]]")):
        path = f"ladder[{j}]"
        lv = FidelityLevel(**_table(ctx, raw, path, _LEVEL_KEYS))
        if lv.name in seen:
            ctx.fail(path + ".name", lv.name, "a unique level name (already used by an earlier level)")
        seen.add(lv.name)
        if lv.adaptive and lv.aero != "kriging":
            ctx.fail(path + ".adaptive", True, f"false, or aero = \"kriging\" (adaptive sampling refines "
                     f"the Kriging surfaces; level {lv.name!r} has aero = {lv.aero!r})")
        levels.append(lv)
    return levels


def _read_optimizer(ctx, d):
    out = _table(ctx, d, "optimizer", _OPTIMIZER_KEYS, extra=("options",))
    if "options" in d:
        opts = d["options"]
        if not isinstance(opts, dict):
            ctx.fail("optimizer.options", opts, "a table of optimizer settings")
        if len(opts) > MAX_OPTIMIZER_OPTIONS:
            ctx.message("optimizer.options", f"{len(opts)} settings; at most {MAX_OPTIMIZER_OPTIONS} "
                        "(IPOPT has about 270 options)")
        for key, v in opts.items():
            if not isinstance(v, (str, int, float, bool)):
                ctx.fail(f"optimizer.options.{key}", v, "a string, number or boolean")
        out["options"] = dict(opts)
    optimizer = Optimizer(**out)
    optimizer.options = _checked_options(ctx, optimizer)
    return optimizer


#: Most settings an [optimizer] options table may hold.
MAX_OPTIMIZER_OPTIONS = 1000


def _checked_options(ctx, optimizer):
    """optimizer.options checked against IPOPT's own option list when the optimizer is IPOPT
    (`ipopt_options.check_ipopt_options`: name, type, range, valid strings; an int for a real option
    becomes a float). Other optimizers' options are passed through as they are."""
    if optimizer.name != "ipopt" or not optimizer.options:
        return optimizer.options
    from .ipopt_options import IpoptOptionError, check_ipopt_options
    try:
        return check_ipopt_options(optimizer.options, "optimizer.options")
    except IpoptOptionError as exc:
        raise MissionError(f"{ctx._prefix()}{exc}") from None
    except ImportError:             # pragma: no cover - no cyipopt: the driver says what to install
        return optimizer.options


def check_run_options(mission, *, levels=None, segments=None):
    """Check what a command line adds to a loaded mission, before anything starts (MissionError, one line):
    the optimizer options against the (possibly overridden) optimizer, ``segments`` (at most what
    grid.num_segments allows) and ``levels`` (a level list needs a fidelity ladder)."""
    ctx = _Ctx(mission.source)
    mission.optimizer.options = _checked_options(ctx, mission.optimizer)
    if segments is not None and not 1 <= segments <= _SEGMENTS.hi:
        raise MissionError(f"--segments {segments}: expected a number of segments per phase in "
                           f"[1, {_SEGMENTS.hi:g}] (as grid.num_segments)")
    if levels and not getattr(mission, "ladder", None):
        raise MissionError(f"{ctx._prefix()}--levels {','.join(str(x) for x in levels)}: the mission has no "
                           "[[ladder]] levels; drop --levels (or give --levels none)")


# ================================================================================================
# Back to the file layout
# ================================================================================================

def _dump(obj, keys):
    out = {}
    for k in keys:
        v = getattr(obj, k.attr)
        if v is None:
            continue
        out[k.key] = v / k.scale if k.kind == "float" else (list(v) if k.kind == "names" else v)
    return out


def mission_to_dict(mission: Mission) -> dict:
    """The mission in the file layout (unit-suffixed keys), derived values explicit.

    JSON-serialisable; `mission_from_dict(mission_to_dict(m))` rebuilds `m` (up to rounding in the
    unit conversions). `source` is not included.
    """
    engines = []
    for e in mission.vehicle.engines.values():
        row = _dump(e, _ENGINE_KEYS)
        for key in ("propellant_kg", "dry_kg", "thrust_N", "exit_area_m2"):
            row[key] /= e.count
        engines.append(row)
    vehicle = _dump(mission.vehicle, _VEHICLE_KEYS)
    vehicle["engines"] = engines
    t = mission.target
    target = {"kind": t.kind}
    target.update(_dump(t, _TARGET_ELEMENT_KEYS if t.kind == "elements" else _TARGET_CIRCULAR_KEYS))
    c = mission.constraints
    constraints = _dump(c, _CONSTRAINT_KEYS)
    constraints["min_altitude_m"] = "off" if c.min_altitude is None else c.min_altitude
    constraints["burnout_alpha_max_deg"] = {k: v / _DEG for k, v in c.burnout_alpha_max.items()}
    constraints["stability"] = [_dump(s, _STABILITY_KEYS) for s in c.stability]
    grid = _dump(mission.grid, _GRID_KEYS)
    grid["segments"] = dict(mission.grid.segments)
    grid["refine"] = list(mission.grid.refine)
    optimizer = _dump(mission.optimizer, _OPTIMIZER_KEYS)
    optimizer["options"] = dict(mission.optimizer.options)
    return {
        "mission": _dump(mission, _MISSION_KEYS),
        "planet": _dump(mission.planet, _PLANET_KEYS),
        "physics": _dump(mission.physics, _PHYSICS_KEYS),
        "atmosphere": _dump(mission.atmosphere, _ATMOSPHERE_KEYS),
        "msis": _dump(mission.msis, _MSIS_KEYS),
        "wind": _dump(mission.wind, _WIND_KEYS),
        "launch": _dump(mission.launch, _LAUNCH_KEYS),
        "target": target,
        "vehicle": vehicle,
        "phases": [_dump(p, _PHASE_KEYS) for p in mission.phases],
        "constraints": constraints,
        "grid": grid,
        "optimizer": optimizer,
        "surrogates": {"aero": _dump(mission.surrogates.aero, _AERO_SURROGATE_KEYS),
                       "wind": _dump(mission.surrogates.wind, _WIND_SURROGATE_KEYS)},
        "adaptive": _dump(mission.adaptive, _ADAPTIVE_KEYS),
        "ladder": [_dump(lv, _LEVEL_KEYS) for lv in mission.ladder],
    }


# ================================================================================================
# Reentry missions (type = "reentry"): separate dataclasses and loader, appended (docs/reentry.md)
# ================================================================================================
#
# A reentry mission shares [mission], [planet], [physics] (gravity, atmosphere), [atmosphere], [msis],
# [grid] and [optimizer] with an ascent, and has its own [entry], [terminal], [vehicle], [heating],
# [controls], [objective], [constraints], [time] and [guess] tables. `load_reentry_mission` reads it;
# `load_mission` is unchanged. Lengths, speeds, areas, masses and densities may be given in SI or in
# Betts' US units (key suffixes _ft, _ft_s, _ft2, _slug, _slug_ft3, _ft3_s2), converted with OpenMDAO's
# unit factors. ``[mission] extends = "other.toml"`` reads that file first and overrides it table by table.

from openmdao.utils.units import unit_conversion as _unit_conversion    # noqa: E402


def _uc(units):
    return _unit_conversion(units, {"ft": "m", "ft/s": "m/s", "ft**2": "m**2", "slug": "kg",
                                    "slug/ft**3": "kg/m**3", "ft**3/s**2": "m**3/s**2",
                                    "Btu/ft**2/s": "W/m**2"}[units])[0]


_FT, _FT_S, _FT2, _SLUG, _SLUG_FT3, _FT3_S2, _BTU = (
    _uc(u) for u in ("ft", "ft/s", "ft**2", "slug", "slug/ft**3", "ft**3/s**2", "Btu/ft**2/s"))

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


_RE_MISSION_KEYS = _MISSION_KEYS + (_s("extends", "extends", "a mission file this one overrides"),)
_RE_PLANET_KEYS = _PLANET_KEYS + (
    _f("mu_ft3_s2", "mu", "a gravitational parameter in ft^3/s^2", _FT3_S2, lo=0, lo_open=True),
    _f("radius_ft", "radius", "a reference radius in ft", _FT, lo=1e3, hi=1e10),
)
_RE_PHYSICS_KEYS = tuple(k for k in _PHYSICS_KEYS if k.key in ("gravity", "atmosphere"))
_RE_ATMOSPHERE_KEYS = _ATMOSPHERE_KEYS + (
    _f("rho0_slug_ft3", "rho0", "a sea-level density in slug/ft^3", _SLUG_FT3, lo=0, lo_open=True),
    _f("scale_height_ft", "scale_height", "a scale height in ft", _FT, lo=0, lo_open=True),
)
_ENTRY_KEYS = (
    _f("altitude_m", "altitude", "an entry altitude in m", 1.0, lo=0, lo_open=True),
    _f("altitude_ft", "altitude", "an entry altitude in ft", _FT, lo=0, lo_open=True),
    _f("speed_m_s", "speed", "a relative entry speed in m/s", 1.0, lo=0, lo_open=True),
    _f("speed_ft_s", "speed", "a relative entry speed in ft/s", _FT_S, lo=0, lo_open=True),
    _f("flight_path_angle_deg", "flight_path_angle", "a flight-path angle in deg", _DEG, -90, 90,
       lo_open=True, hi_open=True, required=True),
    _f("heading_deg", "heading", "a heading (azimuth from north, east positive) in deg", _DEG, -360, 360,
       required=True),
    _f("latitude_deg", "latitude", "a latitude in deg", _DEG, -90, 90, lo_open=True, hi_open=True),
    _f("longitude_deg", "longitude", "a longitude in deg (east positive)", _DEG, -360, 360),
)
_TERMINAL_KEYS = (
    _f("altitude_m", "altitude", "a terminal altitude in m", 1.0, lo=0),
    _f("altitude_ft", "altitude", "a terminal altitude in ft", _FT, lo=0),
    _f("speed_m_s", "speed", "a terminal relative speed in m/s", 1.0, lo=0, lo_open=True),
    _f("speed_ft_s", "speed", "a terminal relative speed in ft/s", _FT_S, lo=0, lo_open=True),
    _f("flight_path_angle_deg", "flight_path_angle", "a flight-path angle in deg", _DEG, -90, 90,
       lo_open=True, hi_open=True),
)
_ENTRY_VEHICLE_KEYS = (
    _f("mass_kg", "mass", "a vehicle mass in kg", 1.0, lo=0, lo_open=True),
    _f("mass_slug", "mass", "a vehicle mass in slug", _SLUG, lo=0, lo_open=True),
    _f("reference_area_m2", "reference_area", "a reference area in m^2", 1.0, lo=0, lo_open=True),
    _f("reference_area_ft2", "reference_area", "a reference area in ft^2", _FT2, lo=0, lo_open=True),
)
_HEATING_KEYS = (
    _c("model", "model", "the heating model", ("betts",)),
    _f("qr_coeff", "qr_coeff", "the q_r coefficient (BTU/ft^2/s per sqrt(slug/ft^3))", lo=0, lo_open=True),
    _f("v_exponent", "v_exponent", "the speed exponent of q_r", lo=0, lo_open=True),
    _f("v_ref_ft_s", "v_ref_ft_s", "the reference speed of q_r in ft/s", lo=0, lo_open=True),
)
_CONTROL_KEYS = (
    _f("alpha_min_deg", "alpha_min", "an angle of attack in deg", _DEG, -180, 180),
    _f("alpha_max_deg", "alpha_max", "an angle of attack in deg", _DEG, -180, 180),
    _f("bank_min_deg", "bank_min", "a bank angle in deg", _DEG, -180, 180),
    _f("bank_max_deg", "bank_max", "a bank angle in deg", _DEG, -180, 180),
)
_ENTRY_OBJECTIVE_KEYS = (_c("kind", "kind", "the objective", REENTRY_OBJECTIVES, required=True),)
_ENTRY_CONSTRAINT_KEYS = (
    _f("max_heat_flux_btu_ft2_s", "max_heat_flux", "a heat-flux limit in BTU/ft^2/s", _BTU, lo=0, lo_open=True),
    _f("max_heat_flux_kW_m2", "max_heat_flux", "a heat-flux limit in kW/m^2", 1e3, lo=0, lo_open=True),
    _f("max_q_kPa", "max_q", "a dynamic-pressure limit in kPa", _KPA, lo=0, lo_open=True),
    _f("max_load_factor_g", "max_load_factor", "an aerodynamic load-factor limit in g0", lo=0, lo_open=True),
    _f("min_altitude_m", "min_altitude", "a minimum altitude in m", lo=-1e4, hi=1e6),
)
_ENTRY_TIME_KEYS = (
    _f("duration_min_s", "duration_min", "a minimum duration in s", lo=0, lo_open=True),
    _f("duration_max_s", "duration_max", "a maximum duration in s", lo=0, lo_open=True),
    _f("duration_guess_s", "duration_guess", "a guessed duration in s", lo=0, lo_open=True),
)
_ENTRY_GUESS_KEYS = (
    _f("crossrange_deg", "crossrange", "a guessed final crossrange in deg", _DEG, -90, 90),
    _f("downrange_deg", "downrange", "a guessed final downrange in deg", _DEG, 0, 360, lo_open=True),
)
_RE_MODEL_KEYS = (_c("states", "states", "the reentry state variables", REENTRY_STATES),)
_RE_TOP_KEYS = ("mission", "planet", "physics", "atmosphere", "msis", "entry", "terminal", "vehicle",
                "heating", "controls", "objective", "constraints", "time", "guess", "grid", "optimizer",
                "model")


def _read_coeffs(ctx, path, value, required):
    if value is _MISSING:
        if required:
            ctx.missing(path, "a list of polynomial coefficients in ascending powers of alpha in deg, "
                              "e.g. [-0.20704, 0.029244]")
        return None
    if (not isinstance(value, list) or not value or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and _finite(x) for x in value)):
        ctx.fail(path, value, "a non-empty list of finite numbers (coefficients in ascending powers of "
                              "alpha in deg)")
    return [float(x) for x in value]


def _read_pair(ctx, path, value, lo, hi):
    """A number or a [start, end] list of numbers in deg within [lo, hi] -> [start, end] in rad."""
    vals = value if isinstance(value, list) else [value, value]
    if (len(vals) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                  and _finite(x) and lo <= x <= hi for x in vals)):
        ctx.fail(path, value, f"an angle in deg in [{lo}, {hi}], or a list [start, end] of two")
    return [float(x) * _DEG for x in vals]


def _re_table(ctx, d, path, keys, extra=()):
    """Like `_table`, for tables whose keys come in alternative units (one attr, several keys)."""
    out = _table(ctx, d, path, keys, extra=extra)
    seen = {}
    for k in keys:
        if k.key in d:
            if k.attr in seen:
                ctx.message(f"{path}.{k.key}", f"give {seen[k.attr]} or {k.key}, not both")
            seen[k.attr] = k.key
    return out


def _need(ctx, out, path, attr, keys):
    if attr not in out:
        ctx.missing(f"{path}.{keys[0]}", f"{keys[0]} (or {' or '.join(keys[1:])})")


def _merge(base, over):
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read_toml(path):
    """The parsed TOML of the mission file at `path`; MissionError (one line) for anything else."""
    return _parse_toml(path, read_mission_text(path))


def _resolve_extends(d, source, depth=0):
    head = d.get("mission") if isinstance(d, dict) else None
    if not isinstance(head, dict) or "extends" not in head:
        return d
    ctx = _Ctx(source)
    base_path = head["extends"]
    if not isinstance(base_path, str):
        ctx.fail("mission.extends", base_path, "the path of a mission file (text)")
    if depth > 8:
        ctx.message("mission.extends", "too many nested 'extends' (a cycle?)")
    if not os.path.isabs(base_path) and source:
        base_path = os.path.join(os.path.dirname(os.path.abspath(source)), base_path)
    base = _resolve_extends(_read_toml(base_path), base_path, depth + 1)
    merged = _merge(base, d)
    merged["mission"] = {k: v for k, v in merged["mission"].items() if k != "extends"}
    return merged


def load_reentry_mission(path) -> ReentryMission:
    """Read, validate and resolve a TOML reentry mission file (MissionError naming the key on a bad value)."""
    path = os.fspath(path)
    return reentry_mission_from_dict(_read_toml(path), source=path)


def reentry_mission_from_dict(d: dict, source: Optional[str] = None) -> ReentryMission:
    """Build a validated ReentryMission from a dict in the reentry mission-file layout (docs/reentry.md)."""
    ctx = _Ctx(source)
    if not isinstance(d, dict):
        ctx.fail("(top level)", d, "a table")
    _check_nesting(ctx, d)
    d = _resolve_extends(d, source)
    for key in d:
        if key not in _RE_TOP_KEYS:
            ctx.unknown("", key, list(_RE_TOP_KEYS))
    head = _table(ctx, _subtable(ctx, d, "mission", True, "a table [mission] with name = ..."),
                  "mission", _RE_MISSION_KEYS)
    head.pop("extends", None)
    if head.get("type") != "reentry":
        ctx.fail("mission.type", head.get("type", "(missing)"), "\"reentry\" for a reentry mission file")
    planet = Planet(**_re_table(ctx, _subtable(ctx, d, "planet"), "planet", _RE_PLANET_KEYS))
    physics = Physics(**_table(ctx, _subtable(ctx, d, "physics"), "physics", _RE_PHYSICS_KEYS))
    atmosphere = ExponentialAtmosphere(**_re_table(ctx, _subtable(ctx, d, "atmosphere"), "atmosphere",
                                                   _RE_ATMOSPHERE_KEYS))
    msis = _read_msis(ctx, _subtable(ctx, d, "msis"))

    e = _subtable(ctx, d, "entry", True, "a table [entry] with altitude, speed, flight_path_angle_deg, "
                                         "heading_deg")
    out = _re_table(ctx, e, "entry", _ENTRY_KEYS)
    _need(ctx, out, "entry", "altitude", ("altitude_m", "altitude_ft"))
    _need(ctx, out, "entry", "speed", ("speed_m_s", "speed_ft_s"))
    entry = EntryState(**out)

    terminal = TerminalState(**_re_table(ctx, _subtable(ctx, d, "terminal"), "terminal", _TERMINAL_KEYS))

    v = _subtable(ctx, d, "vehicle", True, "a table [vehicle] with mass, reference area, cl_coeffs, cd_coeffs")
    out = _re_table(ctx, v, "vehicle", _ENTRY_VEHICLE_KEYS, extra=("cl_coeffs", "cd_coeffs"))
    _need(ctx, out, "vehicle", "mass", ("mass_kg", "mass_slug"))
    _need(ctx, out, "vehicle", "reference_area", ("reference_area_m2", "reference_area_ft2"))
    for key in ("cl_coeffs", "cd_coeffs"):
        out[key] = _read_coeffs(ctx, f"vehicle.{key}", v.get(key, _MISSING), True)
    vehicle = EntryVehicle(**out)

    h = _subtable(ctx, d, "heating")
    out = _table(ctx, h, "heating", _HEATING_KEYS, extra=("qa_coeffs",))
    out["qa_coeffs"] = _read_coeffs(ctx, "heating.qa_coeffs", h.get("qa_coeffs", _MISSING), False)
    heating = EntryHeating(**out)

    controls = EntryControls(**_table(ctx, _subtable(ctx, d, "controls"), "controls", _CONTROL_KEYS))
    for lo, hi in (("alpha_min", "alpha_max"), ("bank_min", "bank_max")):
        if getattr(controls, lo) >= getattr(controls, hi):
            ctx.fail(f"controls.{lo}_deg", getattr(controls, lo) / _DEG, f"a value < controls.{hi}_deg")

    objective = EntryObjective(**_table(ctx, _subtable(ctx, d, "objective", True,
                                                       "a table [objective] with kind = ..."),
                                        "objective", _ENTRY_OBJECTIVE_KEYS))
    constraints = EntryConstraints(**_re_table(ctx, _subtable(ctx, d, "constraints"), "constraints",
                                               _ENTRY_CONSTRAINT_KEYS))
    heat_needed = constraints.max_heat_flux is not None or objective.kind == "heat_load"
    if heat_needed:
        for key in ("qa_coeffs", "qr_coeff", "v_exponent", "v_ref_ft_s"):
            if getattr(heating, key) is None:
                ctx.missing(f"heating.{key}", f"the {heating.model!r} heating-model coefficient {key} "
                                              "(a heat-flux constraint or heat-load objective needs it)")
    time = EntryTime(**_table(ctx, _subtable(ctx, d, "time"), "time", _ENTRY_TIME_KEYS))
    if time.duration_min >= time.duration_max:
        ctx.fail("time.duration_min_s", time.duration_min, "a value < time.duration_max_s")
    if not time.duration_min <= time.duration_guess <= time.duration_max:
        ctx.fail("time.duration_guess_s", time.duration_guess, "a value within [duration_min_s, duration_max_s]")
    g = _subtable(ctx, d, "guess")
    out = _table(ctx, g, "guess", _ENTRY_GUESS_KEYS, extra=("alpha_deg", "bank_deg"))
    if "alpha_deg" in g:
        out["alpha"] = _read_pair(ctx, "guess.alpha_deg", g["alpha_deg"], -180, 180)
    if "bank_deg" in g:
        out["bank"] = _read_pair(ctx, "guess.bank_deg", g["bank_deg"], -180, 180)
    guess = EntryGuess(**out)
    grid = _read_grid(ctx, _subtable(ctx, d, "grid"), [REENTRY_PHASE])
    optimizer = _read_optimizer(ctx, _subtable(ctx, d, "optimizer"))
    model = _table(ctx, _subtable(ctx, d, "model"), "model", _RE_MODEL_KEYS)
    return ReentryMission(entry=entry, terminal=terminal, vehicle=vehicle, heating=heating, planet=planet,
                          physics=physics, atmosphere=atmosphere, msis=msis, controls=controls,
                          objective=objective, constraints=constraints, time=time, guess=guess, grid=grid,
                          optimizer=optimizer, source=source, **model, **head)


def is_reentry_file(path) -> bool:
    """True when the TOML file at `path` declares ``[mission] type = "reentry"`` (for dispatching)."""
    d = _read_toml(os.fspath(path))
    head = d.get("mission") if isinstance(d, dict) else None
    return isinstance(head, dict) and head.get("type") == "reentry"
