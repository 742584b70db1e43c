import numpy as np
import pytest
from numpy.testing import assert_allclose

from mdo_ascent.components.aero import seed_cd, seed_cl
from mdo_ascent.components.wind import representative_profile
from mdo_ascent.surrogates.kriging import (MAX_COND, SMT_DEFAULT_THETA_BOUNDS, KrigingPredictor, LikelihoodLBFGS,
                                           ReducedLikelihood, _regression, fit_kriging, loo_closed_form,
                                           loo_refit, loo_scvr, tune_kriging)
from mdo_ascent.surrogates.sampling import lhs_samples


@pytest.fixture(scope="module")
def data():
    x = lhs_samples()                                     # the seed's 50 initial samples
    return x, {"CD": seed_cd(x[:, 0], x[:, 1]), "CL": seed_cl(x[:, 0], x[:, 1])}


def _eval_points(n=9, seed=3):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.05, 2.95, n), rng.uniform(0.005, 0.17, n)])


def _explicit_variance(model, x):
    """sigma2 (1 - r' R^-1 r + u' (F' R^-1 F)^-1 u) with explicit inverses (reference)."""
    p = KrigingPredictor(model)
    z = (x - p.x_offset) / p.x_scale
    r = p._corr(z, 0)[0]
    R = model.optimal_par["C"] @ model.optimal_par["C"].T
    F = model.F
    Ri = np.linalg.inv(R)
    u = F.T @ Ri @ r.T - _regression(p.poly, z, 0)[0].T
    A = np.linalg.inv(F.T @ Ri @ F)
    return p.sigma2 * (1.0 - np.sum(r.T * (Ri @ r.T), 0) + np.sum(u * (A @ u), 0))


@pytest.mark.parametrize("poly, corr", [("constant", "squar_exp"), ("linear", "matern52"),
                                        ("constant", "matern32"), ("quadratic", "matern52"),
                                        ("linear", "squar_exp")])
def test_predictor_matches_smt(data, poly, corr):
    """Value, gradient, Hessian, variance and its gradient of the NumPy predictor against SMT, on a
    well-conditioned model (20 samples, theta fixed at 2 per standardised input, NoOp) so that the
    comparison tests the formulas, not round-off."""
    x, y = data[0][:20], data[1]["CD"][:20] + data[1]["CL"][:20]
    m = fit_kriging(x, y, poly=poly, corr=corr, theta0=[2.0, 2.0], hyper_opt="NoOp")
    assert np.linalg.cond(m.optimal_par["C"]) < 1e4
    p = KrigingPredictor(m)
    xe = _eval_points()
    v, g, h = p.mean(xe, order=2)
    assert_allclose(v, m.predict_values(xe)[:, 0], rtol=1e-12)
    dx = 1e-6 * np.ptp(x, axis=0)
    if poly != "quadratic":              # SMT has no derivatives for a quadratic trend
        g_smt = np.column_stack([m.predict_derivatives(xe, k)[:, 0] for k in range(2)])
        assert_allclose(g, g_smt, rtol=1e-10, atol=1e-12 * np.max(np.abs(g_smt)))
        # Hessian: central differences of SMT's own gradient
        h_fd = np.stack([(np.column_stack([m.predict_derivatives(xe + dx * e, k)[:, 0] for k in range(2)])
                          - np.column_stack([m.predict_derivatives(xe - dx * e, k)[:, 0] for k in range(2)]))
                         / (2 * dx @ e) for e in np.eye(2)], axis=-1)
    else:
        g_fd = np.column_stack([(m.predict_values(xe + dx * e) - m.predict_values(xe - dx * e))[:, 0]
                                / (2 * dx @ e) for e in np.eye(2)])
        assert_allclose(g, g_fd, rtol=1e-6, atol=1e-8 * np.max(np.abs(g)))
        h_fd = np.stack([(p.mean(xe + dx * e, 1)[1] - p.mean(xe - dx * e, 1)[1]) / (2 * dx @ e)
                         for e in np.eye(2)], axis=-1)
    assert_allclose(h, h_fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(h)))
    assert_allclose(h, np.swapaxes(h, 1, 2), rtol=1e-12, atol=1e-13 * np.max(np.abs(h)))
    s2, ds2 = p.variance(xe, order=1)
    assert_allclose(s2, _explicit_variance(m, xe), rtol=1e-9)
    if poly == "constant":               # SMT's variance is right for a constant trend only (see docstring)
        assert_allclose(s2, m.predict_variances(xe)[:, 0], rtol=1e-10)
        ds2_smt = np.column_stack([m.predict_variance_derivatives(xe, k)[:, 0] for k in range(2)])
        assert_allclose(ds2, ds2_smt, rtol=1e-9, atol=1e-12 * np.max(np.abs(ds2)))
    else:                                # ... and slightly off otherwise (SMT 2.15 solve_triangular bug)
        assert not np.allclose(s2, m.predict_variances(xe)[:, 0], rtol=1e-9)
    ds2_fd = np.column_stack([(p.variance(xe + dx * e) - p.variance(xe - dx * e)) / (2 * dx @ e)
                              for e in np.eye(2)])
    assert_allclose(ds2, ds2_fd, rtol=1e-6, atol=1e-8 * np.max(np.abs(ds2)))


