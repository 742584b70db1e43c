"""ECI velocity of the air: planet rotation plus a horizontal wind that depends on altitude only.

Seed eq. (5): V_tot = [T]_{E->ECI} V_w - V_ECI. This module supplies the air velocity in ECI,

    v_air = omega z_hat x r + W(r, h),     W = s(h) (sin psi_to E + cos psi_to N),

where E, N are the local east and north unit vectors at r (``geometry.local_frame``), s the wind speed and
psi_to the azimuth (clockwise from north) the wind blows TOWARDS. The airflow component forms
V_tot = v_air - v. Wind is horizontal and a function of altitude only, as in the seed paper (Sec. III.B).

Wind profiles implement the small ``WindProfile`` interface below (the tabulated balloon profile here, the
Kriging wind surfaces in ``mdo_ascent.surrogates`` later).
"""
from __future__ import annotations

import csv
import math
from importlib import resources
from pathlib import Path

import numpy as np
import openmdao.api as om

from mdo_ascent import constants as C
from mdo_ascent.components.geometry import block_diag_pattern, local_frame, local_frame_jacobian
from mdo_ascent.cs_math import Spline1D

WIND_CONVENTIONS = ("from", "towards")
WIND_CSV_COLUMNS = ("altitude_km", "speed_m_s", "direction_deg")
REPRESENTATIVE_PROFILE_FILE = "wind_profile_representative.csv"


def check_convention(convention, name="convention"):
    """Raise ValueError naming the option unless ``convention`` is 'from' or 'towards'."""
    if convention not in WIND_CONVENTIONS:
        raise ValueError(f"option '{name}' must be one of {WIND_CONVENTIONS}, got {convention!r}")


class WindProfile:
    """Interface of a horizontal wind profile, a function of altitude only.

    Subclasses set the attribute ``convention`` and implement the four methods below. All take the altitude
    h in m as an array (any shape), return arrays of the same shape and must be complex-step safe
    (h + i*eps -> value + i*eps*derivative), since components are checked and may be differentiated by
    complex step.

    convention
        'from' (meteorological, the default of balloon soundings): ``direction`` is the azimuth the wind
        blows FROM, so a westerly wind has direction 270 deg and moves air eastwards.
        'towards': ``direction`` is the azimuth the air moves TOWARDS.
    speed(h)
        wind speed, m/s (>= 0 over the data).
    direction(h)
        wind azimuth, rad, clockwise from north, in the profile's ``convention``. It need not be reduced to
        [0, 2 pi): it should be continuous in h (unwrapped).
    dspeed_dh(h), ddirection_dh(h)
        derivatives of the two, 1/s and rad/m.
    """

    convention = "from"

    def speed(self, h):
        raise NotImplementedError

    def direction(self, h):
        raise NotImplementedError

    def dspeed_dh(self, h):
        raise NotImplementedError

    def ddirection_dh(self, h):
        raise NotImplementedError


def _hermite_to_constant(t, v0, m0, c):
    """C1 cubic Hermite blend on t in [0, 1] from value v0 with slope m0 (per unit t) at t = 0 to the constant
    c with zero slope at t = 1; equal to c for t >= 1. Returns (value, d value / dt); complex-step safe."""
    beyond = np.real(t) >= 1.0
    h00, h10, h01 = 2.0 * t**3 - 3.0 * t**2 + 1.0, t**3 - 2.0 * t**2 + t, 3.0 * t**2 - 2.0 * t**3
    d00, d10, d01 = 6.0 * t**2 - 6.0 * t, 3.0 * t**2 - 4.0 * t + 1.0, 6.0 * t - 6.0 * t**2
    val = np.where(beyond, c, v0 * h00 + m0 * h10 + c * h01)
    dval = np.where(beyond, 0.0, v0 * d00 + m0 * d10 + c * d01)
    return val, dval


def circular_mean(angles):
    """Circular mean (rad, in (-pi, pi]) of angles in rad."""
    angles = np.asarray(angles, dtype=float)
    return math.atan2(np.mean(np.sin(angles)), np.mean(np.cos(angles)))


