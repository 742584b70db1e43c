"""AscentODE: assembly for each physics choice, values against hand calculations, partials by complex step."""
import numpy as np
import openmdao.api as om
import pytest

from mdo_ascent import constants as C
from mdo_ascent.components.aero import ConstantAeroComp
from mdo_ascent.components.propulsion import combine_engines
from mdo_ascent.components.wind import representative_profile
from mdo_ascent.mission import Engine, ExponentialAtmosphere, LaunchSite, Physics, Planet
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


def test_msis_atmosphere_is_wired():
    pytest.importorskip("pymsis")
    site = LaunchSite(latitude=np.radians(39.53), longitude=np.radians(-119.81))
    p = _prob("t_odes_msis", physics=Physics(atmosphere="msis"), launch=site, engine=combine_engines([ENGINE]))
    _set_states(p, seed=6)
    p.run_model()
    rho = p.get_val("rho")
    assert np.all(rho > 0.0) and np.all(rho < 1.3)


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
