"""results.py and plots.py on a fabricated (not optimised) two-phase ascent."""
import json
import math
import warnings

import numpy as np
import openmdao.api as om
import pytest
from matplotlib.image import imread
from numpy.testing import assert_allclose

from mdo_ascent import constants as C
from mdo_ascent import flight, plots, results
from mdo_ascent.solution import PhaseSummary, Solution

T_STAGE, T_END = 100.0, 400.0
M0, MDOT1, DROP, MDOT2 = 300000.0, 1000.0, 20000.0, 300.0


class _PLANET:                              # WGS 84, as the mission's default planet
    radius, omega = C.WGS84_A, C.WGS84_OMEGA


class _LAUNCH:                              # launched from (0 deg, 0 deg), heading east along the equator
    latitude = longitude = 0.0


def _ascent(t):
    """Smooth planar ascent: altitude, downrange angle and their time derivatives."""
    s = t / T_END
    h, hdot = 200e3 * s**1.5, 200e3 * 1.5 * s**0.5 / T_END
    th, thdot = 0.3 * s**2, 0.6 * s / T_END
    rad = C.WGS84_A + h
    c, sn, z = np.cos(th), np.sin(th), np.zeros_like(t)
    r = rad[:, None] * np.stack([c, sn, z], axis=1)
    v = hdot[:, None] * np.stack([c, sn, z], axis=1) + (rad * thdot)[:, None] * np.stack([-sn, c, z], axis=1)
    return h, r, v


def synthetic_solution(name="synthetic two-stage", converged=True, infeasibility=None, extra=None):
    """A Solution with a smooth 2-phase timeseries (boundary node duplicated, as Dymos does)."""
    t1 = np.linspace(0.0, T_STAGE, 20)
    t2 = np.linspace(T_STAGE, T_END, 30)
    t = np.concatenate([t1, t2])
    phase = np.array(["stage1"] * t1.size + ["stage2"] * t2.size)
    h, r, v_ground = _ascent(t)
    omega = np.array([0.0, 0.0, C.WGS84_OMEGA])
    v = v_ground + np.cross(omega, r)                   # launched from a rotating planet
    m = np.concatenate([M0 - MDOT1 * t1, M0 - MDOT1 * T_STAGE - DROP - MDOT2 * (t2 - T_STAGE)])
    v_rel = np.cross(omega, r) - v
    speed_air = np.sqrt(np.sum(v_rel * v_rel, axis=1))
    pitch = 0.5 * np.pi * (1.0 - t / T_END)
    u = np.stack([np.cos(pitch), np.sin(pitch), np.zeros_like(t)], axis=1)
    w = np.stack([np.sin(pitch), -np.cos(pitch), np.zeros_like(t)], axis=1) * (-0.5 * np.pi / T_END)
    ts = {
        "time": t, "phase": phase, "r": r, "v": v, "m": m, "u": u, "w": w, "h": h,
        "mach": speed_air / 340.0, "alpha": 0.05 * np.sin(np.pi * t / T_END),
        "q": 0.5 * C.RHO_SL * np.exp(-h / 7300.0) * speed_air**2,
        "thrust": np.where(phase == "stage1", 4.0e6, 1.0e6), "v_rel": v_rel,
        "a_axial": np.where(phase == "stage1", 4.0e6, 1.0e6) / m, "W": 0.5 * np.sin(np.pi * t / T_END) ** 2,
    }
    ts.update(flight.flight_quantities(ts, _PLANET, _LAUNCH))   # lat/lon, downrange, angles as the extraction adds
    m1_end = M0 - MDOT1 * T_STAGE
    return Solution(
        mission=name, converged=converged, final_mass=np.float64(m[-1]), final_time=np.float64(T_END),
        nlp_iterations=np.int64(42), wall_time=12.5, message="Optimization terminated successfully",
        phases=[PhaseSummary("stage1", 0.0, T_STAGE, M0, m1_end),
                PhaseSummary("stage2", T_STAGE, T_END, m1_end - DROP, float(m[-1]))],
        terminal={"altitude_km": 200.0, "a_km": 6578.137, "e": np.float64(1e-4), "i_deg": 28.5,
                  "raan_deg": 10.0, "argp_deg": float("nan")},
        simulate_terminal_error={"position_m": np.float32(12.5), "velocity_m_s": 0.02, "mass_kg": 0.0},
        timeseries=ts, infeasibility=infeasibility, extra=dict(extra or {}),
    )