class TableWindProfile(WindProfile):
    """Wind profile interpolated from balloon samples (seed Sec. III.B), with cubic splines
    (``cs_math.Spline1D``) of the speed and of the unwrapped direction.

    Parameters
    ----------
    alt_m : altitudes of the samples, m, strictly increasing (at least 4 samples).
    speed_m_s : wind speed, m/s, >= 0.
    direction_deg : wind azimuth, deg clockwise from north, in ``convention``.
    convention : 'from' (meteorological, default: the direction the wind blows FROM, as balloon soundings
        report it) or 'towards' (the direction the air moves to).
    blend_m : width of the transition bands at the table ends, m (default 1 km).

    Inside the table: natural cubic splines (``cs_math.Spline1D``) through the samples (the direction is
    unwrapped first, so it is continuous). Outside the table (seed Sec. III.B): above the highest sample
    the speed is held at the top sample value and the direction at the circular mean of all samples (on
    the branch nearest the top sample, so the wind does not spin a full turn); below the lowest sample
    speed and direction are held at the bottom sample values. So that the optimizer sees no kink, the
    profile goes from the spline end (value and slope) to each constant (zero slope) along a C1 cubic
    Hermite over a band of width ``blend_m`` beyond the end sample: the constants are exact from
    ``blend_m`` past the end samples onwards, the splines exact within the table. (Within a band the
    Hermite may overshoot the two end values by up to 4/27 * blend_m * |end slope|.)
    """

    def __init__(self, alt_m, speed_m_s, direction_deg, convention="from", blend_m=1000.0):
        check_convention(convention)
        alt = np.asarray(alt_m, dtype=float)
        spd = np.asarray(speed_m_s, dtype=float)
        dirn = np.asarray(direction_deg, dtype=float)
        if not (alt.ndim == spd.ndim == dirn.ndim == 1 and alt.size == spd.size == dirn.size):
            raise ValueError("TableWindProfile: alt_m, speed_m_s and direction_deg must be 1-D, of equal "
                             "length")
        if alt.size < 4:
            raise ValueError("TableWindProfile: at least 4 samples are needed")
        if not (np.all(np.isfinite(alt)) and np.all(np.isfinite(spd)) and np.all(np.isfinite(dirn))):
            raise ValueError("TableWindProfile: samples must be finite")
        if np.any(np.diff(alt) <= 0.0):
            raise ValueError("TableWindProfile: alt_m must be strictly increasing")
        if np.any(spd < 0.0):
            raise ValueError("TableWindProfile: speed_m_s must be >= 0")
        if not blend_m > 0.0:
            raise ValueError(f"option 'blend_m' must be positive, got {blend_m!r}")
        self.convention = convention
        self.blend_m = float(blend_m)
        self.alt_m, self.speed_m_s, self.direction_deg = alt, spd, dirn
        psi = np.unwrap(np.radians(dirn))
        self._speed = Spline1D(alt, spd, bc_type="natural")
        self._dir = Spline1D(alt, psi, bc_type="natural")
        self.h_bottom, self.h_top = alt[0], alt[-1]
        self.speed_top = spd[-1]
        mean = circular_mean(psi)
        self.direction_mean = mean                                    # rad, in (-pi, pi]
        self._dir_top = mean + 2.0 * math.pi * round((psi[-1] - mean) / (2.0 * math.pi))
        self._spd_ends = (spd[0], spd[-1])
        self._dir_ends = (psi[0], self._dir_top)

    @classmethod
    def from_csv(cls, path, convention="from", blend_m=1000.0):
        """Load a profile from a CSV file with the header ``altitude_km,speed_m_s,direction_deg``.

        Blank lines and lines starting with '#' are skipped. A malformed row raises ValueError naming the
        file and line number.
        """
        path = Path(path)
        alt, spd, dirn = [], [], []
        header_seen = False
        with open(path, newline="") as f:
            for lineno, row in enumerate(csv.reader(f), start=1):
                if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                    continue
                cells = [c.strip() for c in row]
                if not header_seen:
                    if tuple(cells) != WIND_CSV_COLUMNS:
                        raise ValueError(f"{path}:{lineno}: header must be {','.join(WIND_CSV_COLUMNS)}, "
                                         f"got {','.join(cells)}")
                    header_seen = True
                    continue
                if len(cells) != 3:
                    raise ValueError(f"{path}:{lineno}: expected 3 columns, got {len(cells)}")
                try:
                    a, s, d = (float(c) for c in cells)
                except ValueError:
                    raise ValueError(f"{path}:{lineno}: non-numeric value in {','.join(cells)}") from None
                if not (math.isfinite(a) and math.isfinite(s) and math.isfinite(d)):
                    raise ValueError(f"{path}:{lineno}: non-finite value in {','.join(cells)}")
                if s < 0.0:
                    raise ValueError(f"{path}:{lineno}: negative wind speed {s}")
                if alt and a * 1000.0 <= alt[-1]:
                    raise ValueError(f"{path}:{lineno}: altitude {a} km does not increase")
                alt.append(a * 1000.0)
                spd.append(s)
                dirn.append(d)
        if not header_seen:
            raise ValueError(f"{path}: empty file, expected header {','.join(WIND_CSV_COLUMNS)}")
        if len(alt) < 4:
            raise ValueError(f"{path}: at least 4 samples are needed, got {len(alt)}")
        return cls(alt, spd, dirn, convention=convention, blend_m=blend_m)

    def _eval(self, spline, ends, h):
        """Value and derivative of one spline with the end bands (see the class docstring)."""
        b, lo, hi = self.blend_m, self.h_bottom, self.h_top
        hr = np.real(h)
        v, dv = spline.value(h), spline.deriv(h)
        v_lo, v_hi = spline.value(np.array([lo, hi]))
        m_lo, m_hi = spline.deriv(np.array([lo, hi]))
        val_hi, dval_hi = _hermite_to_constant((h - hi) / b, v_hi, m_hi * b, ends[1])
        val_lo, dval_lo = _hermite_to_constant((lo - h) / b, v_lo, -m_lo * b, ends[0])
        above, below = hr > hi, hr < lo
        val = np.where(above, val_hi, np.where(below, val_lo, v))
        dval = np.where(above, dval_hi / b, np.where(below, -dval_lo / b, dv))
        return val, dval

    @staticmethod
    def _as_array(h):
        return h if np.iscomplexobj(h) else np.asarray(h, dtype=float)

    def speed(self, h):
        return self._eval(self._speed, self._spd_ends, self._as_array(h))[0]

    def dspeed_dh(self, h):
        return self._eval(self._speed, self._spd_ends, self._as_array(h))[1]

    def direction(self, h):
        return self._eval(self._dir, self._dir_ends, self._as_array(h))[0]

    def ddirection_dh(self, h):
        return self._eval(self._dir, self._dir_ends, self._as_array(h))[1]


