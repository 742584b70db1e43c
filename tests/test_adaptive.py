"""EIF adaptive sampling and the fidelity ladder (mdo_ascent.adaptive).

Fast tests use synthetic paths and small surrogates (no optimisation), or a 2-segment seed problem with a
few IPOPT iterations (the mechanics of the outer loop do not need a converged optimum). The ladder
convergence / warm-start test runs real optimisations on a coarse grid.
"""
import copy
import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import adaptive as A
from mdo_ascent import constants as C
from mdo_ascent.eif import expected_improvement
from mdo_ascent.mission import MissionError, load_mission, mission_from_dict, mission_to_dict
from mdo_ascent.surrogates import AeroSurrogate, AnalyticAeroSource

SEED = Path(__file__).resolve().parents[1] / "problems" / "seed_two_stage.toml"


@pytest.fixture(scope="module")
def mission():
    return load_mission(SEED)


@pytest.fixture
def small_surrogate():
    src = AnalyticAeroSource()
    return AeroSurrogate.from_source(src, n=16, tune=False, poly="constant", corr="squar_exp", n_start=1), src


def _path(n=41):
    """A synthetic ascent path: two phases, Mach 0 -> 6, alpha bump, q bump peaking mid stage 1."""
    t = np.linspace(0.0, 200.0, n)
    mach = 6.0 * (t / 200.0) ** 1.5
    alpha = np.radians(2.0 + 12.0 * np.exp(-((t - 60.0) / 25.0) ** 2))
    q = 3.0e4 * np.exp(-((t - 70.0) / 30.0) ** 2)
    phase = np.where(t <= 100.0, "stage1", "stage2").astype(object)
    return {"time": t, "phase": phase, "mach": mach, "alpha": alpha, "q": q}


# ------------------------------------------------------------------------------------------------
# mission sections
# ------------------------------------------------------------------------------------------------

def test_seed_mission_ladder_and_surrogate_sections(mission):
    names = [lv.name for lv in mission.ladder]
    assert len(names) == 5
    l1, l2, l3, l4, l5 = mission.ladder
    assert (l1.gravity, l1.atmosphere, l1.wind, l1.thrust_at_altitude) == ("spherical", "exponential", False, False)
    assert l2.wind and not l1.wind and l3.atmosphere == "msis" and l2.atmosphere == "exponential"
    assert l4.gravity == "j2" and l4.thrust_at_altitude and l4.q_alpha and l4.stability and not l4.adaptive
    assert l5.adaptive and all(lv.aero == "kriging" for lv in mission.ladder)
    a = mission.surrogates.aero
    assert (a.initial_samples, a.mach_min, a.mach_max) == (50, 0.0, 3.0)
    assert a.alpha_max == pytest.approx(10.0 * C.DEG, rel=1e-15)
    assert mission.adaptive.budget == 20 and mission.surrogates.wind.model == "kriging"


def test_level_mission_switches_constraints(mission):
    l1, l4 = mission.ladder[0], mission.ladder[3]
    m1, m4 = A.level_mission(mission, l1), A.level_mission(mission, l4)
    assert m1.constraints.max_q_alpha is None and m1.constraints.stability == []
    assert m4.constraints.max_q_alpha == mission.constraints.max_q_alpha
    assert len(m4.constraints.stability) == 1
    assert m1.constraints.max_axial_accel == mission.constraints.max_axial_accel        # always on
    assert (m4.physics.gravity, m4.physics.atmosphere, m4.physics.aero) == ("j2", "msis", "kriging")
    assert mission.physics.gravity == "spherical"                                        # not mutated


def test_bad_ladder_and_adaptive_keys(mission):
    d = mission_to_dict(mission)
    bad = copy.deepcopy(d)
    bad["ladder"][4]["aero"] = "analytic"
    with pytest.raises(MissionError, match=r"ladder\[4\]\.adaptive"):
        mission_from_dict(bad)
    bad = copy.deepcopy(d)
    bad["ladder"][1]["name"] = bad["ladder"][0]["name"]
    with pytest.raises(MissionError, match=r"ladder\[1\]\.name"):
        mission_from_dict(bad)
    bad = copy.deepcopy(d)
    bad["adaptive"]["budgett"] = 3
    with pytest.raises(MissionError, match="did you mean 'budget'"):
        mission_from_dict(bad)
    bad = copy.deepcopy(d)
    bad["surrogates"]["aero"]["mach_min"] = 5.0
    with pytest.raises(MissionError, match="surrogates.aero.mach_min"):
        mission_from_dict(bad)
    with pytest.raises(ValueError, match="no ladder level"):
        A.select_levels(mission, ["nope"])
    assert [lv.name for lv in A.select_levels(mission, [1, mission.ladder[2].name])] == \
        [mission.ladder[0].name, mission.ladder[2].name]


def test_initial_design_reproducible(mission):
    m = dataclasses.replace(mission, surrogates=copy.deepcopy(mission.surrogates))
    m.surrogates.aero.initial_samples = 12
    s1 = A.initial_surrogate(m, tune=False, n_start=1)
    s2 = A.initial_surrogate(m, tune=False, n_start=1)
    assert s1.n_samples == 12 and np.array_equal(s1.x, s2.x)
    assert np.all(s1.x[:, 0] >= 0.0) and np.all(s1.x[:, 0] <= 3.0)
    assert np.all(s1.x[:, 1] >= 0.0) and np.all(s1.x[:, 1] <= 10.0 * C.DEG)
    m.surrogates.aero.seed = 7
    assert not np.array_equal(A.initial_surrogate(m, tune=False, n_start=1).x, s1.x)


# ------------------------------------------------------------------------------------------------
# EIF along the path and the choice of samples
# ------------------------------------------------------------------------------------------------