def _strict_json(path):
    def bad(token):
        raise ValueError(f"invalid JSON constant {token}")
    return json.loads(path.read_text(), parse_constant=bad)


# --- summary.json --------------------------------------------------------------------------------

def test_summary_keys_and_values(tmp_path):
    sol = synthetic_solution(extra={"levels": [{"fidelity": "low", "samples": np.int64(12)}],
                                    "eif_history": np.array([0.3, 0.1, np.nan]),
                                    "grid_history": [5, 10], "problem": object()})
    out = results.write_results(sol, tmp_path / "run")
    s = _strict_json(out / "summary.json")
    assert s == results.read_summary(out)
    assert s["mission"] == "synthetic two-stage"
    assert s["converged"] is True
    assert s["final_mass_kg"] == pytest.approx(M0 - MDOT1 * T_STAGE - DROP - MDOT2 * (T_END - T_STAGE))
    assert s["final_time_s"] == T_END and s["nlp_iterations"] == 42 and s["wall_time_s"] == 12.5
    assert set(s["terminal"]) == set(results.TERMINAL_KEYS)
    assert s["terminal"]["i_deg"] == 28.5 and s["terminal"]["argp_deg"] is None     # NaN -> null
    assert s["simulate_terminal_error"]["position_m"] == pytest.approx(12.5)
    assert [p["name"] for p in s["phases"]] == ["stage1", "stage2"]
    assert s["phases"][1] == {"name": "stage2", "t_start_s": T_STAGE, "t_end_s": T_END,
                              "m_start_kg": M0 - MDOT1 * T_STAGE - DROP, "m_end_kg": s["final_mass_kg"]}
    assert "infeasibility" not in s
    assert s["levels"] == [{"fidelity": "low", "samples": 12}]
    assert s["eif_history"] == [0.3, 0.1, None]
    assert s["extra"] == {"grid_history": [5, 10]}                  # live objects are not dumped
    assert s["files"]["timeseries"] == "timeseries.csv"
    assert sorted(s["files"]["plots"]) == sorted(f"plots/{f}" for _, f, _ in plots.FIGURES)


def test_summary_infeasibility_passed_through(tmp_path):
    report = {"verdict": "insufficient performance", "max_violation": np.float64(0.37),
              "worst_constraint": "final_boundary_constraints.a", "details": ["a short by 120 km"]}
    out = results.write_results(synthetic_solution(converged=False, infeasibility=report), tmp_path / "r")
    s = _strict_json(out / "summary.json")
    assert s["converged"] is False
    assert s["infeasibility"] == {**report, "max_violation": 0.37}


def test_to_jsonable_types():
    got = results.to_jsonable({1: np.float32(2.5), "b": np.bool_(True), "c": (np.int8(3), np.inf),
                               "d": np.arange(3), "e": complex(2.0, 0.0)})
    assert got == {"1": 2.5, "b": True, "c": [3, None], "d": [0, 1, 2], "e": 2.0}
    json.dumps(got, allow_nan=False)


# --- timeseries.csv ------------------------------------------------------------------------------

