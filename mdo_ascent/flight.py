"""Flight quantities a trajectory engineer reads, from the ECI states of a timeseries (plain NumPy).

ECI here is the frame of `trajectory.launch_state`: its x axis is the Greenwich meridian at t = 0 and the
planet turns about z at ``planet.omega``, so the Earth-fixed position is the ECI one turned by -omega t.

* ``lat_deg``, ``lon_deg``: geodetic latitude (WGS 84 ellipsoid when the planet is the WGS 84 Earth, else
  geocentric on the reference sphere) and longitude of the sub-vehicle point, rotating planet;
* ``downrange_km``: great-circle distance on the reference sphere from the launch site to that point;
* ``fpa_inertial_deg`` / ``fpa_relative_deg``: flight-path angle of the inertial velocity / of the velocity
  relative to the rotating planet (v - omega x r), above the local horizontal;
* ``heading_inertial_deg`` / ``heading_relative_deg``: azimuth of those velocities, from north toward east;
* ``thrust_pitch_deg`` / ``thrust_yaw_deg``: elevation of the thrust direction u above the local horizontal
  and its azimuth from north toward east;
* ``segment``, ``node``: transcription segment and node index within the phase (a node shared by two
  segments appears twice, once as the last node of one segment and once as the first of the next).
"""
from __future__ import annotations

import math

import numpy as np

from . import constants as C

#: Iterations of the geodetic-latitude fixed point (converged to < 1e-12 rad below 1000 km after 5).
GEODETIC_ITERATIONS = 6


def earth_fixed(r, t, omega):
    """ECI positions (n,3) at times t (n,) turned into the planet-fixed frame (rotation -omega t about z)."""
    r = np.asarray(r, float)
    ang = omega * np.asarray(t, float)
    c, s = np.cos(ang), np.sin(ang)
    return np.stack([c * r[:, 0] + s * r[:, 1], -s * r[:, 0] + c * r[:, 1], r[:, 2]], axis=1)


def flattening(planet):
    """WGS 84's flattening for the WGS 84 Earth (reference radius WGS84_A), 0 (a sphere) for any other."""
    return C.WGS84_F if abs(planet.radius - C.WGS84_A) < 1.0 else 0.0


def geodetic_lat_lon(r_fixed, a, f):
    """(latitude, longitude) in rad of planet-fixed positions on an ellipsoid (semi-major axis a, flattening
    f; f = 0: geocentric latitude)."""
    x, y, z = np.asarray(r_fixed, float).T
    lon = np.arctan2(y, x)
    p = np.sqrt(x * x + y * y)
    e2 = f * (2.0 - f)
    lat = np.arctan2(z, p * (1.0 - e2))
    for _ in range(GEODETIC_ITERATIONS if f else 0):
        sl = np.sin(lat)
        n = a / np.sqrt(1.0 - e2 * sl * sl)
        h = np.where(np.abs(np.cos(lat)) > 1e-12, p / np.maximum(np.cos(lat), 1e-300) - n, np.abs(z) - n)
        lat = np.arctan2(z, p * (1.0 - e2 * n / (n + h)))
    return lat, lon


def _unit(x):
    return x / np.sqrt(np.sum(x * x, axis=1))[:, None]


def local_frame(r):
    """(up, east, north) unit vectors (n,3) at ECI positions r (east = z x up; at a pole: the x axis)."""
    up = _unit(np.asarray(r, float))
    east = np.cross([0.0, 0.0, 1.0], up)
    bad = np.sum(east * east, axis=1) < 1e-24
    east[bad] = [0.0, 1.0, 0.0]
    east = _unit(east)
    return up, east, np.cross(up, east)


def elevation_azimuth(vec, up, east, north):
    """(elevation above the local horizontal, azimuth from north toward east in [0, 2 pi)) of vectors (n,3)."""
    vec = np.asarray(vec, float)
    mag = np.sqrt(np.sum(vec * vec, axis=1))
    el = np.arcsin(np.clip(np.sum(vec * up, axis=1) / np.maximum(mag, 1e-300), -1.0, 1.0))
    az = np.mod(np.arctan2(np.sum(vec * east, axis=1), np.sum(vec * north, axis=1)), 2.0 * math.pi)
    return el, az


def segment_bounds(t):
    """[(first, last + 1), ...] node-index ranges of the transcription segments of one phase's timeseries.

    Dymos timeseries repeat the shared node of two adjacent segments (Radau, Gauss-Lobatto), so a segment
    ends where the time repeats; a phase without repeats (Birkhoff) is one segment."""
    t = np.asarray(t, float)
    if t.size == 0:
        return []
    dup = np.flatnonzero(np.diff(t) <= 1e-12 * max(1.0, float(np.max(np.abs(t)))))
    starts = np.concatenate([[0], dup + 1])
    ends = np.concatenate([dup + 1, [t.size]])
    return [(int(a), int(b)) for a, b in zip(starts, ends) if b > a]