def representative_profile(convention="from"):
    """The shipped fictional balloon profile (0-22 km every 0.25 km, jet maximum near 11.5 km),
    ``mdo_ascent/data/wind_profile_representative.csv``, generated by ``problems/data/make_wind_profile.py``.
    Its directions are meteorological ('from'); pass convention='towards' only to reinterpret them."""
    ref = resources.files("mdo_ascent").joinpath("data", REPRESENTATIVE_PROFILE_FILE)
    with resources.as_file(ref) as path:
        return TableWindProfile.from_csv(path, convention=convention)


def _towards_sign(profile):
    """+1 if the profile's direction is where the air goes, -1 if where it comes from."""
    check_convention(profile.convention, "profile.convention")
    return -1.0 if profile.convention == "from" else 1.0


def wind_eci(r, h, profile, pole_eps=1.0):
    """Wind vector in ECI (..., 3), m/s, relative to the rotating planet, at positions r (..., 3) m with
    altitudes h (...) m: W = sign * s(h) (sin psi E + cos psi N), sign = -1 for 'from' profiles."""
    east, north, _ = local_frame(r, pole_eps)
    s, psi = profile.speed(h), profile.direction(h)
    amp = _towards_sign(profile) * s
    return amp[..., None] * (np.sin(psi)[..., None] * east + np.cos(psi)[..., None] * north)


