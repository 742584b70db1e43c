import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent.components.stability import StabilityComp, pulse_integral

from tests.partials import assert_partials_scaled


def _fine_reference(t, f, tau, n_fine=200001):
    """Brute-force integral of the held-end piecewise-linear interpolant."""
    out = []
    for tk in t:
        x = np.linspace(tk - tau / 2, tk + tau / 2, n_fine)
        y = np.interp(x, t, f)            # np.interp holds the end values, like the component
        out.append(np.trapezoid(y, x))
    return np.array(out)


def test_constant_and_linear_are_exact():
    t = np.linspace(0.0, 10.0, 11)
    I, _, _ = pulse_integral(t, np.full(11, 3.0), 2.0)
    assert_allclose(I, 6.0, rtol=1e-14)
    f = 2.0 * t + 1.0
    I, _, _ = pulse_integral(t, f, 2.0)
    # interior windows: exact integral of a line is tau * f(t_k)
    assert_allclose(I[1:-1], 2.0 * f[1:-1], rtol=1e-14)
    # first window: held value f(0)=1 on [-1, 0], the line on [0, 1]
    assert_allclose(I[0], 1.0 + 2.0, rtol=1e-14)


def test_matches_brute_force_on_irregular_nodes_with_duplicates():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 20.0, 25))
    t = np.insert(t, 10, t[9])            # a repeated node, as at a Radau segment boundary
    f = np.sin(t) ** 2 + 0.2 * t
    f[10] = f[9]
    for tau in (0.3, 2.0, 7.5, 40.0):
        I, _, _ = pulse_integral(t, f, tau)
        assert_allclose(I, _fine_reference(t, f, tau), rtol=1e-7, atol=1e-9)


def test_two_and_three_nodes_by_hand():
    """One interval [0, 2] with f = 1 -> 3, tau = 2: the window at t = 0 holds 1 on [-1, 0] and follows the line
    to f(1) = 2 (1 + 1.5); at t = 2: 2.5 + 3. Three nodes, f = 1, 3, 3 at t = 0, 2, 4: at t = 2, 2.5 + 3."""
    I, _, _ = pulse_integral(np.array([0.0, 2.0]), np.array([1.0, 3.0]), 2.0)
    assert_allclose(I, [2.5, 5.5], rtol=1e-14)
    I, _, _ = pulse_integral(np.array([0.0, 2.0, 4.0]), np.array([1.0, 3.0, 3.0]), 2.0)
    assert_allclose(I, [2.5, 5.5, 6.0], rtol=1e-14)


def test_window_narrower_than_spacing_tends_to_instantaneous():
    t = np.linspace(0.0, 100.0, 21)       # 5 s spacing
    f = 1.0 + np.cos(t / 20.0)
    I, _, _ = pulse_integral(t, f, 1e-3)
    assert_allclose(I / 1e-3, f, rtol=1e-6, atol=1e-5)  # kinks of the interpolant: O(tau * slope jump)


def _problem(nn, name, **opts):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("stab", StabilityComp(num_nodes=nn, **opts), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_partials(seed):
    rng = np.random.default_rng(seed)
    nn = 16
    t = np.sort(rng.uniform(0.0, 30.0, nn))
    t[6] = t[5]                            # duplicate node
    p = _problem(nn, f"stab_partials_{seed}", tau=2.0 + seed, reference_area=10.52,
                 delta_max=np.radians(6.0), lcp_over_lg=0.3)
    p.set_val("time", t)
    p.set_val("q", rng.uniform(0.0, 40e3, nn))
    cl_dot = rng.normal(0.0, 0.05, nn)
    cl_dot[3] = 0.0                        # sign change of dC_L/dt: |.| smoothed
    p.set_val("CL_dot", cl_dot)
    p.set_val("thrust", rng.uniform(2.0e6, 3.3e6, nn))
    p.run_model()
    cpd = p.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)


