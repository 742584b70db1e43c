"""Where the adaptive loop may sample: ``[adaptive] min_q_fraction`` (no sample where q is a small fraction
of the path's max q), on synthetic paths (no optimisation)."""
import numpy as np
import pytest

from mdo_ascent import adaptive as A
from mdo_ascent.surrogates import AeroSurrogate, AnalyticAeroSource


@pytest.fixture(scope="module")
def surrogate():
    return AeroSurrogate.from_source(AnalyticAeroSource(), n=16, tune=False, poly="constant", corr="squar_exp",
                                     n_start=1)


def _path(n=81):
    """Two phases: Mach 0 -> 10 (far outside the 0-3 sample box late, where s' is large), alpha up to
    14 deg early; q peaks mid stage 1 and is tiny at lift-off and in stage 2."""
    t = np.linspace(0.0, 300.0, n)
    mach = 10.0 * (t / 300.0) ** 1.5
    alpha = np.radians(2.0 + 12.0 * np.exp(-((t - 30.0) / 25.0) ** 2))
    q = 3.0e4 * np.exp(-((t - 70.0) / 25.0) ** 2)
    phase = np.where(t <= 120.0, "stage1", "stage2").astype(object)
    return {"time": t, "phase": phase, "mach": mach, "alpha": alpha, "q": q}


def test_min_q_fraction_keeps_samples_where_q_matters(surrogate):
    path = A.path_eif_along(_path(), surrogate)
    qmax = np.max(path.dense_q)
    # without the floor the EIF goes where s' is largest: high Mach, q a tiny fraction of its max
    pts, idx, _ = A.select_samples(path, surrogate, batch=3, min_distance=0.01)
    assert np.min(path.dense_q[idx] / qmax) < 0.05
    for f in (0.05, 0.3, 0.8):
        pts, idx, _ = A.select_samples(path, surrogate, batch=3, min_distance=0.01, min_q_fraction=f)
        assert idx.size >= 1 and np.all(path.dense_q[idx] >= f * qmax)
        ok = A.admissible(path, f)
        assert ok.sum() < ok.size and np.all(path.dense_q[ok] >= f * qmax)
        # the first pick is the largest combined EIF among the admissible points
        e = np.where(ok, path.dense_eif["combined"], -np.inf)
        assert path.dense_eif["combined"][idx[0]] == pytest.approx(np.max(e), rel=1e-12)
    assert np.all(A.admissible(path, 0.0))


def test_min_q_fraction_is_a_mission_key():
    from mdo_ascent.mission import AdaptiveOptions
    assert AdaptiveOptions().min_q_fraction == 0.0           # the seed's EIF replication


# ------------------------------------------------------------------------------------------------
# the "sensitivity" criterion
# ------------------------------------------------------------------------------------------------

def _offset_aero():
    from mdo_ascent.surrogates.source_aero import SourceAeroComp

    class OffsetAero(SourceAeroComp):
        """The analytic aero with additive per-node offsets of CD and CL (mutable options)."""

        def initialize(self):
            super().initialize()
            self.options.declare("offset", default=None, recordable=False, desc="{'CD': array, 'CL': array}")

        def compute(self, inputs, outputs):
            super().compute(inputs, outputs)
            off = self.options["offset"]
            if off is not None:
                outputs["CD"] += off["CD"]
                outputs["CL"] += off["CL"]
    return OffsetAero


@pytest.mark.slow
@pytest.mark.xfail(reason="not verified yet: IPOPT's re-solve from the optimum with CD (or CL) bumped by 1e-3 at "
                          "one node of the 4-segment seed level 1 ends at max_iter (800), so no finite difference "
                          "of the optimum is available (issue #14 item 3)", strict=False)
