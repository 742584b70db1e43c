import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.geometry import (AltitudeComp, VectorNormComp, altitude, altitude_rate,
                                            block_diag_pattern, local_frame, local_frame_hessian,
                                            local_frame_jacobian)

from tests.partials import assert_partials_scaled


def _positions(rng, nn, h_lo=0.0, h_hi=30e3, lat_max=np.pi / 2):
    lat = rng.uniform(-lat_max, lat_max, nn)
    lon = rng.uniform(-np.pi, np.pi, nn)
    rad = C.WGS84_A + rng.uniform(h_lo, h_hi, nn)
    return rad[:, None] * np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], -1)


def _problem(name, nn, **opts):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("c", AltitudeComp(num_nodes=nn, **opts), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


def test_altitude_values_hand_calc():
    p = _problem("geom_values", 3)
    p.set_val("r", np.array([[C.WGS84_A + 1000.0, 0.0, 0.0],
                             [0.0, 0.0, -(C.WGS84_A + 250e3)],
                             [3.0e6, 4.0e6, 12.0e6]]))
    p.run_model()
    assert_allclose(p.get_val("h"), [1000.0, 250e3, 13.0e6 - C.WGS84_A], rtol=0, atol=1e-8)
    assert_allclose(altitude(np.array([3.0, 4.0, 12.0]), radius=10.0), 3.0)  # the plain function


def test_altitude_radius_option_and_validation():
    p = _problem("geom_radius", 1, radius=6378145.0)  # Delta III benchmark radius
    p.set_val("r", np.array([[0.0, 6378145.0 + 5.0, 0.0]]))
    p.run_model()
    assert_allclose(p.get_val("h"), [5.0], atol=1e-8)
    with pytest.raises(ValueError, match="radius"):
        AltitudeComp(num_nodes=1, radius=-1.0)


def test_altitude_partials():
    rng = np.random.default_rng(11)
    nn = 7
    p = _problem("geom_partials", nn)
    for k in range(3):
        r = _positions(rng, nn, 0.0, 300e3)
        if k == 2:
            r[0] = [0.0, 0.0, C.WGS84_A + 10.0]  # on the polar axis
        p.set_val("r", r)
        p.run_model()
        data = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(data)


def test_block_diag_pattern_matches_dense_layout():
    nn, n_out, n_in = 4, 3, 2
    rows, cols = block_diag_pattern(nn, n_out, n_in)
    jac = np.arange(nn * n_out * n_in, dtype=float).reshape(nn, n_out, n_in) + 1.0
    dense = np.zeros((nn * n_out, nn * n_in))
    dense[rows, cols] = jac.ravel()
    for k in range(nn):
        assert_allclose(dense[k * n_out:(k + 1) * n_out, k * n_in:(k + 1) * n_in], jac[k])
    assert np.count_nonzero(dense) == jac.size


def test_local_frame_orthonormal_and_oriented():
    # at (R, 0, 0): east = +y, north = +z, up = +x
    e, n, u = local_frame(np.array([[C.WGS84_A, 0.0, 0.0]]))
    assert_allclose(e, [[0.0, 1.0, 0.0]], atol=1e-12)
    assert_allclose(n, [[0.0, 0.0, 1.0]], atol=1e-12)
    assert_allclose(u, [[1.0, 0.0, 0.0]], atol=1e-15)
    rng = np.random.default_rng(3)
    r = _positions(rng, 50, lat_max=np.radians(89.0))
    e, n, u = local_frame(r)
    for a in (e, n, u):
        assert_allclose(np.sum(a * a, -1), 1.0, atol=1e-12)
    assert_allclose(np.sum(e * n, -1), 0.0, atol=1e-12)
    assert_allclose(np.sum(e * u, -1), 0.0, atol=1e-12)
    assert_allclose(np.cross(e, n), u, atol=1e-12)   # right-handed E, N, U
    # finite on the polar axis
    e, n, u = local_frame(np.array([[0.0, 0.0, C.WGS84_A]]))
    de, dn = local_frame_jacobian(np.array([[0.0, 0.0, C.WGS84_A]]))
    for a in (e, n, de, dn):
        assert np.all(np.isfinite(a))


def test_local_frame_jacobian_complex_step():
    rng = np.random.default_rng(5)
    r = _positions(rng, 20)
    r[0] = [3.0, -2.0, C.WGS84_A]  # a few metres from the polar axis
    de, dn = local_frame_jacobian(r)
    step = 1e-30
    for j in range(3):
        rc = r.astype(complex)
        rc[:, j] += 1j * step
        e, n, _ = local_frame(rc)
        assert_allclose(np.imag(e) / step, de[..., j], rtol=1e-10, atol=1e-14)
        assert_allclose(np.imag(n) / step, dn[..., j], rtol=1e-10, atol=1e-14)


def test_altitude_rate_off_by_default():
    p = _problem("geom_rate_off", 2)
    assert [n for n, _ in p.model.c.list_outputs(out_stream=None)] == ["h"]
    assert [n for n, _ in p.model.c.list_inputs(out_stream=None)] == ["r"]


def test_altitude_rate_values_hand_calc_and_finite_difference():
    p = _problem("geom_rate_values", 3, output_rate=True)
    r = np.array([[C.WGS84_A + 1000.0, 0.0, 0.0], [3.0e6, 4.0e6, 12.0e6], [3.0e6, 4.0e6, 12.0e6]])
    v = np.array([[120.0, 7000.0, -5.0], [13.0, 0.0, 0.0], [4.0, -3.0, 0.0]])
    p.set_val("r", r)
    p.set_val("v", v)
    p.run_model()
    # radial component by hand: 120; (3,4,12)/13 . (13,0,0) = 3; (4,-3,0) is horizontal there: 0
    assert_allclose(p.get_val("h_dot"), [120.0, 3.0, 0.0], rtol=1e-14, atol=1e-12)
    # total derivative of h along r(t) = r0 + v t (central difference)
    dt = 0.1                     # truncation ~ dt^2 h'''/6 ~ 1e-6 m/s, roundoff ~ 1e-9 m / dt
    fd = (altitude(r + v * dt) - altitude(r - v * dt)) / (2.0 * dt)
    assert_allclose(altitude_rate(r, v), fd, rtol=0, atol=1e-6)


def test_altitude_rate_partials():
    rng = np.random.default_rng(12)
    nn = 7
    p = _problem("geom_rate_partials", nn, output_rate=True)
    for k in range(3):
        r = _positions(rng, nn, 0.0, 300e3)
        if k == 2:
            r[0] = [0.0, 0.0, C.WGS84_A + 10.0]  # on the polar axis
        p.set_val("r", r)
        p.set_val("v", rng.normal(0.0, 3000.0, (nn, 3)))
        p.run_model()
        data = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(data)


def test_local_frame_hessian_complex_step():
    rng = np.random.default_rng(6)
    r = _positions(rng, 20)
    r[0] = [3.0, -2.0, C.WGS84_A]  # a few metres from the polar axis
    h_e, h_n = local_frame_hessian(r)
    assert_allclose(h_e, np.swapaxes(h_e, -1, -2), rtol=1e-12, atol=1e-20)
    assert_allclose(h_n, np.swapaxes(h_n, -1, -2), rtol=1e-12, atol=1e-20)
    step = 1e-30
    for k in range(3):
        rc = r.astype(complex)
        rc[:, k] += 1j * step
        de, dn = local_frame_jacobian(rc)
        scale = 1.0 / np.sum(r * r, axis=1)[:, None, None]          # natural size of the Hessian, 1/m^2
        assert_allclose(np.imag(de) / step, h_e[..., k], rtol=1e-9, atol=1e-9 * scale.max())
        assert_allclose(np.imag(dn) / step, h_n[..., k], rtol=1e-9, atol=1e-9 * scale.max())


# ------------------------------------------------------------------------------------------ VectorNormComp
def _norm_problem(name, nn, **opts):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("c", VectorNormComp(num_nodes=nn, **opts), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


def test_vector_norm_values_and_partials():
    rng = np.random.default_rng(7)
    nn = 6
    p = _norm_problem("t_geom_norm", nn)
    for scale in (1.0, 1e-3, 1e4):
        u = scale * rng.normal(size=(nn, 3))
        u[0] = [0.0, 0.0, scale]                     # one axis-aligned vector
        p.set_val("u", u)
        p.run_model()
        assert_allclose(p.get_val("u_norm"), np.linalg.norm(u, axis=1), rtol=1e-14)
        data = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(data)


def test_vector_norm_names_units_and_zero_vector():
    p = _norm_problem("t_geom_norm_named", 3, vec_name="v", norm_name="speed", units="m/s")
    v = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0], [1.0, 2.0, 2.0]])
    p.set_val("v", v, units="km/s")
    p.run_model()
    assert_allclose(p.get_val("speed", units="km/s"), [5.0, 0.0, 3.0], rtol=1e-14)
    J = p.compute_totals(of=["speed"], wrt=["v"])["speed", "v"]
    assert np.all(np.isfinite(J)) and np.all(J[1] == 0.0)
    with pytest.raises(ValueError, match="vec_name"):
        _norm_problem("t_geom_norm_bad", 2, vec_name="x", norm_name="x")
