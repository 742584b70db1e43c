import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.orbit import OrbitalElementsComp, _orbit, elements_from_rv, rv_from_elements

from tests.partials import assert_partials_scaled

MU = C.WGS84_MU
SMOOTH = ("h_vec", "e_vec", "r_mag", "v_mag", "fpa", "energy")
ANGLES = ("raan", "argp", "ta")


def _angle_diff(a, b):
    """a - b wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def _random_elements(rng, n, e_range=(0.01, 0.9), i_range=(0.05, np.pi - 0.05)):
    a = rng.uniform(6.6e6, 4.2e7, n)
    e = rng.uniform(*e_range, n)
    i = rng.uniform(*i_range, n)
    raan, argp, ta = (rng.uniform(0.0, 2.0 * np.pi, n) for _ in range(3))
    return a, e, i, raan, argp, ta


def _problem(name, r, v):
    prob = om.Problem(name=name, reports=False)
    prob.model.add_subsystem("orb", OrbitalElementsComp(num_nodes=len(r)), promotes=["*"])
    prob.setup(force_alloc_complex=True)
    prob.set_val("r", r, units="m")
    prob.set_val("v", v, units="m/s")
    prob.run_model()
    return prob


def test_vallado_example_2_5():
    """Vallado, Fundamentals of Astrodynamics and Applications, 4th ed., Example 2-5 (km, km/s)."""
    r = np.array([6524.834, 6862.875, 6448.296])
    v = np.array([4.901327, 5.533756, -1.976341])
    el = elements_from_rv(r, v, mu=398600.4418)
    assert_allclose(el["p"], 11067.790, rtol=1e-6)
    assert_allclose(el["a"], 36127.343, rtol=1e-6)
    assert_allclose(el["e"], 0.832853, atol=1e-6)
    deg = np.degrees
    assert_allclose(deg(el["i"]), 87.870, atol=2e-3)
    assert_allclose(deg(el["raan"]), 227.898, atol=1e-3)
    assert_allclose(deg(el["argp"]), 53.38, atol=1e-2)
    assert_allclose(deg(el["ta"]), 92.335, atol=1e-3)

    # the component, in SI, gives the same
    prob = om.Problem(name="orb_vallado", reports=False)
    prob.model.add_subsystem("orb", OrbitalElementsComp(num_nodes=1, mu=398600.4418e9), promotes=["*"])
    prob.setup()
    prob.set_val("r", r[None, :], units="km")
    prob.set_val("v", v[None, :], units="km/s")
    prob.run_model()
    assert_allclose(prob.get_val("a", units="km"), [el["a"]], rtol=1e-12)
    for name in ("e", "i", *ANGLES):
        assert_allclose(prob.get_val(name), [el[name]], rtol=1e-12)


def test_hand_quadrants():
    """Angles come back in the right quadrant, including raan/argp/ta in (180, 360) deg and retrograde."""
    cases = np.radians([[30.0, 200.0, 300.0, 350.0],    # i, raan, argp, ta
                        [150.0, 359.0, 181.0, 185.0],
                        [95.0, 91.0, 271.0, 1.0],
                        [10.0, 5.0, 89.0, 179.0]])
    for i, raan, argp, ta in cases:
        r, v = rv_from_elements(8.0e6, 0.2, i, raan, argp, ta, MU)
        el = elements_from_rv(r, v, MU)
        assert_allclose([el["a"], el["e"]], [8.0e6, 0.2], rtol=1e-12)
        assert_allclose([el["i"], el["raan"], el["argp"], el["ta"]], [i, raan, argp, ta], rtol=1e-11)


def test_smooth_set_independent_formulas():
    rng = np.random.default_rng(3)
    r, v = rv_from_elements(*_random_elements(rng, 20), MU)
    el = elements_from_rv(r, v, MU)
    rm, vm = np.sqrt(np.sum(r * r, 1)), np.sqrt(np.sum(v * v, 1))
    assert_allclose(el["h_vec"], np.cross(r, v), rtol=1e-14)
    assert_allclose(el["r_mag"], rm, rtol=1e-15)
    assert_allclose(el["v_mag"], vm, rtol=1e-15)
    assert_allclose(el["fpa"], np.arcsin(np.sum(r * v, 1) / (rm * vm)), atol=1e-12)
    assert_allclose(el["energy"], 0.5 * vm**2 - MU / rm, rtol=1e-12)
    e_vec = np.cross(v, np.cross(r, v)) / MU - r / rm[:, None]
    assert_allclose(el["e_vec"], e_vec, atol=1e-14)
    assert_allclose(el["e"], np.linalg.norm(e_vec, axis=1), rtol=1e-12)
    # i and the textbook arccos form agree
    h = np.cross(r, v)
    assert_allclose(el["i"], np.arccos(h[:, 2] / np.linalg.norm(h, axis=1)), atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_round_trip_all_quadrants(seed):
    rng = np.random.default_rng(seed)
    elems = _random_elements(rng, 200)
    # plus retrograde and near-polar explicitly
    r, v = rv_from_elements(*elems, MU)
    el = elements_from_rv(r, v, MU)
    a, e, i, raan, argp, ta = elems
    assert_allclose(el["a"], a, rtol=1e-10)
    assert_allclose(el["e"], e, rtol=1e-10)
    assert_allclose(el["i"], i, atol=1e-11)
    for name, ref in zip(ANGLES, (raan, argp, ta)):
        assert np.all((el[name] >= 0.0) & (el[name] < 2.0 * np.pi)), name
        assert_allclose(_angle_diff(el[name], ref), 0.0, atol=1e-9, err_msg=name)
    assert np.any(i > np.pi / 2) and np.any(raan > 1.5 * np.pi) and np.any(ta > 1.5 * np.pi)
    r2, v2 = rv_from_elements(el["a"], el["e"], el["i"], el["raan"], el["argp"], el["ta"], MU)
    assert_allclose(r2, r, rtol=0, atol=1e-6 * 4.2e7 * 1e-3)
    assert_allclose(v2, v, rtol=0, atol=1e-9 * 1e4)


def test_round_trip_hyperbola():
    rng = np.random.default_rng(7)
    n = 50
    e = rng.uniform(1.1, 3.0, n)
    ta_max = np.arccos(-1.0 / e)
    ta = rng.uniform(-0.9, 0.9, n) * ta_max
    elems = (rng.uniform(-4e7, -7e6, n), e, rng.uniform(0.1, 3.0, n), rng.uniform(0, 2 * np.pi, n),
             rng.uniform(0, 2 * np.pi, n), ta)
    r, v = rv_from_elements(*elems, MU)
    el = elements_from_rv(r, v, MU)
    assert_allclose(el["a"], elems[0], rtol=1e-10)
    assert_allclose(el["e"], e, rtol=1e-10)
    assert_allclose(_angle_diff(el["ta"], ta), 0.0, atol=1e-9)
    assert np.all(el["energy"] > 0.0)


def test_component_matches_function_and_partials_random():
    rng = np.random.default_rng(11)
    r, v = rv_from_elements(*_random_elements(rng, 10), MU)
    prob = _problem("orb_cp_rand", r, v)
    el = elements_from_rv(r, v, MU)
    for name in ("a", "e", "i", *ANGLES, *SMOOTH):
        assert_allclose(prob.get_val(name), el[name], rtol=1e-14, err_msg=name)
    cpd = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)


@pytest.mark.parametrize("seed", [0, 1])
def test_partials_random_eccentric_and_retrograde(seed):
    rng = np.random.default_rng(100 + seed)
    r, v = rv_from_elements(*_random_elements(rng, 8, e_range=(0.05, 0.95), i_range=(1.7, 3.0)), MU)
    prob = _problem(f"orb_cp_retro{seed}", r, v)
    cpd = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)


def _subset(cpd, outputs):
    return {comp: {k: d for k, d in data.items() if k[0] in outputs} for comp, data in cpd.items()}


@pytest.mark.parametrize("case", ["near_circular", "near_polar", "near_equatorial", "circular_equatorial"])
def test_partials_awkward_smooth_set(case):
    rng = np.random.default_rng(5)
    n = 6
    a = rng.uniform(6.6e6, 4.2e7, n)
    raan, argp, ta = (rng.uniform(0.0, 2.0 * np.pi, n) for _ in range(3))
    e = rng.uniform(0.05, 0.5, n)
    i = rng.uniform(0.3, 2.8, n)
    if case == "near_circular":
        e = rng.uniform(1e-9, 1e-6, n)
    elif case == "near_polar":
        i = np.pi / 2 + rng.uniform(-1e-6, 1e-6, n)
    elif case == "near_equatorial":
        i = np.where(rng.uniform(size=n) < 0.5, 1e-7, np.pi - 1e-7)
    else:
        e = np.full(n, 1e-8)
        i = np.full(n, 1e-8)
    r, v = rv_from_elements(a, e, i, raan, argp, ta, MU)
    prob = _problem(f"orb_cp_{case}", r, v)
    cpd = prob.check_partials(method="cs", out_stream=None)
    outputs = SMOOTH if case != "near_polar" else (*SMOOTH, "a", "e", "i", *ANGLES)
    assert_partials_scaled(_subset(cpd, outputs))
    if case == "near_polar":
        assert_allclose(prob.get_val("i"), i, atol=1e-11)


def test_partials_finite_at_exact_singularities():
    """Exactly circular and equatorial: values defined, partials finite (subgradients), never NaN."""
    R = 7.0e6
    vc = np.sqrt(MU / R)
    r = np.array([[R, 0.0, 0.0], [0.0, R, 0.0]])
    v = np.array([[0.0, vc, 0.0], [-vc, 0.0, 0.0]])
    val, der = _orbit(r, v, MU, jac=True)
    assert_allclose(val["e"], 0.0, atol=1e-15)
    assert_allclose(val["i"], 0.0, atol=0)
    assert_allclose(val["fpa"], 0.0, atol=0)
    for name, d in der.items():
        assert np.all(np.isfinite(d)), name
    # a small perturbation of the smooth set's Jacobian agrees with a central difference
    for k in range(6):
        dx = np.zeros((2, 6))
        step = 1e-3 if k < 3 else 1e-6
        dx[:, k] = step
        vp, _ = _orbit(r + dx[:, :3], v + dx[:, 3:], MU)
        vm, _ = _orbit(r - dx[:, :3], v - dx[:, 3:], MU)
        for name in ("h_vec", "e_vec", "r_mag", "v_mag", "fpa", "energy"):
            fd = (vp[name] - vm[name]) / (2 * step)
            assert_allclose(der[name][..., k], fd, rtol=1e-6, atol=1e-10 * max(1.0, np.max(np.abs(fd))),
                            err_msg=f"{name} d/dx{k}")


@pytest.mark.parametrize("mu", [0.0, -1.0, float("nan")])
def test_bad_mu(mu):
    prob = om.Problem(name=f"orb_bad_{mu}", reports=False)
    prob.model.add_subsystem("orb", OrbitalElementsComp(num_nodes=2, mu=mu))
    with pytest.raises(ValueError, match="mu"):
        prob.setup()


def test_rv_from_elements_bad_p():
    with pytest.raises(ValueError, match="p = a"):
        rv_from_elements(-7e6, 0.5, 0.1, 0.0, 0.0, 0.0, MU)


def _rank(rows):
    """Numerical rank of stacked Jacobian rows (each (6,) wrt [r, v]), columns scaled to O(1)."""
    J = np.array(rows) * np.array([C.WGS84_A] * 3 + [1e4] * 3)
    J = J / np.max(np.abs(J), axis=1, keepdims=True)
    s = np.linalg.svd(J, compute_uv=False)
    return int(np.sum(s > 1e-9 * s[0]))


def test_constraint_sets_of_the_docstring():
    """h_vec + 2 components of e_vec: 5 independent conditions; the 3rd component adds nothing.
    Circular: r_mag, v_mag, fpa, i are 4 independent conditions; h_vec + r_mag + fpa are 5."""
    r, v = rv_from_elements(2.4e7, 0.7, np.radians(28.5), 1.0, 2.5, 0.3, MU)
    _, der = _orbit(r[None, :], v[None, :], MU, jac=True)
    h, ev = der["h_vec"][0], der["e_vec"][0]
    assert _rank([*h, ev[0], ev[1]]) == 5
    assert _rank([*h, ev[0], ev[1], ev[2]]) == 5          # 6 conditions, rank 5: degenerate
    assert _rank([der[k][0] for k in ("a", "e", "i", "raan", "argp")]) == 5

    r, v = rv_from_elements(6.6e6, 0.0, np.radians(51.6), 1.0, 0.0, 2.0, MU)
    _, der = _orbit(r[None, :], v[None, :], MU, jac=True)
    assert _rank([der[k][0] for k in ("r_mag", "v_mag", "fpa", "i")]) == 4
    assert _rank([*der["h_vec"][0], der["r_mag"][0], der["fpa"][0]]) == 5