def test_sensitivities_match_the_optimum_change_when_a_coefficient_is_perturbed_at_one_node():
    """dJ*/dC at a node (multipliers and totals) against re-optimising with C perturbed there (central
    difference of the converged driver-scaled objective), on the seed's level 1, 4 segments."""
    import dataclasses
    from mdo_ascent import trajectory as T
    from mdo_ascent.mission import load_mission
    from pathlib import Path
    m = load_mission(Path(__file__).resolve().parents[1] / "problems" / "seed_two_stage.toml")
    m = dataclasses.replace(m, grid=dataclasses.replace(m.grid, num_segments=4),
                            optimizer=dataclasses.replace(m.optimizer, tol=1e-9, max_iter=800))
    lm = A.level_mission(m, dataclasses.replace(m.ladder[0], aero="source"))
    cls = _offset_aero()
    comps = []

    def factory(nn):
        c = cls(num_nodes=nn, function=AnalyticAeroSource.truth, output_cl_derivatives=True,
                offset={"CD": np.zeros(nn), "CL": np.zeros(nn)})
        comps.append(c)
        return c
    prob = A.build_level_problem(lm, num_segments=4, aero_factory=factory, name="sens_fd")
    ok, it, msg, secs = T.run_problem(prob)
    assert ok, msg
    sol = T.extract_solution(prob, lm, converged=ok, nlp_iterations=it, wall_time=secs, message=msg)
    sens = A.aero_sensitivities(prob, lm, sol)
    prob.driver.options["invalid_desvar_behavior"] = "ignore"       # as adaptive_sampling's re-solves
    prob.driver.opt_settings["mu_init"] = T.WARM_MU_INIT
    prob.driver.options["warm_start_multipliers"] = True            # a re-solve of a barely changed NLP
    x_opt = prob.driver._dv_array().copy()
    f0 = float(prob.driver.get_objective_values(driver_scaling=True)[prob.driver._obj_name][0])
    stage1 = comps[0]
    n1 = stage1.options["num_nodes"]
    assert np.all(sens.phase[:n1] == "stage1")
    checked = 0
    for k, eps in (("CD", 1e-3), ("CL", 1e-3)):
        g = sens.node[k][:n1]
        i = int(np.argmax(np.abs(g[1:-1]))) + 1            # an interior node where it matters most
        df = []
        for sgn in (1.0, -1.0):
            stage1.options["offset"][k][:] = 0.0
            stage1.options["offset"][k][i] = sgn * eps
            prob.driver._set_dvs(x_opt)
            ok, _, msg, _ = T.run_problem(prob)
            assert ok, msg
            df.append(float(prob.driver.get_objective_values(driver_scaling=True)[prob.driver._obj_name][0]))
        stage1.options["offset"][k][:] = 0.0
        fd = (df[0] - df[1]) / (2 * eps)
        assert abs(g[i]) > 0.0
        assert fd == pytest.approx(g[i], rel=0.05, abs=1e-3 * np.max(np.abs(g)))
        checked += 1
    assert checked == 2
    # the score: s'-weighted densities, zero where s' is zero, positive along the path
    s = AeroSurrogate.from_source(AnalyticAeroSource(), n=12, tune=False, n_start=1)
    path = A.path_eif_along(sol, s)
    score = A.sensitivity_scores(path, sens, s)
    assert score.shape == path.dense_time.shape and np.all(score >= 0.0) and np.max(score) > 0.0
    prob.cleanup()


def test_sensitivity_criterion_in_the_loop_picks_its_admissible_maximum():
    """One cycle with criterion = "sensitivity" and min_q_fraction on a 2-segment problem (a few IPOPT
    iterations: the multipliers of any IPOPT run will do for the mechanics)."""
    import dataclasses
    from pathlib import Path
    from mdo_ascent.mission import load_mission
    m = load_mission(Path(__file__).resolve().parents[1] / "problems" / "seed_two_stage.toml")
    m = dataclasses.replace(m, optimizer=dataclasses.replace(m.optimizer, max_iter=3),
                            adaptive=dataclasses.replace(m.adaptive, budget=1, batch=1, criterion="sensitivity",
                                                         min_q_fraction=0.1))
    lm = A.level_mission(m, m.ladder[0])
    src = AnalyticAeroSource()
    s = AeroSurrogate.from_source(src, n=12, tune=False, n_start=1)
    prob = A.build_level_problem(lm, num_segments=2, aero_factory=A.kriging_aero_factory(s), name="sens_loop")
    with A.blas_threads(1):
        sol, hist = A.adaptive_sampling(prob, lm, s, src)
    first = hist[0]
    (new,) = first.new_samples
    ok = A.admissible(first.path, 0.1)
    score = np.where(ok, first.path.dense_score, -np.inf)
    i = int(np.argmax(score))
    assert new["mach"] == pytest.approx(first.path.dense_mach[i], rel=1e-12)
    assert new["sensitivity_score"] == pytest.approx(np.max(score), rel=1e-12) and new["q_fraction"] >= 0.1
    assert first.eif_max["sensitivity"] >= first.eif_max["combined_admissible"] > 0.0
    prob.cleanup()
