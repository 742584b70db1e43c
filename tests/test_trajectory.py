"""Trajectory builder and solver: bookkeeping, scaling, guess, Delta III validation, warm start, failure report."""
import copy
import inspect
import math
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from mdo_ascent import trajectory as T
from mdo_ascent.components.orbit import elements_from_rv
from mdo_ascent.mission import load_mission
from mdo_ascent.solution import Solution

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
DELTA3_FINAL_MASS = 7529.712          # kg, GPOPS-II / Betts (problems/delta3_gto.toml)


def delta3():
    m = load_mission(PROBLEMS / "delta3_gto.toml")
    # the benchmark leaves the initial thrust direction free (no vertical lift-off condition)
    m.constraints.vertical_liftoff = False
    return m


PROGRESS = []           # what the driver reported through solve(iteration_progress=...) for d3_solution


@pytest.fixture(scope="module")
def d3_solution():
    m = delta3()
    return m, T.solve(m, grids=[5], name="t_traj_d3", iteration_progress=PROGRESS.append, keep_problem=True)


# ---------------------------------------------------------------------------------------- no optimisation
def test_delta3_bookkeeping():
    m = delta3()
    plans = T.plan_phases(m)
    assert [p.mass_link for p in plans] == ["none", "drop", "drop", "drop"]
    assert plans[0].m_start == pytest.approx(301454.0)
    # dropped: six spent solids, three spent solids, the burnt-out stage 1 (no propellant left)
    assert [p.drop_mass for p in plans[1:]] == pytest.approx([6 * 2280.0, 3 * 2280.0, 8830.0], rel=1e-9)
    assert plans[3].m_start == pytest.approx(4164.0 + 19300.0, rel=1e-9)
    assert [p.t_fixed for p in plans] == [True, True, True, True]
    assert not plans[3].fixed and plans[3].dur_max == pytest.approx(700.0, rel=1e-9)


def test_seed_bookkeeping_fixes_the_mass_after_staging():
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    plans = T.plan_phases(m)
    # stage 1 has a free duration, so its leftover is unknown; the mass after the drop is known exactly
    assert [p.mass_link for p in plans] == ["none", "fixed", "drop"]
    assert plans[1].m_start == pytest.approx(4500.0 + 3500.0 + 40000.0)
    assert [p.t_fixed for p in plans] == [True, False, False]


def test_scales_derived_from_the_mission_match_the_measured_refs():
    sc = T.scales(delta3())
    assert sc["r"] == 6378145.0
    assert sc["v"] == 1e3 and sc["w"] == 1e-2 and sc["t"] == 100.0
    assert sc["objective"] == -1e4 and sc["drop"] == 1e3


def test_automatic_guess_stays_above_ground_and_ends_on_the_target_orbit():
    automatic_guess = inspect.unwrap(T.automatic_guess)      # the guess itself, not --perturb's perturbation
    for name in ("delta3_gto.toml", "seed_two_stage.toml"):
        m = load_mission(PROBLEMS / name)
        g = automatic_guess(m)
        rad = np.sqrt(np.sum(g["r"] ** 2, axis=1))
        assert rad.min() >= m.planet.radius + min(0.0, m.launch.altitude) - 1e-6
        r0, v0, u0 = T.launch_state(m)
        assert np.allclose(g["r"][0], r0) and np.allclose(g["v"][0], v0) and np.allclose(g["u"][0], u0)
        assert np.allclose(np.sqrt(np.sum(g["u"] ** 2, axis=1)), 1.0)
        el = elements_from_rv(g["r"][-1], g["v"][-1], mu=m.planet.mu)
        tg = m.target
        if tg.kind == "circular":
            assert el["r_mag"] - m.planet.radius == pytest.approx(tg.altitude, abs=1.0)
            assert el["e"] < 1e-9
        else:
            assert el["a"] == pytest.approx(tg.a, rel=1e-9) and el["e"] == pytest.approx(tg.e, rel=1e-9)
            assert el["raan"] == pytest.approx(tg.raan, abs=1e-9)
        assert el["i"] == pytest.approx(tg.i, abs=1e-9)
        assert g["m"][0] == m.vehicle.gross_mass


