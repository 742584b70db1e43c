"""ECI velocity of the air: planet rotation plus a horizontal wind that depends on altitude only.

Seed eq. (5): V_tot = [T]_{E->ECI} V_w - V_ECI. This module supplies the air velocity in ECI,

    v_air = omega z_hat x r + W(r, h),     W = s(h) (sin psi_to E + cos psi_to N),

where E, N are the local east and north unit vectors at r (``geometry.local_frame``), s the wind speed and
psi_to the azimuth (clockwise from north) the wind blows TOWARDS. The airflow component forms
V_tot = v_air - v. Wind is horizontal and a function of altitude only, as in the seed paper (Sec. III.B).

Wind profiles implement the small ``WindProfile`` interface below (the tabulated balloon profile here, the
Kriging wind surfaces in ``mdo_ascent.surrogates`` later).

With option ``output_rate`` `WindComp` also gives the total time derivative of v_air along the trajectory,

    v_air_dot = d(v_air)/dr . v + d(v_air)/dh * h_dot
              = omega z_hat x v + (local-frame rotation: dE/dr.v, dN/dr.v) + (wind shear: s', psi' times h_dot),

for dC_L/dt in the stability criterion (seed eq. 4); its partials need the profiles' second derivatives
(``d2speed_dh2``, ``d2direction_dh2``) and ``geometry.local_frame_hessian``.
"""
from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np
import openmdao.api as om

from mdo_ascent import constants as C
from mdo_ascent.components.geometry import (block_diag_pattern, local_frame, local_frame_hessian,
                                            local_frame_jacobian)
from mdo_ascent.cs_math import Spline1D
from mdo_ascent.tables import read_numeric_rows

WIND_CONVENTIONS = ("from", "towards")
WIND_CSV_COLUMNS = ("altitude_km", "speed_m_s", "direction_deg")