def air_velocity(r, h, profile=None, omega=C.WGS84_OMEGA, pole_eps=1.0):
    """ECI velocity of the air, omega z_hat x r + wind (no wind if profile is None). Complex-step safe."""
    r = np.asarray(r)
    zero = np.zeros_like(r[..., 0])
    v = omega * np.stack([-r[..., 1], r[..., 0], zero], axis=-1)
    if profile is not None:
        v = v + wind_eci(r, h, profile, pole_eps)
    return v


def _check_profile(name, value):
    if value is None:
        return
    methods = ("speed", "direction", "dspeed_dh", "ddirection_dh")
    missing = [m for m in methods if not callable(getattr(value, m, None))]
    if missing:
        raise ValueError(f"option '{name}' must implement the WindProfile interface; missing {missing}")
    check_convention(getattr(value, "convention", None), f"{name}.convention")


class WindComp(om.ExplicitComponent):
    """ECI velocity of the air, v_air = omega x r + [T]_{E->ECI} V_w (the air-velocity part of seed eq. 5).

    The wind is horizontal, a function of altitude only (seed Sec. III.B), given by ``profile``
    (a ``WindProfile``; its ``convention`` says whether directions are 'from' or 'towards'). With
    profile=None the air co-rotates with the planet. The local east/north frame is regularised on the
    polar axis (option ``pole_eps``, see ``geometry.local_frame``).
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("profile", default=None, allow_none=True, check_valid=_check_profile,
                             desc="WindProfile (speed, direction vs altitude), or None for no wind")
        self.options.declare("omega", types=(int, float), default=C.WGS84_OMEGA,
                             desc="planet rotation rate about the ECI z axis, rad/s")
        self.options.declare("pole_eps", types=(int, float), default=1.0,
                             desc="regularisation length of the east/north frame on the polar axis, m")

    def setup(self):
        if not self.options["pole_eps"] > 0.0:
            raise ValueError(f"option 'pole_eps' must be positive, got {self.options['pole_eps']!r}")
        nn = self.options["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_input("h", shape=(nn,), units="m", desc="altitude above the reference sphere")
        self.add_output("v_air", shape=(nn, 3), units="m/s",
                        desc="ECI velocity of the air: planet rotation plus wind")
        rows, cols = block_diag_pattern(nn, 3, 3)
        if self.options["profile"] is None:
            # d(omega z x r)/dr is constant: only the entries dv_x/dy = -omega, dv_y/dx = omega
            ar3 = 3 * np.arange(nn)
            omega = self.options["omega"]
            self.declare_partials("v_air", "r", rows=np.concatenate([ar3, ar3 + 1]),
                                  cols=np.concatenate([ar3 + 1, ar3]),
                                  val=np.concatenate([np.full(nn, -omega), np.full(nn, omega)]))
        else:
            self.declare_partials("v_air", "r", rows=rows, cols=cols)
            rows_h, cols_h = block_diag_pattern(nn, 3, 1)
            self.declare_partials("v_air", "h", rows=rows_h, cols=cols_h)

    def compute(self, inputs, outputs):
        o = self.options
        outputs["v_air"] = air_velocity(inputs["r"], inputs["h"], o["profile"], o["omega"], o["pole_eps"])

    def compute_partials(self, inputs, partials):
        o = self.options
        profile = o["profile"]
        if profile is None:
            return
        r, h = inputs["r"], inputs["h"]
        east, north, _ = local_frame(r, o["pole_eps"])
        d_east, d_north = local_frame_jacobian(r, o["pole_eps"])
        sign = _towards_sign(profile)
        s, psi = profile.speed(h), profile.direction(h)
        ds, dpsi = profile.dspeed_dh(h), profile.ddirection_dh(h)
        sp, cp = np.sin(psi)[:, None], np.cos(psi)[:, None]
        horiz = sp * east + cp * north                   # unit vector the wind blows towards (times sign)
        d_horiz = cp * east - sp * north                 # d horiz / d psi
        partials["v_air", "h"] = (sign * (ds[:, None] * horiz + (s * dpsi)[:, None] * d_horiz)).ravel()
        jac = (sign * s)[:, None, None] * (sp[..., None] * d_east + cp[..., None] * d_north)
        jac[:, 0, 1] -= o["omega"]
        jac[:, 1, 0] += o["omega"]
        partials["v_air", "r"] = jac.ravel()