def test_build_problem_constraints_and_guess():
    m = delta3()
    prob = T.build_problem(m, num_segments=3, name="t_traj_build")
    prob.final_setup()
    cons = prob.driver._cons
    names = list(cons)
    assert any("h_vec" in n for n in names) and any("e_vec" in n for n in names)
    e_con = next(n for n in names if "e_vec" in n)
    assert cons[e_con]["size"] == 2                       # two components: h . e = 0 fixes the third
    assert sum("linkages" in n for n in names) == 3 * 4   # r, v, u, m at each of three boundaries
    assert any("u_norm" in n for n in names)
    prob.run_model()
    r0, v0, _ = T.launch_state(m)
    assert np.allclose(prob.get_val("traj.phase1.timeseries.r")[0], r0)
    assert np.allclose(prob.get_val("traj.phase1.timeseries.v")[0], v0)
    assert prob.get_val("traj.phase1.timeseries.m")[0] == pytest.approx(301454.0)
    assert prob.get_val("traj.phase4.timeseries.h").min() > -1.0


def test_other_transcriptions_build():
    for kind in ("gauss-lobatto", "birkhoff"):
        m = delta3()
        m.grid.transcription = kind
        prob = T.build_problem(m, num_segments=2, name=f"t_traj_{kind}")
        prob.run_model()
        assert np.isfinite(prob.get_val("traj.phase4.timeseries.m")).all()


def test_vertical_liftoff_adds_the_initial_direction():
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    prob = T.build_problem(m, num_segments=2, name="t_traj_vertical")
    prob.final_setup()
    assert any(n.startswith("traj.stage1.u[initial]") for n in prob.driver._cons)


# ---------------------------------------------------------------------------------------------- Delta III
def test_delta3_final_mass_on_a_coarse_grid(d3_solution):
    m, sol = d3_solution
    assert isinstance(sol, Solution) and sol.converged, sol.message
    assert sol.final_mass == pytest.approx(DELTA3_FINAL_MASS, rel=1e-3)
    assert sol.final_time == pytest.approx(924.14, abs=1.0)
    t = sol.terminal
    assert t["a_km"] == pytest.approx(24361.14, rel=1e-6) and t["e"] == pytest.approx(0.7308, abs=1e-6)
    assert t["i_deg"] == pytest.approx(28.5, abs=1e-5) and t["raan_deg"] == pytest.approx(269.8, abs=1e-5)
    assert t["argp_deg"] == pytest.approx(130.5, abs=1e-5)
    assert [p.name for p in sol.phases] == ["phase1", "phase2", "phase3", "phase4"]
    for a, b in zip(sol.phases[:-1], sol.phases[1:]):
        assert a.t_end == pytest.approx(b.t_start)
    assert sol.phases[0].m_start - sol.phases[0].m_end == pytest.approx(75.2 * (6 * 628500 / (9.80665 *
                                                                                  283.3336350218602) + 1083100 / (9.80665 * 301.6877640001453)), rel=1e-6)
    for key in ("time", "phase", "r", "v", "m", "u", "w", "h", "mach", "alpha", "q", "thrust", "v_rel"):
        assert key in sol.timeseries
        assert len(sol.timeseries[key]) == len(sol.timeseries["time"])
    assert sol.timeseries["r"].shape[1] == 3
    assert sol.timeseries["h"].min() > -1.0
    assert sol.infeasibility is None
    assert sol.extra["grid_history"][0]["num_segments"] == 5


def test_progress_every_10_iterations_and_the_problem_is_kept(d3_solution):
    m, sol = d3_solution
    assert [p["iteration"] for p in PROGRESS] == list(range(0, sol.nlp_iterations + 1, 10))
    assert all(p["stage"] == "5 seg" and set(p) >= {"objective", "infeasibility", "mu"} for p in PROGRESS)
    prob = sol.extra["problem"]
    assert isinstance(prob, om.Problem) and prob.driver.ipopt_iterations == sol.nlp_iterations
    hist = {h[0]: h for h in prob.driver.ipopt_history}         # (iteration, objective, inf_pr, inf_du, mu)
    for p in PROGRESS:
        assert (p["objective"], p["infeasibility"], p["mu"]) == (hist[p["iteration"]][1], hist[p["iteration"]][2],
                                                                  hist[p["iteration"]][4])
    assert PROGRESS[0]["infeasibility"] > 0.1 > 1e-5 > prob.driver.ipopt_history[-1][2]     # guess -> optimum


