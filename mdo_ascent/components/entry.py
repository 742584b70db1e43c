"""Components of the unpowered (gliding) entry: bank-angle lift direction, polynomial aerodynamics,
Betts' stagnation heating, load factor, range angles and the glide equations of motion.

The entry ODE (`mdo_ascent.reentry.ReentryODE`) reuses the ascent components for the atmosphere,
gravity, co-rotating air (`WindComp`) and the relative airflow (v_rel, airspeed, q, d: seed eqs. 5-7).
What differs from the ascent is the attitude: there is no thrust direction u; angle of attack alpha and
bank angle sigma are the controls. So the lift direction is built here from the relative velocity, the
local vertical and the bank angle, and the aerodynamic coefficients take alpha directly.

Lift direction (`BankLiftComp`). With V = v_rel = v_air - v (the airflow seen by the vehicle, seed eq. 5):

    a  = r x V,              s  = a / |a|              horizontal, to the right of the ground track
    c  = (V.V) r - (V.r) V,  l0 = c / |c|              local vertical projected normal to V ("lift up")
    l  = cos(sigma) l0 + sin(sigma) s                  bank sigma > 0 turns right

(l0 and s are orthonormal and both normal to V, so l is a unit vector normal to the drag direction.)
The sign convention is Betts' [1]: a positive bank angle increases the heading angle (azimuth from north
towards east), i.e. turns the vehicle to its right. The same geometry gives the flight-path angle of
the air-relative velocity, gamma = atan2(-r.V, |r x V|). Both are undefined only for vertical flight
(|r x V| = 0), which an entry never approaches: no regularisation is applied.

Betts' shuttle models [1] (Example 6.1, "Space Shuttle Reentry Trajectory", sec. 6.1 of the 2nd ed.):

    C_L = a0 + a1 alpha_hat,   C_D = b0 + b1 alpha_hat + b2 alpha_hat**2     (alpha_hat in deg)
    q   = q_a q_r,   q_a = c0 + c1 alpha_hat + c2 alpha_hat**2 + c3 alpha_hat**3,
    q_r = 17700 sqrt(rho) (1e-4 v)**3.07                        (BTU/ft**2/s, rho in slug/ft**3, v in ft/s)

`PolynomialAeroComp` and `BettsHeatingComp` take the polynomial coefficients as options (no defaults:
the mission file carries the data, problems/shuttle_reentry.toml cites the source). Unit conversions
to and from Betts' US units are OpenMDAO's (``openmdao.utils.units``), never typed numbers.

[1] J. T. Betts, Practical Methods for Optimal Control and Estimation Using Nonlinear Programming,
    2nd ed., SIAM, 2010, sec. 6.1 (pp. 247-256).
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om
from openmdao.utils.units import unit_conversion

from mdo_ascent import constants as C
from mdo_ascent.cs_math import atan2, datan2
from mdo_ascent.components.eom import aero_force, state_rate_tags
from mdo_ascent.components.geometry import block_diag_pattern

_EYE3 = np.eye(3)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _outer(a, b):
    return np.einsum("ni,nj->nij", a, b)


def _skew(x):
    """[x]_x of shape (nn, 3, 3): [x]_x y = x cross y."""
    z = np.zeros_like(x[:, 0])
    return np.stack([np.stack([z, -x[:, 2], x[:, 1]], -1),
                     np.stack([x[:, 2], z, -x[:, 0]], -1),
                     np.stack([-x[:, 1], x[:, 0], z], -1)], axis=1)


def _unit_jac(x, n):
    """d(x/|x|)/dx = (I - x_hat x_hat^T) / |x|, (nn, 3, 3)."""
    xh = x / n[:, None]
    return (_EYE3[None] - _outer(xh, xh)) / n[:, None, None]


def _poly(coeffs, x):
    """sum_k c_k x**k (Horner), complex-step safe."""
    out = np.zeros_like(x) + coeffs[-1]
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


def _dpoly(coeffs, x):
    return _poly([k * c for k, c in enumerate(coeffs)][1:], x) if len(coeffs) > 1 else np.zeros_like(x)


def _check_coeffs(name, value):
    if value is None:
        return
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"option '{name}' must be a sequence of numbers, got {value!r}") from None
    if arr.ndim != 1 or arr.size < 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"option '{name}' must be a non-empty 1-D sequence of finite numbers, got {value!r}")


def _require(comp, *names):
    for name in names:
        if comp.options[name] is None:
            raise ValueError(f"{type(comp).__name__}: option '{name}' must be set")


def _positive(name, value):
    if value is not None and not value > 0.0:
        raise ValueError(f"option '{name}' must be > 0, got {value!r}")


# =============================================================================================
# Lift direction from the bank angle
# =============================================================================================

def _lift_terms(r, V, bank):
    a = np.cross(r, V)
    A = np.sqrt(_dot(a, a))
    VV = _dot(V, V)
    Vr = _dot(V, r)
    c = VV[:, None] * r - Vr[:, None] * V
    Cn = np.sqrt(_dot(c, c))
    s = a / A[:, None]
    l0 = c / Cn[:, None]
    cb, sb = np.cos(bank), np.sin(bank)
    return {"a": a, "A": A, "VV": VV, "Vr": Vr, "c": c, "Cn": Cn, "s": s, "l0": l0, "cb": cb, "sb": sb,
            "l": cb[:, None] * l0 + sb[:, None] * s, "fpa": atan2(-Vr, A)}


def bank_lift(r, v_rel, bank):
    """Plain-NumPy lift direction l (nn, 3) and relative flight-path angle (nn,) for ECI r, v_rel (nn, 3)
    and bank angle (nn,) in rad (module docstring); complex-step safe."""
    t = _lift_terms(np.atleast_2d(r), np.atleast_2d(v_rel), np.atleast_1d(bank))
    return t["l"], t["fpa"]


class BankLiftComp(om.ExplicitComponent):
    """Unit lift direction from the relative velocity, the local vertical and the bank angle, and the
    flight-path angle of the air-relative velocity (see the module docstring; Betts' sign convention)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_input("v_rel", shape=(nn, 3), units="m/s", desc="relative air velocity v_air - v (seed eq. 5)")
        self.add_input("bank", shape=(nn,), units="rad", desc="bank angle (> 0: lift to the right)")
        self.add_output("l", shape=(nn, 3), units=None, desc="unit lift direction")
        self.add_output("fpa_rel", shape=(nn,), units="rad",
                        desc="flight-path angle of the vehicle's air-relative velocity")
        rows, cols = block_diag_pattern(nn, 3, 3)
        for wrt in ("r", "v_rel"):
            self.declare_partials("l", wrt, rows=rows, cols=cols)
        rows, cols = block_diag_pattern(nn, 3, 1)
        self.declare_partials("l", "bank", rows=rows, cols=cols)
        rows, cols = block_diag_pattern(nn, 1, 3)
        for wrt in ("r", "v_rel"):
            self.declare_partials("fpa_rel", wrt, rows=rows, cols=cols)

    def compute(self, inputs, outputs):
        t = _lift_terms(inputs["r"], inputs["v_rel"], inputs["bank"])
        outputs["l"] = t["l"]
        outputs["fpa_rel"] = t["fpa"]

    def compute_partials(self, inputs, partials):
        r, V = inputs["r"], inputs["v_rel"]
        t = _lift_terms(r, V, inputs["bank"])
        cb, sb = t["cb"][:, None, None], t["sb"][:, None, None]
        ds_da = _unit_jac(t["a"], t["A"])
        dl0_dc = _unit_jac(t["c"], t["Cn"])
        da_dr = -_skew(V)                                   # a = r x V = -V x r
        da_dV = _skew(r)
        dc_dr = t["VV"][:, None, None] * _EYE3[None] - _outer(V, V)
        dc_dV = 2.0 * _outer(r, V) - t["Vr"][:, None, None] * _EYE3[None] - _outer(V, r)
        partials["l", "r"] = (cb * dl0_dc @ dc_dr + sb * ds_da @ da_dr).ravel()
        partials["l", "v_rel"] = (cb * dl0_dc @ dc_dV + sb * ds_da @ da_dV).ravel()
        partials["l", "bank"] = (-t["sb"][:, None] * t["l0"] + t["cb"][:, None] * t["s"]).ravel()
        # fpa = atan2(y, A), y = -V.r, dA/dx = s^T da/dx
        dy, dA = datan2(-t["Vr"], t["A"])
        s = t["s"]
        partials["fpa_rel", "r"] = (-dy[:, None] * V + dA[:, None] * np.einsum("ni,nij->nj", s, da_dr)).ravel()
        partials["fpa_rel", "v_rel"] = (-dy[:, None] * r + dA[:, None] * np.einsum("ni,nij->nj", s, da_dV)).ravel()


# =============================================================================================
# Polynomial aerodynamics C_L(alpha), C_D(alpha)
# =============================================================================================

def polynomial_aero(alpha_deg, cl_coeffs, cd_coeffs):
    """(C_L, C_D) = (sum a_k alpha**k, sum b_k alpha**k) with alpha in deg (Betts' shuttle form)."""
    return _poly(list(cl_coeffs), alpha_deg), _poly(list(cd_coeffs), alpha_deg)


class PolynomialAeroComp(om.ExplicitComponent):
    """C_L and C_D as polynomials of the angle of attack in degrees (Betts [1] eq. 6.4-6.5 form):
    C_L = sum_k cl_coeffs[k] alpha_deg**k, C_D = sum_k cd_coeffs[k] alpha_deg**k. No Mach dependence."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("cl_coeffs", default=None, allow_none=True, check_valid=_check_coeffs,
                             desc="C_L polynomial coefficients in ascending powers of alpha in deg (required)")
        self.options.declare("cd_coeffs", default=None, allow_none=True, check_valid=_check_coeffs,
                             desc="C_D polynomial coefficients in ascending powers of alpha in deg (required)")

    def setup(self):
        _require(self, "cl_coeffs", "cd_coeffs")
        nn = self.options["num_nodes"]
        self.add_input("alpha", shape=(nn,), units="rad", desc="angle of attack")
        self.add_output("CL", shape=(nn,), units=None, desc="lift coefficient")
        self.add_output("CD", shape=(nn,), units=None, desc="drag coefficient")
        ar = np.arange(nn)
        self.declare_partials("CL", "alpha", rows=ar, cols=ar)
        self.declare_partials("CD", "alpha", rows=ar, cols=ar)
        self._cl = [float(c) for c in self.options["cl_coeffs"]]
        self._cd = [float(c) for c in self.options["cd_coeffs"]]

    def compute(self, inputs, outputs):
        outputs["CL"], outputs["CD"] = polynomial_aero(inputs["alpha"] / C.DEG, self._cl, self._cd)

    def compute_partials(self, inputs, partials):
        a = inputs["alpha"] / C.DEG
        partials["CL", "alpha"] = _dpoly(self._cl, a) / C.DEG
        partials["CD", "alpha"] = _dpoly(self._cd, a) / C.DEG


# =============================================================================================
# Betts' shuttle heating
# =============================================================================================

def betts_heat_flux(rho_slug_ft3, v_ft_s, alpha_deg, qa_coeffs, qr_coeff, v_exponent, v_ref_ft_s):
    """Betts' leading-edge heat flux q = q_a(alpha) q_r(rho, v) in BTU/ft**2/s ([1] eq. 6.7-6.9):
    q_r = qr_coeff sqrt(rho) (v / v_ref)**v_exponent, q_a = sum c_k alpha_deg**k (Betts' US units)."""
    qr = qr_coeff * np.sqrt(rho_slug_ft3) * (v_ft_s / v_ref_ft_s) ** v_exponent
    return _poly(list(qa_coeffs), alpha_deg) * qr


class BettsHeatingComp(om.ExplicitComponent):
    """Betts' shuttle heat flux q = q_a(alpha) q_r(rho, airspeed) ([1] sec. 6.1), output in W/m**2.

    The model is stated in US units (rho in slug/ft**3, v in ft/s, q in BTU/ft**2/s); the component converts
    with OpenMDAO's unit factors, so a constraint ``units='Btu/ft**2/s'`` sees Betts' numbers exactly. The
    density must be > 0 (d q / d rho ~ rho**-1/2), which the exponential atmosphere guarantees.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("qa_coeffs", default=None, allow_none=True, check_valid=_check_coeffs,
                             desc="q_a polynomial coefficients in ascending powers of alpha in deg (required)")
        self.options.declare("qr_coeff", types=(int, float), default=None, allow_none=True, check_valid=_positive,
                             desc="q_r coefficient, BTU/ft**2/s per sqrt(slug/ft**3) (required; Betts: 17700)")
        self.options.declare("v_exponent", types=(int, float), default=None, allow_none=True,
                             check_valid=_positive, desc="speed exponent of q_r (required; Betts: 3.07)")
        self.options.declare("v_ref", types=(int, float), default=None, allow_none=True, check_valid=_positive,
                             desc="reference speed of q_r, ft/s (required; Betts: 1e4)")

    def setup(self):
        _require(self, "qa_coeffs", "qr_coeff", "v_exponent", "v_ref")
        nn = self.options["num_nodes"]
        self.add_input("rho", shape=(nn,), units="kg/m**3", desc="atmospheric density")
        self.add_input("airspeed", shape=(nn,), units="m/s", desc="airspeed |v_rel|")
        self.add_input("alpha", shape=(nn,), units="rad", desc="angle of attack")
        self.add_output("heat_flux", shape=(nn,), units="W/m**2", desc="Betts' leading-edge heat flux")
        ar = np.arange(nn)
        for wrt in ("rho", "airspeed", "alpha"):
            self.declare_partials("heat_flux", wrt, rows=ar, cols=ar)
        self._k_rho = unit_conversion("kg/m**3", "slug/ft**3")[0]
        self._k_v = unit_conversion("m/s", "ft/s")[0]
        self._k_q = unit_conversion("Btu/ft**2/s", "W/m**2")[0]
        self._qa = [float(c) for c in self.options["qa_coeffs"]]

    def _terms(self, inputs):
        o = self.options
        rho_us = inputs["rho"] * self._k_rho
        v_us = inputs["airspeed"] * self._k_v
        a = inputs["alpha"] / C.DEG
        qr = float(o["qr_coeff"]) * np.sqrt(rho_us) * (v_us / float(o["v_ref"])) ** float(o["v_exponent"])
        return qr, _poly(self._qa, a), a

    def compute(self, inputs, outputs):
        qr, qa, _ = self._terms(inputs)
        outputs["heat_flux"] = self._k_q * qa * qr

    def compute_partials(self, inputs, partials):
        qr, qa, a = self._terms(inputs)
        q = self._k_q * qa * qr
        partials["heat_flux", "rho"] = 0.5 * q / inputs["rho"]
        partials["heat_flux", "airspeed"] = float(self.options["v_exponent"]) * q / inputs["airspeed"]
        partials["heat_flux", "alpha"] = self._k_q * qr * _dpoly(self._qa, a) / C.DEG


# =============================================================================================
# Load factor
# =============================================================================================

class LoadFactorComp(om.ExplicitComponent):
    """Aerodynamic load factor n = |L + D| / (m g0) = q S sqrt(C_L**2 + C_D**2) / (m g0) (lift is normal to
    drag). Written with the smooth ``sqrt``: C_L and C_D never vanish together for a lifting body."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("reference_area", types=(int, float), default=None, allow_none=True,
                             check_valid=_positive, desc="aerodynamic reference area S, m**2 (required)")
        self.options.declare("g0", types=(int, float), default=C.G0, check_valid=_positive,
                             desc="standard gravity that defines one g, m/s**2")

    def setup(self):
        _require(self, "reference_area")
        nn = self.options["num_nodes"]
        self.add_input("CD", shape=(nn,), units=None, desc="drag coefficient")
        self.add_input("CL", shape=(nn,), units=None, desc="lift coefficient")
        self.add_input("q", shape=(nn,), units="Pa", desc="dynamic pressure")
        self.add_input("m", val=np.ones(nn), units="kg", desc="vehicle mass")
        self.add_output("load_factor", shape=(nn,), units=None, desc="aerodynamic load factor in g0")
        ar = np.arange(nn)
        for wrt in ("CD", "CL", "q", "m"):
            self.declare_partials("load_factor", wrt, rows=ar, cols=ar)

    def _k(self, inputs):
        o = self.options
        return float(o["reference_area"]) / (inputs["m"] * float(o["g0"]))

    def compute(self, inputs, outputs):
        cf = np.sqrt(inputs["CD"] ** 2 + inputs["CL"] ** 2)
        outputs["load_factor"] = inputs["q"] * self._k(inputs) * cf

    def compute_partials(self, inputs, partials):
        CD, CL, q = inputs["CD"], inputs["CL"], inputs["q"]
        cf = np.sqrt(CD * CD + CL * CL)
        k = self._k(inputs)
        partials["load_factor", "CD"] = q * k * CD / cf
        partials["load_factor", "CL"] = q * k * CL / cf
        partials["load_factor", "q"] = k * cf
        partials["load_factor", "m"] = -q * k * cf / inputs["m"]


# =============================================================================================
# Range angles in the Earth-fixed frame
# =============================================================================================

def _range_basis(r0, heading0):
    e1 = np.asarray(r0, float)
    e1 = e1 / np.sqrt(e1 @ e1)
    e2 = np.asarray(heading0, float)
    e2 = e2 - (e2 @ e1) * e1
    e2 = e2 / np.sqrt(e2 @ e2)
    return np.stack([e1, e2, np.cross(e1, e2)])


def _rz_minus(omega, t):
    """Rz(-omega t) (nn, 3, 3), ECI -> Earth-fixed, and its time derivative."""
    c, s = np.cos(omega * t), np.sin(omega * t)
    z, o = np.zeros_like(c), np.ones_like(c)
    R = np.stack([np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], axis=1)
    dR = omega * np.stack([np.stack([-s, c, z], -1), np.stack([-c, -s, z], -1), np.stack([z, z, z], -1)], axis=1)
    return R, dR


def _range_terms(r, t, omega, basis):
    R, dR = _rz_minus(omega, t)
    ref = np.einsum("nij,nj->ni", R, r)                 # Earth-fixed position
    p = ref @ basis.T                                    # (r.e1, r.e2, r.e3)
    rho_p = np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2)
    rho_e = np.sqrt(ref[:, 0] ** 2 + ref[:, 1] ** 2)
    return {"R": R, "dR": dR, "ref": ref, "p": p, "rho_p": rho_p, "rho_e": rho_e,
            "downrange": atan2(p[:, 1], p[:, 0]), "crossrange": atan2(p[:, 2], rho_p),
            "lat": atan2(ref[:, 2], rho_e), "lon": atan2(ref[:, 1], ref[:, 0])}


