"""Tests of mdo_ascent.components.aero: seed Eqs. 13-14 and the constant-coefficient component."""
import math

import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent.components.aero import (AnalyticAeroComp, ConstantAeroComp, seed_cd, seed_cd_partials,
                                        seed_cd_second_partials, seed_cl, seed_cl_partials,
                                        seed_cl_second_partials)

from tests.partials import assert_partials_scaled

DEG = math.pi / 180.0

# Hand evaluation of Eqs. 13-14, polynomials multiplied out by hand:
#   (M, alpha)   CD numerator, denominator          CL numerator, denominator
HAND = [
    # M = 0.5: 0.11875 - 0.35635 + 0.3049 ; 0.25 - 0.957 + 1.042
    #          12.375 + 0.06585 + 46.08   ; 0.125 + 148.475 - 264.3 + 962.1
    (0.5, 5.0, 0.0673, 0.335, 58.52085, 846.4),
    # M = 1.2: 0.684 - 0.85524 + 0.3049  ; 1.44 - 2.2968 + 1.042
    #          71.28 + 0.15804 + 46.08   ; 1.728 + 855.216 - 634.32 + 962.1
    (1.2, 2.0, 0.13366, 0.1852, 117.51804, 1184.724),
    # M = 3:   4.275 - 2.1381 + 0.3049   ; 9 - 5.742 + 1.042
    #          445.5 + 0.3951 + 46.08    ; 27 + 5345.1 - 1585.8 + 962.1
    (3.0, 10.0, 2.4418, 4.3, 491.9751, 4748.4),
]


def _problem(comp, name, mach, alpha):
    p = om.Problem(reports=False, name=name)
    p.model.add_subsystem("c", comp, promotes=["*"])
    p.setup(force_alloc_complex=True)
    p.set_val("mach", mach)
    p.set_val("alpha", alpha, units="rad")
    p.run_model()
    return p


@pytest.mark.parametrize("mach, alpha_deg, cdn, cdd, cln, cld", HAND)
def test_seed_coefficients_hand_values(mach, alpha_deg, cdn, cdd, cln, cld):
    a = alpha_deg * DEG
    assert_allclose(seed_cd(mach, a), math.cos(a) * cdn / cdd, rtol=1e-13)
    assert_allclose(seed_cl(mach, a), 80.0 * math.sin(a) * cln / cld, rtol=1e-13)


def test_analytic_comp_hand_values():
    mach = np.array([h[0] for h in HAND])
    a = np.array([h[1] for h in HAND]) * DEG
    p = _problem(AnalyticAeroComp(num_nodes=3), "test_aero_hand", mach, a)
    assert_allclose(p.get_val("CD"), [math.cos(x) * h[2] / h[3] for x, h in zip(a, HAND)], rtol=1e-13)
    assert_allclose(p.get_val("CL"), [80 * math.sin(x) * h[4] / h[5] for x, h in zip(a, HAND)], rtol=1e-13)
    # alpha is in rad: 5 deg given in deg must agree
    p.set_val("alpha", np.array([h[1] for h in HAND]), units="deg")
    p.run_model()
    assert_allclose(p.get_val("CD"), seed_cd(mach, a), rtol=1e-14)


def test_limits_mach_to_zero_and_to_infinity_finite_positive():
    a = np.array([1.0, 10.0, 45.0, 89.0]) * DEG
    # M -> 0: ratios of the constant terms
    assert_allclose(seed_cd(1e-12, a), np.cos(a) * 0.3049 / 1.042, rtol=1e-10)
    assert_allclose(seed_cl(1e-12, a), 80.0 * np.sin(a) * 46.08 / 962.1, rtol=1e-10)
    # M -> inf: CD -> 0.4750 cos(alpha); CL ~ 80 * 49.50 sin(alpha) / M -> 0+
    big = 1e9
    assert_allclose(seed_cd(big, a), 0.4750 * np.cos(a), rtol=1e-8)
    assert_allclose(seed_cl(big, a) * big, 80.0 * 49.50 * np.sin(a), rtol=1e-6)
    # positive and finite throughout 0 <= M <= 1e4 for 0 < alpha < 90 deg
    m, aa = np.meshgrid(np.concatenate([np.linspace(0.0, 30.0, 3001), np.logspace(1.5, 4, 50)]), a)
    for fun in (seed_cd, seed_cl):
        val = fun(m, aa)
        assert np.all(np.isfinite(val)) and np.all(val > 0.0)


def test_partial_functions_match_complex_step():
    rng = np.random.default_rng(7)
    m = rng.uniform(0.0, 25.0, 200)
    a = rng.uniform(0.0, np.pi, 200)
    h = 1e-30
    for fun, pfun in ((seed_cd, seed_cd_partials), (seed_cl, seed_cl_partials)):
        val, d_dm, d_da = pfun(m, a)
        assert_allclose(val, fun(m, a), rtol=1e-15)
        assert_allclose(d_dm, np.imag(fun(m + 1j * h, a)) / h, rtol=1e-12, atol=1e-15)
        assert_allclose(d_da, np.imag(fun(m, a + 1j * h)) / h, rtol=1e-12, atol=1e-15)


def test_analytic_comp_partials_random():
    rng = np.random.default_rng(42)
    for k in range(3):
        nn = 25
        m = rng.uniform(0.0, 25.0, nn)
        m[:3] = [0.0, 1.0, 0.957]          # M = 0, the transonic peak region
        a = rng.uniform(0.0, np.pi, nn)
        a[:2] = [0.0, np.pi]
        p = _problem(AnalyticAeroComp(num_nodes=nn), f"test_aero_cp_{k}", m, a)
        cpd = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(cpd)


