import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose
from openmdao.utils.assert_utils import assert_check_partials


from mdo_ascent import constants as C
from mdo_ascent.components.aero import seed_cd, seed_cl
from mdo_ascent.surrogates.aero_data import AnalyticAeroSource
from mdo_ascent.surrogates.kriging import (DEFAULT_HYPER_OPT, MAX_COND, SMT_DEFAULT_THETA0, ReducedLikelihood,
                                           fit_kriging)
from mdo_ascent.surrogates.kriging_aero import WARM_REFIT_STARTS, AeroSurrogate, KrigingAeroComp, saturate
from tests.partials import assert_partials_scaled

OUTS = ("CD", "CL", "CD_std", "CL_std", "CL_mach", "CL_alpha")


@pytest.fixture(scope="module")
def surrogate():
    # small, fast fit: 24 samples, fixed kernels (the SCVR tuning is tested in test_kriging.py)
    return AeroSurrogate.from_source(AnalyticAeroSource(), n=24, tune=False, poly="linear",
                                     corr="matern52", n_start=1)


def _problem(name, s, mach, alpha):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("c", KrigingAeroComp(num_nodes=len(mach), surrogate=s), promotes=["*"])
    p.setup(force_alloc_complex=True)
    p.set_val("mach", mach)
    p.set_val("alpha", alpha)
    p.run_model()
    return p


# inside the box, near its edges, and far outside (M up to 25, alpha up to 180 deg)
INSIDE = (np.array([0.3, 1.1, 1.7, 2.6, 0.9]), np.radians([1.0, 4.0, 7.5, 9.0, 2.2]))
OUTSIDE = (np.array([2.95, 3.2, 4.0, 8.0, 25.0, 1.0, 0.5, 3.5]),
           np.radians([9.9, 10.5, 20.0, 45.0, 90.0, 95.0, 170.0, 11.0]))


@pytest.mark.parametrize("pts", [INSIDE, OUTSIDE], ids=["inside", "outside"])
def test_partials(surrogate, pts):
    p = _problem(f"kaero_partials_{len(pts[0])}", surrogate, *pts)
    # complex step (compute is cs-safe by the value + i J.imag trick) ...
    assert_partials_scaled(p.check_partials(method="cs", out_stream=None), rtol=1e-10)
    # ... and central differences of the real compute, the independent check of the analytic partials
    d = p.check_partials(method="fd", form="central", step=1e-6, out_stream=None)
    assert_check_partials(d, atol=2e-6, rtol=2e-6)
    for key, jac in d["c"].items():     # and relative to each Jacobian's own magnitude (1e-5 of it: the central
        # differences' truncation error on the standard errors, measured 5e-6 of the CL_std Jacobian's scale)
        scale = max(np.max(np.abs(jac["J_fd"])), np.max(np.abs(jac["J_fwd"])), 1e-300)
        assert_allclose(jac["J_fwd"], jac["J_fd"], rtol=1e-5, atol=1e-5 * scale, err_msg=str(key))
    # CL_mach/CL_alpha partials are nonzero second derivatives inside the box
    if pts is INSIDE:
        assert np.max(np.abs(d["c"]["CL_alpha", "alpha"]["J_fwd"])) > 1e-3


def test_values_against_seed_model_and_predictor(surrogate):
    m, a = INSIDE
    p = _problem("kaero_values", surrogate, m, a)
    cd, cl = p.get_val("CD"), p.get_val("CL")
    # a 24-sample surface reproduces eqs. 13-14 to a few percent inside the box ...
    assert_allclose(cd, seed_cd(m, a), rtol=0.06)
    assert_allclose(cl, seed_cl(m, a), rtol=0.06, atol=0.01)
    # ... its slope dCL/dalpha is close to the analytic one (CL nearly linear in alpha)
    assert_allclose(p.get_val("CL_alpha"), seed_cl_alpha(m, a), rtol=0.1)
    # ... and it returns the samples themselves at the samples, with a tiny s'
    xs = surrogate.x[:5]
    p2 = _problem("kaero_at_samples", surrogate, xs[:, 0], xs[:, 1])
    assert_allclose(p2.get_val("CD"), surrogate.y["CD"][:5], rtol=1e-8)
    assert np.all(p2.get_val("CD_std") < 1e-5) and np.all(p.get_val("CD_std") > 1e-6)
    # direct SMT prediction inside the box (no saturation there)
    smt = surrogate.models["CL"].predict_values(np.column_stack(INSIDE))[:, 0]
    assert_allclose(cl, smt, rtol=1e-10)