def test_path_eif_is_eq12_with_normalised_q_and_s(small_surrogate):
    s, _ = small_surrogate
    ts = _path()
    path = A.path_eif_along(ts, s)
    qmax = np.max(path.dense_q)
    pred = s.predict(ts["mach"], ts["alpha"])
    for k in ("CD", "CL"):
        sig = np.std(s.y[k])
        ref = expected_improvement(-ts["q"] / qmax, pred[k + "_std"][0] / sig, -1.0)
        assert_allclose(path.eif[k], ref, rtol=1e-12, atol=1e-300)
        assert_allclose(path.std[k], pred[k + "_std"][0], rtol=1e-14)
    # the dense path passes through the nodes and stays within each phase
    assert_allclose(np.interp(ts["time"], path.dense_time, path.dense_mach), ts["mach"], rtol=1e-12)
    assert set(path.dense_phase) == {"stage1", "stage2"}
    assert_allclose(path.dense_eif["combined"], path.dense_eif["CD"] + path.dense_eif["CL"], rtol=1e-14)


def test_select_samples_takes_the_maximum_and_rejects_close_points(small_surrogate):
    s, _ = small_surrogate
    path = A.path_eif_along(_path(), s)
    pts, idx, rej = A.select_samples(path, s, batch=1, min_distance=0.01)
    assert pts.shape == (1, 2) and rej == 0
    assert idx[0] == int(np.argmax(path.dense_eif["combined"]))
    assert_allclose(pts[0], [path.dense_mach[idx[0]], path.dense_alpha[idx[0]]])
    # once that point is a sample, it is rejected and the next maximum is taken
    s.add_samples(pts[:, 0], pts[:, 1], *AnalyticAeroSource().evaluate(pts[:, 0], pts[:, 1]), refit=False)
    path_same = dataclasses.replace(path)              # same EIF values, the sample now present
    pts2, idx2, rej2 = A.select_samples(path_same, s, batch=1, min_distance=0.01)
    assert rej2 >= 1 and idx2[0] != idx[0]
    # a batch: distinct local maxima, mutually farther apart than min_distance
    pts3, idx3, _ = A.select_samples(path, s, batch=3, min_distance=0.05)
    assert len(set(idx3.tolist())) == len(idx3)
    d = A._distances(pts3, pts3, A._box_scale(s)) + np.eye(len(pts3))
    assert np.all(d >= 0.05)


def test_surrogate_quality_records(small_surrogate):
    s, _ = small_surrogate
    path = A.path_eif_along(_path(), s)
    q = A.surrogate_quality(s, path, A.analytic_truth)
    assert q["n_samples"] == 16
    for k in ("CD", "CL"):
        assert q[f"max_abs_scvr_{k}"] > 0.0 and q[f"path_rms_error_{k}"] > 0.0
        assert q[f"path_max_std_{k}"] == pytest.approx(np.max(path.std[k]))


# ------------------------------------------------------------------------------------------------
# One adaptive iteration on a real (coarse, unconverged) problem
# ------------------------------------------------------------------------------------------------

def test_one_adaptive_iteration_samples_the_eif_maximum_on_the_same_problem(mission):
    m = dataclasses.replace(mission, optimizer=dataclasses.replace(mission.optimizer, max_iter=3),
                            adaptive=dataclasses.replace(mission.adaptive, budget=1, batch=1))
    lm = A.level_mission(m, mission.ladder[0])
    src = AnalyticAeroSource()
    s = AeroSurrogate.from_source(src, n=20, tune=False, n_start=1)
    factory = A.kriging_aero_factory(s)
    prob = A.build_level_problem(lm, num_segments=2, aero_factory=factory, name="adaptive_one_iter")
    comp = [c for c in prob.model.system_iter(recurse=True, typ=A.KrigingAeroComp)]
    assert comp and all(c.options["surrogate"] is s for c in comp)
    s0 = copy.deepcopy(s)
    with A.blas_threads(1):
        sol, hist = A.adaptive_sampling(prob, lm, s, src)
    assert len(hist) == 2 and hist[-1].stop == "budget spent"
    first = hist[0]
    (new,) = first.new_samples
    i = int(np.argmax(first.path.dense_eif["combined"]))
    assert new["mach"] == pytest.approx(first.path.dense_mach[i], rel=1e-12)
    assert new["alpha_deg"] == pytest.approx(first.path.dense_alpha[i] / C.DEG, rel=1e-12)
    assert s.n_samples == 21 and src.n_evaluations == 21
    # s' there dropped (it is now a sample) for both coefficients
    x = ([new["mach"]], [new["alpha_deg"] * C.DEG])
    for k in ("CD", "CL"):
        before, after = s0.predict(*x)[k + "_std"][0][0], s.predict(*x)[k + "_std"][0][0]
        assert before > 0.0 and after < 1e-3 * before
    # the loop re-ran the SAME problem (the component reads the refitted surrogate)
    assert hist[1].solution is sol and sol is not first.solution
    assert prob.driver.iter_count > 0
    prob.cleanup()


# ------------------------------------------------------------------------------------------------
# The ladder
# ------------------------------------------------------------------------------------------------

def _two_level_mission(mission, max_iter, nseg):
    """Level a: level 1 of the seed ladder; level b: + J2 and thrust at altitude (same surfaces)."""
    a = dataclasses.replace(mission.ladder[0], name="a")
    b = dataclasses.replace(a, name="b", gravity="j2", thrust_at_altitude=True)
    opts = dict(mission.optimizer.options, acceptable_obj_change_tol=1e-5, acceptable_iter=10,
                acceptable_constr_viol_tol=1e-4)
    return dataclasses.replace(mission, ladder=[a, b], grid=dataclasses.replace(mission.grid, num_segments=nseg),
                               optimizer=dataclasses.replace(mission.optimizer, max_iter=max_iter, options=opts))


