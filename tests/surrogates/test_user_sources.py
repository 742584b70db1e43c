"""The user's aero code as a data source (surrogates.user_sources): python function, external command,
the safety rules (explicit permission, no shell, whole-argument placeholders, run folder), retry, timeout
and the one-line error keeping the completed samples."""
import copy
import json
import os
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mdo_ascent import adaptive as A
from mdo_ascent import constants as C
from mdo_ascent.mission import MissionError, load_mission, mission_from_dict, mission_to_dict
from mdo_ascent.surrogates import CachedAeroSource
from mdo_ascent.surrogates import user_sources as U

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
sys.path.insert(0, str(PROBLEMS))
import stand_in_cfd  # noqa: E402  (the example's truth, problems/stand_in_cfd.py)

sys.path.remove(str(PROBLEMS))

CFD = str(PROBLEMS / "stand_in_cfd.py")
PY = sys.executable


def _points():
    return np.array([0.3, 0.95, 1.2, 2.5]), np.radians([1.0, 4.0, 7.5, 9.0])


# ------------------------------------------------------------------------------------------------
# mission keys
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def example():
    return load_mission(PROBLEMS / "stand_in_cfd.toml")


def test_example_mission_reads_the_command_source(example):
    a = example.surrogates.aero
    assert a.source == "command" and a.command[1] == "stand_in_cfd.py" and a.timeout_s == 600.0
    assert example.adaptive.workers == 2 and example.adaptive.min_q_fraction == 0.0


@pytest.mark.parametrize("edit, key", [
    ({"source": "python"}, "surrogates.aero.function: missing"),
    ({"source": "python", "function": "os.system"}, "surrogates.aero.function"),
    ({"source": "python", "function": "a b:c"}, "surrogates.aero.function"),
    ({"source": "command", "command": None}, "surrogates.aero.command: missing"),
    ({"source": "command", "command": []}, "surrogates.aero.command"),
    ({"source": "command", "command": ["cfd", "--mach={mach}"]}, "placeholders as whole arguments"),
    ({"source": "command", "command": ["cfd", "{machh}"]}, "surrogates.aero.command"),
    ({"source": "command", "command": "cfd {mach}"}, "surrogates.aero.command"),
    ({"source": "command", "command": ["cfd"], "timeout_s": 0}, "surrogates.aero.timeout_s"),
])
def test_bad_code_source_keys_are_one_line_naming_the_key(example, edit, key):
    d = mission_to_dict(example)
    aero = d["surrogates"]["aero"]
    for k, v in edit.items():
        if v is None:
            aero.pop(k, None)
        else:
            aero[k] = v
    with pytest.raises(MissionError, match=key.replace("{", r"\{").replace("(", r"\(")) as exc:
        mission_from_dict(d, source=str(PROBLEMS / "x.toml"))
    assert "\n" not in str(exc.value)


def test_bad_workers_and_min_q_fraction(example):
    for key, value in (("workers", 0), ("min_q_fraction", 1.0), ("min_q_fraction", -0.1)):
        d = mission_to_dict(example)
        d["adaptive"][key] = value
        with pytest.raises(MissionError, match=f"adaptive.{key}"):
            mission_from_dict(d)


# ------------------------------------------------------------------------------------------------
# explicit permission
# ------------------------------------------------------------------------------------------------

def test_code_is_refused_without_permission(example, tmp_path, monkeypatch):
    monkeypatch.delenv(U.TRUSTED_DIRS_ENV, raising=False)
    with pytest.raises(U.CodeNotAllowed, match="--allow-code") as exc:
        A.aero_source(example, run_root=tmp_path)
    assert "\n" not in str(exc.value) and "stand_in_cfd.toml" in str(exc.value)
    assert not any(tmp_path.iterdir())               # nothing ran
    src = A.aero_source(example, allow_code=True, run_root=tmp_path)
    assert isinstance(src, U.CommandAeroSource)
    # a trusted folder (the mission's, or a parent of it) allows it too; another folder does not
    monkeypatch.setenv(U.TRUSTED_DIRS_ENV, str(tmp_path))
    with pytest.raises(U.CodeNotAllowed):
        A.aero_source(example, run_root=tmp_path)
    monkeypatch.setenv(U.TRUSTED_DIRS_ENV, os.pathsep.join([str(tmp_path), str(ROOT)]))
    assert isinstance(A.aero_source(example, run_root=tmp_path), U.CommandAeroSource)