def test_constant_aero_comp_values_independent_of_inputs():
    p = _problem(ConstantAeroComp(num_nodes=4), "test_aero_const", [0.1, 1.0, 5.0, 20.0],
                 np.array([0.0, 5.0, 30.0, 90.0]) * DEG)
    assert_allclose(p.get_val("CD"), 0.5, rtol=0)
    assert_allclose(p.get_val("CL"), 0.0, atol=0)
    cpd = p.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(cpd)
    p2 = _problem(ConstantAeroComp(num_nodes=2, cd=0.3, cl=-0.1), "test_aero_const2", [3.0, 7.0], [0.1, 0.2])
    assert_allclose(p2.get_val("CD"), [0.3, 0.3])
    assert_allclose(p2.get_val("CL"), [-0.1, -0.1])


@pytest.mark.parametrize("opt", ["cd", "cl"])
def test_constant_aero_non_finite_option_raises_value_error(opt):
    with pytest.raises(ValueError, match=opt):
        ConstantAeroComp(num_nodes=2, **{opt: float("nan")})


# --- option output_cl_derivatives: CL_mach, CL_alpha and second derivatives ---------------------------

def test_second_partial_functions_match_complex_step_of_first():
    rng = np.random.default_rng(8)
    m = np.concatenate([rng.uniform(0.0, 25.0, 200), [0.0, 0.957, 1.0]])
    a = np.concatenate([rng.uniform(0.0, np.pi, 200), [0.0, np.pi / 2, np.pi]])
    h = 1e-30
    for pfun, p2fun in ((seed_cd_partials, seed_cd_second_partials), (seed_cl_partials, seed_cl_second_partials)):
        d_mm, d_ma, d_aa = p2fun(m, a)
        _, dm_m, da_m = (np.imag(x) / h for x in pfun(m + 1j * h, a))
        _, dm_a, da_a = (np.imag(x) / h for x in pfun(m, a + 1j * h))
        assert_allclose(d_mm, dm_m, rtol=1e-12, atol=1e-15)
        assert_allclose(d_ma, dm_a, rtol=1e-12, atol=1e-15)
        assert_allclose(d_ma, da_m, rtol=1e-12, atol=1e-15)     # symmetry of the mixed partial
        assert_allclose(d_aa, da_a, rtol=1e-12, atol=1e-15)


def test_second_partials_hand_values():
    # CL = 80 sin(a) N/D: at M = 0, (N/D)'' = (N'' - 2 r' D' - r D'')/D with N(0) = 46.08, N' = 0.1317,
    # N'' = 99, D(0) = 962.1, D' = -528.6, D'' = 1187.8; r = N/D, r' = (N' D - N D')/D^2
    N, N1, N2, D, D1, D2 = 46.08, 0.1317, 99.0, 962.1, -528.6, 1187.8
    r = N / D
    r1 = (N1 * D - N * D1) / D**2
    r2 = (N2 - 2 * r1 * D1 - r * D2) / D
    a = 0.3
    d_mm, d_ma, d_aa = seed_cl_second_partials(0.0, a)
    assert_allclose([d_mm, d_ma, d_aa], [80 * math.sin(a) * r2, 80 * math.cos(a) * r1, -80 * math.sin(a) * r],
                    rtol=1e-13)


def test_cl_derivative_outputs_off_by_default_and_values():
    for comp in (AnalyticAeroComp(num_nodes=2), ConstantAeroComp(num_nodes=2)):
        p = _problem(comp, f"test_aero_clder_off_{type(comp).__name__}", [0.5, 2.0], [0.1, 0.2])
        names = [n for n, _ in p.model.c.list_outputs(out_stream=None)]
        assert "CL_mach" not in names and "CL_alpha" not in names
    rng = np.random.default_rng(3)
    m, a = rng.uniform(0.0, 8.0, 6), rng.uniform(0.0, 0.5, 6)
    p = _problem(AnalyticAeroComp(num_nodes=6, output_cl_derivatives=True), "test_aero_clder_on", m, a)
    _, cl_m, cl_a = seed_cl_partials(m, a)
    assert_allclose(p.get_val("CL_mach"), cl_m, rtol=1e-15)
    assert_allclose(p.get_val("CL_alpha"), cl_a, rtol=1e-15)
    assert_allclose(p.get_val("CL_alpha", units="1/deg"), cl_a * DEG, rtol=1e-14)
    # independent check: central differences of CL itself
    dm, da = 1e-6, 1e-7
    assert_allclose(p.get_val("CL_mach"), (seed_cl(m + dm, a) - seed_cl(m - dm, a)) / (2 * dm), rtol=1e-7)
    assert_allclose(p.get_val("CL_alpha"), (seed_cl(m, a + da) - seed_cl(m, a - da)) / (2 * da), rtol=1e-7)
    pc = _problem(ConstantAeroComp(num_nodes=3, cl=0.2, output_cl_derivatives=True), "test_aero_clder_const",
                  [0.5, 1.0, 3.0], [0.1, 0.0, 0.3])
    assert np.all(pc.get_val("CL_mach") == 0.0) and np.all(pc.get_val("CL_alpha") == 0.0)
    assert_partials_scaled(pc.check_partials(method="cs", out_stream=None))


def test_analytic_comp_cl_derivative_partials_random():
    rng = np.random.default_rng(43)
    for k in range(3):
        nn = 25
        m = rng.uniform(0.0, 25.0, nn)
        m[:3] = [0.0, 1.0, 0.957]
        a = rng.uniform(0.0, np.pi, nn)
        a[:2] = [0.0, np.pi]
        p = _problem(AnalyticAeroComp(num_nodes=nn, output_cl_derivatives=True), f"test_aero_clder_cp_{k}", m, a)
        cpd = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(cpd)
