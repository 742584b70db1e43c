"""Stage sizing (mdo_ascent.sizing) and the sizing-trajectory coupling (problems/sizing_study.py)."""
import importlib.util
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose
from openmdao.utils.assert_utils import assert_check_partials

from mdo_ascent import sizing as S
from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
SEED = ROOT / "problems" / "seed_two_stage.toml"


def _group_problem(name, mission=None):
    m = mission or load_mission(SEED)
    stages = S.seed_stage_mers(m)
    drops, kept, fixed_mass, fixed_dry = S.sizing_layout(m, stages)
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("sizing", S.StageSizingGroup(stages=stages, drops=drops, kept=kept, fixed_mass=fixed_mass,
                                                       fixed_dry=fixed_dry), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p, m, stages


def test_seed_mers_reproduce_the_baseline_vehicle():
    p, m, stages = _group_problem("t_sizing_baseline")
    for s in stages:
        e = m.vehicle.engines[s.name]
        p.set_val(f"m_prop_{s.name}", e.propellant_mass)
    p.set_val("payload", m.vehicle.payload_mass)
    p.set_val("m_final", 9912.0)
    p.run_model()
    for s in stages:
        e = m.vehicle.engines[s.name]
        assert p.get_val(f"m_dry_{s.name}")[0] == pytest.approx(e.dry_mass, rel=1e-12)
        assert p.get_val(f"t_burn_{s.name}")[0] == pytest.approx(e.burn_time, rel=1e-12)
    assert p.get_val("m_liftoff")[0] == pytest.approx(m.vehicle.gross_mass, rel=1e-12)    # 242000 kg
    assert p.get_val("m_drop_staging")[0] == pytest.approx(14000.0)                        # stage-1 dry mass
    assert p.get_val("leftover")[0] == pytest.approx(9912.0 - 4500.0 - 3500.0)             # stage 2 kept


def test_mer_values_by_hand_and_partials():
    p, m, stages = _group_problem("t_sizing_partials")
    rng = np.random.default_rng(3)
    for _ in range(3):
        props = {s.name: s.m_prop_ref * rng.uniform(0.6, 1.4) for s in stages}
        for k, v in props.items():
            p.set_val(f"m_prop_{k}", v)
        p.set_val("payload", rng.uniform(2e3, 8e3))
        p.set_val("m_final", rng.uniform(8e3, 12e3))
        p.run_model()
        s1, s2 = stages
        # hand calculation: stage 1 f = 0.05, m_fixed = 14000 - 0.05 * 180000 = 5000 kg
        assert p.get_val("m_dry_stage1")[0] == pytest.approx(5000.0 + 0.05 * props["stage1"], rel=1e-14)
        assert p.get_val("t_burn_stage2")[0] == pytest.approx(props["stage2"] / m.vehicle.engines["stage2"].mdot)
        gross = p.get_val("payload")[0] + sum(props[s.name] + p.get_val(f"m_dry_{s.name}")[0] for s in stages)
        assert p.get_val("m_liftoff")[0] == pytest.approx(gross, rel=1e-14)
        data = p.check_partials(method="cs", out_stream=None)
        assert_check_partials(data, atol=1e-10, rtol=1e-10)


@pytest.mark.parametrize("bad", [dict(mdot=0.0), dict(f_prop=-0.1)])
def test_bad_stage_data(bad):
    kw = dict(name="s", f_prop=0.05, m_fixed=1000.0, mdot=100.0)
    kw.update(bad)
    p = om.Problem(name=f"t_sizing_bad_{list(bad)[0]}", reports=False)
    p.model.add_subsystem("mer", S.StructuralMassComp(stages=[S.StageMER(**kw)]))
    with pytest.raises(ValueError, match="stages"):
        p.setup()


def test_seed_mers_reject_a_negative_fixed_mass():
    with pytest.raises(ValueError, match="negative fixed mass"):
        S.seed_stage_mers(load_mission(SEED), f_prop={"stage1": 0.5})


# ------------------------------------------------------------------------------- the coupled problem
def _study():
    spec = importlib.util.spec_from_file_location("sizing_study", ROOT / "problems" / "sizing_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("objective", ["payload", "glom"])
def test_totals_of_the_coupled_problem_are_exact(objective):
    """check_totals (complex step) of every objective and constraint with respect to the sizing design
    variables, on a 3-segment grid: the coupling carries exact derivatives."""
    SS = _study()
    m = load_mission(SEED)
    prob = SS.build_sizing_problem(m, num_segments=3, force_alloc_complex=True, objective=objective,
                                   name=f"t_sizing_totals_{objective}")
    prob.run_model()
    wrt = [f"sizing.m_prop_{s}" for s in ("stage1", "stage2")] + (["sizing.payload"] if objective == "payload" else [])
    assert list(prob.driver._objs) == ["sizing.payload" if objective == "payload" else "sizing.m_liftoff"]
    data = prob.check_totals(wrt=wrt, method="cs", out_stream=None)
    coupled = 0
    for (of, w), d in data.items():
        J, Jc = np.asarray(d["J_fwd"]), np.asarray(d["J_fd"])
        scale = max(float(np.max(np.abs(Jc))), 1e-12)
        assert float(np.max(np.abs(J - Jc))) <= 1e-8 * scale + 1e-14, (of, w)
        coupled += of.startswith("traj.") and float(np.max(np.abs(Jc))) > 0.0
    # the trajectory's constraints do depend on the sizing variables (defects through the lift-off mass and
    # the burn time, the staging drop), i.e. the test sees the coupling
    assert coupled >= 5
    assert float(np.max(np.abs(data[("mass_drop_staging.gap", "sizing.m_prop_stage1")]["J_fd"]))) == \
        pytest.approx(0.05)                                   # d(gap)/d(m_prop1) = -f of the MER


def test_n2_shows_the_sizing_trajectory_coupling(tmp_path):
    SS = _study()
    prob = SS.build_sizing_problem(load_mission(SEED), num_segments=2, name="t_sizing_n2")
    from openmdao.visualization.n2_viewer.n2_viewer import _get_viewer_data
    om.n2(prob, outfile=str(tmp_path / "n2.html"), show_browser=False, display_in_notebook=False)
    assert (tmp_path / "n2.html").stat().st_size > 100_000
    conns = {(c["src"], c["tgt"]) for c in _get_viewer_data(prob)["connections_list"]}   # what the N2 draws
    for src, tgt in (("sizing.mass.m_liftoff", "traj.phases.stage1.indep_states.initial_states:m"),
                     ("sizing.burn.t_burn_stage1", "traj.phases.stage1.time.t_duration"),
                     ("sizing.mass.m_drop_staging", "mass_drop_staging.drop")):
        assert (src, tgt) in conns, (src, tgt)
    assert any(s.startswith("traj.phases.stage2.timeseries") and t == "closure.m_final" for s, t in conns)
    # the sizing group runs before the trajectory and the closure after it: feed-forward, no solver loop
    order = list(prob.model._subsystems_allprocs)
    assert order.index("sizing") < order.index("traj") < order.index("closure")


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known defect, issue 7: measured: from the baseline vehicle's trajectory (payload 4500 kg, "
                   "1908 kg of propellant left) the coupled NLP ends at payload 4495.8 kg on the 6 g stage-2 "
                   "burnout boundary (m_final = 7647.9 kg); with the loads held to +-0.1 % it does not even "
                   "recover feasibility (trajectory sizing=True under investigation, see the report)")
def test_sizing_optimum_beats_the_baseline_vehicle():
    SS = _study()
    m = load_mission(SEED)
    base = T.solve(m, grids=[4], simulate=False, name="t_sizing_base")
    spare = base.final_mass - T.final_mass_estimate(m)          # propellant the baseline vehicle has left
    assert spare > 1000.0
    prob = SS.build_sizing_problem(m, num_segments=4, name="t_sizing_opt")
    SS.set_baseline(prob, base)
    ok, iters, msg, secs = T.run_problem(prob)
    assert ok, msg
    s = SS.sizing_summary(prob, m)
    # better than the baseline vehicle: more payload than it carries (and it carried it with spare propellant)
    assert s["payload_kg"] > m.vehicle.payload_mass + 0.3 * spare, (s, spare)
    # every constraint satisfied (driver scaling, as IPOPT sees them) and the design inside its bounds
    viol = prob.driver.get_constraint_values(driver_scaling=True, viol=True)
    assert max(float(np.max(np.abs(v))) for v in viol.values()) < 1e-4
    assert s["leftover_kg"] > -1.0 and s["liftoff_twr"] >= SS.TWR_MIN * (1 - 1e-6)
    for st, e in zip(s["stages"].values(), m.vehicle.engines.values()):
        assert 0.5 * e.propellant_mass <= st["m_prop_kg"] <= 1.6 * e.propellant_mass
