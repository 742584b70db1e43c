"""The mission-file tables an ascent and a reentry share: [mission], [planet], [physics], [atmosphere],
[msis], [grid] and [optimizer] (file layout: unit-suffixed keys; defaults in file units)."""

from datetime import date as _date, datetime as _datetime
from typing import Annotated, ClassVar, Literal, Optional, Union

from pydantic import Field, StrictBool, StrictFloat, StrictInt, StrictStr, field_validator, model_validator

from .. import constants as C
from ._types import Finite, Flag, Int, MissionModel, Text, choice, flag, integer, number, text
from .errors import rule

#: Grids of a mesh sequence (grid.refine).
MAX_REFINE = 10
#: Most settings an [optimizer] options table may hold.
MAX_OPTIMIZER_OPTIONS = 1000
#: Largest number of segments per phase (grid.num_segments, grid.segments, grid.refine, --segments).
MAX_SEGMENTS = 1000

GRAVITY = ("spherical", "j2")
ATMOSPHERES = ("exponential", "msis")
SEGMENTS = Annotated[Int, integer("a number of segments", ge=1, le=MAX_SEGMENTS)]


class MissionHead(MissionModel):
    """[mission]: what the mission is called and what kind it is."""
    name: Text = text("a mission name (text)")
    """Mission name (results, plots)."""
    type: Literal["ascent", "reentry"] = choice("the mission type", default="ascent")
    """An ascent (this file layout) or a reentry (docs/reentry.md)."""
    description: Text = text("a description (text)", default="")
    """Free text."""


class AlternativeUnits(MissionModel):
    """A table whose quantities may be given in one of several units (`altitude_m` or `altitude_ft`):
    `alternatives` lists the groups of keys for one quantity, `required` those of which one must be given."""
    alternatives: ClassVar[tuple] = ()
    required: ClassVar[tuple] = ()

    @model_validator(mode="after")
    def _one_unit(self):
        given = self.model_fields_set
        for group in self.alternatives:
            named = [k for k in group if k in given]
            if len(named) > 1:
                raise rule(named[1], None, f"give {named[0]} or {named[1]}, not both", kind="message")
            if not named and group in self.required:
                raise rule(group[0], None, f"{group[0]} (or {' or '.join(group[1:])})", kind="missing")
        return self


class PlanetTable(MissionModel):
    """[planet]: the central body (defaults: WGS 84, `mdo_ascent.constants`)."""
    mu_m3_s2: Finite = number("a gravitational parameter in m^3/s^2", "m^3/s^2", gt=0, attr="mu", default=C.WGS84_MU)
    """Gravitational parameter."""
    radius_m: Finite = number("a reference radius in m", "m", ge=1e3, le=1e9, attr="radius", default=C.WGS84_A)
    """Radius of the reference sphere (altitudes are above it)."""
    omega_rad_s: Finite = number("a rotation rate in rad/s", "rad/s", ge=-1e-2, le=1e-2, attr="omega",
                                 default=C.WGS84_OMEGA)
    """Rotation rate (0: a non-rotating planet)."""
    j2: Finite = number("a dimensionless J2", "-", ge=-1.0, le=1.0, default=C.WGS84_J2)
    """Second zonal harmonic, used when `physics.gravity = "j2"`."""


class PhysicsTable(MissionModel):
    """[physics]: the fidelity choices of a single solve (a [[ladder]] level sets its own)."""
    gravity: Literal[GRAVITY] = choice("the gravity model", default="spherical")
    """Point-mass gravity, or with the J2 term."""
    atmosphere: Literal[ATMOSPHERES] = choice("the atmosphere model", default="exponential")
    """Isothermal exponential ([atmosphere]) or NRLMSIS 2.1 ([msis])."""
    wind: Flag = flag("true or false (wind profile on/off)", default=False)
    """Wind profile on (the air co-rotates with the planet either way)."""
    thrust_at_altitude: Flag = flag("true or false (seed eq. 10 on/off)", default=True)
    """Seed eq. 10, F = F_d + A_e (p_d - p); false: F = F_d."""
    aero: Literal["constant", "analytic", "kriging"] = choice("the aerodynamics model", default="analytic")
    """`"constant"` (C_D = vehicle.cd, no lift), `"analytic"` (seed eqs. 13-14) or `"kriging"` (the
    response surfaces of [surrogates.aero])."""


class AtmosphereTable(MissionModel):
    """[atmosphere]: exponential and isothermal, rho = rho0 exp(-h/H), p = p0 exp(-h/H)."""
    rho0_kg_m3: Finite = number("a sea-level density in kg/m^3", "kg/m^3", gt=0, attr="rho0", default=C.RHO_SL)
    """Sea-level density."""
    p0_Pa: Finite = number("a sea-level pressure in Pa", "Pa", gt=0, attr="p0", default=C.P_SL)
    """Sea-level pressure."""
    scale_height_m: Finite = number("a scale height in m", "m", gt=0, attr="scale_height", default=7300.0)
    """Scale height H (seed: 7.3 km; Delta III: 7.2 km)."""
    temperature_K: Finite = number("an isothermal temperature in K", "K", gt=0, attr="temperature", default=C.T_SL)
    """Temperature of the isothermal air (speed of sound)."""


