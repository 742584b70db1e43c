"""The `mdo-ascent run` command on the shipped seed mission made infeasible: real loading, real solve path."""
import json
import re
from pathlib import Path

import pytest

from mdo_ascent.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _seed_with_payload(tmp_path, payload_kg):
    text = (ROOT / "problems" / "seed_two_stage.toml").read_text()
    text, n = re.subn(r"(?m)^payload_kg = [0-9.]+", f"payload_kg = {payload_kg}", text)
    assert n == 1
    path = tmp_path / "seed_heavy.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("levels", [["--levels", "none"], []], ids=["single-solve", "ladder"])
def test_payload_50t_is_insufficient_performance_exit_2(tmp_path, capsys, levels):
    mission = _seed_with_payload(tmp_path, 50000.0)
    out = tmp_path / "out"
    code = main(["run", str(mission), "--out", str(out), "--no-n2", "-q", *levels])
    err = capsys.readouterr().err
    assert code == 2
    assert "insufficient performance" in err
    assert "best constraint violation reached" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is False
    assert summary["infeasibility"]["verdict"] == "insufficient performance"
    assert summary["infeasibility"]["ideal_delta_v_m_s"] < summary["infeasibility"]["orbit_speed_m_s"]
    assert not (tmp_path / "out.progress").exists()           # the ladder's checkpoint is gone with results
    if levels == []:
        from mdo_ascent.surrogates.aero_data import read_aero_csv
        assert summary["files"]["aero_samples"] == "aero_samples.csv"
        mach, alpha, cd, cl = read_aero_csv(out / "aero_samples.csv")
        assert mach.size == 50 and (out / "aero_samples.csv").read_text().startswith(
            "# mdo_ascent aero samples: rows 1-50 the initial design, no adaptive samples")


def test_a_failing_ladder_keeps_its_progress(tmp_path, capsys, monkeypatch):
    """An exception inside the ladder: exit 1, no results directory, and DIR.progress/ says what failed and
    holds the aero samples taken so far."""
    from mdo_ascent import adaptive
    from mdo_ascent import trajectory as T
    from mdo_ascent.checkpoint import read_progress
    from mdo_ascent.surrogates import AeroSurrogate, AnalyticAeroSource

    def small_surrogate(mission, source=None, **kw):           # fast: no SCVR tuning
        return AeroSurrogate.from_source(source or AnalyticAeroSource(), n=12, tune=False, n_start=1)

    def crash(prob):
        raise RuntimeError("node lost")

    monkeypatch.setattr(adaptive.ladder, "initial_surrogate", small_surrogate)   # where run_ladder looks it up
    monkeypatch.setattr(T, "run_problem", crash)
    out = tmp_path / "out"
    code = main(["run", str(ROOT / "problems" / "seed_two_stage.toml"), "--out", str(out), "--no-n2", "-q",
                 "--segments", "2", "--levels", "1"])
    err = capsys.readouterr().err
    assert code == 1 and not out.exists()
    assert "out.progress" in err and "ladder_progress.json" in err
    prog = read_progress(tmp_path / "out.progress")
    assert prog["status"] == "failed: RuntimeError: node lost" and prog["levels"] == []
    assert prog["n_aero_samples"] == 12 and (tmp_path / "out.progress" / "aero_samples.csv").exists()


def test_resume_takes_the_samples_of_the_failed_run(tmp_path, capsys, monkeypatch):
    """After a failed ladder run: a plain rerun refuses to overwrite its samples (exit 2); --resume answers
    the same points from the file (no new evaluation), finishes, and removes DIR.progress/. Its n2.html is of
    the problem that produced the answer (the last level's, parked by run_ladder's keep_problem), not of one
    built for it from the mission's base physics."""
    from mdo_ascent import adaptive, results
    from mdo_ascent import trajectory as T
    from mdo_ascent.surrogates import AeroSurrogate, AnalyticAeroSource

    def small_surrogate(mission, source=None, **kw):
        return AeroSurrogate.from_source(source or AnalyticAeroSource(), n=12, tune=False, n_start=1)

    run_problem = T.run_problem

    def crash(prob):
        raise RuntimeError("node lost")

    monkeypatch.setattr(adaptive.ladder, "initial_surrogate", small_surrogate)   # where run_ladder looks it up
    monkeypatch.setattr(T, "run_problem", crash)
    out = tmp_path / "out"
    argv = ["run", str(ROOT / "problems" / "seed_two_stage.toml"), "--out", str(out), "--no-n2", "-q",
            "--segments", "2", "--levels", "1"]
    assert main(argv) == 1
    monkeypatch.setattr(T, "run_problem", run_problem)
    capsys.readouterr()
    assert main(argv) == 2
    assert "--resume reuses them" in capsys.readouterr().err and not out.exists()
    drawn, write_n2 = [], results._write_n2

    def spy(problem, path):
        drawn.append(problem._name)
        return write_n2(problem, path)
    monkeypatch.setattr(results, "_write_n2", spy)
    code = main([a for a in argv if a != "--no-n2"] + ["--resume"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == (0 if summary["converged"] else 1)          # cli docstring: 0 converged, 1 not (results written)
    assert summary["files"]["n2"] == "n2.html" and (out / "n2.html").stat().st_size > 10_000
    assert len(drawn) == 1 and drawn[0].startswith("ladder_seed_two_stage_1"), drawn
    assert summary["extra"]["aero_samples_from_cache"] == 12 and summary["extra"]["aero_samples_evaluated"] == 0
    assert not (tmp_path / "out.progress").exists()
    assert main([*argv, "--resume"]) == 2                     # nothing left to resume
    assert "no failed ladder run to resume" in capsys.readouterr().err
    assert main(["run", str(ROOT / "problems" / "delta3_gto.toml"), "--out", str(tmp_path / "d3"), "--resume"]) == 2
    assert "only a fidelity-ladder run" in capsys.readouterr().err


def test_ladder_probes_the_top_level_unless_every_level(tmp_path, monkeypatch):
    """By default (run_ladder drop_levels) the top level of `--levels 1,2` is solved first from the guess, and
    either level 1 is skipped, with the reason (the probe converged), or level 2
    records the failed probe, whichever way IPOPT's path goes. `--every-level`: no probe, level 2 warm from
    level 1 (the seed's ladder); `--drop-levels`, the old name of the default, is still accepted."""
    from mdo_ascent import adaptive
    from mdo_ascent.surrogates import AeroSurrogate, AnalyticAeroSource

    def small_surrogate(mission, source=None, **kw):           # fast: no SCVR tuning
        return AeroSurrogate.from_source(source or AnalyticAeroSource(), n=12, tune=False, n_start=1)

    monkeypatch.setattr(adaptive.ladder, "initial_surrogate", small_surrogate)
    for flag in ("--drop-levels", "--every-level"):
        out = tmp_path / flag.strip("-")
        argv = ["run", str(ROOT / "problems" / "seed_two_stage.toml"), "--out", str(out), "--no-n2", "-q",
                "--segments", "2", "--levels", "1,2", flag]
        code = main(argv)
        summary = json.loads((out / "summary.json").read_text())
        first, second = summary["levels"]
        assert code == (0 if summary["converged"] else 1)
        if flag == "--every-level":
            assert not ({"skipped", "probe"} & (set(first) | set(second))) and second["guess"] == "warm: " + first["name"]
        else:
            assert (first.get("skipped") and "probe" in first["why"]) or "probe" in second, (first, second)