def test_delta3_explicit_simulation_agrees(d3_solution):
    m, sol = d3_solution
    err = sol.simulate_terminal_error
    assert set(err) >= {"position_m", "velocity_m_s", "mass_kg"}
    # 5 Radau segments: with the control interpolated per segment the collocated and integrated states
    # agree to metres (measured 5.4 m); the spline of w across segments had given a few km
    assert err["position_m"] < 200.0 and err["velocity_m_s"] < 0.5 and err["mass_kg"] < 1e-3
    assert err["adequate"] and err["threshold_position_m"] == pytest.approx(1e-4 * 6558018.888)   # 1e-4 r_p


def test_the_simulation_tolerance_adds_nothing_to_the_error_it_measures(d3_solution):
    """`trajectory.SIMULATION_RTOL` (the rtol of the explicit simulation's RK45): the terminal errors agree with a
    100x tighter integration to centimetres, far below the collocation error (metres) and the thresholds."""
    m, sol = d3_solution
    base = T.simulate_solution(m, sol)
    tight = T.simulate_solution(m, sol, rtol=T.SIMULATION_RTOL / 100)
    assert abs(base["position_m"] - tight["position_m"]) < 0.05 < 1.0 < tight["position_m"]
    assert abs(base["velocity_m_s"] - tight["velocity_m_s"]) < 1e-4 and base["nfev"] <= tight["nfev"]


def test_warm_start_from_a_solution_starts_at_its_optimum(d3_solution):
    """A warm start from a solution on the same grid: IPOPT's iteration 0 has the optimum's objective (the
    guess is written exactly), and the run converges to the same final mass. How many iterations it then
    takes follows the floating-point path (bench/ascent.py measures warm vs cold over perturbed ensembles)."""
    m, sol = d3_solution
    prob = T.build_problem(m, num_segments=5, name="t_traj_warm")
    T.set_initial_guess(prob, m, sol)
    ok, iters, msg, _ = T.run_problem(prob)
    warm = T.extract_solution(prob, m, converged=ok, nlp_iterations=iters, message=msg)
    assert ok, msg
    cold_end, warm_start = sol.extra["problem"].driver.ipopt_history[-1], prob.driver.ipopt_history[0]
    assert warm_start[0] == 0 and warm_start[1] == pytest.approx(cold_end[1], rel=1e-9)
    # both converged (tol 1e-6 on the scaled NLP); the optimum is flat in the last digits
    assert warm.final_mass == pytest.approx(sol.final_mass, abs=0.05)


def test_a_vehicle_that_cannot_fly_the_mission_gets_a_clear_report():
    m = delta3()
    m.name = "delta3_overloaded"
    m.vehicle.payload_mass = 60000.0          # ideal delta-v below the orbital speed
    sol = T.solve(m, name="t_traj_heavy")
    assert not sol.converged
    inf = sol.infeasibility
    assert inf["verdict"] == "insufficient performance"
    assert inf["max_violation"] > 0.0 and inf["worst_constraint"]
    assert inf["ideal_delta_v_m_s"] < inf["orbit_speed_m_s"]


# ------------------------------------------------------------------------------------- seed two-stage
def test_seed_two_stage_reaches_the_185_km_polar_orbit():
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    sol = T.solve(m, grids=[10], name="t_traj_seed", simulate=False)
    assert sol.converged, sol.message
    t = sol.terminal
    assert t["altitude_km"] == pytest.approx(185.0, abs=0.1)
    assert t["i_deg"] == pytest.approx(90.0, abs=0.01)
    assert t["e"] < 1e-4
    ts = sol.timeseries
    assert ts["q_alpha"].max() <= m.constraints.max_q_alpha * (1 + 1e-4)
    assert ts["a_axial"].max() <= m.constraints.max_axial_accel * (1 + 1e-4)
    stage1 = ts["phase"] == "stage1"
    assert ts["alpha"][stage1][-1] <= m.constraints.burnout_alpha_max["stage1"] + 1e-4
    assert sol.phases[1].m_start == pytest.approx(48000.0)       # stage 1 dropped with what it did not burn
    # final mass by hand: 48 t after staging less the stage-2 flow 450 kN / (g0 345 s) over its burn (problem
    # file), exact for a constant flow on any mesh; the vehicle reaches orbit with payload and stage-2 dry mass
    burn = sol.phases[-1]
    assert sol.final_mass == pytest.approx(48000.0 - 450e3 / (9.80665 * 345.0) * (burn.t_end - burn.t_start), rel=1e-9)
    assert sol.final_mass > 4500.0 + 3500.0