def test_ladder_records_and_warm_start_fast(mission):
    """Mechanics on a 2-segment grid with a few iterations: records, shared surrogate, warm start."""
    from mdo_ascent import trajectory as T
    m = _two_level_mission(mission, max_iter=4, nseg=2)
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_fast", drop_levels=False)
    recs = res.solution.extra["levels"]
    assert [r["name"] for r in recs] == ["a", "b"]
    for r in recs:
        assert set(r) >= {"final_mass_kg", "converged", "nlp_iterations", "wall_time_s", "n_aero_samples"}
        assert r["n_aero_samples"] == 20 and r["nlp_iterations"] >= 1
    assert recs[0]["guess"] == "automatic" and recs[1]["guess"] == "warm: a"
    assert res.solution.extra["eif_history"] == [] and res.solution.figure_data is res
    assert all(lv.initial_eif is not None for lv in res.levels)
    # the warm start puts level a's optimum into level b's problem (same grid: same node values)
    sol_a = res.levels[0].solution
    lm = A.level_mission(m, m.ladder[1])
    prob = A.build_level_problem(lm, num_segments=2, aero_factory=A.kriging_aero_factory(s), guess=sol_a,
                                 name="ladder_fast_check")
    for plan in T.plan_phases(lm):
        ph = prob.model._get_subsystem(f"{T.TRAJ}.phases.{plan.pid}")
        v = ph.get_val("states:v")
        sel = np.asarray(sol_a.timeseries["phase"]) == plan.name
        ts_v = np.asarray(sol_a.timeseries["v"])[sel]
        # (atol: a component that is exactly 0 in one may be round-off in the other; |v| is ~1e2-1e4 m/s)
        assert_allclose(v[-1], ts_v[-1], rtol=1e-9, atol=1e-9)
        assert_allclose(v[0], ts_v[0], rtol=1e-9, atol=1e-9)
    prob.cleanup()


def test_ladder_summary_reports_what_produced_the_answer(mission, tmp_path):
    """Issue #13 item 6: the physics of the last level, the ladder's iterations, the final solution simulated
    with that level's physics and surfaces."""
    from mdo_ascent import results
    m = _two_level_mission(mission, max_iter=4, nseg=2)
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_honest", drop_levels=False)
    sol = res.solution
    assert sol.extra["solved_level"] == "b"
    assert sol.extra["solved_physics"]["gravity"] == "j2" and sol.extra["solved_physics"]["thrust_at_altitude"]
    assert sol.extra["nlp_iterations_ladder"] == sum(r["nlp_iterations"] for r in sol.extra["levels"])
    assert sol.nlp_iterations == sol.extra["levels"][-1]["nlp_iterations"]
    s_json = results.summary_dict(sol, m)
    assert s_json["mission_details"]["physics"]["gravity"] == "j2"
    assert s_json["mission_details"]["file_physics"]["gravity"] == m.physics.gravity
    assert s_json["nlp_iterations_ladder"] == sol.extra["nlp_iterations_ladder"]
    # 4 iterations do not converge, so nothing was simulated; a converged answer is simulated like a solve's
    assert not sol.converged and sol.simulate_terminal_error == {}
    sol.converged = True
    A._honest_summary(m, res, None, None, True)
    err = sol.simulate_terminal_error
    assert set(err) >= {"position_m", "velocity_m_s", "adequate"} and err["position_m"] >= 0.0


@pytest.mark.slow
def test_ladder_two_levels_converges_to_the_cold_optimum(mission):
    """A 2-level ladder on a coarse (6-segment) grid: both levels converge, and level b warm started from
    level a reaches the optimum of level b solved cold from the automatic guess. Not asserted: that the warm
    start needs fewer iterations (an iteration count follows the floating-point path; bench/adaptive.py and
    bench/ladder_variants.py compare ladder and cold runs)."""
    m = _two_level_mission(mission, max_iter=500, nseg=6)
    with A.blas_threads(1):
        s = A.initial_surrogate(m)                      # the seed's 50 LHS, kernels tuned by SCVR (~20 s)
    res = A.run_ladder(m, surrogate=s, name="ladder_slow", drop_levels=False)
    a, b = res.solution.extra["levels"]
    assert a["converged"] and b["converged"], (a, b)
    cold = A.run_ladder(m, levels=["b"], surrogate=s, name="ladder_slow_cold")
    (c,) = cold.solution.extra["levels"]
    assert c["converged"]
    assert b["final_mass_kg"] == pytest.approx(c["final_mass_kg"], rel=1e-3)
    # the ladder with drop_levels (level a skipped if the probe of b converges) reaches the same optimum
    auto = A.run_ladder(m, surrogate=s, name="ladder_slow_auto", drop_levels=True)
    ra, rb = auto.solution.extra["levels"]
    assert auto.solution.converged and rb["final_mass_kg"] == pytest.approx(c["final_mass_kg"], rel=1e-3)
    assert ra.get("skipped") or ra["converged"]


@pytest.mark.slow
def test_ladder_converges_with_a_tight_q_alpha(mission):
    """Seed case with q*alpha <= 20 kPa*deg (instead of 150), level 4 on the mission's 10 segments: levels
    1-4 of the ladder converge and the tight limit holds along the optimum. Whether level 4 cold from the
    automatic guess converges in max_iter is a matter of its iterative path (measured once: the ladder 266
    iterations, cold not converged in 500): bench/ladder_variants.py compares the two, not this test."""
    m = copy.deepcopy(mission)
    m.constraints.max_q_alpha = mission.constraints.max_q_alpha * 20.0 / 150.0
    with A.blas_threads(1):
        s = A.initial_surrogate(m)
        wind = A.wind_model(m)
        lad = A.run_ladder(m, levels=[1, 2, 3, 4], surrogate=copy.deepcopy(s), wind=wind, name="ladder_qa20", drop_levels=False)
    recs = lad.solution.extra["levels"]
    assert [r["num_segments"] for r in recs] == [3, 3, 3, 10]
    assert lad.solution.converged, recs[-1]["message"]
    q_alpha = lad.solution.timeseries["q"] * np.abs(lad.solution.timeseries["alpha"])
    assert q_alpha.max() <= m.constraints.max_q_alpha * (1 + 1e-3)       # the tight limit holds