def test_value_against_hand_calculation():
    # constant q |dCL/dt| = 20e3 Pa * 0.01 1/s = 200 Pa/s over tau = 2 s -> 400 Pa
    nn = 5
    p = _problem(nn, "stab_value", tau=2.0, reference_area=10.0, delta_max=np.radians(30.0), lcp_over_lg=0.5)
    p.set_val("time", np.linspace(0.0, 8.0, nn))
    p.set_val("q", np.full(nn, 20e3))
    p.set_val("CL_dot", np.full(nn, -0.01))
    p.set_val("thrust", np.full(nn, 1.0e6))
    p.run_model()
    # W = S/(F sin delta) * lcp/lg * 400 = 10/(1e6*0.5)*0.5*400 = 4e-3
    assert_allclose(p.get_val("W"), 4e-3, rtol=1e-8)  # eps smoothing: 5e-9


@pytest.mark.parametrize("key,val", [("tau", 0.0), ("reference_area", -1.0), ("delta_max", 2.0)])
def test_bad_options(key, val):
    opts = dict(tau=2.0, reference_area=10.0, delta_max=0.1, lcp_over_lg=0.3)
    opts[key] = val
    with pytest.raises(ValueError, match=key):
        _problem(4, f"stab_bad_{key}", **opts)


# --- LiftRateComp: dC_L/dt by the chain rule --------------------------------------------------------

from mdo_ascent.components.stability import LiftRateComp, lift_rate  # noqa: E402


def _trajectory(t):
    """A smooth made-up flight: relative air velocity, thrust direction and speed of sound vs time."""
    t = np.atleast_1d(t)
    V = np.stack([-300.0 - 40.0 * t + 5.0 * np.sin(t), 20.0 * np.cos(0.7 * t), -100.0 - 30.0 * t], axis=1)
    Vd = np.stack([-40.0 + 5.0 * np.cos(t), -14.0 * np.sin(0.7 * t), -30.0 + 0.0 * t], axis=1)
    ang = 0.3 + 0.1 * t
    u = np.stack([np.cos(ang), 0.2 * np.sin(0.5 * t), np.sin(ang)], axis=1) * (1.0 + 0.01 * t)[:, None]
    w = np.stack([-0.1 * np.sin(ang), 0.1 * np.cos(0.5 * t), 0.1 * np.cos(ang)], axis=1) * (1.0 + 0.01 * t)[:, None] \
        + 0.01 * u / (1.0 + 0.01 * t)[:, None]
    a = 340.0 - 2.0 * t
    ad = -2.0 + 0.0 * t
    return V, Vd, u, w, a, ad


def _cl(M, alpha):
    return 0.3 * np.sin(alpha) * (1.0 + 0.1 * M**2), 0.06 * np.sin(alpha) * M, 0.3 * np.cos(alpha) * (1.0 + 0.1 * M**2)


def _mach_alpha(V, u, eps_v=1e-3):
    A = np.sqrt(np.sum(V * V, axis=1) + eps_v**2)
    d = V / A[:, None]
    uh = u / np.sqrt(np.sum(u * u, axis=1))[:, None]
    c = -np.sum(uh * d, axis=1)
    up = uh + c[:, None] * d
    return A, np.arctan2(np.sqrt(np.sum(up * up, axis=1)), c)


def test_lift_rate_matches_finite_difference_along_a_fixed_trajectory():
    t = np.linspace(0.5, 9.0, 7)
    V, Vd, u, w, a, ad = _trajectory(t)
    A, alpha = _mach_alpha(V, u)
    M = A / a
    _, CLM, CLa = _cl(M, alpha)
    mach_dot, alpha_dot, cl_dot = lift_rate(V, Vd, u, w, a, ad, CLM, CLa, 1e-3, 1e-6)
    h = 1e-5

    def along(tt):
        Vx, _, ux, _, ax, _ = _trajectory(tt)
        Ax, alx = _mach_alpha(Vx, ux)
        return Ax / ax, alx, _cl(Ax / ax, alx)[0]

    Mp, ap_, CLp = along(t + h)
    Mm, am, CLm = along(t - h)
    assert_allclose(mach_dot, (Mp - Mm) / (2 * h), rtol=1e-6)
    assert_allclose(alpha_dot, (ap_ - am) / (2 * h), rtol=1e-6)
    assert_allclose(cl_dot, (CLp - CLm) / (2 * h), rtol=1e-6)