def range_angles(r, t, r0, heading0, omega=0.0):
    """Plain-NumPy (downrange, crossrange, latitude, longitude) in rad; see `RangeComp`."""
    t = _range_terms(np.atleast_2d(r), np.atleast_1d(t), omega, _range_basis(r0, heading0))
    return t["downrange"], t["crossrange"], t["lat"], t["lon"]


class RangeComp(om.ExplicitComponent):
    """Downrange and crossrange angles from the entry point, and geocentric latitude and longitude, all in
    the Earth-fixed frame (ECI rotated by -omega t; the frames coincide at t = 0).

    The entry great circle passes through the entry position ``r0`` with the entry heading ``heading0`` (any
    vector, its component normal to r0 is used): e1 = r0_hat, e2 = heading, e3 = e1 x e2 (left of track).
    With p = (r.e1, r.e2, r.e3) of the Earth-fixed position: downrange = atan2(p2, p1) and
    crossrange = atan2(p3, sqrt(p1**2 + p2**2)) (> 0 to the left). For an equatorial entry heading due
    east (Betts' shuttle) crossrange is the latitude and downrange the longitude change.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("r0", default=None, allow_none=True, desc="ECI entry position at t = 0 (m), required")
        self.options.declare("heading0", default=None, allow_none=True,
                             desc="entry heading direction at t = 0 (horizontal ECI vector), required")
        self.options.declare("omega", types=(int, float), default=C.WGS84_OMEGA,
                             desc="planet rotation rate (rad/s) about ECI z")

    def setup(self):
        _require(self, "r0", "heading0")
        r0, h0 = (np.asarray(self.options[k], float) for k in ("r0", "heading0"))
        if r0.shape != (3,) or not r0 @ r0 > 0.0:
            raise ValueError(f"RangeComp: option 'r0' must be a non-zero 3-vector, got {self.options['r0']!r}")
        if h0.shape != (3,) or np.sqrt(np.sum(np.cross(r0, h0) ** 2)) <= 1e-9 * np.sqrt(r0 @ r0 * (h0 @ h0)):
            raise ValueError("RangeComp: option 'heading0' must be a 3-vector not parallel to r0, "
                             f"got {self.options['heading0']!r}")
        self._basis = _range_basis(r0, h0)
        nn = self.options["num_nodes"]
        self.add_input("r", shape=(nn, 3), units="m", desc="ECI position")
        self.add_input("time", shape=(nn,), units="s", desc="time since entry (ECI and Earth-fixed frames coincide at 0)")
        for name, desc in (("downrange", "downrange angle along the entry great circle"),
                           ("crossrange", "crossrange angle off the entry great circle, > 0 to the left"),
                           ("lat", "geocentric latitude"), ("lon", "longitude (Earth-fixed)")):
            self.add_output(name, shape=(nn,), units="rad", desc=desc)
            rows, cols = block_diag_pattern(nn, 1, 3)
            self.declare_partials(name, "r", rows=rows, cols=cols)
            if self.options["omega"] != 0.0 and name != "lat":
                ar = np.arange(nn)
                self.declare_partials(name, "time", rows=ar, cols=ar)

    def _terms(self, inputs):
        return _range_terms(inputs["r"], inputs["time"], float(self.options["omega"]), self._basis)

    def compute(self, inputs, outputs):
        t = self._terms(inputs)
        for name in ("downrange", "crossrange", "lat", "lon"):
            outputs[name] = t[name]

    def compute_partials(self, inputs, partials):
        t = self._terms(inputs)
        B, R, p, ref = self._basis, t["R"], t["p"], t["ref"]
        dp_dr = np.einsum("ij,njk->nik", B, R)            # (nn, 3, 3)
        dref_dt = np.einsum("nij,nj->ni", t["dR"], inputs["r"])
        dp_dt = dref_dt @ B.T
        # angle = atan2(y, x) of combinations of p (or of ref)
        d_dr = {}
        d_dt = {}
        dy, dx = datan2(p[:, 1], p[:, 0])
        g = dy[:, None] * np.array([0, 1, 0]) + dx[:, None] * np.array([1, 0, 0])
        d_dr["downrange"], d_dt["downrange"] = np.einsum("ni,nij->nj", g, dp_dr), _dot(g, dp_dt)
        dy, dx = datan2(p[:, 2], t["rho_p"])
        g = dx[:, None] * np.stack([p[:, 0], p[:, 1], np.zeros_like(p[:, 0])], -1) / t["rho_p"][:, None]
        g = g + dy[:, None] * np.array([0, 0, 1])
        d_dr["crossrange"], d_dt["crossrange"] = np.einsum("ni,nij->nj", g, dp_dr), _dot(g, dp_dt)
        dy, dx = datan2(ref[:, 2], t["rho_e"])
        g = dx[:, None] * np.stack([ref[:, 0], ref[:, 1], np.zeros_like(ref[:, 0])], -1) / t["rho_e"][:, None]
        g = g + dy[:, None] * np.array([0, 0, 1])
        d_dr["lat"] = np.einsum("ni,nij->nj", g, R)        # latitude does not depend on time
        dy, dx = datan2(ref[:, 1], ref[:, 0])
        g = dy[:, None] * np.array([0, 1, 0]) + dx[:, None] * np.array([1, 0, 0])
        d_dr["lon"], d_dt["lon"] = np.einsum("ni,nij->nj", g, R), _dot(g, dref_dt)
        for name in ("downrange", "crossrange", "lat", "lon"):
            partials[name, "r"] = d_dr[name].ravel()
            if self.options["omega"] != 0.0 and name != "lat":
                partials[name, "time"] = d_dt[name]


# =============================================================================================
# Glide equations of motion
# =============================================================================================

class GlideEOMComp(om.ExplicitComponent):
    """Unpowered point-mass state rates in ECI (seed eqs. 1 with F = 0, constant mass):

        dr/dt = v,   dv/dt = (C_D q S d + C_L q S l) / m + g

    The aerodynamic force is `eom.aero_force`, the ascent's. `EOMComp` itself is not reused: its
    ``m_dot`` and ``u_dot`` outputs carry Dymos state-rate tags, so any ODE containing it gets the states m
    and u (with rate w) discovered and added to the phase, which a glide does not have.
    """

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("reference_area", types=(int, float), default=None, allow_none=True,
                             check_valid=_positive, desc="aerodynamic reference area S, m**2 (required)")

    def setup(self):
        _require(self, "reference_area")
        nn = self.options["num_nodes"]
        v3, s1 = (nn, 3), (nn,)
        self.add_input("v", shape=v3, units="m/s", desc="ECI inertial velocity")
        self.add_input("m", val=np.ones(nn), units="kg", desc="vehicle mass")
        self.add_input("CD", shape=s1, units=None, desc="drag coefficient")
        self.add_input("CL", shape=s1, units=None, desc="lift coefficient")
        self.add_input("q", shape=s1, units="Pa", desc="dynamic pressure")
        self.add_input("d", shape=v3, units=None, desc="unit vector of the drag direction")
        self.add_input("l", shape=v3, units=None, desc="unit vector of the lift direction")
        self.add_input("g", shape=v3, units="m/s**2", desc="gravitational acceleration")
        self.add_output("r_dot", shape=v3, units="m/s", desc="ECI position rate", tags=state_rate_tags("r", "m"))
        self.add_output("v_dot", shape=v3, units="m/s**2", desc="ECI inertial acceleration",
                        tags=state_rate_tags("v", "m/s"))
        ar3 = np.arange(3 * nn)
        rep = np.repeat(np.arange(nn), 3)
        self.declare_partials("r_dot", "v", rows=ar3, cols=ar3, val=1.0)
        self.declare_partials("v_dot", "g", rows=ar3, cols=ar3, val=1.0)
        for wrt in ("d", "l"):
            self.declare_partials("v_dot", wrt, rows=ar3, cols=ar3)
        for wrt in ("m", "CD", "CL", "q"):
            self.declare_partials("v_dot", wrt, rows=ar3, cols=rep)

    def _force(self, inputs):
        return aero_force(inputs["CD"], inputs["CL"], inputs["q"], float(self.options["reference_area"]),
                          inputs["d"], inputs["l"])

    def compute(self, inputs, outputs):
        outputs["r_dot"] = inputs["v"]
        outputs["v_dot"] = self._force(inputs) / inputs["m"][:, None] + inputs["g"]

    def compute_partials(self, inputs, partials):
        S = float(self.options["reference_area"])
        CD, CL, q, d, l = inputs["CD"], inputs["CL"], inputs["q"], inputs["d"], inputs["l"]
        inv_m = (1.0 / inputs["m"])[:, None]
        qS_m = (q * S)[:, None] * inv_m
        ones = np.ones((1, 3))
        partials["v_dot", "d"] = (CD[:, None] * qS_m * ones).ravel()
        partials["v_dot", "l"] = (CL[:, None] * qS_m * ones).ravel()
        partials["v_dot", "m"] = (-self._force(inputs) * inv_m * inv_m).ravel()
        partials["v_dot", "CD"] = (qS_m * d).ravel()
        partials["v_dot", "CL"] = (qS_m * l).ravel()
        partials["v_dot", "q"] = (S * (CD[:, None] * d + CL[:, None] * l) * inv_m).ravel()


# =============================================================================================
# Spherical-state glide (h, lon, lat, v, gamma, psi): Betts' / Vinh's equations
# =============================================================================================

def spherical_glide_rates(h, v, gamma, psi, lat, lift_acc, drag_acc, bank, *, radius, mu, omega=0.0):
    """State rates of a point mass gliding over a spherical planet, in Earth-fixed spherical states.

    States (Betts [1] eqs. 6.1-6.3 with omega = 0; Vinh [2] ch. 2 with the planet's rotation omega):
    altitude h, longitude lon, latitude lat, speed v relative to the surface, flight-path angle gamma and
    heading psi (azimuth from north, east positive) of the relative velocity; r = radius + h,
    g = mu / r**2, L and D the lift and drag accelerations (N/kg), bank sigma > 0 turns right::

        h'     = v sin(gamma)
        lon'   = v cos(gamma) sin(psi) / (r cos(lat))
        lat'   = v cos(gamma) cos(psi) / r
        v'     = -D - g sin(gamma) + w**2 r cos(lat) (sin(gamma) cos(lat) - cos(gamma) sin(lat) cos(psi))
        gamma' = L cos(sigma) / v + (v / r - g / v) cos(gamma) + 2 w cos(lat) sin(psi)
                 + w**2 r cos(lat) (cos(gamma) cos(lat) + sin(gamma) cos(psi) sin(lat)) / v
        psi'   = L sin(sigma) / (v cos(gamma)) + v cos(gamma) sin(psi) tan(lat) / r
                 - 2 w (tan(gamma) cos(psi) cos(lat) - sin(lat)) + w**2 r sin(lat) cos(lat) sin(psi) / (v cos(gamma))

    The w terms are the Coriolis and centripetal accelerations of the rotating frame (the ECI formulation
    `GlideEOMComp` has them implicitly; tests/components/test_entry.py checks the two agree). Singular at
    the poles (cos(lat) = 0), for vertical flight (cos(gamma) = 0) and at v = 0; an entry stays away.
    Returns a dict with the six rates and the partials ``d[(rate, x)]`` for x in h, v, gamma, psi, lat,
    L, D, bank (plain NumPy, complex-step safe).

    [2] N. X. Vinh, A. Busemann, R. D. Culp, Hypersonic and Planetary Entry Flight Mechanics, Univ. of
        Michigan Press, 1980, ch. 2 (eqs. 2.21 for the relative velocity over a rotating spherical planet).
    """
    r = radius + h
    g = mu / (r * r)
    sg, cg, sp, cp = np.sin(gamma), np.cos(gamma), np.sin(psi), np.cos(psi)
    sl, cl, sb, cb = np.sin(lat), np.cos(lat), np.sin(bank), np.cos(bank)
    tl, tg = sl / cl, sg / cg
    W = omega * omega
    A = cl * (sg * cl - cg * sl * cp)                 # centripetal terms
    B = cl * (cg * cl + sg * cp * sl)
    T1 = lift_acc * sb / (v * cg)
    T2 = v * cg * sp * tl / r
    T3 = -2.0 * omega * (tg * cp * cl - sl)
    T4 = W * r * sl * cl * sp / (v * cg)
    out = {"h_dot": v * sg,
           "lon_dot": v * cg * sp / (r * cl),
           "lat_dot": v * cg * cp / r,
           "v_dot": -drag_acc - g * sg + W * r * A,
           "gamma_dot": lift_acc * cb / v + (v / r - g / v) * cg + 2.0 * omega * cl * sp + W * r * B / v,
           "psi_dot": T1 + T2 + T3 + T4}
    z = np.zeros_like(out["h_dot"])
    lon_dot, lat_dot = out["lon_dot"], out["lat_dot"]
    d = {("h_dot", "v"): sg + z, ("h_dot", "gamma"): v * cg + z,
         ("lon_dot", "h"): -lon_dot / r, ("lon_dot", "v"): cg * sp / (r * cl) + z,
         ("lon_dot", "gamma"): -v * sg * sp / (r * cl), ("lon_dot", "psi"): v * cg * cp / (r * cl),
         ("lon_dot", "lat"): lon_dot * tl,
         ("lat_dot", "h"): -lat_dot / r, ("lat_dot", "v"): cg * cp / r + z, ("lat_dot", "gamma"): -v * sg * cp / r,
         ("lat_dot", "psi"): -v * cg * sp / r,
         ("v_dot", "h"): 2.0 * g * sg / r + W * A, ("v_dot", "gamma"): -g * cg + W * r * cl * (cg * cl + sg * sl * cp),
         ("v_dot", "psi"): W * r * cl * cg * sl * sp,
         ("v_dot", "lat"): W * r * (-2.0 * sg * cl * sl - cg * cp * (cl * cl - sl * sl)),
         ("v_dot", "D"): -1.0 + z,
         ("gamma_dot", "h"): (-v / (r * r) + 2.0 * g / (r * v)) * cg + W * B / v,
         ("gamma_dot", "v"): -lift_acc * cb / (v * v) + (1.0 / r + g / (v * v)) * cg - W * r * B / (v * v),
         ("gamma_dot", "gamma"): -(v / r - g / v) * sg + W * r * cl * (-sg * cl + cg * cp * sl) / v,
         ("gamma_dot", "psi"): 2.0 * omega * cl * cp - W * r * sg * sp * sl * cl / v,
         ("gamma_dot", "lat"): (-2.0 * omega * sl * sp
                                + W * r * (-2.0 * cg * cl * sl + sg * cp * (cl * cl - sl * sl)) / v),
         ("gamma_dot", "L"): cb / v, ("gamma_dot", "bank"): -lift_acc * sb / v,
         ("psi_dot", "h"): (T4 - T2) / r, ("psi_dot", "v"): (T2 - T1 - T4) / v,
         ("psi_dot", "gamma"): (T1 + T4) * tg - v * sg * sp * tl / r - 2.0 * omega * cp * cl / (cg * cg),
         ("psi_dot", "psi"): v * cg * cp * tl / r + 2.0 * omega * tg * sp * cl + W * r * sl * cl * cp / (v * cg),
         ("psi_dot", "lat"): (v * cg * sp / (r * cl * cl) + 2.0 * omega * (tg * cp * sl + cl)
                              + W * r * (cl * cl - sl * sl) * sp / (v * cg)),
         ("psi_dot", "L"): sb / (v * cg), ("psi_dot", "bank"): lift_acc * cb / (v * cg)}
    return out, d


_SPH_RATES = {"h_dot": ("h", "m/s"), "lon_dot": ("lon", "rad/s"), "lat_dot": ("lat", "rad/s"),
              "v_dot": ("v", "m/s**2"), "gamma_dot": ("gamma", "rad/s"), "psi_dot": ("psi", "rad/s")}


#: partials that vanish on a non-rotating planet (not declared when omega = 0)
_ROTATION_ONLY = {("v_dot", "lat"), ("v_dot", "psi"), ("gamma_dot", "lat"), ("gamma_dot", "psi")}


class SphericalGlideEOMComp(om.ExplicitComponent):
    """Glide state rates in spherical Earth-fixed states h, lon, lat, v, gamma, psi over a spherical
    (optionally rotating) planet with inverse-square gravity: `spherical_glide_rates` (Betts [1] eqs.
    6.1-6.3 for omega = 0, Vinh [2] with rotation). Lift and drag are q S C_L / m and q S C_D / m; the
    longitude does not enter the rates. Used by `reentry.ReentrySphericalODE` (``[model] states =
    "spherical"``)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("reference_area", types=(int, float), default=None, allow_none=True,
                             check_valid=_positive, desc="aerodynamic reference area S, m**2 (required)")
        self.options.declare("radius", types=(int, float), default=C.WGS84_A, check_valid=_positive,
                             desc="radius of the spherical planet, m (h = r - radius)")
        self.options.declare("mu", types=(int, float), default=C.WGS84_MU, check_valid=_positive,
                             desc="gravitational parameter, m**3/s**2")
        self.options.declare("omega", types=(int, float), default=0.0,
                             desc="planet rotation rate, rad/s (0: Betts' non-rotating Earth)")

    def setup(self):
        _require(self, "reference_area")
        nn = self.options["num_nodes"]
        s1 = (nn,)
        ones = np.ones(nn)
        self.add_input("h", shape=s1, units="m", desc="altitude above the reference sphere")
        self.add_input("v", val=1e3 * ones, units="m/s", desc="speed relative to the planet's surface")
        self.add_input("gamma", shape=s1, units="rad", desc="flight-path angle of the relative velocity")
        self.add_input("psi", shape=s1, units="rad", desc="heading of the relative velocity (from north, east > 0)")
        self.add_input("lat", shape=s1, units="rad", desc="geocentric latitude")
        self.add_input("q", shape=s1, units="Pa", desc="dynamic pressure")
        self.add_input("CL", shape=s1, units=None, desc="lift coefficient")
        self.add_input("CD", shape=s1, units=None, desc="drag coefficient")
        self.add_input("bank", shape=s1, units="rad", desc="bank angle (> 0: lift to the right)")
        self.add_input("m", val=ones, units="kg", desc="vehicle mass")
        for name, (state, units) in _SPH_RATES.items():
            self.add_output(name, shape=s1, units=units, desc=f"rate of the state {state}")
        ar = np.arange(nn)
        self._wrt = {}
        _, d = spherical_glide_rates(*(np.ones(1) * 0.3 for _ in range(8)), radius=1.0, mu=1.0, omega=1.0)
        rotating = float(self.options["omega"]) != 0.0
        for (of, x) in d:
            if rotating or (of, x) not in _ROTATION_ONLY:
                self._wrt.setdefault(of, []).append(x)
        for of, xs in self._wrt.items():
            for x in xs:
                if x in ("L", "D"):
                    for wrt in ("q", "CL" if x == "L" else "CD", "m"):
                        self.declare_partials(of, wrt, rows=ar, cols=ar)
                else:
                    self.declare_partials(of, x, rows=ar, cols=ar)

    def _rates(self, inputs):
        o = self.options
        S = float(o["reference_area"])
        qS_m = inputs["q"] * S / inputs["m"]
        out, d = spherical_glide_rates(inputs["h"], inputs["v"], inputs["gamma"], inputs["psi"], inputs["lat"],
                                       qS_m * inputs["CL"], qS_m * inputs["CD"], inputs["bank"],
                                       radius=float(o["radius"]), mu=float(o["mu"]), omega=float(o["omega"]))
        return out, d, qS_m, S

    def compute(self, inputs, outputs):
        out, _, _, _ = self._rates(inputs)
        for name in _SPH_RATES:
            outputs[name] = out[name]

    def compute_partials(self, inputs, partials):
        _, d, qS_m, S = self._rates(inputs)
        m = inputs["m"]
        for of, xs in self._wrt.items():
            for x in xs:
                dx = d[(of, x)]
                if x in ("L", "D"):
                    coef = inputs["CL"] if x == "L" else inputs["CD"]
                    partials[of, "q"] = dx * S * coef / m
                    partials[of, "CL" if x == "L" else "CD"] = dx * qS_m
                    partials[of, "m"] = -dx * qS_m * coef / m
                else:
                    partials[of, x] = dx


class AirdataComp(om.ExplicitComponent):
    """Dynamic pressure q = rho v**2 / 2 and Mach number v / a from the airspeed (seed eq. 6 with the
    airspeed a state: the spherical-state reentry, where v is the speed relative to the air)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("rho", shape=(nn,), units="kg/m**3", desc="atmospheric density")
        self.add_input("v", val=1e3 * np.ones(nn), units="m/s", desc="airspeed")
        self.add_input("sos", val=300.0 * np.ones(nn), units="m/s", desc="speed of sound")
        self.add_output("q", shape=(nn,), units="Pa", desc="dynamic pressure")
        self.add_output("mach", shape=(nn,), units=None, desc="Mach number")
        ar = np.arange(nn)
        self.declare_partials("q", ["rho", "v"], rows=ar, cols=ar)
        self.declare_partials("mach", ["v", "sos"], rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        v = inputs["v"]
        outputs["q"] = 0.5 * inputs["rho"] * v * v
        outputs["mach"] = v / inputs["sos"]

    def compute_partials(self, inputs, partials):
        v, a = inputs["v"], inputs["sos"]
        partials["q", "rho"] = 0.5 * v * v
        partials["q", "v"] = inputs["rho"] * v
        partials["mach", "v"] = 1.0 / a
        partials["mach", "sos"] = -v / (a * a)


def _great_circle_basis(lat0, lon0, heading0):
    cl, sl, cn, sn = np.cos(lat0), np.sin(lat0), np.cos(lon0), np.sin(lon0)
    up = np.array([cl * cn, cl * sn, sl])
    east = np.array([-sn, cn, 0.0])
    north = np.array([-sl * cn, -sl * sn, cl])
    e2 = np.sin(heading0) * east + np.cos(heading0) * north
    return np.stack([up, e2, np.cross(up, e2)])


def _gc_terms(lat, lon, basis):
    cl, sl, cn, sn = np.cos(lat), np.sin(lat), np.cos(lon), np.sin(lon)
    u = np.stack([cl * cn, cl * sn, sl], axis=-1)
    p = u @ basis.T
    rho_p = np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2)
    return {"u": u, "p": p, "rho_p": rho_p, "du_dlat": np.stack([-sl * cn, -sl * sn, cl], axis=-1),
            "du_dlon": np.stack([-cl * sn, cl * cn, np.zeros_like(cl)], axis=-1),
            "downrange": atan2(p[:, 1], p[:, 0]), "crossrange": atan2(p[:, 2], rho_p)}


def great_circle_range(lat, lon, lat0, lon0, heading0):
    """Plain-NumPy (downrange, crossrange) angles (rad) of Earth-fixed (lat, lon) from the great circle
    through (lat0, lon0) with heading heading0 (the same definitions as `RangeComp`)."""
    t = _gc_terms(np.atleast_1d(lat), np.atleast_1d(lon), _great_circle_basis(lat0, lon0, heading0))
    return t["downrange"], t["crossrange"]


class GreatCircleRangeComp(om.ExplicitComponent):
    """Downrange and crossrange angles of an Earth-fixed (lat, lon) point from the entry great circle, for
    the spherical-state reentry. With the unit position u and the basis e1 = entry position, e2 = entry
    heading, e3 = e1 x e2 (left of track), p = (u.e1, u.e2, u.e3): downrange = atan2(p2, p1),
    crossrange = atan2(p3, sqrt(p1**2 + p2**2)) (> 0 to the left), as in `RangeComp`."""

    def initialize(self):
        self.options.declare("num_nodes", types=int, desc="number of nodes")
        self.options.declare("lat0", types=(int, float), default=0.0, desc="entry latitude, rad")
        self.options.declare("lon0", types=(int, float), default=0.0, desc="entry longitude, rad")
        self.options.declare("heading0", types=(int, float), default=0.5 * np.pi,
                             desc="entry heading (from north, east > 0), rad")

    def setup(self):
        o = self.options
        if not abs(o["lat0"]) < 0.5 * np.pi:
            raise ValueError(f"GreatCircleRangeComp: option 'lat0' must be within (-pi/2, pi/2), got {o['lat0']!r}")
        self._basis = _great_circle_basis(float(o["lat0"]), float(o["lon0"]), float(o["heading0"]))
        nn = o["num_nodes"]
        self.add_input("lat", shape=(nn,), units="rad", desc="geocentric latitude")
        self.add_input("lon", shape=(nn,), units="rad", desc="longitude (Earth-fixed)")
        self.add_output("downrange", shape=(nn,), units="rad", desc="downrange angle along the entry great circle")
        self.add_output("crossrange", shape=(nn,), units="rad",
                        desc="crossrange angle off the entry great circle, > 0 to the left")
        ar = np.arange(nn)
        self.declare_partials(["downrange", "crossrange"], ["lat", "lon"], rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        t = _gc_terms(inputs["lat"], inputs["lon"], self._basis)
        outputs["downrange"], outputs["crossrange"] = t["downrange"], t["crossrange"]

    def compute_partials(self, inputs, partials):
        t = _gc_terms(inputs["lat"], inputs["lon"], self._basis)
        p, B = t["p"], self._basis
        dy, dx = datan2(p[:, 1], p[:, 0])
        g_down = dx[:, None] * B[0] + dy[:, None] * B[1]                      # d downrange / d u
        dy, dx = datan2(p[:, 2], t["rho_p"])
        g_cross = (dx[:, None] * (p[:, 0:1] * B[0] + p[:, 1:2] * B[1]) / t["rho_p"][:, None]
                   + dy[:, None] * B[2])
        for name, gvec in (("downrange", g_down), ("crossrange", g_cross)):
            partials[name, "lat"] = _dot(gvec, t["du_dlat"])
            partials[name, "lon"] = _dot(gvec, t["du_dlon"])