def test_cli_levels_option_and_table():
    from mdo_ascent import cli
    assert cli.parse_levels("all") is None and cli.parse_levels("none") == []
    assert cli.parse_levels("1, 2,5") == [1, 2, 5] and cli.parse_levels("2 + wind,4") == ["2 + wind", 4]
    args = cli.build_parser().parse_args(["run", "m.toml", "--levels", "1,3"])
    assert args.levels == [1, 3]
    text = cli.format_levels({"levels": [
        {"name": "1 spherical", "final_mass_kg": 8751.4, "converged": True, "nlp_iterations": 96,
         "wall_time_s": 30.0, "n_aero_samples": 50},
        {"name": "4 + J2", "final_mass_kg": 8700.0, "converged": False, "nlp_iterations": 300,
         "wall_time_s": 90.0, "n_aero_samples": 50, "note": "stability not applied"}],
        "eif_history": [{"new_samples": [{}, {}]}, {"new_samples": [], "stop": "budget spent"}]})
    assert "8751.400" in text and "NO" in text and "stability not applied" in text
    assert "2 samples in 1 iterations; stop: budget spent" in text
    assert cli.format_levels({}) == ""
    summary = {"mission": "m", "converged": True, "final_mass_kg": 9819.4, "final_time_s": 454.9,
               "nlp_iterations": 303, "wall_time_s": 43.3, "terminal": {},
               "levels": [{"nlp_iterations": 100, "num_segments": 3}, {"nlp_iterations": 303, "num_segments": 10,
                                                                       "loop_segments": 6}]}
    text = cli.format_summary(summary, "out")
    assert "303 NLP iterations in the last level, 403 in the ladder, 43.3 s wall" in text
    assert "6->10" in cli.format_levels(summary)
    assert "(303 NLP iterations, 43.3 s wall)" in cli.format_summary(dict(summary, levels=[]), "out")


def test_level_grids_and_nlp_identity(mission):
    l1, l2, l3, l4, l5 = mission.ladder
    assert A.same_nlp(l4, l5) and not A.same_nlp(l3, l4)
    assert not A.same_nlp(l4, dataclasses.replace(l5, num_segments=3))
    ch = mission.ladder
    assert [A._level_segments([3, None, 4], k, lv, mission) for k, lv in enumerate(ch)] == \
        [3, mission.grid.num_segments, 4, mission.grid.num_segments, mission.grid.num_segments]
    assert A._level_segments(7, 2, l3, mission) == 7
    # level 5 continues on level 4's problem; levels 1-3 only start the next NLP (intermediate); 4 does not
    plan = A.ladder_plan(mission, ch, 6, loop_segments=0)
    assert [p.continued for p in plan] == [False, False, False, True, False]
    assert [p.intermediate for p in plan] == [True, True, True, False, False]
    assert not any(p.coarse_loop for p in plan)
    assert A.ladder_plan(mission, ch, 6, reuse=False, loop_segments=0)[3].intermediate
    assert not A.ladder_plan(mission, ch, [6, 6, 6, 6, 3])[3].continued     # a different grid: a new problem


def test_coarse_eif_loop_plan(mission):
    """loop_segments coarser than the adaptive level's grid: level 4 (continued) and the loop on the loop
    grid with the intermediate options, then one final solve of level 5 on its own grid."""
    ch = mission.ladder
    assert mission.adaptive.loop_segments == 6                     # the seed file's choice
    plan = A.ladder_plan(mission, ch, 10, intermediate_segments=3)   # loop_segments from the mission
    assert [(p.grid, p.final_grid) for p in plan] == [(3, 3), (3, 3), (3, 3), (6, 6), (6, 10)]
    assert [p.intermediate for p in plan] == [True] * 5
    assert [p.coarse_loop for p in plan] == [False] * 4 + [True]
    assert not plan[4].final_intermediate and plan[3].continued
    assert A.level_grids(mission, ch, 10, intermediate_segments=3) == [3, 3, 3, 6, 6]
    # the loop never runs finer than the level's grid; 0 switches it off
    assert [p.grid for p in A.ladder_plan(mission, ch, 5, intermediate_segments=3)] == [3, 3, 3, 5, 5]
    assert not A.ladder_plan(mission, ch, 10, intermediate_segments=3, loop_segments=0)[4].coarse_loop
    # level 5 alone (the cold run): the loop's first solve is cold on the loop grid
    (p5,) = A.ladder_plan(mission, ch[4:], 10)
    assert (p5.grid, p5.final_grid, p5.intermediate, p5.continued) == (6, 10, True, False)
    # an explicit per-level sequence is taken as given
    assert not A.ladder_plan(mission, ch, [3, 3, 3, 10, 10])[4].coarse_loop
    with pytest.raises(ValueError, match="loop_segments"):
        A.ladder_plan(mission, ch, 10, loop_segments=-2)


def _adaptive_third_level(mission):
    """The two-level mission (2 segments) with a third, adaptive level on b's NLP (one sample), every solve
    "converged" after a few iterations."""
    m = _two_level_mission(mission, max_iter=4, nseg=2)
    a, b = m.ladder
    c = dataclasses.replace(b, name="c", adaptive=True)
    return dataclasses.replace(m, ladder=[a, b, c], adaptive=dataclasses.replace(m.adaptive, budget=1, batch=1),
                               optimizer=dataclasses.replace(m.optimizer, options=dict(
                                   m.optimizer.options, acceptable_iter=1, acceptable_constr_viol_tol=1e10,
                                   acceptable_obj_change_tol=1e10, acceptable_compl_inf_tol=1e10)))


def test_adaptive_level_continues_on_the_previous_problem(mission):
    """An adaptive level with the previous level's NLP does not re-solve it: its first EIF is evaluated
    on that optimum, and the optimizer runs only after the batch (2 segments, a few iterations)."""
    m = _adaptive_third_level(mission)
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_reuse", drop_levels=False)
    rb, rc = res.levels[1], res.levels[2]
    assert rb.solution.converged, rb.solution.message
    assert rc.guess.startswith("optimum of: b") and rc.setup_time_s == 0.0
    first = rc.eif_history[0]
    assert first.solution is rb.solution and first.final_mass_kg == rb.solution.final_mass
    assert len(rc.eif_history) == 2 and len(first.new_samples) == 1
    assert rc.nlp_iterations_total == rc.eif_history[1].nlp_iterations >= 1   # only the re-optimisation
    assert rb.solution.nlp_iterations == rb.nlp_iterations_total               # level b's record untouched
    assert rc.solution is not rb.solution and s.n_samples == 21


