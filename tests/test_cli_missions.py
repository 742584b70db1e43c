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