@pytest.mark.parametrize("seed", [0, 1])
def test_lift_rate_partials(seed):
    rng = np.random.default_rng(seed)
    nn = 6
    t = rng.uniform(0.0, 10.0, nn)
    V, Vd, u, w, a, ad = _trajectory(t)
    p = om.Problem(name=f"liftrate_partials_{seed}", reports=False)
    p.model.add_subsystem("lr", LiftRateComp(num_nodes=nn), promotes=["*"])
    p.setup(force_alloc_complex=True)
    p.set_val("v_rel", V)
    p.set_val("v_air_dot", Vd + rng.normal(0.0, 3.0, (nn, 3)))
    p.set_val("v_dot", rng.normal(0.0, 3.0, (nn, 3)))
    p.set_val("u", u)
    p.set_val("w", w)
    p.set_val("sos", a)
    p.set_val("sos_dot", ad)
    p.set_val("CL_mach", rng.normal(0.0, 0.1, nn))
    p.set_val("CL_alpha", rng.uniform(0.5, 3.0, nn))
    p.run_model()
    cpd = p.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)


# --- the real components chained along a fixed trajectory ---------------------------------------------

from mdo_ascent import constants as C  # noqa: E402
from mdo_ascent.components.aero import AnalyticAeroComp  # noqa: E402
from mdo_ascent.components.airflow import RelativeAirflowComp  # noqa: E402
from mdo_ascent.components.atmosphere import ExponentialAtmosphereComp, MSISAtmosphereComp  # noqa: E402
from mdo_ascent.components.geometry import AltitudeComp  # noqa: E402
from mdo_ascent.components.wind import WindComp, representative_profile  # noqa: E402


def _ascent(t):
    """A fixed ascent-like trajectory: r(t) cubic in t (so v_dot = a0 + j t exactly) from 6 km above Cape
    Canaveral, climbing through the jet of the representative wind profile, and a thrust direction u(t)
    (not unit length) pitching over in the up-east plane with a small out-of-plane wobble; w = du/dt."""
    t = np.atleast_1d(t)[:, None]
    lat = np.radians(28.5)
    up = np.array([np.cos(lat), 0.0, np.sin(lat)])
    east = np.array([0.0, 1.0, 0.0])
    north = np.cross(up, east)
    r0 = (C.WGS84_A + 6e3) * up
    v0 = 300.0 * up + (C.WGS84_OMEGA * C.WGS84_A * np.cos(lat) + 150.0) * east + 20.0 * north
    a0 = 12.0 * up + 14.0 * east - 1.0 * north
    jerk = 0.3 * up + 0.2 * east + 0.05 * north
    r = r0 + v0 * t + 0.5 * a0 * t**2 + jerk * t**3 / 6.0
    v = v0 + a0 * t + 0.5 * jerk * t**2
    v_dot = a0 + jerk * t
    th, thd = 0.35 + 0.012 * t, 0.012
    ph, phd = 0.05 * np.sin(0.4 * t), 0.02 * np.cos(0.4 * t)
    sc, scd = 1.0 + 0.002 * t, 0.002
    dirn = np.cos(th) * up + np.sin(th) * east + ph * north
    ddirn = thd * (-np.sin(th) * up + np.cos(th) * east) + phd * north
    return r, v, v_dot, sc * dirn, scd * dirn + sc * ddirn