def test_ladder_checkpoint_keeps_levels_and_samples_when_a_run_fails(mission, tmp_path):
    """The aero source fails on the second EIF sample: run_ladder raises, and its checkpoint holds the
    finished levels, the EIF history so far and every sample taken (the first EIF sample included)."""
    from mdo_ascent.checkpoint import read_progress
    from mdo_ascent.surrogates import CallableAeroSource
    from mdo_ascent.surrogates.aero_data import read_aero_csv

    m = _two_level_mission(mission, max_iter=4, nseg=2)
    a, b = m.ladder
    c = dataclasses.replace(b, name="c", adaptive=True)
    m = dataclasses.replace(m, ladder=[a, b, c], adaptive=dataclasses.replace(m.adaptive, budget=3, batch=1))
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    exact = AnalyticAeroSource()
    calls = []

    def cfd(mach, alpha):
        calls.append(mach.size)
        if len(calls) == 2:
            raise RuntimeError("CFD job 2 crashed")
        return exact.evaluate(mach, alpha)

    ckpt = tmp_path / "progress"
    with pytest.raises(RuntimeError, match="CFD job 2 crashed"):
        A.run_ladder(m, surrogate=s, source=CallableAeroSource(cfd), name="ladder_ckpt", checkpoint=ckpt, drop_levels=False)
    prog = read_progress(ckpt)
    assert prog["status"] == "failed: RuntimeError: CFD job 2 crashed"
    assert [lv["name"] for lv in prog["levels"]] == ["a", "b"]
    assert prog["n_aero_samples"] == 21 and len(prog["eif_history"]) == 2
    first = prog["eif_history"][0]["new_samples"]
    assert len(first) == 1
    mach, alpha, cd, cl = read_aero_csv(ckpt / "aero_samples.csv")
    assert mach.size == 21
    assert mach[-1] == pytest.approx(first[0]["mach"]) and cd[-1] == pytest.approx(first[0]["CD"])
    assert_allclose(cd, s.y["CD"], rtol=1e-15) and (ckpt / "aero_samples.csv").read_text().startswith(
        "# mdo_ascent aero samples: rows 1-20 the initial design, rows 21-21 adaptive (EIF) samples")
    # the rerun (same mission, same surfaces) asks for the same first EIF point: it comes from the file
    from mdo_ascent.surrogates import CachedAeroSource
    inner = AnalyticAeroSource()
    src = CachedAeroSource(inner, ckpt / "aero_samples.csv")
    s2 = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s2, source=src, name="ladder_ckpt_resume", checkpoint=ckpt, drop_levels=False)
    assert src.n_cached == 1 and inner.n_evaluations == 2 and s2.n_samples == 23
    assert s2.x[20, 0] == pytest.approx(first[0]["mach"], rel=1e-12)
    assert res.solution.extra["aero_samples_from_cache"] == 1 and res.solution.extra["aero_samples_evaluated"] == 2
    assert read_progress(ckpt)["status"] == "done" and read_aero_csv(ckpt / "aero_samples.csv")[0].size == 23


def _coarse_loop_mission(mission):
    """Levels a, b, c (c: b adaptive, budget 1, its EIF loop on 2 segments of its 3), IPOPT "converged" after a
    few iterations."""
    m = _two_level_mission(mission, max_iter=4, nseg=3)
    a, b = m.ladder
    c = dataclasses.replace(b, name="c", adaptive=True)
    return dataclasses.replace(m, ladder=[a, b, c],
                               adaptive=dataclasses.replace(m.adaptive, budget=1, batch=1, loop_segments=2),
                               optimizer=dataclasses.replace(m.optimizer, options=dict(
                                   m.optimizer.options, acceptable_iter=1, acceptable_constr_viol_tol=1e10,
                                   acceptable_obj_change_tol=1e10,
                                   acceptable_compl_inf_tol=1e10)))     # "converged" after a few iterations


def _coarse_loop_ladder(mission, name):
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    return A.run_ladder(_coarse_loop_mission(mission), surrogate=s, name=name, intermediate_segments=None,
                        intermediate_options={}, drop_levels=False), s


def test_coarse_eif_loop_ends_with_a_solve_on_the_level_grid(mission):
    """A coarse EIF loop (loop_segments 2 < the level's 3): level b continued on 2 segments, the loop adds
    its sample on b's problem, and one final solve on 3 segments (warm from the loop's optimum, the new
    surfaces) gives the level's answer; records say which grid each optimum is on."""
    res, s = _coarse_loop_ladder(mission, "ladder_coarse_loop")     # the loose options everywhere
    rb, rc = res.levels[1], res.levels[2]
    assert (rb.num_segments, rc.num_segments, rc.loop_segments) == (2, 3, 2)
    hist = rc.eif_history
    assert [h.num_segments for h in hist] == [2, 2, 3]
    assert hist[0].solution is rb.solution and len(hist[0].new_samples) == 1 and s.n_samples == 21
    assert hist[1].stop == "budget spent" and hist[2].stop.startswith("final solve on the level's grid")
    final = hist[2].solution
    assert rc.solution is final and final.final_mass == hist[2].final_mass_kg
    assert len(final.timeseries["time"]) > len(hist[1].solution.timeseries["time"])   # a finer grid
    assert rc.nlp_iterations_total == hist[1].nlp_iterations + hist[2].nlp_iterations
    rec = res.solution.extra["levels"][2]
    assert rec["num_segments"] == 3 and rec["loop_segments"] == 2 and "loop_segments" not in res.solution.extra["levels"][1]
    assert [h["num_segments"] for h in res.solution.extra["eif_history"]] == [2, 2, 3]


def test_final_solve_after_a_coarse_loop_gets_its_own_ipopt_options_unless_the_mission_sets_them(mission,
                                                                                                monkeypatch):
    """`adaptive.final.FINAL_IPOPT` (L-BFGS's extended augmented system) reaches the final solve's driver, and
    only that one's (the last solve: the levels and the loop's re-solves keep IPOPT's default); a mission that
    sets the option keeps its value everywhere."""
    from mdo_ascent import trajectory as T
    real, seen = T.run_problem, []

    def spy(prob):
        seen.append(dict(prob.driver.opt_settings).get("limited_memory_aug_solver"))
        return real(prob)

    from mdo_ascent import forked
    monkeypatch.setattr(forked, "fork_safe", lambda: False)        # every solve in this process, seen
    monkeypatch.setattr(T, "run_problem", spy)
    _coarse_loop_ladder(mission, "ladder_final_options")
    assert A.final.FINAL_IPOPT == {"limited_memory_aug_solver": "extended"}
    assert len(seen) >= 3 and seen[-1] == "extended" and set(seen[:-1]) == {None}, seen
    seen.clear()
    m = _coarse_loop_mission(mission)
    m = dataclasses.replace(m, optimizer=dataclasses.replace(m.optimizer, options=dict(
        m.optimizer.options, limited_memory_aug_solver="sherman-morrison")))
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    A.run_ladder(m, surrogate=s, name="ladder_final_options_mission", intermediate_segments=None,
                 intermediate_options={}, drop_levels=False)
    assert len(seen) >= 3 and set(seen) == {"sherman-morrison"}, seen


