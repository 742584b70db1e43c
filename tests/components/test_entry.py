"""Tests of mdo_ascent.components.entry: partials (complex step) and values against independent references
(the Dymos shuttle-reentry example's implementation of Betts' models, hand calculations, geometry)."""
import numpy as np
import openmdao.api as om
import pytest
from openmdao.utils.units import unit_conversion

from mdo_ascent.components.entry import (AirdataComp, BankLiftComp, BettsHeatingComp, GlideEOMComp,
                                         GreatCircleRangeComp, LoadFactorComp, PolynomialAeroComp, RangeComp,
                                         SphericalGlideEOMComp, bank_lift, great_circle_range, range_angles)
from mdo_ascent.components.eom import acceleration

from tests.partials import assert_partials_scaled

# Betts, Practical Methods for Optimal Control (2nd ed.), sec. 6.1: test fixtures
CL = [-0.20704, 0.029244]
CD = [0.07854, -0.61592e-2, 0.621408e-3]
QA = [1.0672181, -0.19213774e-1, 0.21286289e-3, -0.10117249e-5]
HEAT = dict(qa_coeffs=QA, qr_coeff=17700.0, v_exponent=3.07, v_ref=1.0e4)
NN = 6
_count = [0]


def _run(comp, vals, partials=True):
    _count[0] += 1
    p = om.Problem(name=f"test_entry_{_count[0]}", reports=False)
    p.model.add_subsystem("c", comp, promotes=["*"])
    p.setup(force_alloc_complex=True)
    for k, v in vals.items():
        p.set_val(k, v)
    p.run_model()
    if partials:
        data = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(data)
    return p


def _positions(rng, n, awkward=False):
    u = rng.normal(size=(n, 3))
    if awkward:
        u[0] = [0.0, 0.0, 1.0]                  # over the pole
        u[1] = [1.0, 0.0, 1e-9]                 # on the equator
    u /= np.sqrt(np.sum(u * u, axis=1))[:, None]
    return (6.371e6 + rng.uniform(2e4, 1.2e5, n))[:, None] * u


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bank_lift_partials(seed):
    rng = np.random.default_rng(seed)
    r = _positions(rng, NN, awkward=seed == 0)
    V = rng.normal(size=(NN, 3)) * rng.uniform(300, 8000, NN)[:, None]
    bank = rng.uniform(-np.pi / 2, np.pi / 2, NN)
    if seed == 0:
        bank[:2] = [np.pi / 2, -np.pi / 2]
    _run(BankLiftComp(num_nodes=NN), {"r": r, "v_rel": V, "bank": bank})


