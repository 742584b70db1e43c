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


DOCS = Path(__file__).resolve().parents[1] / "docs"


def recipe_code():
    """The code block of docs/user-guide.md's "Recipe: the payload as a design variable", as written there."""
    text = (DOCS / "user-guide.md").read_text()
    section = text[text.index("### Recipe: the payload as a design variable"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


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
    """sizing.payload_design_problem on Delta III: the mass inputs follow the payload (the lift-off mass and
    the fixed initial masses of the upper stages), the closure margin is m_f - payload, the payload is the
    design variable and the objective, and the masses run before the trajectory."""
    from mdo_ascent import sizing
    m = _delta3()
    prob = sizing.payload_design_problem(m, num_segments=2)
    p0 = m.vehicle.payload_mass
    fixed = {k: v for k, (v, _, _) in ma.sizing_inputs(m).items() if k.startswith("sizing:initial_mass:")}
    prob.set_val("payload", p0 + 100.0, units="kg")
    prob.run_model()
    assert prob.get_val("sizing:liftoff_mass")[0] == pytest.approx(m.vehicle.gross_mass + 100.0)
    for k, v in fixed.items():
        assert prob.get_val(k)[0] == pytest.approx(v + 100.0)
    m_f, index = ma.final_mass_source(prob)
    assert prob.get_val("payload_closure.margin")[0] == pytest.approx(prob.get_val(m_f)[index, 0] - p0 - 100.0)
    assert "payload" in prob.driver._designvars
    assert list(prob.driver._objs) == ["payload_masses.payload_kg"]
    order = [s.name for s in prob.model._subsystems_myproc]
    assert order.index("payload_masses") < order.index("traj") < order.index("payload_closure")


def _no_propellant_left(mission, payload, num_segments):
    """The independent check of a largest payload: the plain problem (maximum final mass, the payload a
    fixed part of the vehicle) of the vehicle carrying it ends with its payload plus the dry mass carried to
    orbit and nothing more. Returns final mass - payload - dry mass (kg)."""
    import dataclasses
    heavy = dataclasses.replace(mission, vehicle=dataclasses.replace(mission.vehicle, payload_mass=payload))
    sol = ma.solve(heavy, grids=[num_segments], simulate=False)
    assert sol.converged, sol.message
    return sol.final_mass - T.final_mass_estimate(heavy)


def test_payload_recipe_converges_to_the_largest_payload():
    """The recipe of docs/user-guide.md, run as written (seed case, 5 segments, automatic guess): IPOPT
    converges, and the vehicle carrying the payload found has no propellant left on its plain optimum."""
    scope = {}
    exec(compile(recipe_code(), "user-guide recipe", "exec"), scope)
    prob, mission = scope["prob"], scope["mission"]
    assert not prob.driver.fail, prob.driver.ipopt_message
    payload = float(prob.get_val("payload", units="kg")[0])
    m_f, index = ma.final_mass_source(prob)
    assert float(prob.get_val(m_f, units="kg")[index, 0]) - payload - 3500.0 >= -0.5       # closure met
    assert payload > mission.vehicle.payload_mass + 1000.0          # the seed vehicle leaves 1.9 t at 4.5 t
    assert _no_propellant_left(mission, payload, 5) == pytest.approx(0.0, abs=1.0)


def test_max_payload_on_a_coarse_mesh():
    """sizing.max_payload in one call (seed case, 4 segments): the same independent check."""
    from mdo_ascent import sizing
    m = ma.load_mission(PROBLEMS / "seed_two_stage.toml")
    payload, ok, prob = sizing.max_payload(m, num_segments=4)
    assert ok, prob.driver.ipopt_message
    assert _no_propellant_left(m, payload, 4) == pytest.approx(0.0, abs=1.0)


@pytest.mark.slow
def test_max_payload_of_delta3():
    """Delta III (5 segments, measured 137 iterations, 77 s with the check on a loaded machine): 5175.4 kg,
    and its plain optimum carrying that payload has no propellant left."""
    from mdo_ascent import sizing
    m = _delta3()
    payload, ok, prob = sizing.max_payload(m, num_segments=5)
    assert ok, prob.driver.ipopt_message
    assert payload > m.vehicle.payload_mass
    assert _no_propellant_left(m, payload, 5) == pytest.approx(0.0, abs=1.0)


def test_write_results_from_a_run_problem_and_no_out_folder_in_the_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("OPENMDAO_WORKDIR", raising=False)      # the package's own default (conftest sets one)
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
