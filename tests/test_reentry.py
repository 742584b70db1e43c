"""Reentry: the ECI glide ODE against the Dymos spherical implementation of Betts' shuttle, the spherical-state
ODE against the ECI one on a rotating Earth, the mission files, the infeasibility report, both of Betts'
published optima on a coarse grid (spherical states, seconds), and (slow) the fine grid and the ECI states."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

from mdo_ascent import reentry
from mdo_ascent.mission import MissionError, load_reentry_mission, reentry_mission_from_dict

ROOT = Path(__file__).resolve().parents[1]
SHUTTLE = ROOT / "problems" / "shuttle_reentry.toml"
HEAT_LIMITED = ROOT / "problems" / "shuttle_reentry_heat_limited.toml"
# Betts, Practical Methods for Optimal Control (2nd ed.), sec. 6.1
BETTS = {"free": (2008.59, 34.1412), "heat_limited": (2198.67, 30.6255)}


def _spherical(r, v):
    rm = np.sqrt(np.sum(r * r, axis=1))
    vm = np.sqrt(np.sum(v * v, axis=1))
    up = r / rm[:, None]
    lat, lon = np.arcsin(up[:, 2]), np.arctan2(r[:, 1], r[:, 0])
    east = np.stack([-np.sin(lon), np.cos(lon), 0 * lon], axis=1)
    north = np.cross(up, east)
    return {"rm": rm, "v": vm, "gamma": np.arcsin(np.sum(up * v, axis=1) / vm), "lat": lat, "lon": lon,
            "psi": np.arctan2(np.sum(v * east, axis=1), np.sum(v * north, axis=1))}


def test_ode_matches_dymos_spherical_shuttle():
    """The ECI state rates, mapped to Betts' spherical states, equal the Dymos example's (non-rotating)."""
    from dymos.examples.shuttle_reentry.shuttle_ode import ShuttleODE
    m = load_reentry_mission(SHUTTLE)
    g = reentry.automatic_guess(m, n=7)
    nn = 7
    p = om.Problem(name="test_reentry_ode_eci", reports=False)
    p.model.add_subsystem("o", reentry.ReentryODE(num_nodes=nn, mission=m), promotes=["*"])
    p.setup()
    for k in ("r", "v", "alpha", "bank"):
        p.set_val(k, g[k])
    p.set_val("m", np.full(nn, m.vehicle.mass))
    p.run_model()
    r, v, a = g["r"], g["v"], p.get_val("v_dot")
    s0 = _spherical(r, v)
    dt = 1e-3                                   # rates of the spherical states by a tiny Euler step
    s1 = _spherical(r + v * dt, v + a * dt)
    q = om.Problem(name="test_reentry_ode_dymos", reports=False)
    q.model.add_subsystem("o", ShuttleODE(num_nodes=nn), promotes=["*"])
    q.setup()
    q.set_val("h", s0["rm"] - m.planet.radius, units="m")
    q.set_val("v", s0["v"], units="m/s")
    for ours, theirs in (("gamma", "gamma"), ("lat", "theta"), ("psi", "psi")):
        q.set_val(theirs, s0[ours])
    q.set_val("alpha", g["alpha"], units="rad")
    q.set_val("beta", g["bank"])
    q.run_model()
    np.testing.assert_allclose(np.sum(a * v, axis=1) / s0["v"], q.get_val("vdot", units="m/s**2"), rtol=1e-10)
    for ours, theirs in (("gamma", "gammadot"), ("lat", "thetadot"), ("psi", "psidot"), ("lon", "phidot")):
        np.testing.assert_allclose((s1[ours] - s0[ours]) / dt, q.get_val(theirs), rtol=2e-4, atol=1e-9)
    np.testing.assert_allclose(p.get_val("heat_flux", units="Btu/ft**2/s"), q.get_val("q"), rtol=1e-10)
    np.testing.assert_allclose(p.get_val("crossrange"), s0["lat"], atol=1e-14)
    np.testing.assert_allclose(p.get_val("fpa_rel"), s0["gamma"], atol=1e-12)


def test_spherical_ode_matches_eci_on_a_rotating_earth():
    """The spherical-state rates (Vinh's rotation terms included) equal the ECI ODE's, mapped to the spherical
    states by a central difference along the flow; the derived outputs agree; the state maps are inverse."""
    m = load_reentry_mission(SHUTTLE)
    m = dataclasses.replace(m, planet=dataclasses.replace(m.planet, omega=7.292115e-5),
                            entry=dataclasses.replace(m.entry, latitude=0.4, longitude=0.3, heading=0.8))
    nn = 7
    g = reentry.automatic_guess(m, n=nn)
    p = om.Problem(name="test_reentry_rot_eci", reports=False)
    p.model.add_subsystem("o", reentry.ReentryODE(num_nodes=nn, mission=m), promotes=["*"])
    p.setup()
    for k in ("r", "v", "alpha", "bank", "time"):
        p.set_val(k, g[k])
    p.set_val("m", np.full(nn, m.vehicle.mass))
    p.run_model()
    a, r, v, t = p.get_val("v_dot"), g["r"], g["v"], g["time"]
    dt = 1e-3
    s0 = reentry.eci_to_spherical(m, t, r, v)
    sp = reentry.eci_to_spherical(m, t + dt, r + v * dt, v + a * dt)
    sm = reentry.eci_to_spherical(m, t - dt, r - v * dt, v - a * dt)
    q = om.Problem(name="test_reentry_rot_sph", reports=False)
    q.model.add_subsystem("o", reentry.ReentrySphericalODE(num_nodes=nn, mission=m), promotes=["*"])
    q.setup()
    for k in s0:
        q.set_val(k, s0[k])
    for k in ("alpha", "bank"):
        q.set_val(k, g[k])
    q.set_val("m", np.full(nn, m.vehicle.mass))
    q.run_model()
    for k in s0:
        rate = q.get_val(f"{k}_dot")
        np.testing.assert_allclose((sp[k] - sm[k]) / (2 * dt), rate, rtol=1e-7, atol=1e-9 * np.max(np.abs(rate)),
                                   err_msg=k)
    for k in ("q", "mach", "heat_flux", "load_factor"):
        np.testing.assert_allclose(q.get_val(k), p.get_val(k), rtol=1e-11, err_msg=k)
    for k in ("crossrange", "downrange"):
        np.testing.assert_allclose(q.get_val(k), p.get_val(k), atol=1e-12, err_msg=k)
    r2, v2 = reentry.spherical_to_eci(m, t, *(s0[k] for k in ("h", "lon", "lat", "v", "gamma", "psi")))
    np.testing.assert_allclose(r2, r, atol=1e-7)
    np.testing.assert_allclose(v2, v, atol=1e-9)


def test_model_states_key():
    assert load_reentry_mission(SHUTTLE).states == "spherical"
    d = _shuttle_dict()
    d["model"] = {"states": "eci"}
    assert reentry_mission_from_dict(d, source="x.toml").states == "eci"
    d["model"] = {"states": "polar"}
    with pytest.raises(MissionError, match=r"model\.states"):
        reentry_mission_from_dict(d, source="x.toml")
    d["model"] = {"states": "spherical"}
    d["physics"] = {"gravity": "j2"}
    with pytest.raises(ValueError, match="gravity"):
        reentry.build_problem(reentry_mission_from_dict(d, source="x.toml"), num_segments=2)


def test_mission_files_load_in_si():
    m = load_reentry_mission(SHUTTLE)
    assert m.type == "reentry" and m.objective.kind == "crossrange"
    assert m.entry.altitude == pytest.approx(260000 * 0.3048, rel=1e-15)
    assert m.entry.speed == pytest.approx(25600 * 0.3048, rel=1e-15)
    assert m.terminal.flight_path_angle == pytest.approx(math.radians(-5.0))
    assert m.vehicle.mass == pytest.approx(203000 * 4.4482216152605 / (32.174 * 0.3048), rel=1e-8)
    assert m.constraints.max_heat_flux is None
    h = load_reentry_mission(HEAT_LIMITED)
    assert h.name == "shuttle_reentry_heat_limited"
    assert h.constraints.max_heat_flux / reentry._W_PER_BTU_FT2_S == pytest.approx(70.0)
    assert h.entry == m.entry and h.vehicle == m.vehicle


def _shuttle_dict():
    import tomllib
    with open(SHUTTLE, "rb") as f:
        return tomllib.load(f)


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["vehicle"].pop("cl_coeffs"), r"vehicle\.cl_coeffs: missing"),
    (lambda d: d["entry"].update(altitude_m=1.0), r"entry\.altitude_ft: give altitude_m or altitude_ft, not both"),
    (lambda d: d["objective"].update(kind="range"), r"objective\.kind"),
    (lambda d: d["controls"].update(bank_min_deg=5.0), r"controls\.bank_min_deg"),
    (lambda d: d["heating"].pop("qr_coeff") and d.setdefault("constraints", {}).update(max_q_kPa=1.0)
     or d["constraints"].update(max_heat_flux_kW_m2=100.0), r"heating\.qr_coeff: missing"),
])
def test_bad_reentry_files(edit, match):
    d = _shuttle_dict()
    edit(d)
    with pytest.raises(MissionError, match=match):
        reentry_mission_from_dict(d, source="x.toml")


def test_unreachable_terminal_condition_report():
    """A glide cannot end faster than it entered: a clear report, no NLP run."""
    m = load_reentry_mission(SHUTTLE)
    m = dataclasses.replace(m, terminal=dataclasses.replace(m.terminal, speed=9000.0))
    sol = reentry.solve(m)
    assert not sol.converged and sol.nlp_iterations == 0
    rep = sol.infeasibility
    assert rep["verdict"] == "insufficient performance"
    assert "glide only loses energy" in rep["reason"] and "speed 9000.0 m/s" in rep["reason"]


def _check_betts(path, key, tol, grids=(20,), **changes):
    m = dataclasses.replace(load_reentry_mission(path), **changes)
    sol = reentry.solve(m, grids=list(grids))
    assert sol.converged, sol.message
    t_ref, cr_ref = BETTS[key]
    assert sol.final_time == pytest.approx(t_ref, rel=tol)
    assert sol.extra["crossrange_deg"] == pytest.approx(cr_ref, rel=tol)
    assert sol.terminal["altitude_km"] == pytest.approx(24.384, abs=1e-4)
    assert sol.terminal["speed_m_s"] == pytest.approx(762.0, abs=1e-3)
    assert sol.terminal["fpa_deg"] == pytest.approx(-5.0, abs=1e-5)
    return sol


def test_betts_max_crossrange_coarse():
    """Spherical states, L-BFGS, Radau 20 x 3 (measured: ~100 iterations, a few seconds)."""
    sol = _check_betts(SHUTTLE, "free", 5e-3)
    assert 0 < sol.nlp_iterations <= load_reentry_mission(SHUTTLE).optimizer.max_iter


def test_betts_heat_limited_coarse():
    """Spherical states, L-BFGS, Radau 20 x 3 (measured: t_f 2196.6 s, 30.585 deg, ~10 s)."""
    sol = _check_betts(HEAT_LIMITED, "heat_limited", 5e-3)
    assert sol.extra["max_heat_flux"]["BTU/ft**2/s"] <= 70.0 * (1 + 1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("path, key", [(SHUTTLE, "free"), (HEAT_LIMITED, "heat_limited")])
def test_betts_fine_grid(path, key):
    """Mesh sequence 20 -> 50 -> 100 segments: within 0.05 % of Betts (measured ~10 s and ~25 s)."""
    _check_betts(path, key, 5e-4, grids=(20, 50, 100))


@pytest.mark.slow
def test_betts_max_crossrange_eci_states():
    """The ECI formulation (exact Hessian by default; measured 54 iterations, 100-120 s)."""
    _check_betts(SHUTTLE, "free", 5e-3, states="eci")


def test_cli_run_reentry(tmp_path, capsys, monkeypatch):
    """`mdo-ascent run problems/shuttle_reentry.toml` (20 segments): summary.json carries the reentry figures
    of merit; the printed summary names them; n2.html is drawn from the problem that was solved (no problem is
    built for it: `reentry.build_problem` is what the CLI would call)."""
    import json
    from mdo_ascent import cli

    def no_build(*args, **kwargs):
        raise AssertionError("a problem was built for n2.html")
    monkeypatch.setattr(reentry, "build_problem", no_build)
    out = tmp_path / "shuttle"
    rc = cli.main(["run", str(SHUTTLE), "--segments", "20", "--out", str(out), "--quiet"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["files"]["n2"] == "n2.html" and (out / "n2.html").stat().st_size > 10_000
    assert s["converged"] is True and 0 < s["nlp_iterations"] <= load_reentry_mission(SHUTTLE).optimizer.max_iter
    assert s["final_time_s"] == pytest.approx(BETTS["free"][0], rel=5e-3)
    assert s["crossrange_deg"] == pytest.approx(BETTS["free"][1], rel=5e-3)
    # downrange and peak heating against the written timeseries, by formulas independent of the package: the
    # entry is equatorial, heading due east, on a non-rotating sphere (problem file), so the downrange angle is
    # the final longitude atan2(y, x) and the crossrange the final latitude; Betts' heating (sec. 6.1, eqs.
    # 6.4-6.6 as in the problem file) from altitude, airspeed and alpha at the nodes, with his exponential
    # atmosphere rho = 0.002378 exp(-h / 23800 ft) slug/ft**3
    from mdo_ascent.results import read_timeseries_csv
    ts = read_timeseries_csv(out / "timeseries.csv")
    radius = 20902900.0 * 0.3048
    x, y, z = ts["x [m]"][-1], ts["y [m]"][-1], ts["z [m]"][-1]
    assert s["downrange_km"] == pytest.approx(radius * math.atan2(y, x) / 1e3, rel=1e-9)
    assert s["crossrange_km"] == pytest.approx(radius * math.atan2(z, math.hypot(x, y)) / 1e3, rel=1e-9)
    a = ts["alpha [deg]"]
    rho = 0.002378 * np.exp(-ts["altitude [m]"] / 0.3048 / 23800.0)
    q_r = 17700.0 * np.sqrt(rho) * (ts["airspeed [m/s]"] / 0.3048 / 1e4) ** 3.07
    q_a = 1.0672181 - 0.19213774e-1 * a + 0.21286289e-3 * a**2 - 0.10117249e-5 * a**3
    q_max = float(np.max(q_a * q_r))
    assert s["max_heat_flux"]["BTU/ft**2/s"] == pytest.approx(q_max, rel=1e-9)
    assert s["max_heat_flux"]["W/m**2"] == pytest.approx(q_max * 1055.05585262 / 0.3048**2, rel=1e-9)  # IT Btu
    printed = capsys.readouterr().out
    assert f"crossrange {s['crossrange_deg']:.4f}" in printed and f"downrange {s['downrange_km']:.1f} km" in printed
    assert f"max heat flux {q_max:.3f}" in printed


def test_adaptive_eif_iteration_on_reentry():
    """One EIF iteration on the shuttle with C_D, C_L as Kriging surfaces of its polynomials (12 LHS
    samples, 20 segments): the sample goes where the combined EIF along the optimum is largest, the source
    gives the exact polynomials there, and the re-solve on the same problem converges near the optimum
    with the exact polynomials."""
    from mdo_ascent import adaptive as A
    from mdo_ascent.mission import AdaptiveOptions
    from mdo_ascent.surrogates import AeroSurrogate
    m = load_reentry_mission(SHUTTLE)
    exact = reentry.solve(m, grids=[20], name="test_reentry_adaptive_exact")
    assert exact.converged
    (m_lo, m_hi), (a_lo, a_hi) = bounds = reentry.aero_bounds(m)
    assert m_lo == 0.0 and 20.0 < m_hi < 30.0 and a_lo == 0.0 and a_hi == pytest.approx(math.radians(45.0))
    src = reentry.polynomial_aero_source(m)
    sur = AeroSurrogate.from_source(src, n=12, bounds=bounds, seed=1, tune=False)
    prob = reentry.build_problem(m, num_segments=20, aero_factory=A.kriging_aero_factory(sur),
                                 name="test_reentry_adaptive_kriging")
    reentry.set_initial_guess(prob, m, exact)
    sol, hist = A.adaptive_sampling(prob, m, sur, src, options=AdaptiveOptions(budget=1), max_cycles=1)
    assert len(hist) == 2 and hist[0].solution.converged and hist[-1].stop == "budget spent"
    path = hist[0].path
    i = int(np.argmax(path.dense_eif["combined"]))
    assert sur.n_samples == 13 and src.n_evaluations == 13
    np.testing.assert_allclose(sur.x[-1], [path.dense_mach[i], path.dense_alpha[i]], rtol=1e-12)
    new = hist[0].new_samples[0]
    cl, cd = reentry.polynomial_aero(math.degrees(sur.x[-1, 1]), m.vehicle.cl_coeffs, m.vehicle.cd_coeffs)
    assert new["CD"] == pytest.approx(cd, rel=1e-12) and new["CL"] == pytest.approx(cl, rel=1e-12)
    # the timeseries Mach is that of AirdataComp, which the Kriging component reads
    ts = hist[0].solution.timeseries
    np.testing.assert_allclose(sur.predict(ts["mach"], ts["alpha"])["CD"][0], ts["CD"], rtol=1e-10)
    assert "path_rms_error_CD" in hist[0].quality                       # the source's truth is known
    assert sol.converged
    assert sol.extra["crossrange_deg"] == pytest.approx(exact.extra["crossrange_deg"], rel=2e-3)
    prob.cleanup()