def test_closed_form_loo_equals_refits_without_each_point(data):
    x, y = data
    m = fit_kriging(x[:30], y["CD"][:30], poly="linear", corr="matern52", n_start=1)
    e_cf, s2_cf = loo_closed_form(m)
    e_rf, s2_rf = loo_refit(m, hold_theta=True)          # 30 SMT refits, theta held (NoOp)
    assert np.linalg.cond(m.optimal_par["C"]) ** 2 < 1e8  # so that 1e-8 measures the formula, not round-off
    assert_allclose(e_cf, e_rf, rtol=1e-8, atol=1e-8 * np.max(np.abs(e_rf)))
    assert_allclose(s2_cf, s2_rf, rtol=1e-8)
    assert np.max(np.abs(e_cf)) > 1e-4                 # a real, nonzero cross-validation error


def test_scvr_tuning_no_worse_than_smt_defaults(data):
    """On the seed's 50 initial CD samples: SMT's default model choices (constant trend, squar_exp, theta0
    1e-2, bounds [1e-6, 20], SMT's nugget), scored by refits without each point (SMT's own predictions,
    theta held), against the SCVR-tuned choice scored by the closed form."""
    x, y = data[0], data[1]["CD"]
    res = tune_kriging(x, y, polys=("constant", "linear"), corrs=("squar_exp", "matern52"),
                       theta_bounds=(SMT_DEFAULT_THETA_BOUNDS,))
    assert len(res.scores) == len(res.models) == 4
    i_def = [(s.poly, s.corr) for s in res.scores].index(("constant", "squar_exp"))
    default = res.models[i_def]
    assert list(default.options["theta_bounds"]) == list(SMT_DEFAULT_THETA_BOUNDS)
    assert list(default.options["theta0"]) == [1e-2, 1e-2]
    e, s2 = loo_refit(default, hold_theta=True)
    default_max = np.max(np.abs(e / np.sqrt(s2)))
    assert_allclose(default_max, res.scores[i_def].max_abs_scvr, rtol=1e-5)
    assert res.chosen.max_abs_scvr <= default_max * (1 + 1e-6)
    assert res.chosen.max_abs_scvr == min(s.max_abs_scvr for s in res.scores)
    assert_allclose(np.max(np.abs(loo_scvr(res.model))), res.chosen.max_abs_scvr, rtol=1e-12)
    assert "*" in res.table() and res.chosen.label in res.table()
    # CD is the hard one (seed Fig. 1): the tuning must help there
    assert res.chosen.max_abs_scvr < 0.8 * default_max


def test_non_smooth_kernels_are_scored_but_not_chosen(data):
    x, y = data[0][:15], data[1]["CL"][:15]
    res = tune_kriging(x, y, polys=("constant",), corrs=("abs_exp", "matern32"), theta_bounds=((1e-6, 20.0),),
                       n_start=1)
    assert [s.corr for s in res.scores] == ["abs_exp", "matern32"]
    assert not res.scores[0].eligible and res.chosen.corr == "matern32"
    res_any = tune_kriging(x, y, polys=("constant",), corrs=("abs_exp", "matern32"),
                           theta_bounds=((1e-6, 20.0),), n_start=1, require_c2=False)
    assert res_any.chosen.max_abs_scvr == min(s.max_abs_scvr for s in res_any.scores)


def test_bad_options_and_non_smooth_kernel(data):
    x, y = data
    with pytest.raises(ValueError, match="option 'poly'"):
        fit_kriging(x, y["CD"], poly="cubic")
    with pytest.raises(ValueError, match="option 'theta_bounds'"):
        fit_kriging(x, y["CD"], theta_bounds=(1.0, 0.5))
    with pytest.raises(ValueError, match="rows"):
        fit_kriging(x, y["CD"][:-1])
    m = fit_kriging(x[:15], y["CD"][:15], corr="abs_exp", theta0=[1.0, 1.0], hyper_opt="NoOp")
    with pytest.raises(ValueError, match="not twice differentiable"):
        KrigingPredictor(m)
    with pytest.raises(ValueError, match="option 'method'"):
        loo_scvr(m, method="jackknife")