def _final_solve_texts(msgs):
    return [t for t in msgs if t.startswith("final solve")]


def test_final_problem_built_beside_the_loop_same_numbers_forked_or_not(mission, monkeypatch):
    """`adaptive.final`: a coarse loop's final problem is built and set up in a forked child while the loop
    runs; the child gets the final surfaces and the loop's last optimum, solves and sends the Solution back.
    With one core the same calls are made after the loop, and if the child fails the parent makes them: the
    same answer to the bit in all three, and the problem kept for n2.html (``keep_problem``) holds it. The
    ``on_surfaces`` hook of the final surfaces runs while the child solves (once it has its message)."""
    from mdo_ascent import forked
    from mdo_ascent.adaptive import final
    monkeypatch.setattr(forked, "fork_safe", lambda: True)          # an earlier om.Problem started MPI
    out = {}
    parent = os.getpid()
    real_solve = final._solve

    def failing_in_child(built, message):
        if os.getpid() != parent:
            raise RuntimeError("the child fails")
        return real_solve(built, message)

    sent = []
    real_send = forked.Waiting.send
    monkeypatch.setattr(forked.Waiting, "send", lambda self, message: sent.append(1) or real_send(self, message))
    for case, workers in (("forked", 2), ("serial", 1), ("child fails", 2)):
        monkeypatch.setattr(forked, "default_workers", lambda w=workers: w)
        monkeypatch.setattr(final, "_solve", failing_in_child if case == "child fails" else real_solve)
        msgs, hooks = [], []
        sent.clear()
        s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
        res = A.run_ladder(_coarse_loop_mission(mission), surrogate=s, name=f"ladder_built_{workers}",
                           intermediate_segments=None, intermediate_options={}, drop_levels=False,
                           progress=msgs.append, keep_problem=True,
                           on_surfaces=lambda stage, *a: hooks.append((stage, len(sent), len(msgs))))
        out[case] = res, _final_solve_texts(msgs)
        # the 'final' hook runs once the child has its message (while it solves), after the final solve's first line
        final_call = [h for h in hooks if h[0] == "final"]
        assert len(final_call) == 1 and final_call[0][1] == (0 if case == "serial" else 1), (case, hooks)
        assert msgs[final_call[0][2] - 1].startswith("final solve on"), (case, msgs)
        # the kept problem (n2.html) holds the answer: built here while the child solved, or the solved one
        from mdo_ascent import trajectory as T
        kept = T.extract_solution(res.solution.extra["problem"], _coarse_loop_mission(mission))
        assert kept.final_mass == pytest.approx(res.solution.final_mass, rel=1e-12), case
        np.testing.assert_allclose(kept.timeseries["r"], res.solution.timeseries["r"], rtol=1e-12)
    assert "its problem built beside it" in out["forked"][1][-1], out["forked"][1]
    for case in ("serial", "child fails"):
        assert "with the build" in out[case][1][-1], out[case][1]
        assert out[case][0].solution.final_mass == out["forked"][0].solution.final_mass
        for key in ("r", "v", "m", "u", "w", "time"):
            np.testing.assert_array_equal(out[case][0].solution.timeseries[key],
                                          out["forked"][0].solution.timeseries[key])
        assert out[case][0].levels[2].eif_history[-1].nlp_iterations == \
            out["forked"][0].levels[2].eif_history[-1].nlp_iterations


def test_intermediate_levels_get_the_coarse_grid(mission):
    """level_grids: intermediate levels (their optimum only starts the next, different NLP) on
    min(intermediate_segments, own grid); a level continued by the next and the continuing level keep
    theirs; an explicit per-level sequence is taken as given."""
    ch = mission.ladder                                   # 1-3 intermediate, 5 continues on 4's problem
    assert A.level_grids(mission, ch, 6, intermediate_segments=3) == [3, 3, 3, 6, 6]
    assert A.level_grids(mission, ch, 6, intermediate_segments=None) == [6] * 5
    assert A.level_grids(mission, ch, 6, intermediate_segments=8) == [6] * 5      # never finer
    assert A.level_grids(mission, ch, 6, reuse=False, intermediate_segments=3) == [3, 3, 3, 3, 6]
    assert A.level_grids(mission, ch, [6, 5, 6, 6, 6], intermediate_segments=3) == [6, 5, 6, 6, 6]
    assert A.level_grids(mission, ch[3:], 6, intermediate_segments=3) == [6, 6]  # the cold level 4-5 run
    a, b = ch[3], dataclasses.replace(ch[3], name="b", adaptive=True)
    assert A.level_grids(mission, [a, b, ch[0]], 6, intermediate_segments=3) == [6, 6, 6]
    with pytest.raises(ValueError, match="intermediate_segments"):
        A.level_grids(mission, ch, 6, intermediate_segments=-1)


def test_ladder_solves_intermediate_levels_on_the_coarse_grid(mission):
    """run_ladder(intermediate_segments=2) on a 4-segment ladder: level a on 2 segments, level b on 4,
    warm started from a's coarse optimum (a few IPOPT iterations)."""
    m = _two_level_mission(mission, max_iter=4, nseg=4)
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_coarse", intermediate_segments=2, drop_levels=False)
    ra, rb = res.solution.extra["levels"]
    assert (ra["num_segments"], rb["num_segments"]) == (2, 4)
    assert rb["guess"] == "warm: a"

    def nodes(lv):
        return int(np.sum(np.asarray(lv.solution.timeseries["phase"]) == "stage1"))
    assert 2 * nodes(res.levels[0]) == nodes(res.levels[1])
    assert ra["nlp_iterations"] >= 1 and rb["nlp_iterations"] >= 1