def _iso_date(value):
    """A TOML date-time literal becomes its ISO text; a string must parse as one."""
    if isinstance(value, (_datetime, _date)):
        return value.isoformat()
    if isinstance(value, str):
        _datetime.fromisoformat(value.replace("Z", "+00:00"))     # ValueError: reported with the key's text
    return value


class MsisTable(MissionModel):
    """[msis]: NRLMSIS 2.1 through pymsis, when `physics.atmosphere = "msis"`."""
    date: Text = text("an ISO 8601 UTC date-time such as \"2007-04-23T12:00:00\"", default="2007-04-23T12:00:00")
    """Launch date and time (UTC), an ISO 8601 string or a TOML date-time."""
    f107_sfu: Finite = number("the previous day's F10.7 in sfu", "sfu", gt=0, le=1000, attr="f107", default=150.0)
    """Previous day's F10.7 solar flux."""
    f107a_sfu: Finite = number("the 81-day mean F10.7 in sfu", "sfu", gt=0, le=1000, attr="f107a", default=150.0)
    """81-day mean F10.7 solar flux."""
    ap: Finite = number("the daily Ap index", "-", ge=0, le=400, default=4.0)
    """Daily Ap geomagnetic index."""

    _date = field_validator("date", mode="before")(_iso_date)


def _refine(value):
    """grid.refine as a whole: a list of at most MAX_REFINE integers >= 1 (each is then checked as a count)."""
    if not isinstance(value, list) or len(value) > MAX_REFINE:
        raise rule("", value, f"a list of at most {MAX_REFINE} segment counts, e.g. [20, 40]")
    if any(isinstance(x, bool) or not isinstance(x, int) or x < 1 for x in value):
        raise rule("", value, "a list of segment counts >= 1, e.g. [20, 40]")
    return value


class GridTable(MissionModel):
    """[grid]: the transcription of every phase."""
    transcription: Literal["radau", "gauss-lobatto", "birkhoff"] = choice("the transcription", default="radau")
    """Dymos transcription (`"gauss-lobatto"` needs an odd `order` >= 3)."""
    num_segments: Int = integer("a number of segments per phase", ge=1, le=MAX_SEGMENTS, default=10)
    """Segments per phase."""
    order: Int = integer("a transcription order", ge=1, le=50, default=3)
    """Transcription order."""
    segments: dict[str, SEGMENTS] = {}
    """Per-phase override of `num_segments`, a table `{ phase = num_segments }`."""
    refine: Annotated[list[SEGMENTS], Field(max_length=MAX_REFINE)] = []
    """Mesh sequence: at most 10 further segment counts, each solved warm started from the previous."""

    _refine = field_validator("refine", mode="before")(_refine)

    @field_validator("segments", mode="before")
    @classmethod
    def _segments(cls, value):
        if not isinstance(value, dict):
            raise rule("", value, "a table of phase name = number of segments, e.g. { coast = 3 }")
        return value

    @model_validator(mode="after")
    def _order(self):
        if self.transcription == "gauss-lobatto" and (self.order < 3 or self.order % 2 == 0):
            raise rule("order", self.order, "an odd order >= 3 for transcription = \"gauss-lobatto\"")
        return self


OptionValue = Union[StrictBool, StrictInt, StrictFloat, StrictStr]


def _options(value):
    """optimizer.options: a table of at most MAX_OPTIMIZER_OPTIONS strings, numbers or booleans."""
    if not isinstance(value, dict):
        raise rule("", value, "a table of optimizer settings")
    if len(value) > MAX_OPTIMIZER_OPTIONS:
        raise rule("", None, f"{len(value)} settings; at most {MAX_OPTIMIZER_OPTIONS} (IPOPT has about 270 options)",
                   kind="message")
    for key, v in value.items():
        if not isinstance(v, (str, int, float, bool)):
            raise rule(str(key), v, "a string, number or boolean")
    return value


class OptimizerTable(MissionModel):
    """[optimizer]: the driver and its settings."""
    name: Literal["ipopt", "slsqp", "pyoptsparse:SNOPT", "pyoptsparse:IPOPT"] = choice("the optimizer", default="ipopt")
    """The optimizer (IpoptDriver, or OpenMDAO's ScipyOptimizeDriver / pyOptSparseDriver)."""
    max_iter: Int = integer("a maximum number of iterations", ge=1, le=10 ** 7, default=500)
    """Iteration limit."""
    tol: Finite = number("a convergence tolerance", "-", gt=0, le=1, default=1e-6)
    """Convergence tolerance."""
    print_level: Int = integer("a print level", ge=0, le=12, default=0)
    """Optimizer output level."""
    hessian: Optional[Literal["limited-memory", "collocation", "auto", "fd-colored"]] = choice(
        "the Hessian of the Lagrangian", default=None)
    """IpoptDriver's Hessian (docs/drivers.md): IPOPT's L-BFGS ("limited-memory"), the exact Hessian of a Radau
    NLP from its ODEs' per-node second derivatives ("collocation"; "auto": where it applies, else L-BFGS), or
    colored finite differences of the whole model ("fd-colored"). Unset: ascent "limited-memory"; reentry
    "auto" in spherical states, "fd-colored" in ECI states."""
    options: dict[str, OptionValue] = {}
    """Settings passed to the driver (`opt_settings`); for IPOPT checked at load against IPOPT's own option
    list (name, type, range, valid strings) and, besides IPOPT's options, ``hessian`` (as the key above)."""

    _options = field_validator("options", mode="before")(_options)