def seed_cl_alpha(m, a):
    from mdo_ascent.components.aero import seed_cl_partials
    return seed_cl_partials(m, a)[2]


def test_outside_the_box_is_saturated_and_uncertain(surrogate):
    mach = np.concatenate([np.linspace(0.0, 25.0, 60), np.full(40, 1.5)])
    alpha = np.concatenate([np.full(60, 5.0 * C.DEG), np.linspace(0.0, np.pi, 40)])
    pred = surrogate.predict(mach, alpha)
    for k in OUTS:
        assert np.all(np.isfinite(pred[k][0]))
    assert np.all(pred["CD"][0] > 0.1)                   # finite, positive CD everywhere
    lo, hi = surrogate.box[0]
    w = surrogate.margin * (hi - lo)
    far = mach > hi + 20 * w
    # held: the mean at M = 25 equals the mean at the saturation limit hi + w (tanh(20) = 1 - 8e-18)
    at_limit = surrogate.predictors["CD"].mean(np.array([[hi + w, 5 * C.DEG]]))[0]
    assert_allclose(pred["CD"][0][far], at_limit, rtol=1e-9)
    assert np.all(np.abs(pred["CL_mach"][0][far]) < 1e-8)
    # s' keeps growing away from the data, far beyond its in-box size
    s_far = pred["CD_std"][0][mach > 10.0]
    assert np.all(np.diff(s_far) >= -1e-12) and s_far[-1] > 50 * np.max(surrogate.predict(*INSIDE)["CD_std"][0])
    # saturation is C2: identity inside, slope 1 and zero curvature at the edge
    v, d1, d2 = saturate(np.array([1.0, 3.0, 3.0 + 1e-9, 100.0]), 0.0, 3.0, 0.3)
    assert_allclose(v, [1.0, 3.0, 3.0 + 1e-9, 3.3])
    assert_allclose(d1[:3], 1.0)
    assert_allclose(d2, 0.0, atol=1e-7)


def test_retrain_in_place_without_new_setup():
    src = AnalyticAeroSource()
    s = AeroSurrogate.from_source(src, n=12, tune=False, corr="squar_exp", n_start=1)
    m, a = np.array([1.0, 5.0]), np.radians([5.0, 30.0])
    p = _problem("kaero_retrain", s, m, a)
    cd0, std0 = p.get_val("CD").copy(), p.get_val("CD_std").copy()
    v0, n0 = s.version, src.n_evaluations
    s.sample(src, m, a)                                 # new expensive samples exactly at the query points
    assert s.version == v0 + 1 and s.n_samples == 14 and src.n_evaluations == n0 + 2
    p.run_model()                                        # same Problem, no setup
    assert_allclose(p.get_val("CD"), seed_cd(m, a), rtol=1e-6)
    assert not np.allclose(p.get_val("CD"), cd0)
    assert np.all(p.get_val("CD_std") < 1e-3 * std0)
    assert s.box[1, 1] == pytest.approx(np.radians(30.0))  # the box grew to the new sample
    assert_partials_scaled(p.check_partials(method="cs", out_stream=None), rtol=1e-9)


@pytest.mark.parametrize("corr", ["squar_exp", "matern52"])
def test_warm_refit_starts_from_the_previous_theta(corr):
    """After new samples the warm refit starts SMT at the previous optimum (rescaled to the new input
    standardisation) with `WARM_REFIT_STARTS` starts, optimises (L-BFGS-B, `kriging.LikelihoodLBFGS`), and
    ends at a reduced likelihood at least that of its start, unless R is numerically singular there and a
    well-conditioned optimum was found. That is what the search guarantees on any machine: the start is the
    first point evaluated and the search returns the best well-conditioned point it evaluated (else the best
    one). Not asserted: that the 1-start fit reaches the likelihood of a 3-start cold fit. The likelihood is
    multimodal and which optimum a start climbs to follows the floating-point path."""
    src = AnalyticAeroSource()
    s = AeroSurrogate.from_source(src, n=30, tune=False, poly="constant", corr=corr, n_start=3)
    prev = {k: np.asarray(s.models[k].optimal_theta).copy() for k in ("CD", "CL")}
    x_prev = s.x.copy()
    s.sample(src, np.array([6.0, 0.05]), np.radians([4.0, 60.0]))      # two far outside the box
    for k in ("CD", "CL"):
        warm = s.models[k]
        # the start: the previous physical length scales in the new standardisation
        power = 2.0 if corr == "squar_exp" else 1.0
        ratio = np.std(s.x, axis=0, ddof=1) / np.std(x_prev, axis=0, ddof=1)
        theta0 = warm.options["theta0"]
        assert_allclose(theta0, np.clip(prev[k] * ratio**power, *warm.options["theta_bounds"]), rtol=1e-10)
        assert warm.options["n_start"] == WARM_REFIT_STARTS and warm.options["hyper_opt"] == DEFAULT_HYPER_OPT
        # the same model held at its start theta: the likelihood the optimisation began from
        start = fit_kriging(s.x, s.y[k], poly="constant", corr=corr, theta0=theta0,
                            theta_bounds=warm.options["theta_bounds"], hyper_opt="NoOp")
        assert_allclose(start.optimal_theta, theta0, rtol=1e-12)
        rlf_start, rlf_warm = float(start.optimal_rlf_value), float(warm.optimal_rlf_value)
        assert np.isfinite(rlf_start)
        lik = ReducedLikelihood.of(warm)
        if lik.well_conditioned(np.log10(theta0)) or not lik.well_conditioned(np.log10(warm.optimal_theta)):
            assert rlf_warm >= rlf_start - 1e-9 * abs(rlf_start)
        else:       # a singular R at the start: a well-conditioned optimum is preferred (`MAX_COND`)
            assert np.linalg.cond(warm.optimal_par["C"], 1) < 1.01 * MAX_COND
        # fitted on every sample, the two new ones included
        assert_allclose(warm.training_points[None][0][0], s.x, rtol=0, atol=0)
    s.refit(warm=False)                                  # from scratch: SMT's default start, n_start 3
    assert s.models["CD"].options["n_start"] == 3
    assert_allclose(s.models["CD"].options["theta0"], SMT_DEFAULT_THETA0)


