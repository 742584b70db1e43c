"""Tests of mdo_ascent.components.atmosphere (exponential and NRLMSIS atmospheres)."""
import itertools
import math
import urllib.request

import numpy as np
import openmdao.api as om
import pymsis
import pymsis.msis
import pymsis.utils
import pytest
from openmdao.utils.assert_utils import assert_near_equal


from mdo_ascent import constants as C
from mdo_ascent.components import atmosphere as atm
from mdo_ascent.components.atmosphere import (ExponentialAtmosphereComp, MSISAtmosphereComp,
                                              exponential_atmosphere, msis_table)

from tests.partials import assert_partials_scaled

_ids = itertools.count()

SITE = dict(latitude_deg=28.5, longitude_deg=-80.6)        # Cape Canaveral
DATE = "2007-04-23T12:00:00"
# A few different configurations: quiet mid-latitude, active polar winter night, MSIS 2.0 / 00.
CONFIGS = [
    dict(SITE, date=DATE),
    dict(latitude_deg=-75.0, longitude_deg=300.0, date="2015-07-01T03:30:00", f107=250.0,
         f107a=220.0, ap=80.0),
    dict(latitude_deg=5.2, longitude_deg=-52.8, date="2020-12-21T18:00:00", f107=70.0,
         f107a=70.0, ap=0.0, msis_version=2.0),
    dict(latitude_deg=45.6, longitude_deg=63.3, date="1999-01-10T00:00:00", msis_version=0),
]


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    """Every test gets its own empty disk cache and in-process memo (never ~/.cache)."""
    monkeypatch.setenv("MDO_ASCENT_CACHE", str(tmp_path / "cache"))
    atm.clear_msis_memo()
    yield
    atm.clear_msis_memo()


def _problem(comp, h):
    prob = om.Problem(name=f"test_atmosphere_{next(_ids)}", reports=False)
    prob.model.add_subsystem("atm", comp, promotes=["*"])
    prob.setup(force_alloc_complex=True)
    prob.set_val("h", h)
    prob.run_model()
    return prob


def _random_altitudes(seed, n=12):
    """Random altitudes in 0-200 km plus the awkward ones outside the table."""
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.uniform(0.0, 200e3, n), [-500.0, 0.0, 200e3, 220e3, 199.9e3]])


def _msis_direct(cfg, h_m):
    """pymsis called directly (not through the table): rho, n, T at altitudes h_m (m)."""
    out = pymsis.calculate(np.datetime64(cfg["date"]), cfg["longitude_deg"], cfg["latitude_deg"],
                           np.asarray(h_m) / 1e3, [cfg.get("f107", 150.0)],
                           [cfg.get("f107a", 150.0)], [[cfg.get("ap", 4.0)] * 7],
                           version=cfg.get("msis_version", 2.1)).reshape(-1, 11).astype(float)
    n = np.nansum(out[:, 1:10], axis=1)
    return out[:, 0], n, out[:, 10]


# ------------------------------------------------------------------------------------------
# Exponential atmosphere
# ------------------------------------------------------------------------------------------

def test_exponential_values_hand_calculation():
    h = np.array([0.0, 7300.0, 14600.0, 50e3, -500.0])
    prob = _problem(ExponentialAtmosphereComp(num_nodes=h.size), h)
    # rho0 e^(-h/7300): 1.225, 1.225/e, 1.225/e^2, 1.225 e^(-50/7.3), 1.225 e^(5/73)
    assert_near_equal(prob.get_val("rho"),
                      [1.225, 0.4506523154, 0.1657857220, 1.298722455e-3, 1.311844280], 1e-9)
    assert_near_equal(prob.get_val("p"),
                      [101325.0, 37275.38438, 13712.84757, 107.4229002, 108508.2626], 1e-9)
    # isothermal at the US 1976 sea-level temperature and speed of sound
    assert_near_equal(prob.get_val("T"), np.full(5, 288.15), 1e-6)
    assert_near_equal(prob.get_val("sos"), np.full(5, 340.294), 1e-5)