# --------------------------------------------------------------------- stability criterion (seed eq. 4)
@pytest.fixture(scope="module")
def seed_coarse():
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    return m, T.solve(m, grids=[5], name="t_traj_seed_stab", simulate=False)


def test_stability_criterion_is_a_constraint_of_the_seed_case():
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    assert [s.phase for s in m.constraints.stability] == ["stage1"]
    prob = T.build_problem(m, num_segments=2, name="t_traj_stab_build")
    prob.final_setup()
    con = prob.driver._cons["stability_stage1.W"]
    nn = prob.get_val("traj.stage1.timeseries.time").size
    assert con["size"] == nn and con["upper"] == pytest.approx(1.0)
    prob.run_model()
    W = prob.get_val("stability_stage1.W")
    assert np.all(np.isfinite(W)) and np.all(W >= 0.0)
    # without a criterion the ODE has no lift-rate chain and the model no StabilityComp
    m.constraints.stability = []
    prob = T.build_problem(m, num_segments=2, name="t_traj_stab_none")
    prob.final_setup()
    assert not any("stability" in n for n in prob.driver._cons)


def test_stability_criterion_satisfied_at_the_optimum(seed_coarse):
    m, sol = seed_coarse
    assert sol.converged, sol.message
    assert sol.terminal["altitude_km"] == pytest.approx(185.0, abs=0.1)
    rep = sol.extra["stability"]
    assert len(rep) == 1 and rep[0]["phase"] == "stage1"
    ts = sol.timeseries
    stage1 = ts["phase"] == "stage1"
    W = ts["W"]
    assert np.all(np.isfinite(W[stage1])) and np.all(np.isnan(W[~stage1]))
    assert np.all(np.isfinite(ts["CL_dot"][stage1]))
    assert 0.0 < np.max(W[stage1]) <= 1.0 + 1e-6
    assert sol.extra["max_W"]["stage1"] == pytest.approx(np.max(W[stage1]))
    assert not rep[0]["active"]          # W ~ 0.01 without wind: far below 1


def test_a_small_w_max_makes_the_stability_criterion_active(seed_coarse):
    m0, sol0 = seed_coarse
    m = copy.deepcopy(m0)
    w_max = 0.5 * sol0.extra["max_W"]["stage1"]
    m.constraints.stability[0].w_max = w_max
    sol = T.solve(m, grids=[5], name="t_traj_seed_stab_tight", simulate=False, guess=sol0)
    assert sol.converged, sol.message
    rep = sol.extra["stability"][0]
    assert rep["active"] and rep["max_W"] == pytest.approx(w_max, rel=1e-4)
    assert sol.final_mass < sol0.final_mass          # a binding constraint costs payload
    assert sol.terminal["altitude_km"] == pytest.approx(185.0, abs=0.1)


# ------------------------------------------------------------------------------------------- sizing hooks
def _sized_problem(m, name, connect=True):
    import openmdao.api as om
    prob = T.build_problem(m, num_segments=2, name=name, setup=False, sizing=True)
    inputs = T.sizing_inputs(m)
    if connect:
        ivc = prob.model.add_subsystem("sizer", om.IndepVarComp(), promotes_outputs=["*"])
        for key, (val, units, _) in inputs.items():
            ivc.add_output(key.replace("sizing:", "out:"), val=val, units=units)
            prob.model.connect(key.replace("sizing:", "out:"), key)
    prob.setup(check=False, force_alloc_complex=True)
    T.set_initial_guess(prob, m)
    return prob, inputs


def test_sizing_inputs_of_the_two_cases():
    d3 = T.sizing_inputs(delta3())
    assert set(d3) == {"sizing:liftoff_mass", "sizing:drop_mass:phase2", "sizing:drop_mass:phase3",
                       "sizing:drop_mass:phase4", "sizing:duration:phase1", "sizing:duration:phase2",
                       "sizing:duration:phase3"}
    assert d3["sizing:drop_mass:phase2"][0] == pytest.approx(6 * 2280.0)
    assert d3["sizing:duration:phase3"][0] == pytest.approx(110.6, abs=1e-9)
    seed = T.sizing_inputs(load_mission(PROBLEMS / "seed_two_stage.toml"))
    # stage 1 burns for a free time: the mass after its drop is the input, not the dropped mass
    assert set(seed) == {"sizing:liftoff_mass", "sizing:initial_mass:staging"}
    assert seed["sizing:initial_mass:staging"][0] == pytest.approx(48000.0)


