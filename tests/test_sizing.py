"""Stage sizing (mdo_ascent.sizing) and the sizing-trajectory coupling (problems/sizing_study.py)."""
import importlib.util
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import sizing as S
from mdo_ascent import trajectory as T
from mdo_ascent.mission import load_mission

from tests.partials import assert_partials_scaled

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
        assert_partials_scaled(data)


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


def test_totals_match_finite_differences_along_random_directions():
    """Every response of the coupled problem against every design variable (the trajectory's too), by
    central differences of the whole model along random directions: catches a coupling connection whose
    derivative lands on the wrong column (measured: the final mass taken with src_indices=[-1] had its
    derivative on the last velocity state, OpenMDAO 3.45.1 assembled Jacobian; the optimum then ended
    below the baseline vehicle)."""
    SS = _study()
    prob = SS.build_sizing_problem(load_mission(SEED), num_segments=3, name="t_sizing_fd_dirs")
    drv = prob.driver
    dvs = drv._designvars
    x0 = {k: np.array(v, copy=True) for k, v in drv.get_design_var_values(driver_scaling=False).items()}

    def set_x(x):
        for k, v in x.items():
            src, idx = dvs[k]["source"], dvs[k]["indices"]
            full = np.array(prob.get_val(src), copy=True)
            full.ravel()[slice(None) if idx is None else idx()] = np.ravel(v)
            prob.set_val(src, full)

    def responses():
        prob.run_model()
        out = dict(drv.get_constraint_values(driver_scaling=False))
        out.update(drv.get_objective_values(driver_scaling=False))
        return {k: np.array(v, copy=True).ravel() for k, v in out.items()}

    f0 = responses()
    J = prob.compute_totals(of=list(f0), wrt=list(x0), driver_scaling=False)
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(2):
        # a step of about h ref in every design variable (driver scaling), random signs and sizes
        d = {k: rng.standard_normal(np.shape(v)) / (dvs[k]["total_scaler"] or 1.0) for k, v in x0.items()}
        set_x({k: x0[k] + h * d[k] for k in x0})
        fp = responses()
        set_x({k: x0[k] - h * d[k] for k in x0})
        fm = responses()
        set_x(x0)
        for of in f0:
            fd = (fp[of] - fm[of]) / (2.0 * h)
            jd = sum(np.asarray(J[of, w]).reshape(fd.size, -1) @ np.ravel(d[w]) for w in x0)
            assert np.max(np.abs(jd - fd)) <= 1e-4 * max(np.max(np.abs(fd)), 1.0), of
    assert "closure.leftover" in f0 and "mass_drop_staging.gap" in f0


# ------------------------------------------------------------------------------- the optima (6 segments)
NSEG = 6      # measured: the baseline converges in 145 iterations (8 s), the sizing NLPs in 5-9 s; on 4
#               segments the baseline alone ran 500 iterations (46 s) without converging


@pytest.fixture(scope="module")
def baseline():
    m = load_mission(SEED)
    base = T.solve(m, grids=[NSEG], simulate=False, name="t_sizing_base")
    assert base.converged
    spare = base.final_mass - T.final_mass_estimate(m)          # propellant the baseline vehicle has left
    assert spare > 1000.0                                         # measured 1912.5 kg
    return m, base, spare


def _optimum(baseline, objective):
    SS = _study()
    m, base, spare = baseline
    prob = SS.build_sizing_problem(m, num_segments=NSEG, objective=objective, name=f"t_sizing_opt_{objective}")
    SS.set_baseline(prob, base)
    ok, iters, msg, secs = T.run_problem(prob)
    assert ok, msg
    s = SS.sizing_summary(prob, m)
    # every constraint satisfied (driver scaling, as IPOPT sees them) and the design inside its bounds
    assert s["max_violation"] < 1e-4, s
    assert s["leftover_kg"] > -1.0
    for st, e in zip(s["stages"].values(), m.vehicle.engines.values()):
        assert 0.5 * e.propellant_mass <= st["m_prop_kg"] <= 1.6 * e.propellant_mass
    return m, s, spare, SS


def test_sizing_optimum_beats_the_baseline_vehicle(baseline):
    m, s, spare, SS = _optimum(baseline, "payload")
    # better than the baseline vehicle: more payload than it carries (and it carried it with spare propellant)
    assert s["payload_kg"] > m.vehicle.payload_mass + 0.3 * spare, (s, spare)      # measured 6604.3 kg
    # at the optimum both mass limits are active (more propellant buys payload until lift-off thrust runs out;
    # propellant left at insertion would be payload): the lift-off mass is F_sl / (TWR_min g0) by hand,
    # 2800 kN / (1.15 g0) = 248.3 t, and nothing is left over (IPOPT's constraint tolerance, driver scaling)
    assert s["m_liftoff_kg"] == pytest.approx(2.8e6 / (SS.TWR_MIN * 9.80665), rel=1e-6)
    assert s["leftover_kg"] == pytest.approx(0.0, abs=1.0)


def test_min_lift_off_mass_is_below_the_baseline_vehicle(baseline):
    m, s, spare, SS = _optimum(baseline, "glom")
    assert s["payload_kg"] == pytest.approx(m.vehicle.payload_mass, rel=1e-12)     # held
    assert s["m_liftoff_kg"] < m.vehicle.gross_mass - 10.0 * spare, s              # measured 166.2 t < 242 t
    assert s["leftover_kg"] == pytest.approx(0.0, abs=1.0)     # active: propellant left at insertion is dead mass