def _chain_problem(nn, name, atmosphere):
    p = om.Problem(name=name, reports=False)
    m = p.model
    m.add_subsystem("alt", AltitudeComp(num_nodes=nn, output_rate=True), promotes=["*"])
    m.add_subsystem("atm", atmosphere, promotes_inputs=["h", "h_dot"], promotes_outputs=["rho", "sos", "sos_dot"])
    m.add_subsystem("wind", WindComp(num_nodes=nn, profile=representative_profile(), output_rate=True),
                    promotes=["*"])
    m.add_subsystem("air", RelativeAirflowComp(num_nodes=nn), promotes=["*"])
    m.add_subsystem("aero", AnalyticAeroComp(num_nodes=nn, output_cl_derivatives=True), promotes=["*"])
    m.add_subsystem("lr", LiftRateComp(num_nodes=nn), promotes=["*"])
    p.setup()
    return p


def _set_trajectory(p, t):
    r, v, v_dot, u, w = _ascent(t)
    for name, val in (("r", r), ("v", v), ("v_dot", v_dot), ("u", u), ("w", w)):
        p.set_val(name, val)
    p.run_model()


@pytest.mark.parametrize("model", ["exponential", "msis"])
def test_cl_dot_of_the_real_chain_matches_finite_difference_in_time(model, tmp_path):
    """CL_dot from LiftRateComp fed by the rate outputs of AltitudeComp -> atmosphere -> WindComp ->
    RelativeAirflowComp -> AnalyticAeroComp, against a central difference in time of the CL that the same
    chain computes along the trajectory (with one Richardson step: the wind jet is sharp)."""
    t = np.linspace(0.0, 40.0, 9)            # 6 km to ~26 km: the jet at 11.5 km and the upper blend band
    nn = t.size
    atm = (ExponentialAtmosphereComp(num_nodes=nn, output_rate=True) if model == "exponential" else
           MSISAtmosphereComp(num_nodes=nn, output_rate=True, latitude_deg=28.5, longitude_deg=-80.6,
                              cache_dir=str(tmp_path)))
    p = _chain_problem(nn, f"cl_dot_chain_{model}", atm)
    _set_trajectory(p, t)
    cl_dot = p.get_val("CL_dot").copy()
    h = p.get_val("h")
    assert h[0] == pytest.approx(6e3) and h[-1] > 22e3
    alpha = p.get_val("alpha", units="deg")
    assert np.all((alpha > 0.5) & (alpha < 30.0))
    if model == "msis":
        assert np.max(np.abs(p.get_val("sos_dot"))) > 0.5          # the sos rate matters here

    def cl_at(dt):
        _set_trajectory(p, t + dt)
        return p.get_val("CL").copy()

    dt = 2e-3
    fd1 = (cl_at(dt) - cl_at(-dt)) / (2.0 * dt)
    fd2 = (cl_at(2.0 * dt) - cl_at(-2.0 * dt)) / (4.0 * dt)
    fd = (4.0 * fd1 - fd2) / 3.0
    assert_allclose(cl_dot, fd, rtol=1e-7, atol=1e-9)         # measured: 1.5e-9 relative
    assert np.max(np.abs(cl_dot)) > 1e-2

    # the test can fail: leaving out the wind part of v_air_dot (planet rotation only) changes CL_dot a lot
    _set_trajectory(p, t)
    v, v_dot = p.get_val("v"), p.get_val("v_dot")
    rotation_only = C.WGS84_OMEGA * np.stack([-v[:, 1], v[:, 0], np.zeros(nn)], -1)
    _, _, cl_dot_no_wind = lift_rate(p.get_val("v_rel"), rotation_only - v_dot, p.get_val("u"), p.get_val("w"),
                                     p.get_val("sos"), p.get_val("sos_dot"), p.get_val("CL_mach"),
                                     p.get_val("CL_alpha"), 1e-3, 1e-6)
    assert_allclose(lift_rate(p.get_val("v_rel"), p.get_val("v_air_dot") - v_dot, p.get_val("u"),
                              p.get_val("w"), p.get_val("sos"), p.get_val("sos_dot"), p.get_val("CL_mach"),
                              p.get_val("CL_alpha"), 1e-3, 1e-6)[2], cl_dot, rtol=1e-14)
    assert np.max(np.abs(cl_dot_no_wind - fd)) > 1e-2 * np.max(np.abs(fd))
