"""flight.py (latitude, longitude, downrange, flight-path and steering angles, segments) against formulas
written out independently here, and the timeseries.csv columns they become."""
import math

import numpy as np
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent import flight, results
from mdo_ascent.mission import LaunchSite, Planet

from .test_results import synthetic_solution

EARTH = Planet()                                   # WGS 84
SPHERE = Planet(mu=3.986012e14, radius=6378145.0, omega=7.29211585e-5)     # Delta III's planet


def _eci_from_geodetic(lat, lon, h, t, omega):
    """Forward geodetic -> ECEF (prime-vertical radius N) -> ECI (rotation +omega t about z)."""
    a, f = C.WGS84_A, C.WGS84_F
    e2 = f * (2 - f)
    n = a / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    x = (n + h) * np.cos(lat) * np.cos(lon)
    y = (n + h) * np.cos(lat) * np.sin(lon)
    z = (n * (1 - e2) + h) * np.sin(lat)
    c, s = np.cos(omega * t), np.sin(omega * t)
    return np.stack([c * x - s * y, s * x + c * y, z], axis=1)


def test_geodetic_latitude_and_longitude_on_the_rotating_earth():
    lat = np.radians([0.0, 28.5, -45.0, 63.0, 89.0])
    lon = np.radians([0.0, -80.6, 120.0, 179.0, -170.0])
    h = np.array([0.0, 1.0e4, 2.0e5, 5.0e4, 4.0e5])
    t = np.array([0.0, 100.0, 600.0, 3000.0, 9000.0])
    r = _eci_from_geodetic(lat, lon, h, t, EARTH.omega)
    q = flight.flight_quantities({"time": t, "r": r, "v": np.ones_like(r)}, EARTH,
                                 LaunchSite(latitude=0.0, longitude=0.0))
    assert_allclose(q["lat_deg"], np.degrees(lat), atol=1e-9)
    assert_allclose(q["lon_deg"], np.degrees(lon), atol=1e-9)


def test_sphere_latitude_is_geocentric_and_downrange_is_the_great_circle():
    t = np.array([0.0, 50.0, 200.0])
    lat = np.radians([28.5, 30.0, 35.0])
    lon = np.radians([-80.6, -79.0, -70.0])
    rad = SPHERE.radius + np.array([0.0, 5e4, 1.5e5])
    ef = rad[:, None] * np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=1)
    ang = SPHERE.omega * t
    r = np.stack([np.cos(ang) * ef[:, 0] - np.sin(ang) * ef[:, 1],
                  np.sin(ang) * ef[:, 0] + np.cos(ang) * ef[:, 1], ef[:, 2]], axis=1)
    site = LaunchSite(latitude=lat[0], longitude=lon[0])
    q = flight.flight_quantities({"time": t, "r": r, "v": np.ones_like(r)}, SPHERE, site)
    assert_allclose(q["lat_deg"], np.degrees(lat), atol=1e-10)
    # haversine on the reference sphere
    dlat, dlon = lat - lat[0], lon - lon[0]
    hav = np.sin(dlat / 2) ** 2 + np.cos(lat[0]) * np.cos(lat) * np.sin(dlon / 2) ** 2
    assert_allclose(q["downrange_km"], SPHERE.radius * 2 * np.arcsin(np.sqrt(hav)) / 1e3, rtol=1e-9, atol=1e-9)


def test_flight_path_angles_headings_and_thrust_angles():
    # on the equator at x = R: up = +x, east = +y, north = +z
    rad = SPHERE.radius + 1e5
    r = np.array([[rad, 0.0, 0.0]] * 4)
    v = np.array([[100.0, 1000.0, 0.0], [0.0, 0.0, 500.0], [-50.0, -300.0, 300.0], [0.0, 2000.0, 0.0]])
    u = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [math.sqrt(0.5), 0.0, math.sqrt(0.5)], [0.6, 0.8, 0.0]])
    ts = {"time": np.zeros(4), "r": r, "v": v, "u": u}
    q = flight.flight_quantities(ts, SPHERE, LaunchSite(latitude=0.0, longitude=0.0))
    # flight-path angle from r . v
    rv = np.sum(r * v, axis=1) / (np.sqrt(np.sum(r * r, axis=1)) * np.sqrt(np.sum(v * v, axis=1)))
    assert_allclose(q["fpa_inertial_deg"], 90.0 - np.degrees(np.arccos(rv)), atol=1e-10)
    assert_allclose(q["heading_inertial_deg"], [90.0, 0.0, 315.0, 90.0], atol=1e-10)
    v_ground = v - np.array([0.0, SPHERE.omega * rad, 0.0])           # omega x r at (R, 0, 0)
    rvg = np.sum(r * v_ground, axis=1) / (rad * np.sqrt(np.sum(v_ground ** 2, axis=1)))
    assert_allclose(q["fpa_relative_deg"], 90.0 - np.degrees(np.arccos(rvg)), atol=1e-10)
    assert_allclose(q["heading_relative_deg"][3], 90.0, atol=1e-10)
    assert_allclose(q["thrust_pitch_deg"], [90.0, 0.0, 45.0, math.degrees(math.asin(0.6))], atol=1e-10)
    assert_allclose(q["thrust_yaw_deg"][1:], [90.0, 0.0, 90.0], atol=1e-10)


def test_segment_and_node_explain_the_repeated_times():
    t = np.array([0.0, 1.0, 2.0, 2.0, 3.0, 4.0, 4.0, 5.0, 5.0, 6.0])
    phase = np.array(["a"] * 8 + ["b"] * 2)
    seg, node = flight.segment_and_node(t, phase)
    assert seg.tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 0, 0]
    assert node.tolist() == [0, 1, 2, 3, 4, 5, 6, 7, 0, 1]


def test_csv_columns_are_the_independent_formulas(tmp_path):
    sol = synthetic_solution()
    ts = sol.timeseries
    n = ts["time"].size
    ts["a_axial"] = np.linspace(10.0, 50.0, n)
    ts["q_alpha"] = np.linspace(0.0, 2000.0, n)
    ts["W"] = np.full(n, np.nan)
    ts.update(flight.flight_quantities(ts, EARTH, LaunchSite(latitude=0.0, longitude=0.0)))
    cols = results.read_timeseries_csv(results.write_results(sol, tmp_path / "run") / "timeseries.csv")
    assert_allclose(cols["a_axial [g]"], ts["a_axial"] / 9.80665, rtol=1e-12)
    assert_allclose(cols["q_alpha [kPa*deg]"], ts["q_alpha"] * 180.0 / math.pi / 1000.0, rtol=1e-12)
    # the synthetic ascent is planar in the equatorial plane, launched from (lat 0, lon 0): lat 0, and
    # longitude = downrange angle th minus the planet's rotation
    th = 0.3 * (ts["time"] / 400.0) ** 2
    assert_allclose(cols["lat [deg]"], 0.0, atol=1e-9)
    assert_allclose(cols["lon [deg]"], np.degrees(th - EARTH.omega * ts["time"]), atol=1e-9)
    assert_allclose(cols["downrange [km]"], EARTH.radius * np.abs(th - EARTH.omega * ts["time"]) / 1e3,
                    rtol=1e-9, atol=1e-6)
    assert cols["segment [-]"].dtype.kind == "i" and cols["node [-]"][20] == 0     # stage 2 starts again
    assert np.all(np.isnan(cols["W [-]"]))