def test_exponential_options_and_function():
    h = np.array([0.0, 7200.0, 30e3])
    comp = ExponentialAtmosphereComp(num_nodes=3, rho0=1.2, p0=1.0e5, scale_height=7200.0)
    prob = _problem(comp, h)
    assert_near_equal(prob.get_val("rho"), [1.2, 1.2 / math.e, 1.2 * math.exp(-30 / 7.2)], 1e-12)
    assert_near_equal(prob.get_val("p"), [1e5, 1e5 / math.e, 1e5 * math.exp(-30 / 7.2)], 1e-12)
    T = 1.0e5 / (1.2 * C.R_AIR)
    assert_near_equal(prob.get_val("T"), np.full(3, T), 1e-12)
    assert_near_equal(prob.get_val("sos"), np.full(3, math.sqrt(1.4 * C.R_AIR * T)), 1e-12)
    # the plain function agrees with the component
    rho, p, T2, sos = exponential_atmosphere(h, 1.2, 1.0e5, 7200.0)
    assert_near_equal(prob.get_val("sos"), sos, 1e-14)
    # unit conversion on connection: ask for km-based units
    assert_near_equal(prob.get_val("rho", units="g/cm**3")[0], 1.2e-3, 1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_exponential_partials(seed):
    h = _random_altitudes(seed)
    prob = _problem(ExponentialAtmosphereComp(num_nodes=h.size, scale_height=7200.0 + 100 * seed),
                    h)
    data = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(data)


@pytest.mark.parametrize("name, value", [("scale_height", 0.0), ("scale_height", -7300.0),
                                         ("rho0", 0.0), ("p0", -1.0), ("gamma", 0.0),
                                         ("r_gas", -287.0), ("scale_height", float("nan"))])
def test_exponential_bad_options(name, value):
    prob = om.Problem(name=f"test_atmosphere_{next(_ids)}", reports=False)
    prob.model.add_subsystem("atm", ExponentialAtmosphereComp(num_nodes=2, **{name: value}))
    with pytest.raises(ValueError, match=name):
        prob.setup()


# ------------------------------------------------------------------------------------------
# MSIS table
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cfg", CONFIGS)
def test_msis_table_matches_pymsis_off_grid(cfg):
    """Spline values vs pymsis called directly, midway between table points and at random.

    Measured on 20,000 altitudes, 0.5 km table, MSIS 2.0/2.1: max relative error 1e-5 in rho and
    p (the float32 noise of pymsis itself: a 0.25 km table gives the same), 4e-6 in T, 2e-6 in sos;
    a 1 km table gives 3e-5, a 2 km table 3e-4. MSISE-00 (version 0) has a density step at 72.5 km
    and a temperature-gradient kink near 123.4 km that a cubic spline smooths over: 2e-3 there.
    """
    tol, tol_T = (3e-3, 3e-3) if cfg.get("msis_version") == 0 else (5e-5, 2e-5)
    prof = atm.msis_profile(**cfg)
    rng = np.random.default_rng(42)
    h = np.concatenate([np.arange(250.0, 200e3, 500.0)[::3], rng.uniform(0.0, 200e3, 100)])
    rho, p, T, sos = prof(h)
    rho_d, n_d, T_d = _msis_direct(cfg, h)
    p_d = n_d * C.BOLTZMANN * T_d
    assert_near_equal(rho, rho_d, tol)
    assert_near_equal(p, p_d, tol)
    assert_near_equal(T, T_d, tol_T)
    assert_near_equal(sos, np.sqrt(1.4 * p_d / rho_d), tol)
    # table nodes reproduce pymsis exactly (up to float32 -> float64)
    t = prof.table
    rho_n, n_n, T_n = _msis_direct(cfg, t.h[::20])
    assert_near_equal(t.rho[::20], rho_n, 1e-12)
    assert_near_equal(t.T[::20], T_n, 1e-12)


def test_msis_pressure_is_nkT_and_gas_constant():
    t = msis_table(**SITE, date=DATE)
    # p == n k T, with n the sum of the species (NaN species, e.g. O below 72.5 km, count as 0)
    assert np.all(np.isfinite(t.p)) and np.all(t.p > 0)
    assert_near_equal(t.p, t.n * C.BOLTZMANN * t.T, 1e-14)
    _, n_d, _ = _msis_direct(dict(SITE, date=DATE), t.h)
    assert_near_equal(t.n, n_d, 1e-12)
    # Independent physics: the lower atmosphere is well mixed dry air, R = p/(rho T) = 287.05
    R = t.p / (t.rho * t.T)
    low = t.h <= 80e3
    assert_near_equal(R[low], np.full(low.sum(), C.R_AIR), 2e-3)
    # ... and R rises in the thermosphere as the mean molecular mass falls (atomic O)
    assert R[-1] > 1.3 * C.R_AIR
    # sea-level pressure of a mid-latitude spring day is within a few % of the standard one
    assert abs(t.p[0] / C.P_SL - 1.0) < 0.05
    assert 270.0 < t.T[0] < 310.0


def test_msis_no_space_weather_download(monkeypatch):
    """Explicit f107/f107a/ap: pymsis must not look up (or download) space-weather data."""
    calls = []

    def forbidden(*args, **kwargs):
        calls.append(args)
        raise AssertionError("space-weather lookup/download attempted")

    monkeypatch.setattr(pymsis.utils, "download_f107_ap", forbidden)
    monkeypatch.setattr(pymsis.utils, "_load_f107_ap_data", forbidden)
    monkeypatch.setattr(pymsis.utils, "get_f107_ap", forbidden)
    monkeypatch.setattr(pymsis.msis, "get_f107_ap", forbidden)
    monkeypatch.setattr(urllib.request, "urlopen", forbidden)
    # the trap works: pymsis without indices would hit it
    with pytest.raises(AssertionError, match="space-weather"):
        pymsis.calculate(np.datetime64(DATE), 0.0, 0.0, [10.0])
    calls.clear()
    for cfg in CONFIGS:
        t = msis_table(**cfg, use_cache=False)
        assert np.all(np.isfinite(t.rho))
    assert calls == []


@pytest.mark.parametrize("column", [0, 10])          # mass density, temperature
def test_msis_non_physical_profile_is_refused(column, monkeypatch):
    real_calculate = pymsis.calculate

    def broken(*args, **kwargs):
        out = np.array(real_calculate(*args, **kwargs), dtype=float)
        out.reshape(-1, 11)[5, column] *= -1.0
        return out

    monkeypatch.setattr(pymsis, "calculate", broken)
    with pytest.raises(RuntimeError, match="non-physical"):
        msis_table(**SITE, date=DATE, use_cache=False)


def test_msis_cache_file_created_and_reused(tmp_path, monkeypatch):
    counter = {"n": 0}
    real_calculate = pymsis.calculate

    def counting(*args, **kwargs):
        counter["n"] += 1
        return real_calculate(*args, **kwargs)

    monkeypatch.setattr(pymsis, "calculate", counting)
    cache = tmp_path / "mycache"
    h = np.array([1e3, 55.25e3, 150e3])
    comp_opts = dict(SITE, date=DATE, cache_dir=str(cache))

    p1 = _problem(MSISAtmosphereComp(num_nodes=3, **comp_opts), h)
    assert counter["n"] == 1
    files = list(cache.glob("msis_table_*.npz"))
    assert len(files) == 1
    # same configuration in this process: the memo, no pymsis and no disk read
    p2 = _problem(MSISAtmosphereComp(num_nodes=3, **comp_opts), h)
    assert counter["n"] == 1
    # "another process": forget the memo, the file is reread
    atm.clear_msis_memo()
    p3 = _problem(MSISAtmosphereComp(num_nodes=3, **comp_opts), h)
    assert counter["n"] == 1
    for name in ("rho", "p", "T", "sos"):
        assert_near_equal(p2.get_val(name), p1.get_val(name), 0.0)
        assert_near_equal(p3.get_val(name), p1.get_val(name), 0.0)
    # a different configuration gets its own file
    _problem(MSISAtmosphereComp(num_nodes=3, **dict(comp_opts, ap=15.0)), h)
    assert counter["n"] == 2
    assert len(list(cache.glob("msis_table_*.npz"))) == 2
    # equivalent spellings of the same configuration share a file (date normalised to UTC)
    atm.clear_msis_memo()
    msis_table(28.5, -80.6, "2007-04-23T08:00:00-04:00", cache_dir=cache)
    assert counter["n"] == 2
    # a corrupt file is rebuilt, with a warning
    files[0].write_bytes(b"not a table")
    atm.clear_msis_memo()
    with pytest.warns(UserWarning, match="unreadable"):
        t = msis_table(**SITE, date=DATE, cache_dir=cache)
    assert counter["n"] == 3 and np.all(np.isfinite(t.rho))
    # default directory: $MDO_ASCENT_CACHE
    env_dir = tmp_path / "envcache"
    monkeypatch.setenv("MDO_ASCENT_CACHE", str(env_dir))
    atm.clear_msis_memo()
    msis_table(**SITE, date=DATE)
    assert len(list(env_dir.glob("msis_table_*.npz"))) == 1


def test_msis_extrapolation_is_continuous_and_log_linear():
    prof = atm.msis_profile(**SITE, date=DATE)
    eps = 1e-3
    for edge in (0.0, 200e3):
        below = np.array(prof(np.array([edge - eps])))
        above = np.array(prof(np.array([edge + eps])))
        assert_near_equal(above, below, 1e-6)
    # ln(rho) is linear outside the table: equal ratios over equal steps
    rho = prof(np.array([220e3, 240e3, 260e3]))[0]
    assert_near_equal(rho[1] / rho[0], rho[2] / rho[1], 1e-10)
    rho = prof(np.array([-2000.0, -1000.0, 0.0]))[0]
    assert_near_equal(rho[1] / rho[0], rho[2] / rho[1], 1e-10)
    assert np.all(np.isfinite(prof(np.array([-50e3, 1000e3]))))


@pytest.mark.parametrize("seed, cfg", [(0, CONFIGS[0]), (1, CONFIGS[1]), (2, CONFIGS[3])])
def test_msis_partials(seed, cfg):
    h = _random_altitudes(seed)
    prob = _problem(MSISAtmosphereComp(num_nodes=h.size, **cfg), h)
    data = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(data)


@pytest.mark.parametrize("name, value", [
    ("latitude_deg", 90.5), ("latitude_deg", -91.0), ("longitude_deg", 360.1),
    ("longitude_deg", -180.5), ("date", "yesterday"), ("date", "2007-13-01T00:00:00"),
    ("date", "10000-01-01T00:00:00"), ("f107", -1.0), ("f107a", -0.1), ("ap", -4.0),
    ("h_max", 0.0), ("h_max", -1e3), ("spacing", 0.0), ("spacing", 100e3),
    ("msis_version", 3.0), ("latitude_deg", float("nan")),
])
def test_msis_bad_options(name, value):
    kwargs = dict(SITE, date=DATE)
    kwargs[name] = value
    with pytest.raises(ValueError, match=name):
        msis_table(**kwargs)
    prob = om.Problem(name=f"test_atmosphere_{next(_ids)}", reports=False)
    prob.model.add_subsystem("atm", MSISAtmosphereComp(num_nodes=2, **kwargs))
    with pytest.raises(ValueError, match=name):
        prob.setup()


def test_msis_bad_gamma():
    prob = om.Problem(name=f"test_atmosphere_{next(_ids)}", reports=False)
    prob.model.add_subsystem("atm", MSISAtmosphereComp(num_nodes=2, **SITE, gamma=-1.4))
    with pytest.raises(ValueError, match="gamma"):
        prob.setup()


def test_msis_any_year_accepted():
    """With explicit indices pymsis uses only day of year and UT: the year has no effect."""
    a = msis_table(**SITE, date="1850-04-23T12:00:00", use_cache=False)
    b = msis_table(**SITE, date="2150-04-23T12:00:00", use_cache=False)
    c = msis_table(**SITE, date="2150-10-23T12:00:00", use_cache=False)
    assert_near_equal(a.rho, b.rho, 0.0)
    assert np.max(np.abs(c.rho / b.rho - 1.0)) > 1e-3


def test_msis_cache_robustness(tmp_path):
    # an unusable cache directory (a file) only warns: the table is still built
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    with pytest.warns(UserWarning, match="could not write"):
        t = msis_table(**SITE, date=DATE, cache_dir=blocker)
    assert np.all(np.isfinite(t.p))
    # shared tables are read-only
    with pytest.raises(ValueError):
        t.rho[0] = 0.0
    # a cache file with the right config but truncated arrays is rejected and rebuilt
    cache = tmp_path / "c"
    atm.clear_msis_memo()   # the memo is keyed by configuration, not by directory
    good = msis_table(**SITE, date=DATE, cache_dir=cache)
    (path,) = cache.glob("msis_table_*.npz")
    with np.load(path) as z:
        items = {k: z[k] for k in z.files}
    items["rho"] = items["rho"][:10]
    np.savez(path, **items)
    atm.clear_msis_memo()
    with pytest.warns(UserWarning, match="bad table arrays"):
        again = msis_table(**SITE, date=DATE, cache_dir=cache)
    assert_near_equal(again.rho, good.rho, 0.0)


# ------------------------------------------------------------------------------------------
# Rate of the speed of sound (option output_rate)
# ------------------------------------------------------------------------------------------

def _rate_problem(comp, h, h_dot):
    prob = om.Problem(name=f"test_atmosphere_{next(_ids)}", reports=False)
    prob.model.add_subsystem("atm", comp, promotes=["*"])
    prob.setup(force_alloc_complex=True)
    prob.set_val("h", h)
    prob.set_val("h_dot", h_dot)
    prob.run_model()
    return prob


def test_rate_outputs_off_by_default():
    for comp in (ExponentialAtmosphereComp(num_nodes=2), MSISAtmosphereComp(num_nodes=2, **SITE)):
        prob = _problem(comp, [1e3, 2e3])
        names = [n for n, _ in prob.model.atm.list_outputs(out_stream=None)]
        assert "sos_dot" not in names
        assert "h_dot" not in [n for n, _ in prob.model.atm.list_inputs(out_stream=None)]


def test_exponential_sos_dot_is_zero():
    h = _random_altitudes(4)
    prob = _rate_problem(ExponentialAtmosphereComp(num_nodes=h.size, output_rate=True), h,
                         np.linspace(-500.0, 3000.0, h.size))
    assert np.all(prob.get_val("sos_dot") == 0.0)
    data = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(data)


@pytest.mark.parametrize("cfg", [CONFIGS[0], CONFIGS[1]])
def test_msis_sos_dot_matches_finite_difference_in_time(cfg):
    """sos_dot against a central difference of sos along h(t) = h0 + h_dot t, and the second
    derivative against a central difference of the first, away from the knots (0.5 km grid)."""
    rng = np.random.default_rng(8)
    h0 = np.round(rng.uniform(1e3, 190e3, 10) / 500.0) * 500.0 + 250.0      # mid-way between knots
    h0 = np.concatenate([h0, [-3000.0, 230e3]])                              # extrapolated: linear ln
    h_dot = rng.uniform(-800.0, 3000.0, h0.size)
    comp = MSISAtmosphereComp(num_nodes=h0.size, output_rate=True, **cfg)
    prob = _rate_problem(comp, h0, h_dot)
    prof = comp._profile
    dt = 1e-3
    fd = (prof(h0 + h_dot * dt)[3] - prof(h0 - h_dot * dt)[3]) / (2.0 * dt)
    assert_near_equal(prob.get_val("sos_dot"), fd, 1e-7)
    d1, d2 = prof.sos_derivs(h0)
    _, dd = prof(h0, derivs=True)
    assert_near_equal(d1, dd[3], 1e-14)
    dh = 1.0
    fd2 = (prof.sos_derivs(h0 + dh)[0] - prof.sos_derivs(h0 - dh)[0]) / (2.0 * dh)
    assert_near_equal(d2, fd2, 1e-6)


@pytest.mark.parametrize("seed, cfg", [(0, CONFIGS[0]), (1, CONFIGS[2])])
def test_msis_rate_partials(seed, cfg):
    h = _random_altitudes(seed)                      # includes the table ends and beyond
    h_dot = np.random.default_rng(seed).uniform(-1000.0, 3000.0, h.size)
    prob = _rate_problem(MSISAtmosphereComp(num_nodes=h.size, output_rate=True, **cfg), h, h_dot)
    data = prob.check_partials(method="cs", out_stream=None)
    assert_partials_scaled(data)


def test_unset_altitude_is_sea_level():
    """The components' default input h = 0 gives the sea-level values their default outputs announce."""
    prob = om.Problem(name=f"test_atmosphere_{next(_ids)}", reports=False)
    prob.model.add_subsystem("exp", ExponentialAtmosphereComp(num_nodes=2, rho0=1.1, p0=9.0e4))
    prob.setup()
    prob.run_model()
    assert_near_equal(prob.get_val("exp.rho"), [1.1, 1.1], 1e-15)
    assert_near_equal(prob.get_val("exp.p"), [9.0e4, 9.0e4], 1e-15)
