"""The user's aero code through a (small) adaptive ladder run: a python source and a command source with
a hanging sample (killed at the timeout, its retry succeeds) and a failing one (the run stops with one
line naming it; the checkpoint keeps every completed sample and a resumed run reuses them)."""
import dataclasses
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from mdo_ascent import adaptive as A
from mdo_ascent.checkpoint import read_progress
from mdo_ascent.mission import load_mission
from mdo_ascent.surrogates import CachedAeroSource
from mdo_ascent.surrogates import user_sources as U
from mdo_ascent.surrogates.aero_data import read_aero_csv

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
CFD = str(PROBLEMS / "stand_in_cfd.py")


def _small(mission, source, min_q_fraction=0.0, **aero):
    """One adaptive level (level 1 physics) on 2 segments, a few IPOPT iterations, 8 untuned LHS samples,
    budget 2 in one batch of 2 run by 2 workers."""
    lv = dataclasses.replace(mission.ladder[0], name="a", adaptive=True)
    sa = dataclasses.replace(mission.surrogates.aero, source=source, initial_samples=8, tune=False, **aero)
    return dataclasses.replace(
        mission, ladder=[lv], grid=dataclasses.replace(mission.grid, num_segments=2),
        optimizer=dataclasses.replace(mission.optimizer, max_iter=4),
        surrogates=dataclasses.replace(mission.surrogates, aero=sa),
        adaptive=dataclasses.replace(mission.adaptive, budget=2, batch=2, workers=2, loop_segments=0,
                                     min_q_fraction=min_q_fraction))


@pytest.fixture(scope="module")
def example():
    return load_mission(PROBLEMS / "stand_in_cfd.toml")


def test_python_source_through_an_adaptive_run_reports_errors_against_itself(example):
    m = _small(example, "python", function="stand_in_cfd:aero", command=None, min_q_fraction=0.2)
    with pytest.raises(U.CodeNotAllowed):
        A.run_ladder(m, name="user_py_refused")            # the default source needs permission
    src = A.aero_source(m, allow_code=True)
    res = A.run_ladder(m, source=src, name="user_py")
    hist = res.solution.extra["eif_history"]
    assert res.surrogate.n_samples == 10 and src.n_evaluations == 10
    new = [smp for h in hist for smp in h["new_samples"]]
    assert len(new) == 2 and all(smp["q_fraction"] >= 0.2 for smp in new)       # min_q_fraction respected
    q = hist[0]["quality"]                                  # errors against the user's own truth
    assert q["path_rms_error_CD"] > 0.0 and q["path_q_rms_error_CL"] > 0.0
    pred = res.surrogate.predict(res.surrogate.x[:, 0], res.surrogate.x[:, 1])
    assert np.allclose(pred["CD"][0], src.truth(res.surrogate.x[:, 0], res.surrogate.x[:, 1])[0], atol=1e-6)


def test_command_source_hang_fail_checkpoint_and_resume(example, tmp_path):
    flaky = tmp_path / "flaky_cfd.py"
    flaky.write_text(textwrap.dedent(f"""
        import os, runpy, sys, time
        run = os.path.basename(sys.argv[3])
        if run == "sample_00009":
            time.sleep(3600)                    # hangs: killed at the timeout, its retry works
        if run.startswith("sample_00010"):
            print("mesh generation failed", file=sys.stderr)
            sys.exit(4)                         # fails twice: the run stops
        sys.argv = [{CFD!r}] + sys.argv[1:]
        runpy.run_path({CFD!r}, run_name="__main__")
    """))
    m = _small(example, "command", command=["{python}", str(flaky), "{mach}", "{alpha_deg}", "{run_dir}"],
               timeout_s=8.0)
    ckpt = tmp_path / "progress"
    runs = Path(A.aero_runs_dir(ckpt))
    src = A.aero_source(m, allow_code=True, run_root=runs)
    with pytest.raises(U.AeroSampleError) as exc:
        A.run_ladder(m, source=src, name="user_cmd", checkpoint=ckpt)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("aero sample 10 (M ") and "failed 2 times" in msg
    assert "exit code 4 (mesh generation failed)" in msg and "sample_00010_retry1" in msg
    assert (runs / "sample_00009_retry1" / U.RESULT_FILE).is_file()        # the hang's retry
    assert not (runs / "sample_00009" / U.RESULT_FILE).exists()
    prog = read_progress(ckpt)
    assert prog["status"].startswith("failed: AeroSampleError: aero sample 10")
    mach, alpha, cd, cl = read_aero_csv(ckpt / "aero_samples.csv")
    assert mach.size == 9                   # 8 initial + the completed sample of the failed batch
    exact = U.PythonAeroSource("stand_in_cfd:aero", search_dir=PROBLEMS).truth(mach, alpha)
    np.testing.assert_allclose(cd, exact[0], rtol=1e-12)
    np.testing.assert_allclose(cl, exact[1], rtol=1e-12)
    # resume (mdo-ascent run --resume): a working code behind the checkpoint's samples; the same points
    # are asked again, the 9 paid ones come from the file, only the failed one runs
    good = dataclasses.replace(m, surrogates=dataclasses.replace(m.surrogates, aero=dataclasses.replace(
        m.surrogates.aero, command=["{python}", CFD, "{mach}", "{alpha_deg}", "{run_dir}"])))
    inner = A.aero_source(good, allow_code=True, run_root=tmp_path / "runs2")
    cached = CachedAeroSource(inner, ckpt / "aero_samples.csv")
    res = A.run_ladder(good, source=cached, name="user_cmd_resume", checkpoint=ckpt)
    assert cached.n_cached == 9 and inner.n_evaluations == 1 and res.surrogate.n_samples == 10
    assert res.solution.extra["aero_samples_from_cache"] == 9 and read_progress(ckpt)["status"] == "done"
    q = res.solution.extra["eif_history"][-1]["quality"]
    assert "path_rms_error_CD" not in q and q["path_max_std_CD"] > 0.0    # no truth behind a command source


def test_initial_design_failing_part_way_keeps_its_completed_samples(example, tmp_path):
    m = _small(example, "command", command=["{python}", CFD, "{mach}", "{alpha_deg}", "{run_dir}",
                                            "--fail-above-mach", "2.2"])
    from mdo_ascent.surrogates import lhs_samples
    x = lhs_samples(8, A.aero_bounds(m), m.surrogates.aero.seed)
    ok = x[:, 0] <= 2.2
    assert 0 < np.count_nonzero(ok) < 8
    ckpt = tmp_path / "progress"
    src = A.aero_source(dataclasses.replace(m, adaptive=dataclasses.replace(m.adaptive, workers=1)),
                        allow_code=True, run_root=tmp_path / "runs")
    with pytest.raises(U.AeroSampleError, match="failed 2 times"):
        A.run_ladder(m, source=src, name="user_cmd_lhs", checkpoint=ckpt)
    mach, alpha, cd, cl = read_aero_csv(ckpt / "aero_samples.csv")
    first_bad = int(np.argmin(ok))                 # workers = 1: the runs stop at the first failure
    np.testing.assert_allclose(mach, x[:first_bad, 0], rtol=1e-12)
    assert read_progress(ckpt)["status"].startswith("failed: AeroSampleError")