@pytest.mark.parametrize("corr", ["squar_exp", "matern52", "matern32", "abs_exp", "pow_exp"])
@pytest.mark.parametrize("poly", ["constant", "quadratic"])
def test_reduced_likelihood_is_smts_with_its_gradient(data, corr, poly):
    """`ReducedLikelihood` gives SMT's reduced likelihood (the model held at a theta, NoOp) and its gradient
    in log10 theta matches central differences, on a well-conditioned model (15 samples, theta (2, 1))."""
    x, y = data[0][:15], data[1]["CD"][:15]
    m = fit_kriging(x, y, poly=poly, corr=corr, theta0=[2.0, 1.0], hyper_opt="NoOp")
    assert np.linalg.cond(m.optimal_par["C"]) ** 2 < 1e2
    lik = ReducedLikelihood.of(m)
    lt = np.log10([2.0, 1.0])
    v, g = lik.value_and_gradient(lt)
    assert_allclose(v, float(m.optimal_rlf_value), rtol=1e-12)
    h = 1e-5
    fd = [(lik.value_and_gradient(lt + h * e)[0] - lik.value_and_gradient(lt - h * e)[0]) / (2 * h)
          for e in np.eye(2)]
    assert_allclose(g, fd, rtol=1e-6, atol=1e-8 * np.max(np.abs(g)))
    assert lik.well_conditioned(lt) and 0.0 < lik.rcond(lt) <= 1.0


@pytest.mark.parametrize("n, key, poly, corr", [(50, "CD", "linear", "matern52"), (50, "CL", "constant", "matern32"),
                                                (24, "CL", "linear", "matern52")])
def test_lbfgs_search_reaches_cobylas_likelihood_at_a_stationary_point(data, n, key, poly, corr):
    """From SMT's starts (plus its screening, see `LikelihoodLBFGS`), L-BFGS-B ends at a stationary point of
    the likelihood (zero gradient inside the bounds) with at least the likelihood SMT's COBYLA reached from
    the same starts. The 24-sample C_L case is the one where L-BFGS-B from SMT's starts alone climbed to the
    corner theta = (20, 20) (rlf 31.5) and COBYLA found the interior optimum (59.5)."""
    x, y = data[0][:n], data[1][key][:n]
    n_start = 1 if n == 24 else 3
    cob = fit_kriging(x, y, poly=poly, corr=corr, n_start=n_start, hyper_opt="Cobyla")
    lb = fit_kriging(x, y, poly=poly, corr=corr, n_start=n_start)
    assert lb.options["hyper_opt"] == "L-BFGS-B"
    rlf_c, rlf_l = float(cob.optimal_rlf_value), float(lb.optimal_rlf_value)
    assert rlf_l >= rlf_c - 1e-9 * abs(rlf_c)
    lt = np.log10(lb.optimal_theta)
    lo, hi = np.log10(lb.options["theta_bounds"])
    v, g = ReducedLikelihood.of(lb).value_and_gradient(lt)
    assert_allclose(v, rlf_l, rtol=1e-9)                 # cond(R) ~ 1e8: SMT's and our factorisations
    interior = (lt > lo + 1e-6) & (lt < hi - 1e-6)
    assert np.any(interior) and np.all(np.abs(g[interior]) < 1e-4 * abs(v))
    # the fitted model is SMT's: its prediction at the samples is the data
    assert_allclose(lb.predict_values(x)[:, 0], y, rtol=1e-6, atol=1e-9 * np.ptp(y))