def test_sizing_model_matches_the_plain_model_at_the_mission_values():
    m = delta3()
    sized, _ = _sized_problem(m, "t_traj_sized_same", connect=False)
    plain = T.build_problem(m, num_segments=2, name="t_traj_plain_same")
    for p in (sized, plain):
        p.run_model()
    for var in ("m", "time", "r"):
        assert np.allclose(sized.get_val(f"traj.phase4.timeseries.{var}"),
                           plain.get_val(f"traj.phase4.timeseries.{var}"), rtol=1e-12)
    # the sized drop constraint holds where the plain linkage does
    gap = sized.get_val("mass_drop_phase2.gap")
    link = plain.get_val("traj.linkages.phase1:m_final|phase2:m_initial")
    assert gap == pytest.approx(link - 6 * 2280.0, abs=1e-6)


def test_sizing_inputs_have_exact_totals():
    m = delta3()
    prob, inputs = _sized_problem(m, "t_traj_sized_totals")
    prob.run_model()
    # perturb the sizing inputs: the model follows them
    prob.set_val("out:liftoff_mass", 300000.0, units="kg")
    prob.set_val("out:duration:phase1", 70.0, units="s")
    prob.run_model()
    assert prob.get_val("traj.phase1.timeseries.m")[0] == pytest.approx(300000.0)
    assert prob.get_val("traj.phase1.timeseries.time")[-1] == pytest.approx(70.0)
    # the start times after a sized burn are design variables tied by the time linkage constraints
    assert prob.get_val("traj.linkages.phase1:time_final|phase2:time_initial") == pytest.approx(70.0 - 75.2)
    assert "traj.phase2.t_initial" in prob.model.get_design_vars()
    of = ["traj.phase1.timeseries.m", "traj.linkages.phase1:time_final|phase2:time_initial", "mass_drop_phase2.gap",
          "traj.phases.phase1.collocation_constraint.defects:m",
          "traj.phases.phase2.collocation_constraint.defects:v", "traj.phases.phase4.collocation_constraint.defects:r"]
    wrt = [k.replace("sizing:", "out:") for k in inputs]
    data = prob.check_totals(of=of, wrt=wrt, method="cs", out_stream=None)
    for key, d in data.items():
        fwd = d["J_fwd"]
        assert np.allclose(fwd, d["J_fd"], rtol=1e-6, atol=1e-8), key
    J = prob.compute_totals(of=of, wrt=wrt)
    assert J["traj.phase1.timeseries.m", "out:liftoff_mass"][0, 0] == pytest.approx(1.0)
    assert J["mass_drop_phase2.gap", "out:drop_mass:phase2"][0, 0] == pytest.approx(-1.0)
    assert J["traj.linkages.phase1:time_final|phase2:time_initial", "out:duration:phase1"][0, 0] == pytest.approx(1.0)
    assert np.abs(J["traj.phases.phase1.collocation_constraint.defects:m", "out:duration:phase1"]).max() > 0.0
    assert np.abs(J["traj.phases.phase1.collocation_constraint.defects:m", "out:liftoff_mass"]).max() > 0.0


# ------------------------------------------------------------------------------ explicit simulation helpers
def test_segment_bounds_split_at_repeated_nodes():
    t = np.array([0.0, 1.0, 2.0, 2.0, 3.0, 4.0, 4.0, 5.0])
    assert T.segment_bounds(t) == [(0, 3), (3, 6), (6, 8)]
    assert T.segment_bounds(np.linspace(0.0, 1.0, 7)) == [(0, 7)]          # Birkhoff: one segment