def test_bank_lift_geometry():
    rng = np.random.default_rng(5)
    r = _positions(rng, NN)
    V = rng.normal(size=(NN, 3)) * 7000.0
    bank = rng.uniform(-np.pi, np.pi, NN)
    l, fpa = bank_lift(r, V, bank)
    d = V / np.sqrt(np.sum(V * V, axis=1))[:, None]
    up = r / np.sqrt(np.sum(r * r, axis=1))[:, None]
    np.testing.assert_allclose(np.sum(l * l, axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(np.sum(l * d, axis=1), 0.0, atol=1e-14)
    # flight-path angle of the vehicle velocity -V
    np.testing.assert_allclose(fpa, np.arcsin(np.sum(up * -d, axis=1)), atol=1e-12)
    # the lift's vertical component is cos(bank) cos(fpa)
    np.testing.assert_allclose(np.sum(l * up, axis=1), np.cos(bank) * np.cos(fpa), atol=1e-12)


def test_bank_lift_east_at_equator():
    r = np.array([[6.5e6, 0.0, 0.0]] * 3)
    v_rel = np.array([[0.0, -7000.0, 0.0]] * 3)          # flying east (+y)
    l, fpa = bank_lift(r, v_rel, np.array([0.0, np.pi / 2, -np.pi / 2]))
    np.testing.assert_allclose(l, [[1, 0, 0], [0, 0, -1], [0, 0, 1]], atol=1e-15)   # up, right = south, north
    np.testing.assert_allclose(fpa, 0.0, atol=1e-15)


def test_polynomial_aero_against_dymos():
    from dymos.examples.shuttle_reentry.aerodynamics_comp import Aerodynamics
    rng = np.random.default_rng(3)
    alpha = rng.uniform(-0.5, 1.2, NN)
    ours = _run(PolynomialAeroComp(num_nodes=NN, cl_coeffs=CL, cd_coeffs=CD), {"alpha": alpha})
    p = om.Problem(name="test_entry_dymos_aero", reports=False)
    p.model.add_subsystem("a", Aerodynamics(num_nodes=NN), promotes=["*"])
    p.setup()
    p.set_val("alpha", alpha, units="rad")
    p.set_val("v", np.full(NN, 2.0))
    p.set_val("rho", np.full(NN, 1.0))
    p.run_model()
    qS = 0.5 * 2690.0 * 4.0
    np.testing.assert_allclose(ours.get_val("CL"), p.get_val("lift") / qS, rtol=1e-13)
    np.testing.assert_allclose(ours.get_val("CD"), p.get_val("drag") / qS, rtol=1e-13)


def test_betts_heating_against_dymos():
    from dymos.examples.shuttle_reentry.heating_comp import AerodynamicHeating
    rng = np.random.default_rng(4)
    vals = {"rho": rng.uniform(1e-6, 1e-2, NN), "airspeed": rng.uniform(500.0, 8000.0, NN),
            "alpha": rng.uniform(0.0, 0.8, NN)}
    ours = _run(BettsHeatingComp(num_nodes=NN, **HEAT), vals)
    p = om.Problem(name="test_entry_dymos_heat", reports=False)
    p.model.add_subsystem("h", AerodynamicHeating(num_nodes=NN), promotes=["*"])
    p.setup()
    p.set_val("rho", vals["rho"], units="kg/m**3")
    p.set_val("v", vals["airspeed"], units="m/s")
    p.set_val("alpha", vals["alpha"], units="rad")
    p.run_model()
    np.testing.assert_allclose(ours.get_val("heat_flux", units="Btu/ft**2/s"), p.get_val("q"), rtol=1e-12)


def test_load_factor_and_glide_eom():
    rng = np.random.default_rng(6)
    S = 249.9
    vals = {"CD": rng.uniform(0.05, 1.0, NN), "CL": rng.uniform(-0.3, 1.0, NN), "q": rng.uniform(1e2, 2e4, NN),
            "m": rng.uniform(5e4, 1e5, NN)}
    p = _run(LoadFactorComp(num_nodes=NN, reference_area=S), vals)
    n = vals["q"] * S * np.hypot(vals["CD"], vals["CL"]) / (vals["m"] * 9.80665)
    np.testing.assert_allclose(p.get_val("load_factor"), n, rtol=1e-14)
    d = rng.normal(size=(NN, 3))
    d /= np.sqrt(np.sum(d * d, axis=1))[:, None]
    l = np.cross(d, rng.normal(size=(NN, 3)))
    l /= np.sqrt(np.sum(l * l, axis=1))[:, None]
    vals.update(v=rng.normal(size=(NN, 3)) * 7e3, d=d, l=l, g=rng.normal(size=(NN, 3)))
    p = _run(GlideEOMComp(num_nodes=NN, reference_area=S), vals)
    zero = np.zeros(NN)
    a = acceleration(zero, np.zeros((NN, 3)), vals["m"], vals["CD"], vals["CL"], vals["q"], S, d, l, vals["g"])
    np.testing.assert_allclose(p.get_val("v_dot"), a, rtol=1e-14)
    np.testing.assert_allclose(p.get_val("r_dot"), vals["v"], rtol=0)
    # the sensed acceleration magnitude is the load factor
    f = p.get_val("v_dot") - vals["g"]
    np.testing.assert_allclose(np.sqrt(np.sum(f * f, axis=1)) / 9.80665, n, rtol=1e-12)


@pytest.mark.parametrize("omega", [0.0, 7.292115e-5])
def test_range_partials(omega):
    rng = np.random.default_rng(7)
    r0 = np.array([6.45e6, 0.0, 0.0])
    _run(RangeComp(num_nodes=NN, r0=r0, heading0=[0.0, 0.3, 1.0], omega=omega),
         {"r": _positions(rng, NN), "time": rng.uniform(0.0, 2500.0, NN)})


def test_range_values():
    R = 6.45e6
    lat, lon = np.radians([10.0, -20.0, 34.0]), np.radians([5.0, 75.0, 120.0])
    r = R * np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=1)
    # equatorial entry due east: crossrange = latitude, downrange = longitude change
    dr, cr, la, lo = range_angles(r, np.zeros(3), [R, 0.0, 0.0], [0.0, 1.0, 0.0], omega=0.0)
    np.testing.assert_allclose(cr, lat, atol=1e-14)
    np.testing.assert_allclose(dr, lon, atol=1e-14)
    np.testing.assert_allclose(la, lat, atol=1e-14)
    np.testing.assert_allclose(lo, lon, atol=1e-14)
    # a point fixed on the rotating Earth keeps its latitude, longitude and range angles
    w, t = 7.292115e-5, np.array([0.0, 800.0, 2400.0])
    c, s = np.cos(w * t), np.sin(w * t)
    p = r[0]
    r_eci = np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1], np.full(3, p[2])], axis=1)
    out = range_angles(r_eci, t, [R, 0.0, 0.0], [0.0, 1.0, 0.0], omega=w)
    for x in out:
        np.testing.assert_allclose(x, x[0], atol=1e-13)