def test_timeseries_csv_columns_and_values(tmp_path):
    sol = synthetic_solution()
    out = results.write_results(sol, tmp_path / "run")
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:21] == [
        "time [s]", "phase", "x [m]", "y [m]", "z [m]", "vx [m/s]", "vy [m/s]", "vz [m/s]",
        "altitude [m]", "mass [kg]", "mach [-]", "alpha [deg]", "q [Pa]", "thrust [N]",
        "wx [1/s]", "wy [1/s]", "wz [1/s]", "ux [-]", "uy [-]", "uz [-]", "airspeed [m/s]"]
    assert {"segment [-]", "node [-]", "lat [deg]", "lon [deg]", "downrange [km]", "fpa_inertial [deg]",
            "fpa_relative [deg]", "heading_inertial [deg]", "heading_relative [deg]", "thrust_pitch [deg]",
            "thrust_yaw [deg]", "a_axial [g]", "q_alpha [kPa*deg]", "CD [-]", "CL [-]", "rho [kg/m**3]",
            "p [Pa]", "W [-]"} <= set(header)
    assert all(h == "phase" or h.endswith("]") for h in header)            # every column names its units
    cols = results.read_timeseries_csv(out / "timeseries.csv")
    ts = sol.timeseries
    assert list(cols["phase"]) == list(ts["phase"])
    assert_allclose(cols["time [s]"], ts["time"], rtol=1e-12)
    assert_allclose(cols["y [m]"], ts["r"][:, 1], rtol=1e-11, atol=1e-6)
    assert_allclose(cols["vx [m/s]"], ts["v"][:, 0], rtol=1e-11, atol=1e-9)
    assert_allclose(cols["alpha [deg]"], ts["alpha"] * 180.0 / math.pi, rtol=1e-11, atol=1e-14)
    assert_allclose(cols["mass [kg]"], ts["m"], rtol=1e-12)
    assert_allclose(cols["uy [-]"], ts["u"][:, 1], rtol=1e-11, atol=1e-14)
    assert_allclose(cols["airspeed [m/s]"], np.sqrt(np.sum(ts["v_rel"] ** 2, axis=1)), rtol=1e-11)


def test_timeseries_missing_key_is_nan_and_bad_length_raises(tmp_path):
    sol = synthetic_solution()
    del sol.timeseries["thrust"]
    results.write_timeseries_csv(sol, tmp_path / "a.csv")
    assert np.all(np.isnan(results.read_timeseries_csv(tmp_path / "a.csv")["thrust [N]"]))
    sol.timeseries["q"] = sol.timeseries["q"][:-1]
    with pytest.raises(ValueError, match="'q'"):
        results.write_timeseries_csv(sol, tmp_path / "b.csv")


# --- atomic write --------------------------------------------------------------------------------

def _snapshot(d):
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _leftovers(parent):
    return [p.name for p in parent.iterdir() if p.name.startswith(".")]


def test_failure_mid_write_leaves_old_results(tmp_path, monkeypatch):
    out = results.write_results(synthetic_solution(name="old"), tmp_path / "run")
    before = _snapshot(out)

    def boom(*args, **kwargs):
        raise RuntimeError("disk full while plotting")

    monkeypatch.setattr(results, "plot_all", boom)        # after timeseries.csv, before summary.json
    with pytest.raises(RuntimeError, match="disk full"):
        results.write_results(synthetic_solution(name="new"), out)
    assert _snapshot(out) == before
    assert results.read_summary(out)["mission"] == "old"
    assert _leftovers(tmp_path) == []