def test_adaptive_level_goes_on_from_an_unconverged_previous_level(mission):
    """When the level before an adaptive level with its NLP stops unconverged (here: max_iter 4), the
    adaptive level does not rebuild and repeat that solve: it re-runs the optimizer on the same problem from
    the last iterate, then samples (2 segments)."""
    m = _two_level_mission(mission, max_iter=4, nseg=2)   # acceptable exit needs 10 iterations: b fails
    a, b = m.ladder
    c = dataclasses.replace(b, name="c", adaptive=True)
    m = dataclasses.replace(m, ladder=[a, b, c], adaptive=dataclasses.replace(m.adaptive, budget=1, batch=1))
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_unconverged", drop_levels=False)
    rb, rc = res.levels[1], res.levels[2]
    assert not rb.solution.converged
    assert rc.guess.startswith("last iterate of: b") and rc.setup_time_s == 0.0
    first = rc.eif_history[0]
    assert first.solution is not rb.solution and first.nlp_iterations >= 1
    # iterations: the re-solve from b's last iterate plus the one after the sample
    assert rc.nlp_iterations_total == first.nlp_iterations + rc.eif_history[1].nlp_iterations
    assert rb.nlp_iterations_total == 4 and s.n_samples == 21


@pytest.mark.parametrize("level_mu", [A.LEVEL_MU_INIT, None])
def test_ladder_barrier_start_per_solve(mission, monkeypatch, level_mu):
    """IPOPT's mu_init of each solve: none set for the automatic guess, ``level_mu_init`` (default IPOPT's
    0.1; None: the warm-start value) for a level started from the previous level's optimum, and the
    warm-start value for every EIF re-solve (2 segments, a few iterations)."""
    from mdo_ascent import trajectory as T
    seen = []
    run = T.run_problem

    def spy(prob):
        seen.append(prob.driver.opt_settings.get("mu_init"))
        return run(prob)
    monkeypatch.setattr(T, "run_problem", spy)
    m = _two_level_mission(mission, max_iter=4, nseg=2)
    a, b = m.ladder
    c = dataclasses.replace(b, name="c", adaptive=True)
    m = dataclasses.replace(m, ladder=[a, b, c], adaptive=dataclasses.replace(m.adaptive, budget=1, batch=1))
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    A.run_ladder(m, surrogate=s, name="ladder_mu", level_mu_init=level_mu, drop_levels=False)
    # a (automatic), b (warm from a), c: re-solve of b's unconverged last iterate, then the EIF re-solve
    warm = T.WARM_MU_INIT
    assert seen == [None, warm if level_mu is None else level_mu, warm, warm]


# ------------------------------------------------------------------------------------------------
# Which levels run (drop_levels) and samples on the cheaper levels (presample)
# ------------------------------------------------------------------------------------------------

def _loose(m):
    """IPOPT "converged" after a few iterations (the mechanics below do not need an optimum)."""
    return dataclasses.replace(m, optimizer=dataclasses.replace(m.optimizer, options=dict(
        m.optimizer.options, acceptable_iter=1, acceptable_constr_viol_tol=1e10, acceptable_obj_change_tol=1e10,
        acceptable_compl_inf_tol=1e10)))


def test_probe_level_is_the_top_nlp(mission):
    ch = mission.ladder
    assert A.probe_level(ch, A.ladder_plan(mission, ch, 10)) == 3          # level 4: level 5 continues on it
    assert A.probe_level(ch[:4], A.ladder_plan(mission, ch[:4], 10)) == 3  # levels 1-4: the last one
    assert A.probe_level(ch[4:], A.ladder_plan(mission, ch[4:], 10)) == 0  # one level: nothing to drop
    assert A.probe_level(ch, A.ladder_plan(mission, ch, 10, reuse=False)) == 4   # level 5 on its own problem
    lower = [dataclasses.replace(ch[0], adaptive=True)] + list(ch[1:])    # an adaptive level below: never
    assert A.probe_level(lower, A.ladder_plan(mission, lower, 10)) == 0


def test_ladder_drops_the_levels_below_a_converged_probe(mission):
    """drop_levels=True: level b, solved first from the automatic guess, converges, so level a is
    skipped; summary.json and the CLI table say so and why (2 segments, a few iterations)."""
    from mdo_ascent import results
    from mdo_ascent.cli import format_levels
    m = _loose(_two_level_mission(mission, max_iter=4, nseg=2))
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_drop", drop_levels=True)
    ra, rb = res.solution.extra["levels"]
    assert ra["name"] == "a" and ra["skipped"] is True and ra["nlp_iterations"] == 0
    assert ra["why"].startswith("level 2 converged from the automatic guess")
    assert "skipped" not in rb and rb["converged"] and rb["guess"].startswith("automatic")
    assert [lv.level.name for lv in res.levels] == ["b"] and [x.level.name for x in res.skipped] == ["a"]
    assert res.solution.extra["nlp_iterations_ladder"] == rb["nlp_iterations"] >= 1
    summary = results.summary_dict(res.solution, m)
    assert summary["levels"][0]["skipped"] is True and summary["levels"][0]["why"] == ra["why"]
    table = format_levels(summary).splitlines()
    assert "skipped: level 2 converged" in table[1] and " NO " not in table[1]     # not run is not "not converged"


def test_a_failed_probe_runs_every_level_and_is_counted(mission):
    """The probe of level b stops unconverged (max_iter 4; the acceptable exit needs 10 iterations): every
    level runs, and the probe's iterations and time are in level b's figures and the ladder's."""
    m = _two_level_mission(mission, max_iter=4, nseg=2)
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_probe_fails", drop_levels=True)
    ra, rb = res.solution.extra["levels"]
    assert "skipped" not in ra and ra["guess"] == "automatic" and rb["guess"] == "warm: a"
    assert rb["probe"]["nlp_iterations"] == 4 and rb["probe"]["outcome"].endswith("every level runs")
    assert rb["nlp_iterations"] == 4 + 4 and rb["wall_time_s"] >= rb["probe"]["wall_time_s"] > 0.0
    assert res.solution.extra["nlp_iterations_ladder"] == ra["nlp_iterations"] + rb["nlp_iterations"]
    assert res.skipped == []


