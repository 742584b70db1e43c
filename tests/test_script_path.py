"""The script path (issue #13 item 7): build_problem runs as it is, the payload-as-design-variable recipe of
docs/user-guide.md with public API only, mdo_ascent.write_results, deterministic names, no *_out in the cwd."""
import re
from pathlib import Path

import numpy as np
import openmdao.api as om
import pytest

import mdo_ascent as ma
from mdo_ascent import trajectory as T

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def payload_problem(mission, num_segments):
    """The recipe of docs/user-guide.md ("Your own vehicle: the payload as a design variable"), verbatim."""
    p0 = mission.vehicle.payload_mass
    prob = ma.build_problem(mission, num_segments=num_segments, setup=False, sizing=True, objective=False)
    # every mass the payload rides in: the lift-off mass and each upper stage's fixed initial mass
    masses = {k: v for k, (v, _, _) in ma.sizing_inputs(mission).items()
              if k == "sizing:liftoff_mass" or k.startswith("sizing:initial_mass:")}
    exprs = [f"m{j} = {base!r} + payload - {p0!r}" for j, base in enumerate(masses.values())]
    prob.model.add_subsystem("payload_masses", om.ExecComp(exprs + ["payload_kg = payload"],
                                                           payload={"units": "kg"},
                                                           payload_kg={"units": "kg"},
                                                           **{f"m{j}": {"units": "kg"} for j in range(len(masses))}),
                             promotes_inputs=["payload"])
    for j, name in enumerate(masses):
        prob.model.connect(f"payload_masses.m{j}", name)
    # what is left at insertion beyond the payload must be at least the dry mass carried to orbit
    m_f, index = ma.final_mass_source(prob)
    prob.model.add_subsystem("closure", om.ExecComp("margin = m_f - payload", m_f={"units": "kg"},
                                                    margin={"units": "kg"}, payload={"units": "kg"}),
                             promotes_inputs=["payload"])
    prob.model.connect(m_f, "closure.m_f", src_indices=[index])
    dry_kept = T.final_mass_estimate(mission) - p0
    prob.model.set_input_defaults("payload", val=p0, units="kg")
    prob.model.add_design_var("payload", lower=0.5 * p0, upper=2.0 * p0, ref=p0)
    prob.model.add_constraint("closure.margin", lower=dry_kept, ref=p0)
    prob.model.add_objective("payload_masses.payload_kg", ref=-p0)
    prob.setup()
    return prob, dry_kept


def _delta3():
    m = ma.load_mission(PROBLEMS / "delta3_gto.toml")
    m.constraints.vertical_liftoff = False
    return m


def test_setup_false_then_setup_holds_the_automatic_guess():
    m = ma.load_mission(PROBLEMS / "seed_two_stage.toml")
    prob = ma.build_problem(m, num_segments=2, setup=False)
    prob.setup()
    prob.run_model()
    r = prob.get_val("traj.stage1.timeseries.r")
    rad = np.sqrt(np.sum(r * r, axis=1))
    assert np.all(rad > m.planet.radius) and np.all(rad < m.planet.radius + 1e6)   # not the default 1.0
    assert prob.get_val("traj.stage1.timeseries.m")[0] == pytest.approx(m.vehicle.gross_mass)


def test_payload_recipe_wiring():
    m = _delta3()
    prob, dry_kept = payload_problem(m, 2)
    p0 = m.vehicle.payload_mass
    prob.set_val("payload", p0 + 100.0, units="kg")
    prob.run_model()
    assert prob.get_val("sizing:liftoff_mass")[0] == pytest.approx(m.vehicle.gross_mass + 100.0)
    m_f, index = ma.final_mass_source(prob)
    assert prob.get_val("closure.margin")[0] == pytest.approx(prob.get_val(m_f)[index, 0] - p0 - 100.0)
    assert "payload" in prob.driver._designvars
    assert list(prob.driver._objs) == ["payload_masses.payload_kg"]


def test_write_results_from_a_run_problem_and_no_out_folder_in_the_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    m = ma.load_mission(PROBLEMS / "seed_two_stage.toml")
    prob = ma.build_problem(m, num_segments=2)
    name = prob._name
    assert re.fullmatch(r"seed_two_stage_2seg(_\d+)?", name)
    assert ma.build_problem(m, num_segments=2, driver=False)._name != name         # repeats made unique
    prob.run_model()
    out = ma.write_results(prob, tmp_path / "res")
    from mdo_ascent import results
    s = results.read_summary(out)
    assert s["mission"] == m.name and (out / "timeseries.csv").is_file() and s["files"]["n2"] == "n2.html"
    assert not list(tmp_path.glob("*_out")) and not Path(prob.get_outputs_dir()).is_relative_to(tmp_path)
