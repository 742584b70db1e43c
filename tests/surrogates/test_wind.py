import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.wind import WindComp, representative_profile
from mdo_ascent.surrogates.wind import KrigingWindProfile
from tests.components.test_geometry import _positions
from tests.partials import assert_partials_scaled


@pytest.fixture(scope="module")
def prof():
    # fixed kernel, one ML start: fast (the SCVR tuning path is exercised in test_kriging.py). The theta
    # bounds exclude the degenerate long-correlation likelihood peak (theta ~ 2e-4, cond(R) ~ 1e15, a
    # "surface" off its samples by 1.7 m/s) that a single start reaches from some seeds (offsets 2 and 3 of
    # 0-5 with SMT's bounds [1e-6, 20]); inside [0.5, 100] every seed tried ends at theta 3.53 (speed) and
    # 7.52 (direction), so the tests below hold whatever the seed.
    return KrigingWindProfile.representative(tune=False, poly="constant", corr="matern32", n_start=1,
                                             theta_bounds=(0.5, 100.0))


def test_reproduces_the_sounding_and_band(prof):
    tab = representative_profile()
    assert_allclose(prof.speed(tab.alt_m), tab.speed_m_s, atol=1e-6)
    assert_allclose(prof.direction(tab.alt_m), np.unwrap(np.radians(tab.direction_deg)), atol=1e-8)
    mid = 0.5 * (tab.alt_m[1:] + tab.alt_m[:-1])
    s_mid, s_at = prof.speed_std(mid), prof.speed_std(tab.alt_m)
    assert np.all(s_at < 1e-4) and np.all(s_mid > 10 * np.max(s_at))  # s' peaks between samples (Fig. 3)
    # between samples the surface stays within its own +/- 3 s' of the spline interpolation, roughly
    assert np.mean(np.abs(prof.speed(mid) - tab.speed(mid)) < 3 * s_mid) > 0.9
    assert prof.direction_std(np.array([40e3]))[0] > prof.direction_std(mid).max()


def test_outside_the_sounding_matches_table_rule(prof):
    tab = representative_profile()
    h = np.array([-3000.0, tab.h_top + 1000.0, tab.h_top + 5000.0, 60e3])
    assert_allclose(prof.speed(h), tab.speed(h), rtol=1e-12)            # held values (top, bottom samples)
    assert_allclose(prof.speed(h[1:]), tab.speed_m_s[-1], rtol=1e-12)
    assert_allclose(prof.direction(h), tab.direction(h), rtol=1e-12)    # circular mean above the top
    assert_allclose(prof.dspeed_dh(h), 0.0, atol=1e-15)
    assert_allclose(prof.d2direction_dh2(h), 0.0, atol=1e-15)


@pytest.mark.parametrize("name", ["speed", "direction"])
def test_derivatives_cs_and_fd(prof, name):
    f, d1, d2 = (getattr(prof, name), getattr(prof, "d" + name + "_dh"), getattr(prof, "d2" + name + "_dh2"))
    rng = np.random.default_rng(4)
    # between samples, in the blend bands above and below, beyond them
    h = np.concatenate([rng.uniform(100.0, 21900.0, 12), [prof.h_top + 300.0, prof.h_top + 700.0, -400.0]])
    h = h + 37.0                                          # off the 250 m sample grid
    eps = 1e-30
    assert_allclose(np.imag(f(h + 1j * eps)) / eps, d1(h), rtol=1e-12, atol=1e-15)
    assert_allclose(np.imag(d1(h + 1j * eps)) / eps, d2(h), rtol=1e-12, atol=1e-15)
    step = 0.05
    fd1 = (f(h + step) - f(h - step)) / (2 * step)
    fd2 = (d1(h + step) - d1(h - step)) / (2 * step)
    assert_allclose(d1(h), fd1, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd1)))
    assert_allclose(d2(h), fd2, rtol=1e-4, atol=1e-5 * np.max(np.abs(fd2)))
    assert np.max(np.abs(d2(h))) > 0.0


