"""The constraints table (summary.json ``constraints``) and the CLI lines, against hand calculations."""
import math
from pathlib import Path

import numpy as np
import pytest

from mdo_ascent import constraint_report as CR
from mdo_ascent import load_mission
from mdo_ascent import results

from .test_results import synthetic_solution

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
G0 = 9.80665


def _seed_like():
    """The seed mission (q*alpha <= 150 kPa*deg, a_axial <= 6 g, burnout alpha <= 5 deg on stage1) and a
    synthetic timeseries whose q*alpha touches its limit at one node of stage1."""
    m = load_mission(PROBLEMS / "seed_two_stage.toml")
    sol = synthetic_solution()
    ts = sol.timeseries
    n = ts["time"].size
    lim = m.constraints.max_q_alpha
    qa = np.full(n, 0.2 * lim)
    qa[7] = lim                                            # on the limit at node 7 (stage1)
    ts["q_alpha"] = qa
    ts["a_axial"] = np.linspace(1.0, 5.0, n) * G0           # peaks at 5 g at the last node
    ts["alpha"] = np.full(n, math.radians(1.0))
    return m, sol


def test_entries_against_a_hand_calculation():
    m, sol = _seed_like()
    ts = sol.timeseries
    n1 = int(np.sum(ts["phase"] == "stage1"))
    lam = {"traj.stage1.q_alpha[path]": np.where(np.arange(n1) == 7, 0.3, 1e-10),
           "traj.stage2.q_alpha[path]": np.full(ts["time"].size - n1, 1e-10)}
    table = CR.constraint_table(m, ts, sol.terminal, multipliers=lam)
    by = {e["name"]: e for e in table}
    qa = by["q*alpha"]
    # 150 kPa*deg: 2617.99 Pa*rad in SI
    assert qa["limit"] == pytest.approx(m.constraints.max_q_alpha * 180 / math.pi / 1e3) == pytest.approx(150.0)
    assert qa["extreme"] == pytest.approx(150.0) and qa["margin"] == pytest.approx(0.0, abs=1e-9)
    assert qa["t_s"] == ts["time"][7] and qa["phase"] == "stage1" and qa["units"] == "kPa*deg"
    assert qa["active"] and qa["multiplier"] == pytest.approx(0.3)
    ax = by["axial acceleration"]
    assert ax["units"] == "g" and ax["limit"] == pytest.approx(6.0) and ax["extreme"] == pytest.approx(5.0)
    assert ax["margin"] == pytest.approx(1.0) and ax["t_s"] == ts["time"][-1] and ax["phase"] == "stage2"
    assert not ax["active"] and ax["multiplier"] == 0.0            # far from the limit: no node near it
    ba = by["burnout alpha (stage1)"]
    assert ba["extreme"] == pytest.approx(1.0) and ba["limit"] == pytest.approx(5.0)
    assert ba["t_s"] == ts["time"][n1 - 1] and not ba["active"]
    assert by["terminal altitude"]["margin"] == pytest.approx(200.0 - 185.0)   # equality: the residual
    assert by["terminal altitude"]["active"]


def test_on_the_limit_without_multiplier_is_not_active():
    m, sol = _seed_like()
    ts = sol.timeseries
    lam = {"traj.stage1.q_alpha[path]": np.full(int(np.sum(ts["phase"] == "stage1")), 1e-10)}
    qa = {e["name"]: e for e in CR.constraint_table(m, ts, sol.terminal, multipliers=lam)}["q*alpha"]
    assert qa["margin"] == pytest.approx(0.0, abs=1e-9) and not qa["active"]
    # without multipliers (another driver) the margin decides
    qa = {e["name"]: e for e in CR.constraint_table(m, ts, sol.terminal)}["q*alpha"]
    assert qa["active"] and qa["multiplier"] is None


def test_summary_json_and_cli_lines(tmp_path):
    m, sol = _seed_like()
    sol.extra["constraints"] = CR.constraint_table(m, sol.timeseries, sol.terminal)
    s = results.read_summary(results.write_results(sol, tmp_path / "run"))
    names = [e["name"] for e in s["constraints"]]
    assert names[:2] == ["axial acceleration", "q*alpha"] and "minimum altitude" in names
    text = CR.format_constraints(s["constraints"])
    assert "active       q*alpha 150 kPa*deg (limit 150 kPa*deg)" in text
    assert "axial acceleration 1 g (5 g of 6 g" in text


def test_progress_prints_the_objective_in_kg(capsys):
    from mdo_ascent import cli
    cli.print_progress({"iteration": 10, "objective": -0.7485, "infeasibility": 0.25, "stage": "5 seg",
                        "objective_value": 7485.0, "objective_units": "kg", "objective_name": "final mass"})
    out = capsys.readouterr().out
    assert "[5 seg] iter    10  final mass 7485.000 kg  infeasibility 2.500000e-01" in out
    assert "-7.485" not in out