def test_segment_polynomials_reproduce_a_piecewise_cubic_control():
    """The control of a collocation is a polynomial per segment with a kink at the boundary: the
    per-segment Lagrange interpolant is exact, a spline across segments is not."""
    from scipy.interpolate import CubicSpline
    nodes = np.array([0.0, 0.155, 0.645, 1.0])                             # Radau-like, order 3
    t = np.concatenate([nodes, 1.0 + nodes])
    f = lambda x: np.where(x <= 1.0, x ** 3, 1.0 + 3.0 * (x - 1.0) - 2.0 * (x - 1.0) ** 2)
    w = np.stack([f(t), -f(t), 2.0 * f(t)], axis=1)
    polys = T._segment_polynomials(t, w)
    assert len(polys) == 2
    for x in (0.3, 0.9, 1.2, 1.8):
        P = next(p for lo, hi, p in polys if lo <= x <= hi)
        assert np.allclose(P(x), [f(x), -f(x), 2.0 * f(x)], rtol=1e-12, atol=1e-12)
    keep = T.segment_bounds(t)
    tt = np.concatenate([t[a:b] if j == 0 else t[a + 1:b] for j, (a, b) in enumerate(keep)])
    ww = np.concatenate([w[a:b] if j == 0 else w[a + 1:b] for j, (a, b) in enumerate(keep)])
    assert abs(CubicSpline(tt, ww[:, 0])(1.2) - f(1.2)) > 1e-3           # the spline misses the kink


def test_grid_verdict_thresholds():
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    rad, speed = T.target_radius_speed(m)
    ok = T.grid_verdict(m, {"position_m": 10.0, "velocity_m_s": 0.03})
    assert ok["adequate"] and ok["threshold_position_m"] == pytest.approx(1e-4 * rad)
    assert ok["threshold_velocity_m_s"] == pytest.approx(1e-4 * speed)
    assert not T.grid_verdict(m, {"position_m": 17e3, "velocity_m_s": 84.0})["adequate"]


def test_an_unfinished_run_is_not_called_insufficient_performance():
    """A state where every burn sits at propellant depletion (where the seed vehicle's max-burnout-mass
    optimum also is) while defects are still violated, as when max_iter stops a run: 'not converged', not
    'insufficient performance' (that needs only final boundary constraints violated, or the ideal delta-v).
    The state is built, not reached: the automatic guess (kinematic: large defects, on the target orbit) with
    every free burn's duration set to its propellant-depletion bound. Where an IPOPT run cut at a given
    iteration stands follows the floating-point path (on one CPU, not at depletion at iteration 60)."""
    from mdo_ascent import adaptive as A
    from mdo_ascent.surrogates.aero_data import AnalyticAeroSource
    from mdo_ascent.surrogates.kriging_aero import AeroSurrogate
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    lm = A.level_mission(m, m.ladder[0])               # ladder level 1
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=20, tune=False, n_start=1)
    prob = A.build_level_problem(lm, num_segments=3, aero_factory=A.kriging_aero_factory(s),
                                 name="t_traj_unfinished")
    free = [p for p in T.plan_phases(lm) if p.kind == "burn" and not p.fixed]
    assert free
    for plan in free:
        T._phase(prob, plan.pid).set_val("t_duration", plan.dur_max, units="s")
    prob.run_model()
    rep = T.infeasibility_report(prob, lm)
    assert rep["burns_at_propellant_depletion"] and rep["ideal_delta_v_m_s"] > rep["orbit_speed_m_s"]
    assert not T._is_terminal(rep["worst_constraint"]) and rep["max_violation_scaled"] > T.VERDICT_VIOLATION
    assert rep["verdict"] == "not converged"
    # one burn short of depletion: the flag follows the durations
    T._phase(prob, free[0].pid).set_val("t_duration", 0.9 * free[0].dur_max, units="s")
    prob.run_model()
    rep = T.infeasibility_report(prob, lm)
    assert not rep["burns_at_propellant_depletion"] and rep["verdict"] == "not converged"
    assert T._is_terminal("traj.stage2.r_mag[final]")
    assert not T._is_terminal("traj.linkages.stage1:r_final|staging:r_initial")