#: physically meaningful ranges of a sounding's samples (`TableWindProfile.from_csv` rejects the rest with the
#: file and line): altitude from below the lowest land (-0.5 km) to above any balloon's burst height (60 km);
#: speed 0 to 200 m/s (the strongest jet streams measured are ~110 m/s); direction an azimuth in [0, 360] deg.
SOUNDING_ALTITUDE_KM = (-0.5, 60.0)
SOUNDING_MAX_SPEED_M_S = 200.0
SOUNDING_DIRECTION_DEG = (0.0, 360.0)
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
    d2speed_dh2(h), d2direction_dh2(h)
        second derivatives of the two, 1/(m*s) and rad/m**2. Needed only by ``WindComp(output_rate=True)``
        (the partials of v_air_dot, for dC_L/dt of seed eq. 4); a profile without them still works for
        v_air. Complex-step safe like the others (h + i*eps -> value + i*eps*third derivative; a profile
        that is only C1 or C2 may return the one-sided third derivative, or 0, in the imaginary part, since
        complex step only checks the partials of v_air_dot where the second derivative is smooth).
        Where the profile is only C1 (e.g. the ends of a spline's blend band) the second derivative jumps;
        return either one-sided value.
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

    def d2speed_dh2(self, h):
        raise NotImplementedError

    def d2direction_dh2(self, h):
        raise NotImplementedError


def _hermite_to_constant(t, v0, m0, c, second=False):
    """C1 cubic Hermite blend on t in [0, 1] from value v0 with slope m0 (per unit t) at t = 0 to the constant
    c with zero slope at t = 1; equal to c for t >= 1. Returns (value, d value / dt), and with `second` also
    d2 value / dt2; complex-step safe."""
    beyond = np.real(t) >= 1.0
    h00, h10, h01 = 2.0 * t**3 - 3.0 * t**2 + 1.0, t**3 - 2.0 * t**2 + t, 3.0 * t**2 - 2.0 * t**3
    d00, d10, d01 = 6.0 * t**2 - 6.0 * t, 3.0 * t**2 - 4.0 * t + 1.0, 6.0 * t - 6.0 * t**2
    val = np.where(beyond, c, v0 * h00 + m0 * h10 + c * h01)
    dval = np.where(beyond, 0.0, v0 * d00 + m0 * d10 + c * d01)
    if not second:
        return val, dval
    dd00, dd10, dd01 = 12.0 * t - 6.0, 6.0 * t - 4.0, 6.0 - 12.0 * t
    return val, dval, np.where(beyond, 0.0, v0 * dd00 + m0 * dd10 + c * dd01)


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

    Second derivatives (``d2speed_dh2``, ``d2direction_dh2``) are those of the splines and of the Hermite
    bands; being C1 only, they jump at the band edges (the natural splines have zero curvature at the end
    samples, the Hermite bands do not).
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
        file and line number, as does a value outside its physical range (``SOUNDING_ALTITUDE_KM``,
        ``SOUNDING_MAX_SPEED_M_S``, ``SOUNDING_DIRECTION_DEG``).
        """
        path = Path(path)
        alt, spd, dirn = [], [], []
        for lineno, (a, s, d) in read_numeric_rows(path, WIND_CSV_COLUMNS):
            if s < 0.0:
                raise ValueError(f"{path}:{lineno}: negative wind speed {s}")
            if s > SOUNDING_MAX_SPEED_M_S:
                raise ValueError(f"{path}:{lineno}: wind speed {s} m/s is not physical (at most "
                                 f"{SOUNDING_MAX_SPEED_M_S:g} m/s)")
            lo, hi = SOUNDING_DIRECTION_DEG
            if not lo <= d <= hi:
                raise ValueError(f"{path}:{lineno}: wind direction {d} deg outside [{lo:g}, {hi:g}] deg")
            lo, hi = SOUNDING_ALTITUDE_KM
            if not lo <= a <= hi:
                raise ValueError(f"{path}:{lineno}: altitude {a} km outside [{lo:g}, {hi:g}] km")
            if alt and a * 1000.0 <= alt[-1]:
                raise ValueError(f"{path}:{lineno}: altitude {a} km does not increase")
            alt.append(a * 1000.0)
            spd.append(s)
            dirn.append(d)
        if len(alt) < 4:
            raise ValueError(f"{path}: at least 4 samples are needed, got {len(alt)}")
        return cls(alt, spd, dirn, convention=convention, blend_m=blend_m)

    def _eval(self, spline, ends, h):
        """Value, first and second derivative of one spline with the end bands (see the class docstring)."""
        b, lo, hi = self.blend_m, self.h_bottom, self.h_top
        hr = np.real(h)
        v, dv, d2v = spline.value(h), spline.deriv(h), spline.deriv2(h)
        v_lo, v_hi = spline.value(np.array([lo, hi]))
        m_lo, m_hi = spline.deriv(np.array([lo, hi]))
        val_hi, dval_hi, d2val_hi = _hermite_to_constant((h - hi) / b, v_hi, m_hi * b, ends[1], second=True)
        val_lo, dval_lo, d2val_lo = _hermite_to_constant((lo - h) / b, v_lo, -m_lo * b, ends[0], second=True)
        above, below = hr > hi, hr < lo
        val = np.where(above, val_hi, np.where(below, val_lo, v))
        dval = np.where(above, dval_hi / b, np.where(below, -dval_lo / b, dv))
        d2val = np.where(above, d2val_hi, np.where(below, d2val_lo, d2v * b * b)) / (b * b)
        return val, dval, d2val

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

    def d2speed_dh2(self, h):
        return self._eval(self._speed, self._spd_ends, self._as_array(h))[2]

    def d2direction_dh2(self, h):
        return self._eval(self._dir, self._dir_ends, self._as_array(h))[2]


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


def _wind_terms(r, h, profile, pole_eps, second=False):
    """Local frame, its Jacobians and the profile terms at (r, h) shared by the wind functions.

    amp = sign * s and its h-derivatives, psi and its h-derivatives, horiz = sin psi E + cos psi N and
    d horiz / d psi = cos psi E - sin psi N; with `second` also the second h-derivatives.
    """
    east, north, _ = local_frame(r, pole_eps)
    d_east, d_north = local_frame_jacobian(r, pole_eps)
    sign = _towards_sign(profile)
    psi = profile.direction(h)
    sp, cp = np.sin(psi)[..., None], np.cos(psi)[..., None]
    t = {"east": east, "north": north, "d_east": d_east, "d_north": d_north, "sp": sp, "cp": cp,
         "amp": sign * profile.speed(h), "amp1": sign * profile.dspeed_dh(h), "psi1": profile.ddirection_dh(h),
         "horiz": sp * east + cp * north, "dhoriz": cp * east - sp * north}
    if second:
        t["amp2"] = sign * profile.d2speed_dh2(h)
        t["psi2"] = profile.d2direction_dh2(h)
    return t


def _dr_matvec(jac, v):
    """(..., 3, 3) Jacobians times (..., 3) vectors."""
    return np.einsum("...ij,...j->...i", jac, v)


def air_velocity_rate(r, h, v, h_dot, profile=None, omega=C.WGS84_OMEGA, pole_eps=1.0):
    """Total time derivative of `air_velocity` along a trajectory with velocity v (..., 3) m/s and altitude
    rate h_dot (...) m/s: omega z_hat x v + (dW/dr) v + (dW/dh) h_dot, m/s**2. Complex-step safe."""
    r, v = np.asarray(r), np.asarray(v)
    zero = np.zeros_like(v[..., 0])
    rate = omega * np.stack([-v[..., 1], v[..., 0], zero], axis=-1)
    if profile is None:
        return rate
    t = _wind_terms(r, h, profile, pole_eps)
    dw_dh = t["amp1"][..., None] * t["horiz"] + (t["amp"] * t["psi1"])[..., None] * t["dhoriz"]
    horiz_v = t["sp"] * _dr_matvec(t["d_east"], v) + t["cp"] * _dr_matvec(t["d_north"], v)
    return rate + dw_dh * np.asarray(h_dot)[..., None] + t["amp"][..., None] * horiz_v


def _implements(profile, method):
    """Whether `profile` has a callable `method` other than the WindProfile stub."""
    fun = getattr(profile, method, None)
    return callable(fun) and getattr(fun, "__func__", fun) is not getattr(WindProfile, method)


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

    With ``output_rate`` the component also takes the vehicle velocity ``v`` and the altitude rate ``h_dot``
    (from ``AltitudeComp(output_rate=True)``: h is a separate input here, so its rate is too) and outputs
    ``v_air_dot``, the total time derivative of v_air along the trajectory (`air_velocity_rate`), for
    dC_L/dt in the stability criterion (seed eq. 4). Its partials use the profile's second derivatives
    (``d2speed_dh2``, ``d2direction_dh2``) and the Hessian of the local frame.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("profile", default=None, allow_none=True, check_valid=_check_profile,
                             desc="WindProfile (speed, direction vs altitude), or None for no wind")
        self.options.declare("omega", types=(int, float), default=C.WGS84_OMEGA,
                             desc="planet rotation rate about the ECI z axis, rad/s")
        self.options.declare("pole_eps", types=(int, float), default=1.0,
                             desc="regularisation length of the east/north frame on the polar axis, m")
        self.options.declare("output_rate", types=bool, default=False,
                             desc="also take inputs v, h_dot and output v_air_dot = d(v_air)/dt along the "
                                  "trajectory (for dC_L/dt, seed eq. 4)")

    def setup(self):
        o = self.options
        if not o["pole_eps"] > 0.0:
            raise ValueError(f"option 'pole_eps' must be positive, got {o['pole_eps']!r}")
        profile, rate = o["profile"], o["output_rate"]
        if rate and profile is not None:
            missing = [m for m in ("d2speed_dh2", "d2direction_dh2") if not _implements(profile, m)]
            if missing:
                raise ValueError(f"option 'profile' must implement {missing} for output_rate=True")
        nn = o["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_input("h", shape=(nn,), units="m", desc="altitude above the reference sphere")
        self.add_output("v_air", shape=(nn, 3), units="m/s",
                        desc="ECI velocity of the air: planet rotation plus wind")
        if rate:
            self.add_input("v", shape=(nn, 3), units="m/s", desc="ECI vehicle velocity")
            self.add_input("h_dot", shape=(nn,), units="m/s", desc="altitude rate dh/dt (= r_hat . v)")
            self.add_output("v_air_dot", shape=(nn, 3), units="m/s**2",
                            desc="time derivative of the ECI air velocity along the trajectory")
        rows, cols = block_diag_pattern(nn, 3, 3)
        rows_h, cols_h = block_diag_pattern(nn, 3, 1)
        if profile is None and o["omega"] == 0.0:
            pass                                       # air at rest in the inertial frame: no partials
        elif profile is None:
            # d(omega z x r)/dr is constant: only the entries dv_x/dy = -omega, dv_y/dx = omega
            ar3 = 3 * np.arange(nn)
            omega = o["omega"]
            pattern = dict(rows=np.concatenate([ar3, ar3 + 1]), cols=np.concatenate([ar3 + 1, ar3]),
                           val=np.concatenate([np.full(nn, -omega), np.full(nn, omega)]))
            self.declare_partials("v_air", "r", **pattern)
            if rate:                                   # v_air_dot = omega z x v: same constant pattern in v
                self.declare_partials("v_air_dot", "v", **pattern)
        else:
            self.declare_partials("v_air", "r", rows=rows, cols=cols)
            self.declare_partials("v_air", "h", rows=rows_h, cols=cols_h)
            if rate:
                self.declare_partials("v_air_dot", ["r", "v"], rows=rows, cols=cols)
                self.declare_partials("v_air_dot", ["h", "h_dot"], rows=rows_h, cols=cols_h)

    def compute(self, inputs, outputs):
        o = self.options
        outputs["v_air"] = air_velocity(inputs["r"], inputs["h"], o["profile"], o["omega"], o["pole_eps"])
        if o["output_rate"]:
            outputs["v_air_dot"] = air_velocity_rate(inputs["r"], inputs["h"], inputs["v"], inputs["h_dot"],
                                                     o["profile"], o["omega"], o["pole_eps"])

    def compute_partials(self, inputs, partials):
        o = self.options
        profile = o["profile"]
        if profile is None:
            return
        rate = o["output_rate"]
        r, h = inputs["r"], inputs["h"]
        t = _wind_terms(r, h, profile, o["pole_eps"], second=rate)
        amp, amp1, psi1, sp, cp = t["amp"], t["amp1"], t["psi1"], t["sp"], t["cp"]
        horiz, dhoriz = t["horiz"], t["dhoriz"]            # wind direction and its psi-derivative
        dv_dh = amp1[:, None] * horiz + (amp * psi1)[:, None] * dhoriz
        dhoriz_dr = sp[..., None] * t["d_east"] + cp[..., None] * t["d_north"]    # d horiz / dr
        jac = amp[:, None, None] * dhoriz_dr
        jac[:, 0, 1] -= o["omega"]
        jac[:, 1, 0] += o["omega"]
        partials["v_air", "h"] = dv_dh.ravel()
        partials["v_air", "r"] = jac.ravel()
        if not rate:
            return
        v, h_dot = inputs["v"], inputs["h_dot"]
        amp2, psi2 = t["amp2"], t["psi2"]
        ddhoriz_dr = cp[..., None] * t["d_east"] - sp[..., None] * t["d_north"]   # d dhoriz / dr
        horiz_v = _dr_matvec(dhoriz_dr, v)                 # (d horiz / dr) v
        dhoriz_v = _dr_matvec(ddhoriz_dr, v)
        # d/dh of dv_dh (d2 horiz / d psi2 = -horiz) and of amp * horiz_v
        d2v_dh2 = (amp2 - amp * psi1 * psi1)[:, None] * horiz + (2.0 * amp1 * psi1 + amp * psi2)[:, None] * dhoriz
        partials["v_air_dot", "h"] = (d2v_dh2 * h_dot[:, None] + amp1[:, None] * horiz_v
                                      + (amp * psi1)[:, None] * dhoriz_v).ravel()
        partials["v_air_dot", "h_dot"] = dv_dh.ravel()
        partials["v_air_dot", "v"] = jac.ravel()           # v_air_dot is linear in v with the matrix dv_air/dr
        h_east, h_north = local_frame_hessian(r, o["pole_eps"])
        hv = (sp[..., None] * np.einsum("nijk,nj->nik", h_east, v)
              + cp[..., None] * np.einsum("nijk,nj->nik", h_north, v))          # d/dr of (d horiz / dr) v
        jac_r = (h_dot[:, None, None] * (amp1[:, None, None] * dhoriz_dr + (amp * psi1)[:, None, None] * ddhoriz_dr)
                 + amp[:, None, None] * hv)
        partials["v_air_dot", "r"] = jac_r.ravel()