def test_predictions_are_cached_until_a_refit():
    """AeroSurrogate.predict keeps its last results (compute, then compute_partials at the same nodes):
    a repeat is the same object, other points or a refit compute anew, and the values are those of an
    uncached prediction."""
    from mdo_ascent.surrogates.kriging import PointCache
    src = AnalyticAeroSource()
    s = AeroSurrogate.from_source(src, n=12, tune=False, n_start=1)
    m, a = np.array([0.5, 1.5, 4.0]), np.radians([2.0, 8.0, 30.0])
    p1 = s.predict(m, a)
    assert s.predict(m.copy(), a.copy()) is p1
    fresh = s._predict(m, a)
    for k in p1:
        for x, y in zip(p1[k], fresh[k]):
            assert np.array_equal(x, y)
    assert s.predict(m + 1e-9, a) is not p1
    s.sample(src, np.array([2.0]), np.radians([5.0]))
    p2 = s.predict(m, a)
    assert p2 is not p1 and not np.array_equal(p2["CD"][0], p1["CD"][0])
    c = PointCache(2)
    for i in range(3):
        c.put(c.key(np.array([i])), i)
    assert c.get(c.key(np.array([0]))) is None and c.get(c.key(np.array([2]))) == 2


def test_bad_options():
    x = np.linspace(0.1, 2.9, 6)
    with pytest.raises(ValueError, match="option 'corr'"):
        AeroSurrogate(x, x / 20, x, x, tune=False, corr="abs_exp")
    with pytest.raises(ValueError, match="option 'margin'"):
        AeroSurrogate(x, x / 20, x, x, tune=False, margin=0.0)
    with pytest.raises(ValueError, match="duplicate"):
        AeroSurrogate(np.r_[x, x[:1]], np.r_[x, x[:1]] / 20, np.r_[x, 0.0], np.r_[x, 0.0], tune=False)
    p = om.Problem(name="kaero_bad", reports=False)
    with pytest.raises(ValueError, match="option 'surrogate'"):
        p.model.add_subsystem("c", KrigingAeroComp(num_nodes=2, surrogate="not a surrogate"))


@pytest.mark.parametrize("pts", [INSIDE, OUTSIDE], ids=["inside", "outside"])
def test_values_only_path_gives_the_full_predictions_values(surrogate, pts):
    """predict_values (and the component's values_only option, the explicit simulation's) is predict's values
    without the derivatives: the same numbers, inside and outside the sample box."""
    full = surrogate.predict(*pts)
    vals = surrogate.predict_values(*pts)
    assert set(vals) == set(OUTS)
    for name in OUTS:
        assert_allclose(vals[name], full[name][0], rtol=1e-13, atol=1e-15)
    p = _problem(f"kaero_values_only_{len(pts[0])}", surrogate, *pts)
    comp = p.model.c
    comp.options["values_only"] = True
    p.run_model()
    for name in OUTS:
        assert_allclose(p.get_val(name), full[name][0], rtol=1e-13, atol=1e-15)
    no_std = surrogate.predict_values(*pts, std=False)        # nothing reads s': no variance computed
    for name in OUTS:
        if name.endswith("_std"):
            assert np.all(np.isnan(no_std[name]))
        else:
            assert np.array_equal(no_std[name], vals[name])
    comp.options["std"] = False
    p.run_model()
    assert np.all(np.isnan(p.get_val("CD_std"))) and np.array_equal(p.get_val("CD"), vals["CD"])


