import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.propulsion import ThrustComp, combine_engines, thrust_at_pressure
from mdo_ascent.mission import Engine

from tests.partials import assert_partials_scaled

# Seed paper, stage 1: F_d = 2800 kN at p_d = 101325 Pa, A_e = 4.5 m^2, I_sp = 304 s
STAGE1 = dict(thrust_design=2800e3, p_design=101325.0, exit_area=4.5, isp_vac=304.0)


def _run(name, p, **opts):
    prob = om.Problem(name=name, reports=False)
    prob.model.add_subsystem("prop", ThrustComp(num_nodes=len(p), **opts), promotes=["*"])
    prob.setup(force_alloc_complex=True)
    prob.set_val("p", p, units="Pa")
    prob.run_model()
    return prob


def test_stage1_sea_level_and_vacuum_by_hand():
    prob = _run("prop_hand", np.array([101325.0, 50000.0, 0.0]), **STAGE1)
    # by hand: F_vac = 2800e3 + 4.5 * 101325 = 3255962.5 N; at 50 kPa: 2800e3 + 4.5 * 51325 = 3030962.5 N
    assert_allclose(prob.get_val("thrust"), [2800e3, 3030962.5, 3255962.5], rtol=1e-14)
    # mdot = 3255962.5 / (9.80665 * 304) = 1092.15715... kg/s at every pressure
    assert_allclose(prob.get_val("mdot"), np.full(3, 3255962.5 / (9.80665 * 304.0)), rtol=1e-14)
    assert_allclose(prob.get_val("mdot")[0], 1092.15715, rtol=1e-8)


def test_low_fidelity_thrust_is_constant_and_mdot_unchanged():
    p = np.array([101325.0, 1000.0, 0.0])
    prob = _run("prop_lofi", p, thrust_at_altitude=False, **STAGE1)
    assert_allclose(prob.get_val("thrust"), np.full(3, 2800e3), rtol=0)
    assert_allclose(prob.get_val("mdot"), np.full(3, 3255962.5 / (C.G0 * 304.0)), rtol=1e-14)
    cpd = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)


def test_coast_is_zero():
    prob = _run("prop_coast", np.array([5000.0, 0.0]), thrust_design=0.0)
    assert_allclose(prob.get_val("thrust"), 0.0, atol=0)
    assert_allclose(prob.get_val("mdot"), 0.0, atol=0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_check_partials(seed):
    rng = np.random.default_rng(seed)
    p = rng.uniform(0.0, 1.1 * C.P_SL, 7)
    prob = _run(f"prop_cp{seed}", p, **STAGE1)
    assert_allclose(prob.get_val("thrust"), thrust_at_pressure(p, 2800e3, 101325.0, 4.5), rtol=1e-14)
    cpd = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)
    # the declared constant partial is -A_e
    assert_allclose(cpd["prop"][("thrust", "p")]["J_fwd"], -4.5 * np.eye(7), rtol=1e-14)


def test_combine_engines_exact():
    core = Engine("core", 95000.0, 6000.0, thrust=1.0e6, isp_vac=301.7, p_design=101325.0, exit_area=1.2)
    srb = Engine("srbs", 6 * 17000.0, 6 * 2000.0, thrust=6 * 0.5e6, isp_vac=274.0, p_design=70000.0,
                 exit_area=6 * 0.6)
    vac = Engine("vac", 1.0, 1.0, thrust=1.1e5, isp_vac=462.0)   # p_design = exit_area = 0
    engines = [core, srb, vac]
    eq = combine_engines(engines)
    f_d, p_d, a_e, isp = eq                           # a plain tuple too
    assert eq.thrust == f_d
    for p in (0.0, 12345.0, 70000.0, C.P_SL, 1.2 * C.P_SL):
        f_sum = sum(thrust_at_pressure(p, e.thrust, e.p_design, e.exit_area) for e in engines)
        assert_allclose(thrust_at_pressure(p, f_d, p_d, a_e), f_sum, rtol=1e-14)
    mdot_sum = sum(e.mdot for e in engines)
    assert_allclose(Engine("eq", 0, 0, f_d, isp, p_d, a_e).mdot, mdot_sum, rtol=1e-14)
    assert_allclose(a_e, 1.2 + 3.6, rtol=1e-15)
    assert_allclose(p_d, (1.2 * 101325.0 + 3.6 * 70000.0) / 4.8, rtol=1e-15)
    # the combined engine in the component reproduces the sum of the engines' flows
    prob = _run("prop_comb", np.array([C.P_SL]), thrust_design=f_d, p_design=p_d, exit_area=a_e, isp_vac=isp)
    assert_allclose(prob.get_val("mdot"), [mdot_sum], rtol=1e-14)
    # one engine is its own equivalent
    assert_allclose(combine_engines([core]), (core.thrust, core.p_design, core.exit_area, core.isp_vac),
                    rtol=1e-15)
    assert combine_engines([]) == (0.0, 0.0, 0.0, None)


@pytest.mark.parametrize("opts, bad", [
    (dict(thrust_design=-1.0, isp_vac=300.0), "thrust_design"),
    (dict(thrust_design=1e5, isp_vac=300.0, p_design=-5.0), "p_design"),
    (dict(thrust_design=1e5, isp_vac=300.0, exit_area=float("nan")), "exit_area"),
    (dict(thrust_design=1e5), "isp_vac"),
    (dict(thrust_design=1e5, isp_vac=0.0), "isp_vac"),
    (dict(thrust_design=0.0, p_design=1e5, exit_area=1.0), "thrust_design"),
])
def test_bad_options_raise(opts, bad, request):
    prob = om.Problem(name=f"prop_bad_{request.node.callspec.id}", reports=False)
    prob.model.add_subsystem("prop", ThrustComp(num_nodes=2, **opts))
    with pytest.raises(ValueError, match=bad):
        prob.setup()


def test_combine_engines_bad_engine():
    with pytest.raises(ValueError, match="isp_vac"):
        combine_engines([Engine("x", 1.0, 1.0, thrust=1e5, isp_vac=-3.0)])