def test_failure_at_swap_restores_old_results(tmp_path, monkeypatch):
    out = results.write_results(synthetic_solution(name="old"), tmp_path / "run")
    before = _snapshot(out)
    real_rename, calls = results.os.rename, []

    def rename(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:                              # old -> aside worked; new -> DIR fails
            raise OSError("rename failed")
        real_rename(src, dst)

    monkeypatch.setattr(results.os, "rename", rename)
    with pytest.raises(OSError, match="rename failed"):
        results.write_results(synthetic_solution(name="new"), out)
    assert _snapshot(out) == before
    assert _leftovers(tmp_path) == []


def test_rewrite_replaces_whole_directory(tmp_path):
    out = results.write_results(synthetic_solution(name="old"), tmp_path / "run")
    assert (out / "plots" / "mach_alpha.png").is_file()
    new = synthetic_solution(name="new")
    for key in ("mach", "u", "w"):                       # fewer figures: the old ones must go
        del new.timeseries[key]
    results.write_results(new, out)
    assert not (out / "plots" / "mach_alpha.png").exists()
    assert results.read_summary(out)["mission"] == "new"
    assert _leftovers(tmp_path) == []


def test_out_path_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "run"
    f.write_text("not a directory")
    with pytest.raises(NotADirectoryError):
        results.write_results(synthetic_solution(), f)
    assert f.read_text() == "not a directory"


# --- n2 ----------------------------------------------------------------------------------------

def _tiny_problem(name):
    p = om.Problem(name=name, reports=False)
    p.model.add_subsystem("c", om.ExecComp("y = 2.0 * x", x={"units": "m"}, y={"units": "m"}),
                          promotes=["*"])
    p.setup()
    return p


def test_n2_written_when_problem_given(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = results.write_results(synthetic_solution(), tmp_path / "run", problem=_tiny_problem("test_results_n2"))
    html = (out / "n2.html").read_text()
    assert len(html) > 10000 and "<html" in html.lower()
    assert results.read_summary(out)["files"]["n2"] == "n2.html"


def test_n2_of_a_problem_with_an_all_nan_output_says_nothing(tmp_path, monkeypatch):
    """A solved problem's unread Kriging s' is all NaN (kriging_aero.unread_std_off): the diagram is written
    without OpenMDAO's 'All-NaN slice encountered' warning for it (once per such variable in the main job)."""
    import warnings
    monkeypatch.chdir(tmp_path)
    p = _tiny_problem("test_results_n2_nan")
    p.set_val("x", np.full(1, np.nan))
    p.run_model()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert results._write_n2(p, tmp_path / "n2.html") is None
    assert (tmp_path / "n2.html").stat().st_size > 10000
    assert not [w for w in caught if "All-NaN" in str(w.message)], [str(w.message) for w in caught]


def test_n2_failure_is_a_warning_not_a_lost_run(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = results.write_results(synthetic_solution(), tmp_path / "run", problem="not a problem")
    assert any("n2 diagram not written" in str(w.message) for w in caught)
    s = results.read_summary(out)
    assert s["files"]["n2"] is None and "n2 diagram not written" in s["files"]["n2_error"]
    assert not (out / "n2.html").exists()


# --- plots ---------------------------------------------------------------------------------------

def test_plot_all_writes_nonblank_pngs(tmp_path):
    paths = plots.plot_all(synthetic_solution(), tmp_path / "plots")
    assert sorted(p.name for p in paths) == sorted(f for _, f, _ in plots.FIGURES)
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 600
        assert img[..., :3].std() > 0.05, f"{p.name} looks blank"


def test_plot_all_skips_figures_without_data(tmp_path):
    sol = synthetic_solution()
    for key in ("mach", "u", "w"):
        del sol.timeseries[key]
    names = {p.name for p in plots.plot_all(sol, tmp_path)}
    assert names == {"altitude.png", "velocity.png", "mass.png", "q_alpha.png", "loads.png", "stability.png",
                     "ground_track.png", "altitude_downrange.png", "flight_angles.png", "steering.png"}
    for key in ("lat_deg", "W", "a_axial"):
        del sol.timeseries[key]
    assert {p.name for p in plots.plot_all(sol, tmp_path / "fewer")} == {
        "altitude.png", "velocity.png", "mass.png", "q_alpha.png", "altitude_downrange.png", "flight_angles.png",
        "steering.png"}
    sol.timeseries = {}
    assert plots.plot_all(sol, tmp_path / "empty") == []


def test_phase_runs_and_airspeed():
    assert plots.phase_runs(["a", "a", "b", "b", "b", "c"]) == [("a", 0, 2), ("b", 2, 5), ("c", 5, 6)]
    assert plots.phase_runs([]) == []
    assert_allclose(plots.airspeed({"v_rel": np.array([[3.0, 4.0, 0.0], [0.0, 0.0, -2.0]])}), [5.0, 2.0])
    assert_allclose(plots.airspeed({"airspeed": [7.0], "v_rel": np.zeros((1, 3))}), [7.0])