def test_bad_options():
    for comp in (PolynomialAeroComp(num_nodes=2, cl_coeffs=CL), BettsHeatingComp(num_nodes=2, qa_coeffs=QA),
                 LoadFactorComp(num_nodes=2), GlideEOMComp(num_nodes=2), RangeComp(num_nodes=2, r0=[1.0, 0, 0])):
        p = om.Problem(name=f"test_entry_bad_{type(comp).__name__}", reports=False)
        p.model.add_subsystem("c", comp)
        with pytest.raises(ValueError, match="option '"):
            p.setup()
    with pytest.raises(ValueError, match="cl_coeffs"):
        PolynomialAeroComp(num_nodes=2, cl_coeffs=[1.0, float("nan")], cd_coeffs=CD)
    with pytest.raises(ValueError, match="option 'cd_coeffs' must be a sequence of numbers"):
        PolynomialAeroComp(num_nodes=2, cl_coeffs=CL, cd_coeffs=["a", 1.0])
    with pytest.raises(ValueError, match="qr_coeff"):
        BettsHeatingComp(num_nodes=2, qr_coeff=-1.0)
    p = om.Problem(name="test_entry_bad_heading", reports=False)
    p.model.add_subsystem("c", RangeComp(num_nodes=2, r0=[1.0, 0, 0], heading0=[2.0, 0, 0]))
    with pytest.raises(ValueError, match="RangeComp: option 'heading0'"):
        p.setup()


# ---------------------------------------------------------------------------------------------------------
# spherical-state glide
def _spherical_inputs(rng, n, awkward=False):
    vals = {"h": rng.uniform(2e4, 8e4, n), "v": rng.uniform(700.0, 7900.0, n), "gamma": rng.uniform(-0.4, 0.1, n),
            "psi": rng.uniform(-np.pi, np.pi, n), "lat": rng.uniform(-1.3, 1.3, n), "q": rng.uniform(1e2, 2e4, n),
            "CL": rng.uniform(-0.2, 1.0, n), "CD": rng.uniform(0.05, 0.9, n), "bank": rng.uniform(-1.6, 1.6, n),
            "m": rng.uniform(5e4, 1e5, n)}
    if awkward:
        vals["lat"][:2] = [1.5, -1.5]           # 4.6 deg from the poles
        vals["gamma"][2] = -1.5                 # nearly vertical descent
        vals["psi"][3], vals["bank"][3] = 0.0, 0.0
        vals["v"][4] = 50.0                     # slow
    return vals


@pytest.mark.parametrize("seed, omega", [(0, 0.0), (1, 7.292115e-5), (2, 7.292115e-5), (3, 1e-3)])
def test_spherical_glide_partials(seed, omega):
    vals = _spherical_inputs(np.random.default_rng(seed), NN, awkward=seed == 2)
    _run(SphericalGlideEOMComp(num_nodes=NN, reference_area=250.0, omega=omega), vals)


def test_spherical_glide_against_dymos():
    """omega = 0: Betts' equations as implemented by the Dymos shuttle example (US units, its constants)."""
    from dymos.examples.shuttle_reentry.flight_dynamics_comp import FlightDynamics
    rng = np.random.default_rng(8)
    vals = _spherical_inputs(rng, NN)
    vals["m"] = np.full(NN, 203000.0 * 4.4482216152605 / (32.174 * 0.3048))      # Dymos' w / g0 in kg
    S = 2690.0 * 0.3048 ** 2
    ours = _run(SphericalGlideEOMComp(num_nodes=NN, reference_area=S, radius=20902900.0 * 0.3048,
                                      mu=0.14076539e17 * 0.3048 ** 3), vals, partials=False)
    p = om.Problem(name="test_entry_dymos_fd", reports=False)
    p.model.add_subsystem("f", FlightDynamics(num_nodes=NN), promotes=["*"])
    p.setup()
    for k in ("gamma", "psi"):
        p.set_val(k, vals[k])
    p.set_val("theta", vals["lat"])
    p.set_val("beta", vals["bank"])
    p.set_val("h", vals["h"], units="m")
    p.set_val("v", vals["v"], units="m/s")
    to_lbf = unit_conversion("N", "lbf")[0]           # Dymos' 'lb' inputs hold pounds-force
    p.set_val("lift", vals["q"] * S * vals["CL"] * to_lbf)
    p.set_val("drag", vals["q"] * S * vals["CD"] * to_lbf)
    p.run_model()
    for ours_name, theirs, units in (("h_dot", "hdot", "ft/s"), ("v_dot", "vdot", "ft/s**2"),
                                     ("gamma_dot", "gammadot", "rad/s"), ("psi_dot", "psidot", "rad/s"),
                                     ("lat_dot", "thetadot", "rad/s"), ("lon_dot", "phidot", "rad/s")):
        np.testing.assert_allclose(ours.get_val(ours_name, units=units), p.get_val(theirs), rtol=2e-7,
                                   err_msg=ours_name)