def test_windcomp_accepts_kriging_profile(prof):
    nn = 10
    r = _positions(np.random.default_rng(2), nn, 50.0, 30e3, lat_max=np.radians(70.0))
    p = om.Problem(name="kwind_check", reports=False)
    p.model.add_subsystem("c", WindComp(num_nodes=nn, profile=prof), promotes=["*"])
    p.setup(force_alloc_complex=True)
    p.set_val("r", r)
    p.set_val("h", np.sqrt(np.sum(r * r, -1)) - C.WGS84_A)
    p.run_model()
    assert_partials_scaled(p.check_partials(method="cs", out_stream=None), rtol=1e-9)
    w = p.get_val("v_air") - C.WGS84_OMEGA * np.stack([-r[:, 1], r[:, 0], np.zeros(nn)], -1)
    assert_allclose(np.sqrt(np.sum(w * w, -1)), prof.speed(p.get_val("h")), rtol=1e-10)


def test_from_csv_and_tuned_fit(tmp_path):
    path = tmp_path / "sounding.csv"
    alt = np.arange(0.0, 10.01, 1.0)
    rows = ["altitude_km,speed_m_s,direction_deg"] + [f"{a},{5 + 2 * a},{(350 + 3 * a) % 360}" for a in alt]
    path.write_text("\n".join(rows) + "\n")
    prof = KrigingWindProfile.from_csv(path, polys=("constant",), corrs=("matern52", "squar_exp"),
                                       theta_bounds_candidates=((1e-6, 20.0),), n_start=1)
    assert set(prof.tuning) == {"speed", "direction"}
    assert_allclose(prof.speed(alt * 1e3), 5 + 2 * alt, atol=1e-4)
    # direction 350 -> 359, 2 -> 20 deg (a sounding's azimuths are in [0, 360]) is unwrapped, continuous through north
    assert_allclose(np.degrees(prof.direction(alt * 1e3)), 350 + 3 * alt, atol=1e-4)
    bad = tmp_path / "bad.csv"
    bad.write_text("altitude_km,speed_m_s,direction_deg\n0,1,2\n1,-1,2\n")
    with pytest.raises(ValueError, match=r"bad.csv:3: negative wind speed"):
        KrigingWindProfile.from_csv(bad)
    with pytest.raises(ValueError, match="option 'corr'"):
        KrigingWindProfile(alt * 1e3, 5 + alt, 10 + alt, tune=False, corr="abs_exp")


def test_repeated_queries_come_from_the_cache_and_stay_intact(prof):
    """speed, its slope and curvature at the same altitudes share one evaluation (`PointCache`); the
    returned arrays are copies, so changing one leaves the next answer intact."""
    h = np.array([500.0, 9e3, 11.5e3, 30e3])
    v = prof.speed(h)
    d = prof._derivs_uncached("speed", h)
    assert np.array_equal(v, d[0]) and np.array_equal(prof.dspeed_dh(h), d[1])
    assert np.array_equal(prof.d2speed_dh2(h), d[2])
    v *= 0.0                                        # a caller writing into its result
    assert np.array_equal(prof.speed(h), d[0])
    assert prof._derivs("speed", h) is prof._derivs("speed", h.copy())


def test_inside_the_sounding_the_kriging_mean_alone(prof):
    """Altitudes all inside the sounding skip the Hermite bands: the same numbers as the same altitudes
    evaluated beside one outside it (the band's path; BLAS may round a longer batch differently)."""
    h = np.linspace(prof.h_bottom, prof.h_top, 7)
    for name in ("speed", "direction"):
        alone = prof._derivs_uncached(name, h)
        mixed = prof._derivs_uncached(name, np.r_[h, prof.h_top + 700.0])
        for k in range(4):
            assert_allclose(alone[k], mixed[k][:-1], rtol=1e-12, atol=1e-12 * np.max(np.abs(mixed[k])))
        assert prof._derivs_uncached(name, h[:1].reshape(()))[0].shape == ()


def test_values_only_view_gives_the_same_values(prof):
    """The simulation's values-only view computes no derivatives but the same speed and direction, inside
    the sounding, in the Hermite bands and beyond them; its derivative methods are the profile's."""
    h = np.array([-1500.0, -200.0, 0.0, 350.0, 12e3, prof.h_top + 300.0, prof.h_top + 5e3])
    view = prof.values_only()
    for k in range(3):                  # also after the cache holds the other path's results
        assert_allclose(view.speed(h), prof.speed(h), rtol=1e-14, atol=1e-12)
        assert_allclose(view.direction(h), prof.direction(h), rtol=1e-14, atol=1e-14)
    assert_allclose(view.dspeed_dh(h), prof.dspeed_dh(h), rtol=1e-14, atol=1e-15)
    assert_allclose(view.d2direction_dh2(h), prof.d2direction_dh2(h), rtol=1e-14, atol=1e-18)
