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
