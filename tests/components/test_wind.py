import math
import runpy
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent.components.wind import (TableWindProfile, WindComp, WindProfile, air_velocity,
                                        air_velocity_rate, representative_profile)
from tests.components.test_geometry import _positions
from tests.partials import assert_partials_scaled

R, OMEGA = C.WGS84_A, C.WGS84_OMEGA


def _problem(name, nn, **opts):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("c", WindComp(num_nodes=nn, **opts), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


def _run(p, r):
    p.set_val("r", r)
    p.set_val("h", np.sqrt(np.sum(r * r, -1)) - R)
    p.run_model()
    return p.get_val("v_air")


def _constant_profile(speed, direction_deg, convention="from"):
    alt = np.linspace(0.0, 20e3, 6)
    return TableWindProfile(alt, np.full(6, speed), np.full(6, direction_deg), convention=convention)


def test_no_wind_is_planet_rotation_hand_calc():
    p = _problem("wind_none_values", 3)
    lat = np.radians(28.5)
    r = np.array([[R, 0.0, 0.0],
                  [0.0, -R, 0.0],
                  [R * np.cos(lat), 0.0, R * np.sin(lat)]])
    v = _run(p, r)
    # equator: omega R = 7.292115e-5 * 6378137 = 465.10 m/s eastwards (+y at (R, 0, 0))
    assert_allclose(v[0], [0.0, 465.10, 0.0], atol=5e-3)
    assert_allclose(v[1], [465.10, 0.0, 0.0], atol=5e-3)
    assert_allclose(v[2], [0.0, 465.10 * np.cos(lat), 0.0], atol=5e-3)  # Cape Canaveral
    assert_allclose(v[2, 1], 408.74, atol=0.01)  # 465.10 * cos(28.5 deg) = 465.10 * 0.87882


def test_westerly_wind_blows_east_at_the_equator():
    p = _problem("wind_westerly", 1, profile=_constant_profile(20.0, 270.0), omega=0.0)
    v = _run(p, np.array([[R + 1e3, 0.0, 0.0]]))
    # east at (R, 0, 0) is +y: a wind FROM the west moves the air towards +y
    assert_allclose(v[0], [0.0, 20.0, 0.0], atol=1e-9)
    # with rotation, the wind adds to omega x r
    p2 = _problem("wind_westerly_rot", 1, profile=_constant_profile(20.0, 270.0))
    v2 = _run(p2, np.array([[R + 1e3, 0.0, 0.0]]))
    assert_allclose(v2[0], [0.0, OMEGA * (R + 1e3) + 20.0, 0.0], rtol=1e-12, atol=1e-9)
    # a north wind (from 0 deg) at 45 N, lon 90 E blows south: -north = (0, +sin45, -cos45)... in ECI
    lat = np.radians(45.0)
    r = (R + 5e3) * np.array([[0.0, np.cos(lat), np.sin(lat)]])
    p3 = _problem("wind_northerly", 1, profile=_constant_profile(10.0, 0.0), omega=0.0)
    v3 = _run(p3, r)
    north = np.array([0.0, -np.sin(lat), np.cos(lat)])
    assert_allclose(v3[0], -10.0 * north, atol=1e-8)


def test_from_and_towards_are_opposite():
    prof = representative_profile()
    frm = TableWindProfile(prof.alt_m, prof.speed_m_s, prof.direction_deg, convention="from")
    tow = TableWindProfile(prof.alt_m, prof.speed_m_s, prof.direction_deg, convention="towards")
    r = _positions(np.random.default_rng(1), 20, 0.0, 25e3, lat_max=np.radians(80.0))
    h = np.sqrt(np.sum(r * r, -1)) - R
    w_from = air_velocity(r, h, frm, omega=0.0)
    w_tow = air_velocity(r, h, tow, omega=0.0)
    assert np.all(np.sqrt(np.sum(w_from**2, -1)) > 0.5)
    assert_allclose(w_from, -w_tow, rtol=1e-14, atol=1e-12)
    # and the wind is horizontal with the profile speed
    assert_allclose(np.sum(w_from * r, -1), 0.0, atol=1e-6)
    assert_allclose(np.sqrt(np.sum(w_from**2, -1)), prof.speed(h), rtol=1e-12)
    # representative_profile(convention=...) passes the convention through
    assert representative_profile("towards").convention == "towards"


def test_shipped_profile_is_representative():
    prof = representative_profile()
    assert prof.convention == "from"
    assert_allclose(prof.alt_m, np.arange(89) * 250.0)           # 0 to 22 km every 0.25 km
    k = np.argmax(prof.speed_m_s)
    assert 45.0 <= prof.speed_m_s[k] <= 50.0 and 11e3 <= prof.alt_m[k] <= 12e3
    assert np.all(prof.speed_m_s[:4] < 6.0)                       # light surface winds
    d = prof.direction_deg[prof.alt_m >= 6e3]
    assert np.all((d > 240.0) & (d < 300.0))                      # westerly aloft
    assert np.mean(prof.direction_deg[-8:]) > np.mean(prof.direction_deg[:8]) + 30.0  # veering


def test_shipped_profile_is_reproducible(tmp_path):
    root = Path(__file__).resolve().parents[2]
    script = runpy.run_path(str(root / "problems" / "data" / "make_wind_profile.py"))
    out = tmp_path / "wind.csv"
    script["main"]([str(out)])
    shipped = root / "mdo_ascent" / "data" / "wind_profile_representative.csv"
    assert out.read_text() == shipped.read_text()


def test_above_top_sample_and_below_bottom():
    prof = representative_profile()
    h = np.array([prof.h_top + prof.blend_m, 25e3, 30e3, 80e3])
    assert_allclose(prof.speed(h), prof.speed_m_s[-1], rtol=1e-15)
    psi = np.radians(prof.direction_deg)
    mean = math.atan2(np.mean(np.sin(psi)), np.mean(np.cos(psi)))   # circular mean of the samples
    assert_allclose(np.mod(prof.direction(h) - mean + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-12)
    assert_allclose(prof.dspeed_dh(h), 0.0, atol=0)
    assert_allclose(prof.ddirection_dh(h), 0.0, atol=0)
    # the blend band goes the short way round from the top sample to the mean (no full turn)
    band = np.linspace(prof.h_top, prof.h_top + prof.blend_m, 101)
    top = prof.direction(np.array([prof.h_top]))[0]
    assert np.max(np.abs(prof.direction(band) - top)) < np.radians(30.0)
    low = np.array([-prof.blend_m, -5e3])
    assert_allclose(prof.speed(low), prof.speed_m_s[0], rtol=1e-15)
    assert_allclose(np.degrees(prof.direction(low)), prof.direction_deg[0], rtol=1e-14)
    # the table itself is interpolated exactly
    assert_allclose(prof.speed(prof.alt_m), prof.speed_m_s, rtol=1e-12, atol=1e-12)


def test_profile_is_c1_across_the_blend_bands():
    prof = representative_profile()
    for h_end in (prof.h_bottom, prof.h_top, prof.h_bottom - prof.blend_m, prof.h_top + prof.blend_m):
        eps = 1e-3
        for f, df in ((prof.speed, prof.dspeed_dh), (prof.direction, prof.ddirection_dh)):
            a, b, c = np.array([h_end - eps]), np.array([h_end + eps]), np.array([h_end])
            # no jump in value: the difference across the point is the slope times 2 eps
            assert_allclose(f(b) - f(a), 2.0 * eps * df(c), atol=1e-9)
            # no jump in slope
            assert_allclose(df(a), df(b), atol=1e-7)
    # derivatives are exact (complex step of the value) inside and outside the table
    h = np.linspace(-1.5e3, 24e3, 517)
    step = 1e-30
    assert_allclose(np.imag(prof.speed(h + 1j * step)) / step, prof.dspeed_dh(h), rtol=1e-9, atol=1e-15)
    assert_allclose(np.imag(prof.direction(h + 1j * step)) / step, prof.ddirection_dh(h),
                    rtol=1e-9, atol=1e-15)


def test_csv_round_trip(tmp_path):
    alt_km = np.array([0.0, 1.0, 2.5, 4.0, 7.0])
    spd = np.array([3.0, 5.5, 9.0, 12.0, 20.0])
    dirn = np.array([350.0, 5.0, 20.0, 30.0, 45.0])      # crosses north: unwrapped, not spun round
    f = tmp_path / "good.csv"
    f.write_text("altitude_km,speed_m_s,direction_deg\n# comment\n"
                 + "".join(f"{a},{s},{d}\n" for a, s, d in zip(alt_km, spd, dirn)) + "\n")
    prof = TableWindProfile.from_csv(f, convention="towards")
    assert prof.convention == "towards"
    assert_allclose(prof.alt_m, alt_km * 1000.0)
    assert_allclose(prof.speed(alt_km * 1000.0), spd, rtol=1e-12)
    assert_allclose(np.mod(np.degrees(prof.direction(alt_km * 1000.0)), 360.0), dirn, rtol=1e-12)
    mid = np.degrees(prof.direction(np.array([500.0])))[0]
    assert 350.0 < mid < 365.0 or -10.0 < mid < 5.0


@pytest.mark.parametrize("bad_row, line, msg", [
    ("3.0,abc,270\n", 5, "non-numeric"),
    ("3.0,10\n", 5, "3 columns"),
    ("3.0,-1.0,270\n", 5, "negative"),
    ("1.5,10.0,270\n", 5, "increase"),
    ("3.0,nan,270\n", 5, "non-finite"),
])
def test_csv_bad_row_names_file_and_line(tmp_path, bad_row, line, msg):
    f = tmp_path / "bad_profile.csv"
    f.write_text("altitude_km,speed_m_s,direction_deg\n0,1,270\n1,2,270\n2,3,270\n" + bad_row + "4,5,270\n")
    with pytest.raises(ValueError, match=rf"bad_profile\.csv:{line}: .*{msg}"):
        TableWindProfile.from_csv(f)


def test_csv_bad_header(tmp_path):
    f = tmp_path / "hdr.csv"
    f.write_text("alt,speed,dir\n0,1,270\n")
    with pytest.raises(ValueError, match=r"hdr\.csv:1: header"):
        TableWindProfile.from_csv(f)


def test_bad_options():
    with pytest.raises(ValueError, match="convention"):
        TableWindProfile([0.0, 1.0, 2.0, 3.0], [1.0] * 4, [270.0] * 4, convention="to")
    with pytest.raises(ValueError, match="profile"):
        WindComp(num_nodes=2, profile=object())

    class Half(WindProfile):
        convention = "sideways"

    with pytest.raises(ValueError, match="profile.convention"):
        WindComp(num_nodes=2, profile=Half())


def _awkward_positions(rng, nn, special):
    """Random positions at 0-30 km with near-polar points; with `special`, one exactly on the polar axis
    and one inside the upper blend band."""
    r = _positions(rng, nn, 0.0, 30e3)
    lat = np.radians([89.9, -89.999, 89.99999, 0.0])          # near-polar: 11 km, 110 m, 1 m off axis
    r[:4] = (R + rng.uniform(0.0, 30e3, 4))[:, None] * np.stack(
        [np.cos(lat) * np.cos(1.0), np.cos(lat) * np.sin(1.0), np.sin(lat)], -1)
    if special:
        r[4] = [0.0, 0.0, R + 12e3]                              # exactly on the polar axis
        r[5] = (R + 22e3 + 500.0) * np.array([0.6, 0.8, 0.0])    # inside the upper blend band
    return r


@pytest.mark.parametrize("with_wind", [True, False])
def test_wind_partials(with_wind):
    rng = np.random.default_rng(21 if with_wind else 22)
    nn = 12
    opts = {"profile": representative_profile()} if with_wind else {}
    p = _problem(f"wind_partials_{with_wind}", nn, **opts)
    for k in range(3):
        r = _awkward_positions(rng, nn, special=(k == 2))
        _run(p, r)
        data = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(data)


# --- option output_rate: v_air_dot ---------------------------------------------------------------------

def _rate_problem(name, nn, **opts):
    return _problem(name, nn, output_rate=True, **opts)


def _run_rate(p, r, v):
    rmag = np.sqrt(np.sum(r * r, -1))
    p.set_val("v", v)
    p.set_val("h_dot", np.sum(r * v, -1) / rmag)          # consistent with r and v
    _run(p, r)
    return p.get_val("v_air_dot")


def test_rate_off_by_default_and_profile_needs_second_derivatives():
    p = _problem("wind_rate_off", 2, profile=representative_profile())
    names = [n for n, _ in p.model.c.list_outputs(out_stream=None)]
    assert names == ["v_air"]

    class FirstOnly(WindProfile):
        convention = "from"
        speed = direction = dspeed_dh = ddirection_dh = staticmethod(lambda h: 0.0 * h)

    WindComp(num_nodes=2, profile=FirstOnly())                 # fine without the rate
    p = om.Problem(name="wind_rate_needs_d2", reports=False)
    p.model.add_subsystem("c", WindComp(num_nodes=2, profile=FirstOnly(), output_rate=True))
    with pytest.raises(ValueError, match="profile.*d2speed_dh2"):
        p.setup()


def test_duck_typed_profile_with_plain_functions_gives_the_rate():
    """A profile whose methods are plain functions (no WindProfile subclass, no bound methods) is accepted with
    output_rate: calm air, so v_air_dot is the rotation of the air with the planet, omega z x v."""
    from types import SimpleNamespace
    zero = lambda h: 0.0 * h  # noqa: E731
    calm = SimpleNamespace(convention="from", speed=zero, direction=zero, dspeed_dh=zero, ddirection_dh=zero,
                           d2speed_dh2=zero, d2direction_dh2=zero)
    p = _rate_problem("wind_rate_duck", 2, profile=calm)
    r = np.array([[R + 1e4, 0.0, 0.0], [0.0, R + 2e4, 1e5]])
    v = np.array([[10.0, 400.0, 30.0], [-300.0, 20.0, 50.0]])
    np.testing.assert_allclose(_run_rate(p, r, v), OMEGA * np.stack([-v[:, 1], v[:, 0], np.zeros(2)], axis=1),
                               rtol=1e-12)


def test_profile_second_derivatives_complex_step():
    prof = representative_profile()
    h = np.linspace(-1.5e3, 24e3, 517)
    h = h[np.min(np.abs(h[:, None] - prof.alt_m[None, :]), axis=1) > 1.0]   # off the knots (d2 kinks)
    step = 1e-30
    assert_allclose(np.imag(prof.dspeed_dh(h + 1j * step)) / step, prof.d2speed_dh2(h), rtol=1e-9, atol=1e-15)
    assert_allclose(np.imag(prof.ddirection_dh(h + 1j * step)) / step, prof.d2direction_dh2(h),
                    rtol=1e-9, atol=1e-18)
    # independent: central differences of the first derivatives, and zero beyond the bands
    dh = 0.01
    hh = np.array([3.1e3, 11.62e3, 22.4e3, -0.3e3])      # in the table, at the jet, in both bands
    assert_allclose(prof.d2speed_dh2(hh), (prof.dspeed_dh(hh + dh) - prof.dspeed_dh(hh - dh)) / (2 * dh),
                    rtol=1e-6, atol=1e-12)
    assert_allclose(prof.d2direction_dh2(hh),
                    (prof.ddirection_dh(hh + dh) - prof.ddirection_dh(hh - dh)) / (2 * dh), rtol=1e-6, atol=1e-14)
    far = np.array([-5e3, 30e3])
    assert np.all(prof.d2speed_dh2(far) == 0.0) and np.all(prof.d2direction_dh2(far) == 0.0)
    assert np.any(np.abs(prof.d2speed_dh2(hh)) > 1e-6)   # not trivially zero


@pytest.mark.parametrize("with_wind", [True, False])
def test_rate_matches_finite_difference_along_straight_line(with_wind):
    """v_air_dot against a central difference of v_air along r(t) = r0 + v t, h(t) = |r(t)| - R."""
    rng = np.random.default_rng(31)
    nn = 10
    profile = representative_profile() if with_wind else None
    r0 = _positions(rng, nn, 500.0, 21e3, lat_max=np.radians(80.0))
    r0[0] = (R + 11.6e3) * np.array([0.0, 0.02, 0.9998])    # near the pole (~130 km from the axis), at the jet
    r0[1] = (R + 22.3e3) * np.array([0.6, 0.8, 0.0])        # in the upper blend band
    v = rng.normal(0.0, 1200.0, (nn, 3))
    v += 800.0 * r0 / np.sqrt(np.sum(r0 * r0, -1))[:, None]  # climbing: crosses the shear layers
    p = _rate_problem(f"wind_rate_fd_{with_wind}", nn, profile=profile)
    vdot = _run_rate(p, r0, v)
    assert_allclose(vdot, air_velocity_rate(r0, p.get_val("h"), v, p.get_val("h_dot"), profile), rtol=1e-15)

    def v_air_at(dt):
        r = r0 + v * dt
        return air_velocity(r, np.sqrt(np.sum(r * r, -1)) - R, profile)

    # central differences with one Richardson step: the sharp jet makes the plain O(dt^2) error ~1e-4
    # at dt = 1 ms and 4 km/s climb rate; the extrapolated one is ~1e-8
    dt = 1e-3
    fd1 = (v_air_at(dt) - v_air_at(-dt)) / (2.0 * dt)
    fd2 = (v_air_at(2.0 * dt) - v_air_at(-2.0 * dt)) / (4.0 * dt)
    fd = (4.0 * fd1 - fd2) / 3.0
    scale = np.max(np.abs(fd))
    assert_allclose(vdot, fd, rtol=1e-7, atol=1e-8 * scale)
    if with_wind:
        # the wind (shear and frame rotation) contributes a lot more than the planet rotation alone
        rot = OMEGA * np.stack([-v[:, 1], v[:, 0], np.zeros(nn)], -1)
        assert np.max(np.abs(vdot - rot)) > 1.0
    else:
        # planet rotation only: omega z x v, by hand
        assert_allclose(vdot, OMEGA * np.stack([-v[:, 1], v[:, 0], np.zeros(nn)], -1), rtol=1e-14)


@pytest.mark.parametrize("with_wind", [True, False])
def test_rate_partials(with_wind):
    rng = np.random.default_rng(41 if with_wind else 42)
    nn = 12
    opts = {"profile": representative_profile()} if with_wind else {}
    p = _rate_problem(f"wind_rate_partials_{with_wind}", nn, **opts)
    for k in range(3):
        r = _awkward_positions(rng, nn, special=(k == 2))
        if k == 2:
            r[6] = (R - 400.0) * np.array([0.0, 0.6, 0.8])           # inside the lower blend band
        v = rng.normal(0.0, 2000.0, (nn, 3))
        _run_rate(p, r, v)
        p.set_val("h_dot", rng.normal(0.0, 1000.0, nn))             # independent input: any value
        p.run_model()
        data = p.check_partials(method="cs", out_stream=None)
        assert_partials_scaled(data)
