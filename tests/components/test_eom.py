import dymos as dm
import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent.components.eom import EOMComp

from tests.partials import assert_partials_scaled

S_REF = 10.0


def _problem(name, nn):
    prob = om.Problem(name=name, reports=False)
    prob.model.add_subsystem("eom", EOMComp(num_nodes=nn, reference_area=S_REF), promotes=["*"])
    prob.setup(force_alloc_complex=True)
    return prob


def _unit(x):
    return x / np.sqrt(np.sum(x * x, axis=-1, keepdims=True))


def test_vertical_thrust_by_hand():
    prob = _problem("eom_hand", 1)
    prob.set_val("v", [[0.0, 0.0, 300.0]])
    prob.set_val("u", [[0.0, 0.0, 1.0]])
    prob.set_val("w", [[1e-3, -2e-3, 0.0]])
    prob.set_val("m", [1.0e5])
    prob.set_val("thrust", [2.8e6])
    prob.set_val("mdot", [1000.0])
    prob.set_val("CD", [0.5])
    prob.set_val("CL", [0.1])
    prob.set_val("q", [2.0e4])
    prob.set_val("d", [[0.0, 0.0, -1.0]])      # drag against the vertical climb
    prob.set_val("l", [[1.0, 0.0, 0.0]])
    prob.set_val("g", [[0.0, 0.0, -9.8]])
    prob.run_model()
    # by hand: a_z = (2.8e6 - 0.5 * 2e4 * 10) / 1e5 - 9.8 = 27 - 9.8 = 17.2; a_x = 0.1 * 2e4 * 10 / 1e5 = 0.2
    assert_allclose(prob.get_val("v_dot"), [[0.2, 0.0, 17.2]], rtol=1e-14, atol=1e-14)
    assert_allclose(prob.get_val("r_dot"), [[0.0, 0.0, 300.0]], rtol=0)
    assert_allclose(prob.get_val("m_dot"), [-1000.0], rtol=0)
    assert_allclose(prob.get_val("u_dot"), [[1e-3, -2e-3, 0.0]], rtol=0)
    # g is an acceleration: doubling the mass halves the force terms only
    prob.set_val("m", [2.0e5])
    prob.run_model()
    assert_allclose(prob.get_val("v_dot"), [[0.1, 0.0, 13.5 - 9.8]], rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_check_partials(seed):
    nn = 6
    rng = np.random.default_rng(seed)
    prob = _problem(f"eom_cp{seed}", nn)
    prob.set_val("v", rng.normal(0.0, 3e3, (nn, 3)))
    prob.set_val("u", _unit(rng.normal(size=(nn, 3))))
    prob.set_val("w", rng.normal(0.0, 1e-2, (nn, 3)))
    prob.set_val("m", rng.uniform(5e3, 3e5, nn))
    prob.set_val("thrust", rng.uniform(0.0, 4e6, nn))
    prob.set_val("mdot", rng.uniform(0.0, 1e3, nn))
    prob.set_val("CD", rng.uniform(0.1, 1.5, nn))
    prob.set_val("CL", rng.uniform(-0.5, 0.5, nn))
    prob.set_val("q", rng.uniform(0.0, 6e4, nn))
    prob.set_val("d", _unit(rng.normal(size=(nn, 3))))
    prob.set_val("l", _unit(rng.normal(size=(nn, 3))))
    prob.set_val("g", rng.normal(0.0, 9.8, (nn, 3)))
    prob.run_model()
    cpd = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)


@pytest.mark.parametrize("bad", [None, -1.0, float("inf")])
def test_bad_reference_area(bad):
    prob = om.Problem(name=f"eom_bad_{bad}", reports=False)
    prob.model.add_subsystem("eom", EOMComp(num_nodes=2, reference_area=bad))
    with pytest.raises(ValueError, match="reference_area"):
        prob.setup()


def test_dymos_discovers_states_from_tags():
    """A phase with no add_state calls finds r, v, m, u, their rate sources and units from the tags."""
    prob = om.Problem(name="eom_dymos", reports=False)
    phase = dm.Phase(ode_class=EOMComp, ode_init_kwargs={"reference_area": S_REF},
                     transcription=dm.Radau(num_segments=2, order=3))
    phase.set_time_options(fix_initial=True, fix_duration=True, units="s")
    phase.add_control("w", units="1/s", shape=(3,))
    prob.model.add_subsystem("phase", phase)
    prob.setup()

    opts = phase.state_options
    assert set(opts) == {"r", "v", "m", "u"}
    expected = {"r": ("r_dot", "m", (3,)), "v": ("v_dot", "m/s", (3,)), "m": ("m_dot", "kg", (1,)),
                "u": ("u_dot", None, (3,))}
    for state, (rate, units, shape) in expected.items():
        assert opts[state]["rate_source"] == rate, state
        assert opts[state]["units"] == units, state
        assert tuple(opts[state]["shape"]) == shape, state

    # and the rates reach the collocation defects: with zero forces and g, v is constant, so r_dot = v
    n_in = prob.get_val("phase.states:v").shape[0]          # state input nodes
    prob.set_val("phase.t_initial", 0.0)
    prob.set_val("phase.t_duration", 10.0)
    prob.set_val("phase.states:v", np.tile([1.0, 2.0, 3.0], (n_in, 1)))
    prob.set_val("phase.states:m", np.full((n_in, 1), 1.0e3))
    prob.run_model()
    r_dot = prob.get_val("phase.rhs_all.r_dot")
    assert r_dot.shape[0] >= n_in
    assert_allclose(r_dot, np.tile([1.0, 2.0, 3.0], (r_dot.shape[0], 1)), rtol=1e-14)