def test_lbfgs_search_prefers_a_well_conditioned_optimum():
    """The wind speed of the representative sounding, linear/matern32 in SMT's default bounds: the likelihood
    peaks at a degenerate long correlation length (theta ~ 2e-4, cond(R) ~ 4e15, the nugget's likelihood)
    and has a second optimum at theta ~ 3.6 with a well-conditioned R. The search returns the second one
    (`MAX_COND`); the first one has the higher likelihood but a numerically singular R."""
    t = representative_profile()
    m = fit_kriging(t.alt_m, t.speed_m_s, poly="linear", corr="matern32")
    lik = ReducedLikelihood.of(m)
    lt = np.log10(m.optimal_theta)
    assert lik.well_conditioned(lt) and np.linalg.cond(m.optimal_par["C"]) ** 2 < MAX_COND
    degenerate = np.log10([1.9e-4])
    assert not lik.well_conditioned(degenerate)
    assert lik.value_and_gradient(degenerate)[0] > float(m.optimal_rlf_value)
    # without the preference (max_cond = inf) the same starts end at the degenerate optimum
    opt = LikelihoodLBFGS(ReducedLikelihood.of(m))
    opt.likelihood.max_cond = np.inf
    res = opt.optimize(None, np.log10([[1e-2]]), bounds=[np.log10(m.options["theta_bounds"])])
    assert res is not None and -res["fun"] > float(m.optimal_rlf_value) and res["x"][0] < -3.0


def test_conditioned_value_is_the_screenings_rule():
    """`ReducedLikelihood.conditioned_value` (the screening's values, one factorisation each, no gradient) is
    ``value_and_gradient(p)[0] if well_conditioned(p) else -inf`` to the bit, on both sides of `MAX_COND` (the
    sounding's degenerate long correlation lengths), for a constant trend (its 1 x 1 shortcut) and a linear one."""
    t = representative_profile()
    for poly in ("constant", "linear"):
        lik = ReducedLikelihood.of(fit_kriging(t.alt_m, t.speed_m_s, poly=poly, corr="matern32"))
        pts = np.linspace(-6.0, np.log10(20.0), 40)[:, None]
        want = [lik.value_and_gradient(p)[0] if lik.well_conditioned(p) else -np.inf for p in pts]
        assert [lik.conditioned_value(p) for p in pts] == want
        assert np.isinf(want).any() and np.isfinite(want).any()


def test_likelihood_repeats_come_from_memory(monkeypatch):
    """`ReducedLikelihood.value_and_gradient` at a theta it has seen returns the numbers of that evaluation (value,
    gradient, ``last_rcond``) without evaluating again; a fit's searches come back to theta's bounds."""
    t = representative_profile()
    lik = ReducedLikelihood.of(fit_kriging(t.alt_m, t.speed_m_s, poly="linear", corr="matern32"))
    calls = []
    real = ReducedLikelihood._evaluate
    monkeypatch.setattr(ReducedLikelihood, "_evaluate", lambda self, *a, **k: calls.append(a) or real(self, *a, **k))
    a, b = np.array([0.3]), np.array([-3.9])            # well conditioned / not (the sounding's long lengths)
    first = [lik.value_and_gradient(p) + (lik.last_rcond,) for p in (a, b)]
    again = [lik.value_and_gradient(p.copy()) + (lik.last_rcond,) for p in (a, b)]
    assert len(calls) == 2 and first[0][2] * MAX_COND >= 1.0 > first[1][2] * MAX_COND
    for f, g in zip(first, again):
        assert f[0] == g[0] and np.array_equal(f[1], g[1]) and f[2] == g[2]
    again[0][1][0] += 1.0                               # the caller's gradient is its own
    assert lik.value_and_gradient(a)[1][0] == first[0][1][0]


def test_local_search_from_the_optimum_keeps_it(data, monkeypatch):
    """fit_kriging(local=True): one L-BFGS-B search from theta0 alone (no random, LHS or screening start).
    From the full search's optimum of the 50 C_D samples plus one more sample, it reaches the full search's
    likelihood for those 51 samples (the warm refit of the EIF loop), with one search instead of several."""
    x, y = data[0], data[1]["CD"]
    x1 = np.vstack([x, [[2.2, 0.11]]])
    y1 = np.r_[y, seed_cd(np.array([2.2]), np.array([0.11]))]
    first = fit_kriging(x, y, poly="constant", corr="matern52")
    searches = []
    real = LikelihoodLBFGS._minimize
    monkeypatch.setattr(LikelihoodLBFGS, "_minimize", lambda self, *a: searches.append(1) or real(self, *a))
    full = fit_kriging(x1, y1, poly="constant", corr="matern52", theta0=first.optimal_theta, n_start=1)
    n_full = len(searches)
    local = fit_kriging(x1, y1, poly="constant", corr="matern52", theta0=first.optimal_theta, n_start=1,
                        local=True)
    assert n_full >= 3 and len(searches) - n_full == 1
    assert float(local.optimal_rlf_value) == pytest.approx(float(full.optimal_rlf_value), rel=1e-6)
    assert float(local.optimal_rlf_value) >= ReducedLikelihood.of(local).value_and_gradient(
        np.log10(first.optimal_theta))[0] - 1e-9