@pytest.mark.parametrize("pts", [INSIDE, OUTSIDE], ids=["inside", "outside"])
def test_without_std_the_other_outputs_and_partials_are_the_same(surrogate, pts):
    """Option std off (what `unread_std_off` sets where nothing reads s'): CD, CL, CL_mach, CL_alpha and their
    partials are those with std on, to the bit; CD_std and CL_std are NaN with zero partials."""
    with_std = surrogate.predict(*pts)
    without = surrogate.predict(*pts, std=False)
    for name in OUTS:
        if name.endswith("_std"):
            assert np.all(np.isnan(without[name][0]))
            assert not np.any(without[name][1]) and not np.any(without[name][2])
        else:
            for a, b in zip(without[name], with_std[name]):
                assert np.array_equal(a, b), name
    p = _problem(f"kaero_no_std_{len(pts[0])}", surrogate, *pts)
    full = {n: p.get_val(n).copy() for n in OUTS}
    p.model.c.options["std"] = False
    p.run_model()
    d = p.check_partials(method="cs", out_stream=None)["c"]
    for (of, wrt), jac in d.items():
        if of.endswith("_std"):
            assert not np.any(jac["J_fwd"])
        else:
            assert_allclose(jac["J_fwd"], jac["J_fd"], rtol=1e-10, atol=1e-14, err_msg=str((of, wrt)))
            assert np.array_equal(p.get_val(of), full[of])
    assert np.all(np.isnan(p.get_val("CD_std"))) and np.all(np.isnan(p.get_val("CL_std")))


def test_unread_std_off_keeps_std_that_an_input_reads(surrogate):
    """`unread_std_off` switches std off only where no input reads CD_std or CL_std."""
    from mdo_ascent.surrogates.kriging_aero import unread_std_off
    mach, alpha = INSIDE
    p = om.Problem(name="kaero_unread_std", reports=False)
    p.model.add_subsystem("a", KrigingAeroComp(num_nodes=len(mach), surrogate=surrogate))
    p.model.add_subsystem("b", KrigingAeroComp(num_nodes=len(mach), surrogate=surrogate))
    p.model.add_subsystem("user", om.ExecComp("y = 2 * x", x=np.ones(len(mach)), y=np.ones(len(mach))))
    p.model.connect("b.CL_std", "user.x")
    p.setup()
    assert unread_std_off(p) == ["a"]
    assert not p.model.a.options["std"] and p.model.b.options["std"]
    p.set_val("b.mach", mach)
    p.set_val("b.alpha", alpha)
    p.run_model()
    assert_allclose(p.get_val("user.y"), 2.0 * surrogate.predict(mach, alpha)["CL_std"][0], rtol=1e-14)


def test_a_retune_in_a_forked_child_is_the_serial_retune(monkeypatch):
    """`AeroSurrogate.refit(retune=True)` tunes C_L in a forked child while C_D is tuned here (`forked.start`);
    with one worker it tunes both here: the same kernel choices, the same candidates' scores and the same
    predictions to the bit, whichever way it ran (and a child was used where one can be forked)."""
    from mdo_ascent import forked
    src = AnalyticAeroSource()
    started = []
    real = forked.start

    def spy(*args, **kwargs):
        job = real(*args, **kwargs)
        started.append(job.forked)
        return job
    monkeypatch.setattr(forked, "start", spy)
    out = {}
    for workers in (2, 1):
        monkeypatch.setattr(forked, "default_workers", lambda workers=workers: workers)
        s = AeroSurrogate.from_source(src, n=16, n_start=1, theta_bounds_candidates=((1e-4, 100.0),))
        pts = (np.array([0.3, 1.1, 2.6]), np.radians([1.0, 4.0, 9.0]))
        pred = s.predict(*pts)
        out[workers] = (s.settings, [(c.poly, c.corr, c.max_abs_scvr) for k in ("CD", "CL") for c in s.tuning[k].scores],
                        [pred[k][0] for k in ("CD", "CL", "CD_std", "CL_std")])
    assert started == [forked.fork_safe(), False]
    assert out[2][0] == out[1][0] and out[2][1] == out[1][1]
    for a, b in zip(out[2][2], out[1][2]):
        assert np.array_equal(a, b)