# ------------------------------------------------------------------- constraints table (issue #13 item 1)
def _check_table_against_the_timeseries(m, sol):
    """Each path entry's extreme is the max (min for the altitude) of its timeseries quantity, reached where
    the entry says; active iff the margin is ~0 and the multiplier nonzero."""
    from mdo_ascent import constraint_report as CR
    ts = sol.timeseries
    by = {e["name"]: e for e in sol.extra["constraints"]}
    for var, label, attr, _, units, k in CR.PATH:
        if getattr(m.constraints, attr, None) is None:       # a reentry limit (load factor): none here
            assert label not in by
            continue
        e = by[label]
        y = np.asarray(ts[var]) * k
        assert e["extreme"] == pytest.approx(float(np.max(y)), rel=1e-12)
        assert e["t_s"] == pytest.approx(float(ts["time"][int(np.argmax(y))]))
        assert e["margin"] == pytest.approx(e["limit"] - e["extreme"], abs=1e-12)
    h = by["minimum altitude"]
    first = 1 if m.launch.altitude <= m.constraints.min_altitude + 1.0 else 0    # a pad on the limit: skipped
    assert h["extreme"] == pytest.approx(float(np.min(np.asarray(ts["h"])[first:])) / 1e3, rel=1e-12)
    for e in sol.extra["constraints"]:
        if e["sense"] != "=":
            assert e["active"] == (e["margin_relative"] <= CR.ACTIVE_MARGIN
                                   and e["multiplier"] > CR.ACTIVE_MULTIPLIER), e


def test_delta3_constraints_table(d3_solution):
    m, sol = d3_solution
    _check_table_against_the_timeseries(m, sol)
    by = {e["name"]: e for e in sol.extra["constraints"]}
    # Delta III (delta3-data.md) targets a = 24361.14 km, e = 0.7308, i = 28.5, RAAN 269.8, argp 130.5 deg
    for name, target in (("semi-major axis", 24361.14), ("eccentricity", 0.7308), ("inclination", 28.5),
                         ("RAAN", 269.8), ("argument of perigee", 130.5)):
        assert by[name]["limit"] == pytest.approx(target, rel=1e-12) and by[name]["active"]
        assert by[name]["extreme"] == pytest.approx(target, rel=1e-5)
    assert by["semi-major axis"]["extreme"] == pytest.approx(sol.terminal["a_km"], rel=1e-12)
    # the progress reports the final mass in kg: the scaled objective times the objective's ref
    ref = T.scales(m)["objective"]
    assert all(p["objective_units"] == "kg" and p["objective_value"] == pytest.approx(p["objective"] * ref)
               for p in PROGRESS)


def test_seed_constraints_table(seed_coarse):
    m, sol = seed_coarse
    _check_table_against_the_timeseries(m, sol)
    by = {e["name"]: e for e in sol.extra["constraints"]}
    # seed limits: q*alpha 150 kPa*deg, axial 6 g, burnout alpha 5 deg, W <= 1
    assert by["q*alpha"]["limit"] == pytest.approx(150.0) and by["axial acceleration"]["limit"] == pytest.approx(6.0)
    assert by["burnout alpha (stage1)"]["extreme"] == pytest.approx(
        math.degrees(float(np.asarray(sol.timeseries["alpha"])[sol.timeseries["phase"] == "stage1"][-1])))
    w = [e for e in sol.extra["constraints"] if e["name"].startswith("stability W")][0]
    assert w["extreme"] == pytest.approx(sol.extra["max_W"]["stage1"])
    assert by["q*alpha"]["active"]              # the seed optimum rides its q*alpha limit (issue #13)


def test_trajectory_problem_computes_no_unread_kriging_std():
    """Nothing in the trajectory model reads the Kriging s' (the EIF takes it from the surrogate): every
    `KrigingAeroComp` of `build_problem` has option std off (`unread_std_off`, no variance computed); a
    problem built with setup=False whose outer model reads CL_std keeps it on that phase."""
    from mdo_ascent.adaptive import initial_surrogate, kriging_aero_factory, level_mission
    from mdo_ascent.surrogates import KrigingAeroComp
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    lm = level_mission(m, m.ladder[0])
    sur = initial_surrogate(lm, n=20, tune=False, poly="constant", corr="matern52", n_start=1)
    prob = T.build_problem(lm, num_segments=2, aero_factory=kriging_aero_factory(sur), name="t_std_off")
    comps = list(prob.model.system_iter(recurse=True, typ=KrigingAeroComp))
    assert comps and not any(c.options["std"] for c in comps)
    prob = T.build_problem(lm, num_segments=2, aero_factory=kriging_aero_factory(sur), setup=False,
                           name="t_std_read")
    nn = 2 * 4                              # Radau order 3: 4 nodes per segment
    prob.model.add_subsystem("user", om.ExecComp("y = 2 * x", x=np.ones(nn), y=np.ones(nn)))
    prob.model.connect("traj.stage1.rhs_all.aero.CL_std", "user.x")
    prob.setup()
    on = {c.pathname: c.options["std"] for c in prob.model.system_iter(recurse=True, typ=KrigingAeroComp)}
    assert on.pop("traj.phases.stage1.rhs_all.aero") and on and not any(on.values())
    prob.run_model()
    assert np.all(np.isfinite(prob.get_val("user.y"))) and np.all(prob.get_val("user.y") > 0.0)