def segment_and_node(time, phase):
    """(segment, node) integer arrays: the segment index and node index within each node's phase."""
    time, names = np.asarray(time, float), np.asarray(phase).astype(str)
    seg = np.zeros(time.size, int)
    node = np.zeros(time.size, int)
    cuts = np.flatnonzero(names[1:] != names[:-1]) + 1 if names.size else np.zeros(0, int)
    for a, b in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [names.size]])):
        node[a:b] = np.arange(b - a)
        for j, (s0, s1) in enumerate(segment_bounds(time[a:b])):
            seg[a + s0:a + s1] = j
    return seg, node


def flight_quantities(ts, planet, launch):
    """The quantities of the module docstring, {key: (n,) array}, from ts['time'], ts['r'], ts['v'] (and
    ts['u'] for the thrust angles, ts['phase'] for segment/node)."""
    t = np.asarray(ts["time"], float)
    r = np.asarray(ts["r"], float)
    v = np.asarray(ts["v"], float)
    out = {}
    rf = earth_fixed(r, t, planet.omega)
    lat, lon = geodetic_lat_lon(rf, planet.radius, flattening(planet))
    out["lat_deg"] = np.degrees(lat)
    out["lon_deg"] = np.degrees(np.mod(lon + math.pi, 2.0 * math.pi) - math.pi)
    site = np.array([math.cos(launch.latitude) * math.cos(launch.longitude),
                     math.cos(launch.latitude) * math.sin(launch.longitude), math.sin(launch.latitude)])
    cos_ang = np.clip(_unit(rf) @ site, -1.0, 1.0)
    out["downrange_km"] = planet.radius * np.arccos(cos_ang) / 1e3
    up, east, north = local_frame(r)
    v_ground = v - np.cross([0.0, 0.0, planet.omega], r)
    for label, vec in (("inertial", v), ("relative", v_ground)):
        el, az = elevation_azimuth(vec, up, east, north)
        out[f"fpa_{label}_deg"] = np.degrees(el)
        out[f"heading_{label}_deg"] = np.degrees(az)
    if "u" in ts:
        el, az = elevation_azimuth(ts["u"], up, east, north)
        out["thrust_pitch_deg"] = np.degrees(el)
        out["thrust_yaw_deg"] = np.degrees(az)
    if "phase" in ts:
        out["segment"], out["node"] = segment_and_node(t, ts["phase"])
    return out


def events(mission, ts, phases):
    """The mission's events from a solution's timeseries: lift-off, each separation (the engines a phase
    drops at its start), each ignition / coast start, each burnout, insertion. [{name, phase, t_s,
    altitude_km, speed_m_s (inertial), speed_relative_m_s, mass_kg}]; phases: the Solution's PhaseSummary
    list (the mass before a separation is the previous phase's final mass)."""
    t = np.asarray(ts["time"], float)
    names = np.asarray(ts["phase"]).astype(str)
    h = np.asarray(ts["h"], float) if "h" in ts else None
    r, v, m = (np.asarray(ts[k], float) for k in ("r", "v", "m"))
    omega = np.array([0.0, 0.0, mission.planet.omega])

    def at(i, name, phase, mass=None):
        vg = v[i] - np.cross(omega, r[i])
        alt = h[i] if h is not None else math.sqrt(r[i] @ r[i]) - mission.planet.radius
        return {"name": name, "phase": phase, "t_s": float(t[i]), "altitude_km": float(alt) / 1e3,
                "speed_m_s": float(math.sqrt(v[i] @ v[i])), "speed_relative_m_s": float(math.sqrt(vg @ vg)),
                "mass_kg": float(m[i] if mass is None else mass)}

    out = []
    kinds = {ph.name: ph for ph in mission.phases}
    for k, ph in enumerate(phases):
        idx = np.flatnonzero(names == ph.name)
        if idx.size == 0:
            continue
        a, b = int(idx[0]), int(idx[-1])
        mph = kinds.get(ph.name)
        if k == 0:
            out.append(at(a, "lift-off", ph.name))
        burning = set(mph.engines) if mph is not None and mph.kind == "burn" else set()
        before = _burning(kinds.get(phases[k - 1].name)) if k > 0 else set()
        after = _burning(kinds.get(phases[k + 1].name)) if k + 1 < len(phases) else burning
        if mph is not None and mph.drop and k > 0:
            out.append(at(a, f"separation: {', '.join(mph.drop)}", ph.name, mass=phases[k - 1].m_end))
        if mph is not None and mph.kind == "coast":
            out.append(at(a, f"coast start ({ph.name})", ph.name))
        if k > 0 and burning - before:
            out.append(at(a, f"ignition: {', '.join(sorted(burning - before))}", ph.name))
        if burning - after:
            out.append(at(b, f"burnout: {', '.join(sorted(burning - after))}", ph.name))
    out.append(at(t.size - 1, "insertion", str(names[-1])))
    return out


def _burning(mission_phase):
    if mission_phase is None or mission_phase.kind != "burn":
        return set()
    return set(mission_phase.engines)


def airspeed(ts):
    """Airspeed (m/s) from the timeseries: ``airspeed`` if present, else the norm of ``v_rel``."""
    if "airspeed" in ts:
        return np.asarray(ts["airspeed"], dtype=float)
    from .cs_math import norm           # (cs_math imports SciPy's interpolate: not at this module's import)
    return norm(np.asarray(ts["v_rel"], dtype=float))