def test_presampled_points_are_kept_and_counted_against_the_budget(mission):
    """presample=2: two EIF samples on level a's optimum (no re-solve; level b sees them), none on b (c
    continues on its problem), and c's loop adds only the rest of the budget of 3."""
    m = _loose(_two_level_mission(mission, max_iter=4, nseg=2))
    a, b = m.ladder
    c = dataclasses.replace(b, name="c", adaptive=True)
    m = dataclasses.replace(m, ladder=[a, b, c], adaptive=dataclasses.replace(m.adaptive, budget=3, batch=1))
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    res = A.run_ladder(m, surrogate=s, name="ladder_presample", drop_levels=False, presample=2,
                       intermediate_options={})       # the loose options above at every level
    ra, rb, rc = res.levels
    (pre,) = ra.eif_history
    assert len(pre.new_samples) == 2 and pre.stop.startswith("presample on level 1") and pre.solution is ra.solution
    assert rb.eif_history == [] and ra.n_aero_samples == 22
    assert sum(len(h.new_samples) for h in rc.eif_history) == 1 and rc.eif_history[-1].stop == "budget spent"
    assert s.n_samples == 23 and rc.n_aero_samples == 23
    for smp in pre.new_samples:                  # kept in the final surfaces
        d = np.abs(s.x[:, 0] - smp["mach"]) + np.abs(s.x[:, 1] - smp["alpha_deg"] * C.DEG)
        assert d.min() < 1e-9
    hist = res.solution.extra["eif_history"]
    assert sum(len(h["new_samples"]) for h in hist) == 3 and hist[0]["stop"].startswith("presample")


def test_surface_figures_drawn_early_are_the_answers(mission, tmp_path):
    """run_ladder's on_surfaces hook: 'fitted' once the surfaces are fitted, 'final' when the last level's
    loop is done; the figures `plots.surface_tasks` draws at each call (what `mdo-ascent run` draws in the
    background meanwhile) are byte for byte those of the answer's own `ladder_tasks`, drawn after the run."""
    from mdo_ascent import plots
    m = _adaptive_third_level(mission)
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    early, calls = tmp_path / "early", []

    def on_surfaces(stage, surrogate, initial, wind, truth):
        calls.append((stage, surrogate.n_samples, initial.n_samples))
        for names, draw in plots.surface_tasks(stage, surrogate, initial, wind, truth, mission=m):
            draw(early)                                 # drawn now, from the objects as they are now
    res = A.run_ladder(m, surrogate=s, name="ladder_early_figures", drop_levels=False, on_surfaces=on_surfaces)
    assert calls == [("fitted", 20, 20), ("final", 21, 20)]
    answer = {n: draw for names, draw in plots.ladder_tasks(res) for n in names}
    drawn = sorted(p.name for p in early.iterdir())
    assert drawn == sorted(["aero_CD.png", "aero_CL.png", "aero_CD_initial.png", "aero_CL_initial.png",
                            "atmosphere.png"])
    late = tmp_path / "late"
    for names, draw in plots.ladder_tasks(res):
        if set(names) & set(drawn):
            draw(late)
    for name in drawn:
        assert name in answer and (early / name).read_bytes() == (late / name).read_bytes(), name


def test_a_level_that_only_starts_the_next_nlp_is_capped(mission):
    """INTERMEDIATE_MAX_ITER caps the levels whose answer only starts a different NLP (levels 1-3 of the
    seed ladder), never the level the EIF loop continues (level 4) or the adaptive level itself (its first
    solve, from the automatic guess in a cold run, and its loop), and never raises a mission's lower cap."""
    ch = list(mission.ladder)
    plans = A.ladder_plan(mission, ch, None, loop_segments=mission.adaptive.loop_segments)
    got = []
    for plan in plans:
        settings = {"max_iter": 500}
        A.intermediate_settings(settings, A.INTERMEDIATE_IPOPT, plan)
        got.append(settings["max_iter"])
        assert settings["acceptable_iter"] == A.INTERMEDIATE_IPOPT["acceptable_iter"]
    assert got == [A.INTERMEDIATE_MAX_ITER] * 3 + [500, 500]
    cold = A.ladder_plan(mission, ch[-1:], None, loop_segments=mission.adaptive.loop_segments)[0]
    settings = {"max_iter": 500}
    A.intermediate_settings(settings, A.INTERMEDIATE_IPOPT, cold)
    assert settings["max_iter"] == 500
    low = {"max_iter": 4}
    A.intermediate_settings(low, A.INTERMEDIATE_IPOPT, plans[0])
    assert low["max_iter"] == 4
    untouched = {"max_iter": 500}
    A.intermediate_settings(untouched, {}, plans[0])
    assert untouched == {"max_iter": 500}


@pytest.mark.parametrize("workers", [2, 1])
def test_surfaces_fitted_in_place_while_the_probe_is_set_up(mission, monkeypatch, workers):
    """`ladder._fit_surfaces`: with tuning and a probe to set up, both coefficients' SCVR tunings run in forked
    children (`AeroSurrogate.start_tuning`) while this process calls ``prebuild`` with the still unfitted
    surrogate object, which the tunings then fill in place: the same surfaces to the bit as
    `initial_surrogate`'s, forked or (one core) not."""
    from mdo_ascent import forked
    from mdo_ascent.adaptive import ladder
    monkeypatch.setattr(forked, "fork_safe", lambda: True)          # an earlier om.Problem started MPI
    monkeypatch.setattr(forked, "default_workers", lambda: workers)
    m = dataclasses.replace(mission, surrogates=dataclasses.replace(mission.surrogates, aero=dataclasses.replace(
        mission.surrogates.aero, initial_samples=20)))
    seen = []

    def prebuild(surr):
        seen.append((surr, hasattr(surr, "models"), surr.n_samples))
        return "built"
    s, built = ladder._fit_surfaces(m, A.aero_source(m), prebuild)
    ref = A.initial_surrogate(m, A.aero_source(m))
    assert built == "built" and seen == [(s, False, 20)]
    assert s.settings == ref.settings and set(s.tuning) == {"CD", "CL"}
    mach, alpha = np.linspace(0.0, 3.0, 7), np.radians(np.linspace(0.0, 10.0, 7))
    for k, v in ref.predict(mach, alpha).items():
        for a, b in zip(s.predict(mach, alpha)[k], v):
            np.testing.assert_array_equal(a, b, err_msg=k)
    # no prebuild, or no tuning: the fit as before, nothing called
    assert ladder._fit_surfaces(m, A.aero_source(m))[1] is None
