"""AscentODE: assembly for each physics choice, values against hand calculations, partials by complex step."""
import numpy as np
import openmdao.api as om
import pymsis
import pytest

from mdo_ascent import constants as C
from mdo_ascent.components.aero import ConstantAeroComp
from mdo_ascent.components.propulsion import combine_engines
from mdo_ascent.components.wind import representative_profile
from mdo_ascent.mission import Engine, ExponentialAtmosphere, LaunchSite, MsisOptions, Physics, Planet
from mdo_ascent.odes import AscentODE

from tests.partials import assert_partials_scaled

NN = 4
ENGINE = Engine("s1", propellant_mass=1.0e5, dry_mass=1.0e4, thrust=2.0e6, isp_vac=300.0, p_design=101325.0,
                exit_area=2.0)


def _prob(name, **opts):
    opts.setdefault("reference_area", 10.0)
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("ode", AscentODE(num_nodes=NN, **opts), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


def _set_states(p, seed=0, radius=C.WGS84_A):
    rng = np.random.default_rng(seed)
    direction = np.array([0.6, 0.3, 0.74]) + 0.05 * rng.normal(size=(NN, 3))
    direction /= np.sqrt(np.sum(direction ** 2, axis=1))[:, None]
    r = (radius + rng.uniform(1e3, 60e3, NN))[:, None] * direction
    v = np.cross([0.0, 0.0, C.WGS84_OMEGA], r) + rng.normal(scale=400.0, size=(NN, 3))
    u = direction + 0.2 * rng.normal(size=(NN, 3))
    u /= np.sqrt(np.sum(u ** 2, axis=1))[:, None]
    p.set_val("r", r)
    p.set_val("v", v)
    p.set_val("u", u)
    p.set_val("w", 1e-2 * rng.normal(size=(NN, 3)))
    p.set_val("m", rng.uniform(5e4, 2e5, NN))
    return r, v, u


PHYSICS = [
    Physics(gravity="spherical", atmosphere="exponential", wind=False, thrust_at_altitude=True, aero="analytic"),
    Physics(gravity="j2", atmosphere="exponential", wind=True, thrust_at_altitude=False, aero="constant"),
    Physics(gravity="j2", atmosphere="exponential", wind=True, thrust_at_altitude=True, aero="analytic"),
]


@pytest.mark.parametrize("k", range(len(PHYSICS)))
def test_partials_every_physics_choice(k):
    p = _prob(f"t_odes_partials_{k}", physics=PHYSICS[k], engine=combine_engines([ENGINE]),
              wind_profile=representative_profile(), orbit=True)
    _set_states(p, seed=k)
    p.run_model()
    data = p.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(data)
    for name in ("v_dot", "r_dot", "m_dot", "u_dot", "q", "alpha", "a_axial", "u_norm", "h_vec"):
        assert np.all(np.isfinite(p.get_val(name)))


def test_vacuum_values_against_hand_calculation():
    """Above the atmosphere (q ~ 0): v_dot = F u / m - mu r / |r|^3, m_dot = -F_vac / (g0 Isp), u_dot = w."""
    planet = Planet()
    p = _prob("t_odes_vacuum", engine=combine_engines([ENGINE]), planet=planet)
    r, v, u = _set_states(p, seed=3, radius=C.WGS84_A + 3.0e6)
    p.run_model()
    rmag = np.sqrt(np.sum(r * r, axis=1))
    m = p.get_val("m")
    f_vac = ENGINE.thrust + ENGINE.exit_area * ENGINE.p_design
    expected = f_vac * u / m[:, None] - planet.mu * r / rmag[:, None] ** 3
    assert np.allclose(p.get_val("v_dot"), expected, rtol=1e-9, atol=1e-9)
    assert np.allclose(p.get_val("m_dot"), -f_vac / (C.G0 * ENGINE.isp_vac), rtol=1e-12)
    assert np.allclose(p.get_val("u_dot"), p.get_val("w"))
    assert np.allclose(p.get_val("r_dot"), v)
    assert np.allclose(p.get_val("h"), rmag - planet.radius)
    assert np.allclose(p.get_val("u_norm"), 1.0)


def test_coast_and_constant_drag_values():
    """A coast (engine None): no thrust, no mass flow; drag = C_D q S along v_rel (Delta III model)."""
    atm = ExponentialAtmosphere(scale_height=7200.0)
    p = _prob("t_odes_coast", engine=None, physics=Physics(aero="constant"), cd=0.5, reference_area=4 * np.pi,
              atmosphere=atm)
    r, v, u = _set_states(p, seed=4)
    p.run_model()
    assert np.all(p.get_val("thrust") == 0.0) and np.all(p.get_val("m_dot") == 0.0)
    rmag = np.sqrt(np.sum(r * r, axis=1))
    rho = 1.225 * np.exp(-(rmag - C.WGS84_A) / 7200.0)
    v_rel = np.cross([0.0, 0.0, C.WGS84_OMEGA], r) - v
    drag = 0.5 * rho[:, None] * np.sqrt(np.sum(v_rel ** 2, axis=1))[:, None] * v_rel * 0.5 * 4 * np.pi
    expected = drag / p.get_val("m")[:, None] - C.WGS84_MU * r / rmag[:, None] ** 3
    assert np.allclose(p.get_val("v_dot"), expected, rtol=1e-8)


def test_aero_factory_replaces_the_aerodynamics():
    calls = []

    def factory(nn):
        calls.append(nn)
        return ConstantAeroComp(num_nodes=nn, cd=0.0, cl=0.0)

    p = _prob("t_odes_factory", engine=combine_engines([ENGINE]), aero_factory=factory)
    _set_states(p, seed=5)
    p.run_model()
    assert calls == [NN]
    assert np.allclose(p.get_val("CD"), 0.0)


def test_bad_options_raise_value_error_naming_the_option():
    with pytest.raises(ValueError, match="physics.gravity"):
        _prob("t_odes_bad_gravity", physics=Physics(gravity="newton"))
    with pytest.raises(ValueError, match="aero_factory"):
        _prob("t_odes_bad_kriging", physics=Physics(aero="kriging"))
    with pytest.raises(ValueError, match="launch"):
        _prob("t_odes_bad_msis", physics=Physics(atmosphere="msis"))


# ----------------------------------------------------------------- physics wiring: every choice, node values
# Each model choice of AscentODE against the model written out here (or pymsis called directly), at the nodes
# of the assembled ODE, to a tolerance far below the difference between the two choices: swapping a model,
# dropping an option on the way to its component or crossing two wires fails. A planet and an atmosphere
# that are not the defaults, so that every option must reach its component.
WIRING_PLANET = Planet(mu=3.95e14, radius=6.40e6, omega=8.0e-5, j2=2.0e-3)
WIRING_ATM = ExponentialAtmosphere(rho0=1.20, p0=1.0e5, scale_height=7000.0, temperature=290.0)
WIRING_MSIS = MsisOptions(date="2015-07-01T06:00:00", f107=90.0, f107a=110.0, ap=12.0)
WIRING_SITE = LaunchSite(latitude=np.radians(28.5), longitude=np.radians(-80.6))
WIRING_CD, WIRING_NOSE, WIRING_S = 0.37, 0.7, 9.0
TIGHT = 1e-10       # the regularisations: eps_v**2 / V**2 < 1e-11 for airspeeds above 300 m/s (airflow docstring)
WIRING = [  # each choice both ways, in combinations that also cross the other choices
    Physics(gravity="spherical", atmosphere="exponential", wind=False, thrust_at_altitude=True, aero="analytic"),
    Physics(gravity="j2", atmosphere="exponential", wind=True, thrust_at_altitude=False, aero="constant"),
    Physics(gravity="spherical", atmosphere="msis", wind=True, thrust_at_altitude=True, aero="constant"),
    Physics(gravity="j2", atmosphere="msis", wind=False, thrust_at_altitude=False, aero="analytic"),
]


def _by_hand_gravity(r, planet, model):
    """Point mass, plus J2 (Vallado eq. 8-30) written out per axis."""
    x, y, z = r.T
    rm = np.sqrt(x * x + y * y + z * z)
    g = -planet.mu * r / rm[:, None] ** 3
    if model == "j2":
        k = -1.5 * planet.j2 * planet.mu * planet.radius ** 2 / rm ** 5
        zr2 = 5.0 * z * z / rm ** 2
        g = g + np.stack([k * x * (1.0 - zr2), k * y * (1.0 - zr2), k * z * (3.0 - zr2)], axis=1)
    return g


def _by_hand_msis(h, site, ms):
    """pymsis called directly at the node altitudes: rho, p = n k T (species summed), T."""
    out = np.asarray(pymsis.calculate(np.datetime64(ms.date), np.degrees(site.longitude),
                                      np.degrees(site.latitude), h / 1e3, f107s=[ms.f107], f107as=[ms.f107a],
                                      aps=[[ms.ap] * 7], version="2.1"), dtype=float).reshape(-1, 11)
    n = np.nansum(out[:, 1:10], axis=1)                 # N2, O2, O, He, H, Ar, N, anomalous O, NO
    T = out[:, 10]
    return out[:, 0], n * 1.380649e-23 * T, T


def _by_hand_wind(r, h, profile):
    """Seed III.B: s(h) towards azimuth psi + 180 deg ('from' convention), in the local east/north frame."""
    zx = np.stack([-r[:, 1], r[:, 0], np.zeros(len(r))], axis=1)
    east = zx / np.sqrt(np.sum(zx * zx, axis=1))[:, None]
    north = np.cross(r / np.sqrt(np.sum(r * r, axis=1))[:, None], east)
    to = profile.direction(h) + np.pi
    return profile.speed(h)[:, None] * (np.sin(to)[:, None] * east + np.cos(to)[:, None] * north)


@pytest.mark.parametrize("k", range(len(WIRING)))
def test_every_physics_choice_is_wired(k, tmp_path, monkeypatch):
    monkeypatch.setenv("MDO_ASCENT_CACHE", str(tmp_path))
    phys, planet, atm, eng = WIRING[k], WIRING_PLANET, WIRING_ATM, combine_engines([ENGINE])
    profile = representative_profile()
    p = _prob(f"t_odes_wiring_{k}", physics=phys, planet=planet, engine=eng, atmosphere=atm, msis=WIRING_MSIS,
              launch=WIRING_SITE, wind_profile=profile, cd=WIRING_CD, nose_radius=WIRING_NOSE,
              reference_area=WIRING_S)
    r, v, u = _set_states(p, seed=30 + k, radius=planet.radius)
    p.run_model()
    m = p.get_val("m")
    got = {name: p.get_val(name) for name in ("h", "rho", "p", "T", "sos", "g", "v_air", "v_rel", "q", "mach",
                                              "alpha", "CD", "CL", "thrust", "mdot", "v_dot", "heat_flux")}

    h = np.sqrt(np.sum(r * r, axis=1)) - planet.radius
    exp_rho = atm.rho0 * np.exp(-h / atm.scale_height)
    if phys.atmosphere == "exponential":        # seed eqs. 15-16, isothermal at the mission's temperature
        rho, pres, T = exp_rho, atm.p0 * np.exp(-h / atm.scale_height), np.full(NN, atm.temperature)
        tol_atm = TIGHT
    else:   # table splines within 1e-5 of pymsis (MSISAtmosphereComp docstring; pymsis computes in float32)
        rho, pres, T = _by_hand_msis(h, WIRING_SITE, WIRING_MSIS)
        tol_atm = 3e-5
        assert np.all(np.abs(rho / exp_rho - 1.0) > 100 * tol_atm)     # the two models are told apart
    sos = np.sqrt(1.4 * pres / rho)             # gamma p / rho = gamma R T of the local gas
    g = _by_hand_gravity(r, planet, phys.gravity)
    if phys.gravity == "j2":
        assert np.max(np.abs(g - _by_hand_gravity(r, planet, "spherical"))) > 1e-4 * np.max(np.abs(g))
    v_air = planet.omega * np.stack([-r[:, 1], r[:, 0], np.zeros(NN)], axis=1)
    if phys.wind:
        wind = _by_hand_wind(r, h, profile)
        assert np.max(np.abs(wind)) > 1.0
        v_air = v_air + wind
    V = v_air - v
    speed = np.sqrt(np.sum(V * V, axis=1))
    d = V / speed[:, None]
    mach, alpha = speed / sos, np.arccos(-np.sum(u * d, axis=1))
    if phys.aero == "analytic":                 # seed eqs. 13-14
        CD = np.cos(alpha) * (0.4750 * mach**2 - 0.7127 * mach + 0.3049) / (mach**2 - 1.914 * mach + 1.042)
        CL = 80.0 * np.sin(alpha) * (49.50 * mach**2 + 0.1317 * mach + 46.08) / (
            mach**3 + 593.9 * mach**2 - 528.6 * mach + 962.1)
    else:
        CD, CL = np.full(NN, WIRING_CD), np.zeros(NN)
    f_vac = ENGINE.thrust + ENGINE.exit_area * ENGINE.p_design
    thrust = ENGINE.thrust + ENGINE.exit_area * (ENGINE.p_design - pres) if phys.thrust_at_altitude else \
        np.full(NN, ENGINE.thrust)
    q = 0.5 * rho * speed ** 2
    lift = u - np.sum(u * d, axis=1)[:, None] * d
    lift /= np.sqrt(np.sum(lift * lift, axis=1))[:, None]
    v_dot = (thrust[:, None] * u + (q * WIRING_S)[:, None] * (CD[:, None] * d + CL[:, None] * lift)) / m[:, None] + g
    heat = 1.7415e-4 * np.sqrt((rho + 1e-12) / WIRING_NOSE) * speed ** 3   # Sutton-Graves (NASA TR R-376), rho_eps

    expected = {"h": (h, TIGHT), "rho": (rho, tol_atm), "p": (pres, tol_atm), "T": (T, tol_atm),
                "sos": (sos, tol_atm), "g": (g, TIGHT), "v_air": (v_air, TIGHT), "v_rel": (V, TIGHT),
                "q": (q, tol_atm), "mach": (mach, tol_atm), "alpha": (alpha, TIGHT), "CD": (CD, tol_atm),
                "CL": (CL, tol_atm), "thrust": (thrust, tol_atm), "mdot": (np.full(NN, f_vac / (C.G0 * 300.0)), TIGHT),
                "v_dot": (v_dot, tol_atm), "heat_flux": (heat, tol_atm)}
    for name, (val, rtol) in expected.items():
        np.testing.assert_allclose(got[name], val, rtol=rtol, atol=1e-12 * np.max(np.abs(val)), err_msg=name)


# ------------------------------------------------------------------------------ stability rates (seed eq. 4)
@pytest.mark.parametrize("k", [0, 2])
def test_stability_rates_partials(k):
    p = _prob(f"t_odes_rates_partials_{k}", physics=PHYSICS[k], engine=combine_engines([ENGINE]),
              wind_profile=representative_profile(), stability_rates=True)
    _set_states(p, seed=10 + k)
    p.run_model()
    data = p.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(data)
    for name in ("h_dot", "sos_dot", "v_air_dot", "CL_mach", "CL_alpha", "CL_dot", "alpha_dot", "mach_dot"):
        assert np.all(np.isfinite(p.get_val(name)))


def test_stability_rates_match_the_directional_derivative_of_cl():
    """CL_dot = dCL/dy . y_dot: central difference of CL(y + s y_dot) in s (wind and analytic aero on)."""
    phys = PHYSICS[2]
    p = _prob("t_odes_rates_fd", physics=phys, engine=combine_engines([ENGINE]),
              wind_profile=representative_profile(), stability_rates=True)
    r, v, u = _set_states(p, seed=21)
    m, w = p.get_val("m").copy(), p.get_val("w").copy()
    p.run_model()
    rates = {key: p.get_val(f"{key}_dot").copy() for key in ("r", "v", "u")}
    cl_dot, h_dot = p.get_val("CL_dot").copy(), p.get_val("h_dot").copy()
    rmag = np.sqrt(np.sum(r * r, axis=1))
    assert np.allclose(h_dot, np.sum(r * v, axis=1) / rmag, rtol=1e-12)
    ds = 1e-3
    cls = []
    for sgn in (1.0, -1.0):
        p.set_val("r", r + sgn * ds * rates["r"])
        p.set_val("v", v + sgn * ds * rates["v"])
        p.set_val("u", u + sgn * ds * rates["u"])
        p.set_val("m", m)
        p.set_val("w", w)
        p.run_model()
        cls.append(p.get_val("CL").copy())
    fd = (cls[0] - cls[1]) / (2.0 * ds)
    assert np.allclose(cl_dot, fd, rtol=1e-5, atol=1e-9)
    assert np.max(np.abs(cl_dot)) > 1e-4               # not trivially zero


def test_stability_rates_off_by_default():
    p = _prob("t_odes_rates_off", engine=combine_engines([ENGINE]))
    p.final_setup()
    outs = {meta["prom_name"] for _, meta in p.model.list_outputs(out_stream=None, prom_name=True)}
    assert "CL_dot" not in outs and "h_dot" not in outs and "CL" in outs
