"""The mdo-ascent command with load_mission / trajectory.solve replaced by fakes (no optimisation runs)."""
import subprocess
import sys
import types

import pytest

import mdo_ascent
from mdo_ascent import cli, mission as mission_mod, plots, results
from mdo_ascent.mission import LaunchSite, Mission, MissionError, Phase, Target, Vehicle
from tests.test_results import synthetic_solution

REPORT = {"verdict": "insufficient performance", "max_violation": 0.0371,
          "worst_constraint": "traj.stage2.final_boundary_constraints.a_km", "details": []}


def _mission(name="synthetic two-stage"):
    return Mission(name=name, launch=LaunchSite(latitude=0.5, longitude=-1.4),
                   target=Target(kind="circular", altitude=200e3),
                   vehicle=Vehicle(reference_area=10.0, payload_mass=1000.0, engines={}),
                   phases=[Phase("stage1"), Phase("stage2")], source="fake.toml")


def _fake_trajectory(monkeypatch, solve):
    traj = types.ModuleType("mdo_ascent.trajectory")
    traj.solve = solve
    traj.build_problem = lambda *a, **k: pytest.fail("build_problem must not be called here")
    monkeypatch.setitem(sys.modules, "mdo_ascent.trajectory", traj)
    monkeypatch.setattr(mdo_ascent, "trajectory", traj, raising=False)
    return traj


@pytest.fixture
def fake(monkeypatch):
    """Fake load_mission and a fake mdo_ascent.trajectory whose solve returns `fake.solution`."""
    state = types.SimpleNamespace(solution=synthetic_solution(), missions=[], loaded=[])

    def load_mission(path):
        state.loaded.append(path)
        return _mission()

    def solve(mission, *, progress=None, **_):
        state.missions.append(mission)
        if progress is not None:
            progress({"iteration": 1, "objective": -1234.5, "infeasibility": 0.25})
            progress(2, -1300.0, 1e-7)
        return state.solution

    _fake_trajectory(monkeypatch, solve)
    monkeypatch.setattr(mission_mod, "load_mission", load_mission)
    return state