def test_airdata_values_and_partials():
    rng = np.random.default_rng(9)
    vals = {"rho": rng.uniform(1e-6, 1.2, NN), "v": rng.uniform(10.0, 8000.0, NN), "sos": rng.uniform(270, 340, NN)}
    p = _run(AirdataComp(num_nodes=NN), vals)
    np.testing.assert_allclose(p.get_val("q"), 0.5 * vals["rho"] * vals["v"] ** 2, rtol=1e-15)
    np.testing.assert_allclose(p.get_val("mach"), vals["v"] / vals["sos"], rtol=1e-15)


@pytest.mark.parametrize("seed", [0, 1])
def test_great_circle_range(seed):
    """Partials, and the values equal RangeComp's (ECI position, non-rotating) for the same entry."""
    rng = np.random.default_rng(seed)
    lat0, lon0, hd0 = rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.uniform(-3, 3)
    vals = {"lat": rng.uniform(-1.4, 1.4, NN), "lon": rng.uniform(-3.1, 3.1, NN)}
    if seed == 0:
        vals["lat"][0], vals["lon"][0] = lat0, lon0            # at the entry point
    p = _run(GreatCircleRangeComp(num_nodes=NN, lat0=lat0, lon0=lon0, heading0=hd0), vals)

    def unit(la, lo):
        return np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
    east0 = np.array([-np.sin(lon0), np.cos(lon0), 0.0])
    north0 = np.array([-np.sin(lat0) * np.cos(lon0), -np.sin(lat0) * np.sin(lon0), np.cos(lat0)])
    r = 7e6 * unit(vals["lat"], vals["lon"])
    down, cross, _, _ = range_angles(r, np.zeros(NN), 7e6 * unit(lat0, lon0),
                                     np.sin(hd0) * east0 + np.cos(hd0) * north0, omega=0.0)
    np.testing.assert_allclose(p.get_val("downrange"), down, atol=1e-13)
    np.testing.assert_allclose(p.get_val("crossrange"), cross, atol=1e-13)
    d2, c2 = great_circle_range(vals["lat"], vals["lon"], lat0, lon0, hd0)
    np.testing.assert_allclose(d2, down, atol=1e-13)
    # an equatorial entry heading due east: crossrange = latitude, downrange = longitude change
    d3, c3 = great_circle_range(np.array([0.3]), np.array([0.5]), 0.0, 0.1, 0.5 * np.pi)
    assert c3[0] == pytest.approx(0.3, abs=1e-15) and d3[0] == pytest.approx(0.4, abs=1e-15)


def test_great_circle_range_defaults_are_an_equatorial_entry_heading_east():
    p = _run(GreatCircleRangeComp(num_nodes=2), {"lat": np.array([0.3, -0.2]), "lon": np.array([0.5, 1.1])})
    np.testing.assert_allclose(p.get_val("crossrange"), [0.3, -0.2], atol=1e-15)
    np.testing.assert_allclose(p.get_val("downrange"), [0.5, 1.1], atol=1e-15)


def test_spherical_bad_options():
    p = om.Problem(name="test_entry_bad_sph_eom", reports=False)
    p.model.add_subsystem("c", SphericalGlideEOMComp(num_nodes=2))
    with pytest.raises(ValueError, match="reference_area"):
        p.setup()
    with pytest.raises(ValueError, match="radius"):
        SphericalGlideEOMComp(num_nodes=2, reference_area=1.0, radius=-1.0)
    p = om.Problem(name="test_entry_bad_gc", reports=False)
    p.model.add_subsystem("c", GreatCircleRangeComp(num_nodes=2, lat0=2.0))
    with pytest.raises(ValueError, match="lat0"):
        p.setup()
