import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.gravity import GravityComp, gravity_accel, gravity_jacobian
from tests.components.test_geometry import _positions
from tests.partials import assert_partials_scaled

MU, R, J2 = C.WGS84_MU, C.WGS84_A, C.WGS84_J2


def _problem(name, nn, **opts):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("c", GravityComp(num_nodes=nn, **opts), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


def test_spherical_surface_value_hand_calc():
    p = _problem("grav_sph_value", 2)
    p.set_val("r", np.array([[R, 0.0, 0.0], [0.0, -R / np.sqrt(2.0), R / np.sqrt(2.0)]]))
    p.run_model()
    g = p.get_val("g")
    # mu / R^2 = 3.986004418e14 / 6378137^2 = 9.7982 m/s^2
    assert_allclose(np.sqrt(np.sum(g * g, -1)), [9.798, 9.798], atol=5e-4)
    assert_allclose(g[0], [-MU / R**2, 0.0, 0.0], rtol=1e-14)
    assert_allclose(g[1], MU / R**2 * np.array([0.0, 1.0, -1.0]) / np.sqrt(2.0), rtol=1e-14)


def test_j2_equator_and_pole_closed_form():
    g = gravity_accel(np.array([[R, 0.0, 0.0], [0.0, 0.0, R]]), "j2")
    g0 = MU / R**2
    # equator: -(mu/R^2)(1 + 3/2 J2) along -x; pole: -(mu/R^2)(1 - 3 J2) along -z
    assert_allclose(g[0], [-g0 * (1.0 + 1.5 * J2), 0.0, 0.0], rtol=1e-14)
    assert_allclose(g[1], [0.0, 0.0, -g0 * (1.0 - 3.0 * J2)], rtol=1e-14)
    # the J2 term is 1.5 J2 g0 = 0.0159 m/s^2 at the equator, 3 J2 g0 = 0.0318 at the pole
    assert_allclose(g[0, 0] - gravity_accel(np.array([R, 0.0, 0.0]))[0], -0.015912, atol=1e-5)


def test_j2_is_gradient_of_the_zonal_potential():
    # independent reference: U = -mu/r [1 - J2 (R/r)^2 P2(z/r)], g = -grad U by central differences
    def potential(x):
        rr = np.sqrt(np.sum(x * x))
        s = x[2] / rr
        return -MU / rr * (1.0 - J2 * (R / rr) ** 2 * 0.5 * (3.0 * s * s - 1.0))

    rng = np.random.default_rng(2)
    for x in _positions(rng, 5, 0.0, 500e3):
        dx = 1.0
        grad = np.array([(potential(x + dx * e) - potential(x - dx * e)) / (2 * dx) for e in np.eye(3)])
        assert_allclose(gravity_accel(x, "j2"), -grad, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("model", ["spherical", "j2"])
def test_gravity_partials(model):
    rng = np.random.default_rng(7 if model == "j2" else 8)
    nn = 6
    p = _problem(f"grav_partials_{model}", nn, model=model)
    for k in range(3):
        r = _positions(rng, nn, 0.0, 2000e3)
        r[0] = [0.0, 0.0, R + 100e3] if k == 0 else [1.0, -2.0, -(R + 5e3)]  # on / near the polar axis
        r[1] = [R + 1e3, 0.0, 0.0]                                          # equator
        p.set_val("r", r)
        p.run_model()
        data = p.check_partials(method="cs", out_stream=None)
        # Jacobian entries are ~1.5e-6 1/s^2: the tolerance must be relative
        assert_partials_scaled(data)


def test_jacobian_function_symmetric():
    # g is a gradient field, so dg/dr is symmetric
    r = _positions(np.random.default_rng(4), 10)
    for model in ("spherical", "j2"):
        jac = gravity_jacobian(r, model)
        assert_allclose(jac, np.swapaxes(jac, -1, -2), rtol=1e-12, atol=1e-20)


def test_bad_model_raises():
    with pytest.raises(ValueError, match="model"):
        gravity_accel(np.array([R, 0.0, 0.0]), "J3")
    p = om.Problem(name="grav_bad_model", reports=False)
    p.model.add_subsystem("c", GravityComp(num_nodes=1, model="oblate"))
    with pytest.raises(ValueError, match="model"):
        p.setup()


def test_mu_radius_options():
    # Delta III benchmark style constants via options
    mu, radius = 3.986012e14, 6378145.0
    p = _problem("grav_opts", 1, model="j2", mu=mu, radius=radius, j2=1.0826e-3)
    p.set_val("r", np.array([[radius, 0.0, 0.0]]))
    p.run_model()
    assert_allclose(p.get_val("g")[0, 0], -mu / radius**2 * (1.0 + 1.5 * 1.0826e-3), rtol=1e-14)