def test_bad_mission_file_exit_2_one_line(tmp_path, capsys, monkeypatch):
    """The real load_mission on a file with an unknown key."""
    _fake_trajectory(monkeypatch, lambda *a, **k: pytest.fail("solve must not run for a bad mission file"))
    bad = tmp_path / "bad.toml"
    bad.write_text('bogus_key = 1\n[mission]\nname = "x"\n')
    rc = cli.main(["run", str(bad), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "bogus_key" in err and str(bad) in err
    assert not (tmp_path / "out").exists()


def test_mission_error_from_loader_is_one_line(tmp_path, capsys, monkeypatch, fake):
    def broken(path):
        raise MissionError("vehicle.reference_area_m2: got -3.0, expected > 0\n(see docs/mission.md)")
    monkeypatch.setattr(mission_mod, "load_mission", broken)
    rc = cli.main(["run", "m.toml", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "m.toml: vehicle.reference_area_m2: got -3.0" in err
    assert fake.missions == []


def test_insufficient_performance_exit_2_with_report(tmp_path, capsys, fake):
    fake.solution = synthetic_solution(converged=False, infeasibility=REPORT)
    rc = cli.main(["run", "m.toml", "--out", str(tmp_path / "out"), "--no-n2"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "insufficient performance" in err
    assert "3.710000e-02" in err and REPORT["worst_constraint"] in err
    assert results.read_summary(tmp_path / "out")["infeasibility"]["verdict"] == "insufficient performance"


def test_success_writes_results_and_prints_summary(tmp_path, capsys, fake):
    out = tmp_path / "out"
    rc = cli.main(["run", "m.toml", "--out", str(out), "--no-n2"])
    stdout = capsys.readouterr().out
    assert rc == 0
    s = results.read_summary(out)
    assert s["converged"] is True and s["mission"] == "synthetic two-stage"
    assert (out / "timeseries.csv").is_file() and len(list((out / "plots").glob("*.png"))) == len(plots.FIGURES)
    assert "iter     1  objective -1.234500e+03 (scaled)  infeasibility 2.500000e-01" in stdout
    assert "iter     2" in stdout
    assert f"{s['final_mass_kg']:.1f} kg" in stdout and "200.00 km" in stdout and str(out) in stdout
    assert "simulation   terminal error 12.5 m, 0.02 m/s, 0 kg" in stdout       # simulate error line


def test_default_out_dir_and_overrides(tmp_path, monkeypatch, capsys, fake):
    monkeypatch.chdir(tmp_path)
    rc = cli.main(["run", "m.toml", "--optimizer", "slsqp", "--segments", "4", "--no-n2", "-q"])
    assert rc == 0
    assert (tmp_path / cli.default_out_dir("synthetic two-stage") / "summary.json").is_file()
    m = fake.missions[0]
    assert m.optimizer.name == "slsqp"
    assert m.grid.num_segments == 4 and m.grid.segments == {} and m.grid.refine == []
    assert "objective" not in capsys.readouterr().out      # --quiet


def test_failed_run_exit_1_still_writes_results(tmp_path, capsys, fake):
    fake.solution = synthetic_solution(converged=False)
    fake.solution.message = "Maximum Number of Iterations Exceeded"
    rc = cli.main(["run", "m.toml", "--out", str(tmp_path / "out"), "--no-n2"])
    assert rc == 1
    assert "Maximum Number of Iterations Exceeded" in capsys.readouterr().err
    assert results.read_summary(tmp_path / "out")["converged"] is False


def test_solve_raising_exit_1(tmp_path, capsys, fake):
    def explode(mission, *, progress=None, **_):
        raise RuntimeError("segfault in spirit")
    mdo_ascent.trajectory.solve = explode
    assert cli.main(["run", "m.toml", "--out", str(tmp_path / "out")]) == 1
    assert "segfault in spirit" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_n2_from_problem_in_solution_extra(tmp_path, monkeypatch, fake):
    from tests.test_results import _tiny_problem
    monkeypatch.chdir(tmp_path)
    fake.solution.extra["problem"] = _tiny_problem("test_cli_n2")
    assert cli.main(["run", "m.toml", "--out", str(tmp_path / "out"), "-q"]) == 0
    assert (tmp_path / "out" / "n2.html").stat().st_size > 10000


def test_usage_errors_and_help(capsys):
    assert cli.main([]) == 2
    assert cli.main(["run", "m.toml", "--optimizer", "nope"]) == 2
    assert cli.main(["run", "m.toml", "--segments", "0"]) == 2
    assert cli.main(["--help"]) == 0
    assert "run" in capsys.readouterr().out


def test_default_out_dir_sanitised():
    assert str(cli.default_out_dir("seed_two_stage")) == "results/seed_two_stage"       # safe names kept
    assert str(cli.default_out_dir("Delta III / GTO")).startswith("results/Delta_III_GTO-")
    assert str(cli.default_out_dir("..")).startswith("results/mission-")


def test_python_dash_m():
    proc = subprocess.run([sys.executable, "-m", "mdo_ascent", "run", "--help"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "MISSION.toml" in proc.stdout


def test_figures_start_before_the_simulation_and_the_ground_track_waits_for_it(tmp_path, monkeypatch, fake):
    """`mdo-ascent run` hands the solve a before_simulation hook that starts drawing the figures; the ground
    track (impact points of the dropped stages) is drawn once the simulation's records are in; every figure is
    written. A solve that raises after the hook leaves no figure worker running. (Where no figure server runs,
    the figures are drawn by this process's own workers: tests/test_figure_server.py has the server's path.)"""
    from mdo_ascent import figure_server
    monkeypatch.setattr(figure_server.FigureServer, "start", classmethod(lambda cls: None))
    started, seen = [], []
    real_start, real_track = plots.start_figures, plots.plot_ground_track

    def start_figures(solution, **kw):
        job = real_start(solution, **kw)
        started.append((job, kw.get("exclude"), [proc for proc, _ in job._children]))
        return job

    def ground_track(solution, path):
        seen.append(solution.extra.get("dropped_stages"))
        return real_track(solution, path)
    monkeypatch.setattr(plots, "start_figures", start_figures)
    monkeypatch.setattr(plots, "FIGURES", tuple((ground_track if f is real_track else f, n, k)
                                                for f, n, k in plots.FIGURES))

    def solve(mission, *, before_simulation=None, **_):
        before_simulation(fake.solution)                         # as trajectory.solve does, then it simulates
        fake.solution.extra["dropped_stages"] = [{"name": "stage1", "impact_lat_deg": 0.5, "impact_lon_deg": 3.0}]
        return fake.solution
    mdo_ascent.trajectory.solve = solve
    out = tmp_path / "out"
    assert cli.main(["run", "m.toml", "--out", str(out), "--no-n2", "-q"]) == 0
    assert len(started) == 1 and started[0][1] == plots.AFTER_SIMULATION
    assert seen == [[{"name": "stage1", "impact_lat_deg": 0.5, "impact_lon_deg": 3.0}]]
    assert sorted(p.name for p in (out / "plots").glob("*.png")) == sorted(f for _, f, _ in plots.FIGURES)

    def raises_after_the_hook(mission, *, before_simulation=None, **_):
        before_simulation(fake.solution)
        raise RuntimeError("simulation lost")
    mdo_ascent.trajectory.solve = raises_after_the_hook
    assert cli.main(["run", "m.toml", "--out", str(tmp_path / "out2"), "--no-n2", "-q"]) == 1
    job, _, procs = started[-1]
    assert len(started) == 2 and len(procs) == (2 if plots.render.fork_safe() else 0)
    assert not any(proc.is_alive() for proc in procs) and not job.directory.exists()


def test_the_console_script_ends_the_process_after_the_exit_handlers(tmp_path):
    """`cli.console_main` (the mdo-ascent script, python -m mdo_ascent) skips the interpreter's teardown but not
    what must happen at exit: the atexit handlers run, the output is flushed, the exit code is main's."""
    import subprocess
    import sys
    marker = tmp_path / "atexit_ran"
    script = ("import atexit, pathlib, sys\n"
              f"atexit.register(lambda: pathlib.Path({str(marker)!r}).write_text('yes'))\n"
              "sys.stdout.write('buffered, not flushed')\n"
              "from mdo_ascent.cli import console_main\n"
              "sys.argv = ['mdo-ascent', 'run', 'no_such_mission.toml']\n"
              "console_main()\n")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2                          # a missing mission file: bad input
    assert "buffered, not flushed" in res.stdout and "no_such_mission.toml" in res.stderr
    assert marker.read_text() == "yes"
    res = subprocess.run([sys.executable, "-m", "mdo_ascent", "--version"], capture_output=True, text=True)
    assert res.returncode == 0 and "mdo-ascent" in res.stdout