def test_simulation_rhs_is_the_mission_model():
    """The explicit simulation's right-hand side (values-only surrogates, values written straight into the
    model's vectors) equals the AscentODE the optimisation runs, with the full Kriging aero and wind, read
    through set_val / get_val."""
    from mdo_ascent.adaptive import initial_surrogate, kriging_aero_factory, level_mission
    from mdo_ascent.surrogates import KrigingWindProfile
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    lm = level_mission(m, m.ladder[-1])
    sur = initial_surrogate(lm, n=20, tune=False, poly="constant", corr="matern52", n_start=1)
    wind = KrigingWindProfile.representative(tune=False, poly="constant", corr="matern32", n_start=1,
                                             theta_bounds=(0.5, 100.0))
    plan = T.plan_phases(lm)[0]
    fast = T._ODEEval(lm, plan, kriging_aero_factory(sur), wind, name="t_sim_rhs_fast")
    assert fast._views is not None
    assert fast._run != fast.p.model.run_solve_nonlinear          # the lean run (no OpenMDAO framework) in use
    assert fast.p.model.ode.aero.options["values_only"]
    assert not fast.p.model.ode.aero.options["std"]            # no input of the one-node model reads s'
    full = T._ODEEval(lm, plan, kriging_aero_factory(sur), wind, name="t_sim_rhs_full")
    full.p.model.ode.aero.options["values_only"] = False
    full.p.model.ode.wind.options["profile"] = wind
    rng = np.random.default_rng(3)
    r0, v0, _ = T.launch_state(lm)
    for h, speed in ((2e3, 150.0), (11e3, 600.0), (45e3, 1800.0)):
        up = r0 / np.linalg.norm(r0)
        y = np.concatenate([r0 + h * up, v0 + speed * (0.6 * up + 0.8 * rng.normal(size=3) / 3),
                            [2.0e5], [0.8, 0.5, 0.33]])
        w = rng.normal(scale=1e-3, size=3)
        assert np.allclose(fast(y, w), full._call_set_get(y, w), rtol=1e-12, atol=1e-12)
        lean = fast(y, w)
        assert np.array_equal(lean, fast._call_set_get(y, w))       # the lean run is the framework's, bitwise


def test_warm_start_from_another_payload_keeps_the_missions_fixed_masses():
    """A guess from a vehicle with another payload (the seed case: 4.5 t lighter) must not carry its masses
    into the fixed initial masses: lift-off and the staging coast (mass known exactly after the drop) start
    at this mission's masses, and the guess's mass history is shifted onto them (its burn kept)."""
    from mdo_ascent.trajectory.plan import plan_phases
    heavy = load_mission(PROBLEMS / "seed_two_stage.toml")
    light = copy.deepcopy(heavy)
    light.vehicle.payload_mass -= 4500.0
    plans_h, plans_l = plan_phases(heavy), plan_phases(light)
    assert any(p.mass_link == "fixed" for p in plans_h[1:])            # the case this test is about
    guess = T.automatic_guess(light, plans_l)
    prob = T.build_problem(heavy, num_segments=2, name="t_traj_other_payload")
    T.set_initial_guess(prob, heavy, guess)
    prob.final_setup()
    for k, plan in enumerate(plans_h):
        m = prob.get_val(f"traj.{plan.pid}.states:m", units="kg").ravel()
        if k == 0:
            assert m[0] == pytest.approx(heavy.vehicle.gross_mass, rel=1e-12)
        elif plan.mass_link == "fixed":
            assert m[0] == pytest.approx(plan.m_start, rel=1e-12)
            assert plan.m_start == pytest.approx(plans_l[k].m_start + 4500.0, rel=1e-12)
        burned = m[0] - m[-1]
        sel = np.asarray(guess["phase"]) == plan.name
        assert burned == pytest.approx(np.ptp(np.asarray(guess["m"])[sel]), rel=1e-6, abs=1e-6)