def test_python_source_is_refused_and_not_imported_without_permission(example, tmp_path, monkeypatch):
    monkeypatch.delenv(U.TRUSTED_DIRS_ENV, raising=False)
    marker = tmp_path / "imported"
    (tmp_path / "evil_aero.py").write_text(f"open({str(marker)!r}, 'w').close()\n"
                                           "def aero(m, a):\n    return m * 0 + 0.3, m * 0\n")
    d = mission_to_dict(example)
    d["surrogates"]["aero"] = dict(d["surrogates"]["aero"], source="python", function="evil_aero:aero")
    d["surrogates"]["aero"].pop("command")
    m = mission_from_dict(d, source=str(tmp_path / "m.toml"))
    assert not marker.exists()                         # reading the mission imports nothing
    with pytest.raises(U.CodeNotAllowed, match="surrogates.aero.source = 'python'"):
        A.aero_source(m)
    assert not marker.exists()
    src = A.aero_source(m, allow_code=True)            # found next to the mission file
    assert marker.exists() and isinstance(src, U.PythonAeroSource)
    cd, cl = src.evaluate([0.5, 1.0], [0.0, 0.1])
    assert np.allclose(cd, 0.3) and src.n_evaluations == 2


def test_cli_refuses_code_without_allow_code(tmp_path, monkeypatch, capsys):
    from mdo_ascent import cli
    monkeypatch.delenv(U.TRUSTED_DIRS_ENV, raising=False)
    rc = cli.main(["run", str(PROBLEMS / "stand_in_cfd.toml"), "--out", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--allow-code" in err[0] and "surrogates.aero.source" in err[0]
    assert not (tmp_path / "out.progress" / "aero_runs").exists()
    assert cli.build_parser().parse_args(["run", "m.toml", "--allow-code"]).allow_code


# ------------------------------------------------------------------------------------------------
# the python source
# ------------------------------------------------------------------------------------------------

def test_python_source_values_truth_and_workers():
    m, a = _points()
    exact = stand_in_cfd.aero(m, a)
    src = U.PythonAeroSource("stand_in_cfd:aero", search_dir=PROBLEMS)
    cd, cl = src.evaluate(m, a)
    np.testing.assert_allclose(cd, exact[0], rtol=1e-15)
    np.testing.assert_allclose(cl, exact[1], rtol=1e-15)
    np.testing.assert_allclose(src.truth(m, a)[1], exact[1], rtol=1e-15)
    assert src.n_evaluations == 4 and A._truth_of(src) == src.truth
    pooled = U.PythonAeroSource("stand_in_cfd:aero", search_dir=PROBLEMS, workers=2)
    cd2, cl2 = pooled.evaluate(m, a)                       # split over a 2-process pool, same order
    np.testing.assert_allclose(cd2, exact[0], rtol=1e-15)
    np.testing.assert_allclose(cl2, exact[1], rtol=1e-15)
    with pytest.raises(ValueError, match="has no 'nope'"):
        U.PythonAeroSource("stand_in_cfd:nope", search_dir=PROBLEMS)


# ------------------------------------------------------------------------------------------------
# the command source
# ------------------------------------------------------------------------------------------------

def test_command_source_runs_one_program_per_sample_in_its_folder(tmp_path):
    m, a = _points()
    src = U.CommandAeroSource(["{python}", CFD, "{mach}", "{alpha_deg}", "{run_dir}"], tmp_path / "runs")
    cd, cl = src.evaluate(m, a)
    exact = stand_in_cfd.aero(m, a)
    np.testing.assert_allclose(cd, exact[0], rtol=1e-12)
    np.testing.assert_allclose(cl, exact[1], rtol=1e-12)
    assert src.n_evaluations == 4 and src.n_runs == 4
    folders = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert folders == ["sample_00001", "sample_00002", "sample_00003", "sample_00004"]
    res = json.loads((tmp_path / "runs" / "sample_00002" / U.RESULT_FILE).read_text())
    assert res["CD"] == pytest.approx(exact[0][1], rel=1e-12)
    # further calls number on
    src.evaluate([0.7], [0.02])
    assert (tmp_path / "runs" / "sample_00005" / U.RESULT_FILE).is_file()


def test_placeholders_are_whole_arguments_and_no_shell(tmp_path):
    """Arguments reach the program verbatim (no shell: ';', '$()', quotes are plain text), placeholders are
    replaced only as whole arguments, and the program runs in its run folder."""
    echo = tmp_path / "echo_args.py"
    echo.write_text(textwrap.dedent("""
        import json, os, sys
        run = sys.argv[-1]
        json.dump({"CD": 0.5, "CL": 0.25, "argv": sys.argv[1:], "cwd": os.getcwd()},
                  open(os.path.join(run, "aero_result.json"), "w"))
    """))
    pwned = tmp_path / "pwned"
    hostile = f"; touch {pwned}"
    cmd = [PY, str(echo), "{mach}", hostile, f"$(touch {pwned})", "{alpha_deg}", "'{re}", "{run_dir}"]
    with pytest.raises(ValueError, match="whole arguments"):
        U.check_command(cmd)
    cmd[6] = "'quoted'"
    src = U.CommandAeroSource(cmd, tmp_path / "runs")
    cd, cl = src.evaluate([0.8], [np.radians(3.0)])
    assert (cd[0], cl[0]) == (0.5, 0.25) and not pwned.exists()
    run = tmp_path / "runs" / "sample_00001"
    out = json.loads((run / U.RESULT_FILE).read_text())
    assert out["argv"] == ["0.8", hostile, f"$(touch {pwned})", repr(float(np.radians(3.0) / C.DEG)),
                           "'quoted'", str(run.resolve())]
    assert Path(out["cwd"]).resolve() == run.resolve()


def test_bad_result_files_are_failures(tmp_path):
    for i, body in enumerate(['{"CD": 1.0}', "not json", '{"CD": "x", "CL": 1}', '{"CD": NaN, "CL": 1}']):
        d = tmp_path / f"r{i}"
        d.mkdir()
        (d / U.RESULT_FILE).write_text(body)
        with pytest.raises(ValueError, match=U.RESULT_FILE):
            U.read_result(d)
    with pytest.raises(ValueError, match="no aero_result.json"):
        U.read_result(tmp_path)


def test_failed_run_is_retried_once_then_one_line_with_the_completed_samples(tmp_path):
    m, a = _points()                       # M 0.3, 0.95, 1.2, 2.5: the fourth fails
    src = U.CommandAeroSource(["{python}", CFD, "{mach}", "{alpha_deg}", "{run_dir}", "--fail-above-mach", "2"],
                              tmp_path / "runs")
    with pytest.raises(U.AeroSampleError) as exc:
        src.evaluate(m, a)
    msg = str(exc.value)
    assert "\n" not in msg and "aero sample 4 (M 2.5, alpha 9 deg) failed 2 times" in msg
    assert "exit code 3" in msg and "solver diverged at M 2.5" in msg and "sample_00004_retry1" in msg
    assert src.n_runs == 5                 # 3 good runs, the failing one twice
    done = exc.value.completed
    np.testing.assert_allclose(done[0], m[:3])
    np.testing.assert_allclose(done[2], stand_in_cfd.aero(m[:3], a[:3])[0], rtol=1e-12)
    assert src.n_evaluations == 3 and src.samples()["mach"].size == 3


def test_hanging_run_is_killed_at_the_timeout_retried_then_reported(tmp_path):
    src = U.CommandAeroSource(["{python}", CFD, "{mach}", "{alpha_deg}", "{run_dir}", "--hang-above-mach", "1"],
                              tmp_path / "runs", timeout_s=6.0, workers=2)
    with pytest.raises(U.AeroSampleError, match=r"aero sample 2 \(M 1.5, .*timeout of 6 s") as exc:
        src.evaluate([0.5, 1.5], [0.01, 0.02])
    np.testing.assert_allclose(exc.value.completed[0], [0.5])
    assert src.n_runs == 3


def test_workers_run_a_batch_concurrently_in_order(tmp_path):
    """Two workers: the results come back in the points' order; the runs overlapped (each one writes its
    start and end time)."""
    m, a = _points()
    stamp = tmp_path / "stamp.py"
    stamp.write_text(textwrap.dedent(f"""
        import sys, time, runpy
        t0 = time.time()
        sys.argv = [{CFD!r}] + sys.argv[1:] + ["--sleep", "0.5"]
        try:
            runpy.run_path({CFD!r}, run_name="__main__")
        except SystemExit:
            pass
        open(sys.argv[3] + "/times.txt", "w").write(f"{{t0}} {{time.time()}}")
    """))
    src = U.CommandAeroSource(["{python}", str(stamp), "{mach}", "{alpha_deg}", "{run_dir}"], tmp_path / "runs",
                              workers=2)
    cd, cl = src.evaluate(m, a)
    np.testing.assert_allclose(cd, stand_in_cfd.aero(m, a)[0], rtol=1e-12)
    spans = [tuple(map(float, (tmp_path / "runs" / f"sample_{k:05d}" / "times.txt").read_text().split()))
             for k in range(1, 5)]
    overlaps = sum(1 for i in range(4) for j in range(i + 1, 4)
                   if spans[i][0] < spans[j][1] and spans[j][0] < spans[i][1])
    assert overlaps >= 1


def test_cached_source_keeps_its_answers_when_the_inner_command_fails(tmp_path):
    csv = tmp_path / "aero_samples.csv"
    m, a = _points()
    cd, cl = stand_in_cfd.aero(m[:2], a[:2])
    csv.write_text("mach,alpha_deg,CD,CL\n" + "".join(f"{float(m[i])!r},{float(np.degrees(a[i]))!r},{float(cd[i])!r},{float(cl[i])!r}\n"
                                                       for i in range(2)))
    inner = U.CommandAeroSource(["{python}", CFD, "{mach}", "{alpha_deg}", "{run_dir}", "--fail-above-mach", "2"],
                                tmp_path / "runs")
    src = CachedAeroSource(inner, csv)
    with pytest.raises(U.AeroSampleError) as exc:
        src.evaluate(m, a)
    np.testing.assert_allclose(np.sort(exc.value.completed[0]), m[:3])
    assert inner.n_runs == 3 and src.n_cached == 2


def test_cli_allow_code_gives_the_ladder_a_command_source_in_the_progress_folder(tmp_path, monkeypatch, capsys):
    from mdo_ascent import cli
    monkeypatch.delenv(U.TRUSTED_DIRS_ENV, raising=False)
    seen = {}

    def fake_ladder(mission, **kw):
        seen.update(kw)
        raise RuntimeError("stop here")
    monkeypatch.setattr(A, "run_ladder", fake_ladder)
    out = tmp_path / "out"
    rc = cli.main(["run", str(PROBLEMS / "stand_in_cfd.toml"), "--out", str(out), "-q", "--allow-code"])
    assert rc == 1 and "stop here" in capsys.readouterr().err
    src = seen["source"]
    assert isinstance(src, U.CommandAeroSource) and src.workers == 2 and src.timeout_s == 600.0
    assert src.run_root.parent == (out.parent / "out.progress" / "aero_runs")
    assert src.command[1] == CFD and src.command[0] == "{python}"
