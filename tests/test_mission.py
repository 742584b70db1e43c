"""Mission file: the shipped problems load to the right SI numbers; every bad input gives one
clear MissionError naming the key, the bad value and the expected range."""
import copy
import json
import math
from dataclasses import asdict
from pathlib import Path

import pytest

from mdo_ascent import constants as C
from mdo_ascent.mission import (Mission, MissionError, load_mission, mission_from_dict,
                                mission_to_dict, propellant_schedule)

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
DELTA3 = PROBLEMS / "delta3_gto.toml"
SEED = PROBLEMS / "seed_two_stage.toml"


# ------------------------------------------------------------------------------------------------
# Shipped files
# ------------------------------------------------------------------------------------------------

def test_delta3_masses_and_engines():
    m = load_mission(DELTA3)
    assert isinstance(m, Mission) and m.source == str(DELTA3)
    assert m.vehicle.gross_mass == pytest.approx(301454.0, abs=1e-9)    # 9x19290+104380+19300+4164
    e = m.vehicle.engines
    assert list(e) == ["solids_6", "solids_3", "stage1", "stage2"]
    assert e["solids_6"].count == 6
    assert e["solids_6"].propellant_mass == 6 * 17010.0
    assert e["solids_6"].dry_mass == 6 * 2280.0
    assert e["solids_6"].thrust == 6 * 628500.0
    assert e["solids_3"].propellant_mass + e["solids_3"].dry_mass == 3 * 19290.0
    assert e["stage1"].propellant_mass + e["stage1"].dry_mass == 104380.0
    assert e["stage2"].propellant_mass + e["stage2"].dry_mass == 19300.0
    # I_sp in the file reproduces the published burn times: mdot = F / (g0 I_sp) = m_p / t_b
    for name, t_b in (("solids_6", 75.2), ("solids_3", 75.2), ("stage1", 261.0), ("stage2", 700.0)):
        assert e[name].burn_time == pytest.approx(t_b, rel=1e-14)
        assert e[name].thrust_vac == e[name].thrust                # no pressure term
    assert e["stage1"].mdot == pytest.approx(95550.0 / 261.0, rel=1e-14)


def test_delta3_environment_target_and_phases():
    m = load_mission(DELTA3)
    assert (m.planet.mu, m.planet.radius, m.planet.omega) == (3.986012e14, 6378145.0, 7.29211585e-5)
    assert m.atmosphere.rho0 == 1.225 and m.atmosphere.scale_height == 7200.0
    assert m.vehicle.reference_area == pytest.approx(4.0 * math.pi, rel=1e-16)
    assert m.vehicle.cd == 0.5 and m.vehicle.payload_mass == 4164.0
    assert (m.physics.gravity, m.physics.atmosphere, m.physics.aero) == ("spherical", "exponential",
                                                                         "constant")
    assert m.physics.wind is False and m.physics.thrust_at_altitude is False
    assert m.launch.latitude == pytest.approx(math.radians(28.5), rel=1e-15)
    assert m.launch.longitude == 0.0 and m.launch.altitude == 0.0
    t = m.target
    assert t.kind == "elements" and t.a == pytest.approx(24361140.0, rel=1e-15) and t.e == 0.7308
    assert t.i == pytest.approx(math.radians(28.5), rel=1e-15)
    assert t.raan == pytest.approx(math.radians(269.8), rel=1e-15)
    assert t.argp == pytest.approx(math.radians(130.5), rel=1e-15)
    assert m.phase_names == ["phase1", "phase2", "phase3", "phase4"]
    assert [p.duration for p in m.phases] == [75.2, 75.2, 110.6, None]
    assert m.phase("phase2").drop == ["solids_6"] and m.phase_index("phase4") == 3
    assert m.phase("phase4").duration_max == 700.0
    with pytest.raises(KeyError, match="phase5"):
        m.phase("phase5")


def test_delta3_propellant_schedule():
    """Stage 1 burns across phases 1-3: what it burns early is gone later (hand calculation)."""
    m = load_mission(DELTA3)
    s = propellant_schedule(m)
    md1 = 95550.0 / 261.0
    assert s[1].start["stage1"] == pytest.approx(95550.0 - 75.2 * md1, rel=1e-13)
    assert s[2].start["stage1"] == pytest.approx(95550.0 - 150.4 * md1, rel=1e-13)
    assert s[2].end_min["stage1"] == pytest.approx(0.0, abs=1e-8)
    assert "solids_6" not in s[1].start and "stage1" not in s[3].start     # dropped
    assert all(x.exact for x in s[:3]) and not s[3].exact
    # masses: yapss/GPOPS-II bookkeeping, m0 - 6 rho_s - (tau_s/tau_1) rho_1 - 6 phi_s, ...
    assert s[0].mass_start == pytest.approx(301454.0)
    assert s[1].mass_start == pytest.approx(301454.0 - 6 * 19290.0 - 75.2 / 261.0 * 95550.0)
    assert s[2].mass_start == pytest.approx(s[1].mass_start - 3 * 19290.0 - 75.2 / 261 * 95550.0)
    assert s[3].mass_start == pytest.approx(19300.0 + 4164.0)
    assert s[3].mass_end_min == pytest.approx(2480.0 + 4164.0)
    assert (s[3].duration_min, s[3].duration_max) == (0.0, pytest.approx(700.0, rel=1e-14))


def test_seed_two_stage():
    m = load_mission(SEED)
    s1, s2 = m.vehicle.engines["stage1"], m.vehicle.engines["stage2"]
    f_vac = 2.8e6 + 4.5 * 101325.0                                     # seed eq. 10 at p = 0
    assert s1.thrust_vac == pytest.approx(f_vac, rel=1e-15)
    t_b1 = 180000.0 * 9.80665 * 304.0 / f_vac                           # m_p / mdot = 164.81 s
    assert s1.burn_time == pytest.approx(t_b1, rel=1e-14) and abs(t_b1 - 164.811) < 1e-3
    assert s2.burn_time == pytest.approx(40000.0 * 9.80665 * 345.0 / 450e3, rel=1e-14)
    assert m.phase("stage1").duration_max == pytest.approx(t_b1, rel=1e-14)   # derived default
    assert m.phase("stage2").duration_max == pytest.approx(s2.burn_time, rel=1e-14)
    assert m.phase("staging").kind == "coast" and m.phase("staging").duration == 3.0
    assert m.phase("staging").drop == ["stage1"]
    assert m.vehicle.gross_mass == 242000.0 and m.vehicle.reference_area == 10.52
    assert m.vehicle.nose_radius == 0.5
    assert m.launch.latitude == pytest.approx(math.radians(39.53), rel=1e-15)
    assert m.launch.longitude == pytest.approx(math.radians(-119.81), rel=1e-15)
    assert m.launch.altitude == 1373.0
    assert m.planet.radius == C.WGS84_A and m.planet.mu == C.WGS84_MU     # defaults
    assert m.atmosphere.scale_height == 7300.0
    t = m.target
    assert (t.kind, t.altitude, t.e) == ("circular", 185e3, 0.0)
    assert t.a == C.WGS84_A + 185e3 and t.i == pytest.approx(math.pi / 2, rel=1e-15)
    c = m.constraints
    assert c.max_axial_accel == pytest.approx(6 * 9.80665, rel=1e-15)
    assert c.max_q_alpha == pytest.approx(150e3 * math.pi / 180, rel=1e-15)   # Pa rad
    assert c.burnout_alpha_max == {"stage1": pytest.approx(math.radians(5.0), rel=1e-15)}
    (st,) = c.stability
    assert (st.phase, st.tau, st.lcp_over_lg, st.w_max) == ("stage1", 2.0, 0.3, 1.0)
    assert st.delta_max == pytest.approx(math.radians(6.0), rel=1e-15)
    assert m.physics.aero == "analytic" and m.physics.thrust_at_altitude is True
    assert m.grid.segments == {"staging": 2}


@pytest.mark.parametrize("path", [DELTA3, SEED])
def test_round_trip(path):
    m = load_mission(path)
    d = mission_to_dict(m)
    json.dumps(d)                                   # serialisable for results
    m2 = mission_from_dict(d, source=m.source)

    def close(a, b):
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(close(a[k], b[k]) for k in a)
        if isinstance(a, list):
            return len(a) == len(b) and all(close(x, y) for x, y in zip(a, b))
        if isinstance(a, float):
            return a == pytest.approx(b, rel=1e-14, abs=1e-300)
        return a == b
    assert close(asdict(m), asdict(m2))


# ------------------------------------------------------------------------------------------------
# Bad input
# ------------------------------------------------------------------------------------------------

BASE = {
    "mission": {"name": "t"},
    "launch": {"latitude_deg": 28.5, "longitude_deg": -80.0},
    "target": {"kind": "circular", "altitude_km": 200.0, "i_deg": 30.0},
    "vehicle": {"reference_area_m2": 10.0, "payload_kg": 1000.0, "engines": [
        {"name": "stage1", "propellant_kg": 1e5, "dry_kg": 1e4, "thrust_N": 2e6, "isp_s": 300.0},
        {"name": "stage2", "propellant_kg": 2e4, "dry_kg": 2e3, "thrust_N": 2e5, "isp_s": 340.0},
    ]},
    "phases": [
        {"name": "burn1", "engines": ["stage1"]},
        {"name": "coast", "kind": "coast", "drop": ["stage1"], "duration_s": 3.0},
        {"name": "burn2", "engines": ["stage2"]},
    ],
}


def base():
    return copy.deepcopy(BASE)


def test_base_is_valid():
    m = mission_from_dict(base())
    assert m.phase("burn1").duration_max == pytest.approx(m.engine("stage1").burn_time)


def _set(d, path, value):
    """_set(d, "vehicle.engines.1.isp_s", v); value DELETE removes the key."""
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    for k in keys[:-1]:
        d = d[k]
    if value is DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value


class _Delete:
    """Marks a key to delete; a fixed repr keeps the test ids the same in every process (pytest-xdist)."""
    def __repr__(self):
        return "DELETE"


DELETE = _Delete()

# (edit path, new value, substrings every message must contain)
BAD = [
    ("vehicle.engines.1.isp_s", "300", ["vehicle.engines[1].isp_s", "'300'", "a number", "in s"]),
    ("vehicle.engines.0.isp_s", math.nan, ["vehicle.engines[0].isp_s", "finite"]),
    ("vehicle.engines.0.thrust_N", True, ["vehicle.engines[0].thrust_N", "True", "a number"]),
    ("vehicle.engines.0.propellant_kg", -5.0, ["vehicle.engines[0].propellant_kg", "-5.0",
                                               "in kg", "> 0"]),
    ("vehicle.engines.1.dry_kg", -1, ["vehicle.engines[1].dry_kg", "-1", ">= 0"]),
    ("vehicle.engines.1.name", "stage1", ["vehicle.engines[1].name", "'stage1'", "unique"]),
    ("vehicle.engines.1.name", "stage 2", ["vehicle.engines[1].name", "'stage 2'", "letter"]),
    ("vehicle.engines.0.count", 1.5, ["vehicle.engines[0].count", "an integer"]),
    ("vehicle.engines.0.isp", 300.0, ["vehicle.engines[0].isp", "unknown key",
                                      "did you mean 'isp_s'"]),
    ("vehicle.engines.0.isp_s", DELETE, ["vehicle.engines[0].isp_s", "missing", "in s"]),
    ("vehicle.payload_kg", DELETE, ["vehicle.payload_kg", "missing", "kg"]),
    ("vehicle.engines", [], ["vehicle.engines = []", "at least one engine"]),
    ("vehicle.colour", "red", ["vehicle.colour", "unknown key", "allowed"]),
    ("vehical", {}, ["vehical", "unknown key", "did you mean 'vehicle'"]),
    ("launch", DELETE, ["launch", "missing"]),
    ("launch.latitude_deg", 91.0, ["launch.latitude_deg", "91.0", "[-90, 90]", "deg"]),
    ("launch.latitude_deg", -90.5, ["launch.latitude_deg", "[-90, 90]"]),
    ("launch.longitude_deg", DELETE, ["launch.longitude_deg", "missing"]),
    ("launch.lattitude_deg", 3.0, ["launch.lattitude_deg", "did you mean 'latitude_deg'"]),
    ("mission.name", DELETE, ["mission.name", "missing"]),
    ("mission.type", "orbit", ["mission.type", "'orbit'", "'ascent'"]),
    ("physics", {"gravity": "j3"}, ["physics.gravity", "'j3'", "did you mean 'j2'"]),
    ("physics", {"atmosphere": "us76"}, ["physics.atmosphere", "'exponential'", "'msis'"]),
    ("physics", {"wind": "yes"}, ["physics.wind", "'yes'", "true or false"]),
    ("target", {"kind": "elements", "a_km": 7000.0, "e": 1.0},
     ["target.e", "1.0", "[0, 1)"]),
    ("target", {"kind": "elements", "e": 0.1}, ["target.a_km", "missing"]),
    ("target", {"kind": "elements", "a_km": 7000.0, "e": 0.5},
     ["target.a_km", "7000.0", "perigee", "inside the planet"]),
    ("target", {"kind": "circular", "i_deg": 30.0}, ["target.altitude_km", "missing", "km"]),
    ("target", {"kind": "circular", "altitude_km": 200.0}, ["target.i_deg", "missing", "deg"]),
    ("target", {"kind": "circular", "altitude_km": 200.0, "i_deg": 30.0, "e": 0.0},
     ["target.e", "unknown key for kind = 'circular'"]),
    ("target", {"altitude_km": 200.0}, ["target.kind", "missing", "'elements'"]),
    ("target", {"kind": "hyperbolic"}, ["target.kind", "'hyperbolic'", "'circular'"]),
    ("target.i_deg", 181.0, ["target.i_deg", "[0, 180]"]),
    ("phases.0.engines", ["stge1"], ["phases[0].engines", "'stge1'", "did you mean 'stage1'"]),
    ("phases.0.engines", "stage1", ["phases[0].engines", "'stage1'", "a list of engine names"]),
    ("phases.0.engines", ["stage1", "stage1"], ["phases[0].engines", "each engine listed once"]),
    ("phases.1.name", "burn1", ["phases[1].name", "'burn1'", "unique"]),
    ("phases.1.engines", ["stage2"], ["phases[1].engines", "no engines in coast phase"]),
    ("phases.1.duration_s", DELETE, ["phases[1].duration_s", "missing", "coast"]),
    ("phases.2.engines", DELETE, ["phases[2].engines", "missing", "burn phase 'burn2'"]),
    ("phases.2.engines", ["stage1"], ["phases[2].engines", "dropped", "'coast'"]),
    ("phases.1.drop", ["stage2"], ["phases[1].drop", "burnt in an earlier phase"]),
    ("phases.0.kind", "boost", ["phases[0].kind", "'boost'", "'burn'"]),
    ("phases.0.duration_s", 1000.0, ["phases[0].duration_s", "1000.0", "'stage1'", "kg"]),
    ("phases.0.duration_max_s", 1000.0, ["phases[0].duration_max_s", "1000.0", "burnout"]),
    ("phases.0.duration_min_s", 1000.0, ["phases[0].duration_min_s", "1000.0", "burnout"]),
    ("phases.1.duration_max_s", 10.0, ["phases[1].duration_max_s", "not allowed with duration_s"]),
    ("phases.0.duration_s", -1.0, ["phases[0].duration_s", "-1.0", "> 0"]),
    ("phases.0.dration_s", 10.0, ["phases[0].dration_s", "did you mean 'duration_s'"]),
    ("constraints", {"max_axial_g": 0.0}, ["constraints.max_axial_g", "0.0", "> 0", "g0"]),
    ("constraints", {"max_q_alpha_kPa_deg": "150"}, ["constraints.max_q_alpha_kPa_deg", "'150'"]),
    ("constraints", {"min_altitude_m": "of"}, ["constraints.min_altitude_m", "'of'", "\"off\""]),
    ("constraints", {"burnout_alpha_max_deg": {"burn3": 5.0}},
     ["constraints.burnout_alpha_max_deg.burn3", "did you mean"]),
    ("constraints", {"burnout_alpha_max_deg": {"coast": 5.0}},
     ["constraints.burnout_alpha_max_deg.coast", "coast"]),
    ("constraints", {"burnout_alpha_max_deg": {"burn1": 95.0}},
     ["constraints.burnout_alpha_max_deg.burn1", "95.0", "[0, 90]"]),
    ("constraints", {"stability": [{"phase": "burn9", "tau_s": 2.0, "delta_max_deg": 6.0,
                                    "lcp_over_lg": 0.3}]},
     ["constraints.stability[0].phase", "'burn9'", "phases are"]),
    ("constraints", {"stability": [{"phase": "burn1", "delta_max_deg": 6.0, "lcp_over_lg": 0.3}]},
     ["constraints.stability[0].tau_s", "missing", "in s"]),
    ("grid", {"num_segments": 2.5}, ["grid.num_segments", "2.5", "an integer"]),
    ("grid", {"transcription": "gauss-lobatto", "order": 4}, ["grid.order", "odd"]),
    ("grid", {"segments": {"coats": 2}}, ["grid.segments.coats", "did you mean 'coast'"]),
    ("grid", {"refine": [10, 0]}, ["grid.refine", ">= 1"]),
    ("optimizer", {"name": "snopt"}, ["optimizer.name", "'snopt'", "'ipopt'"]),
    ("optimizer", {"options": {"nested": {"a": 1}}}, ["optimizer.options.nested"]),
    ("msis", {"date": "yesterday"}, ["msis.date", "'yesterday'", "ISO 8601"]),
    ("wind", {"file": "no_such_wind.csv"}, ["wind.file", "no_such_wind.csv", "existing"]),
]


@pytest.mark.parametrize("path, value, needles", BAD, ids=[f"{p}={v!r}"[:60] for p, v, _ in BAD])
def test_bad_input_one_clear_error(path, value, needles):
    d = base()
    _set(d, path, value)
    with pytest.raises(MissionError) as err:
        mission_from_dict(d, source="bad.toml")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"bad.toml: {needles[0]}"), msg       # the key path comes first
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"


def test_engine_never_burnt():
    d = base()
    d["vehicle"]["engines"].append({"name": "kick", "propellant_kg": 100.0, "dry_kg": 10.0,
                                    "thrust_N": 1e3, "isp_s": 290.0})
    with pytest.raises(MissionError, match=r"vehicle\.engines\[2\].*'kick' is not burnt"):
        mission_from_dict(d)


def test_drop_twice():
    d = base()
    d["phases"][2]["drop"] = ["stage1"]
    with pytest.raises(MissionError, match=r"phases\[2\]\.drop.*'stage1' was dropped .* 'coast'"):
        mission_from_dict(d)


def test_mission_error_is_value_error():
    assert issubclass(MissionError, ValueError)


def test_min_altitude_off_and_msis_datetime():
    d = base()
    d["constraints"] = {"min_altitude_m": "off"}
    from datetime import datetime
    d["msis"] = {"date": datetime(2010, 1, 2, 3, 4, 5)}             # TOML date-time literal
    m = mission_from_dict(d)
    assert m.constraints.min_altitude is None and m.msis.date == "2010-01-02T03:04:05"


def test_engine_burning_in_two_phases():
    """A restartable stage: the second burn's maximum is what the first (fixed) burn left."""
    d = base()
    d["phases"] = [
        {"name": "burn1", "engines": ["stage1"], "duration_s": 100.0},
        {"name": "coast", "kind": "coast", "duration_s": 10.0},
        {"name": "burn1b", "engines": ["stage1"]},
        {"name": "burn2", "engines": ["stage2"], "drop": ["stage1"], "duration_min_s": 5.0},
    ]
    m = mission_from_dict(d)
    e1 = m.engine("stage1")
    assert m.phase("burn1b").duration_max == pytest.approx(e1.burn_time - 100.0, rel=1e-14)
    s = propellant_schedule(m)
    assert s[2].start["stage1"] == pytest.approx(1e5 - 100.0 * e1.mdot, rel=1e-14)
    assert s[2].end_min["stage1"] == 0.0 and s[2].end_max["stage1"] == s[2].start["stage1"]
    assert s[3].duration_min == 5.0
    # the second burn of stage 2 would now overrun: a fixed 100 s first burn + 1000 s
    d["phases"][2]["duration_s"] = e1.burn_time - 99.0
    with pytest.raises(MissionError, match=r"phases\[2\]\.duration_s.*'stage1'"):
        mission_from_dict(d)


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "typo.toml"
    bad.write_text(DELTA3.read_text().replace("isp_s = 467.21311371054946", "isp_s = \"467\""))
    with pytest.raises(MissionError) as err:
        load_mission(bad)
    assert str(err.value).startswith(f"{bad}: vehicle.engines[3].isp_s = '467': expected a number")
    broken = tmp_path / "broken.toml"
    broken.write_text("[mission\nname = 1\n")
    with pytest.raises(MissionError, match=r"broken\.toml: not valid TOML"):
        load_mission(broken)
    with pytest.raises(MissionError, match=r"nothere\.toml: mission file not found"):
        load_mission(tmp_path / "nothere.toml")


def test_wind_file_relative_to_mission_file(tmp_path):
    (tmp_path / "wind.csv").write_text("altitude_km,speed_m_s,direction_deg\n0,5,270\n1,6,275\n2,8,280\n3,9,285\n")
    d = base()
    d["wind"] = {"file": "wind.csv"}
    m = mission_from_dict(d, source=str(tmp_path / "m.toml"))
    assert m.wind.file == str(tmp_path / "wind.csv")


DOC = Path(__file__).resolve().parents[1] / "docs" / "mission-file.md"


def test_doc_example_loads_and_every_key_is_documented():
    import re
    from mdo_ascent.mission import _toml as tomllib      # tomllib, or tomli on Python 3.10
    text = DOC.read_text()
    (example,) = re.findall(r"```toml\n(.*?)```", text, re.S)
    m = mission_from_dict(tomllib.loads(example))
    assert m.phase("burn1").duration_max == pytest.approx(m.engine("stage1").burn_time)
    d = base()
    d["constraints"] = {"max_lateral_g": 1.0, "max_q_kPa": 50.0, "max_heat_flux_kW_m2": 100.0,
                        "w_zero_at_burnout": True}
    keys = set()
    for mission in (load_mission(DELTA3), load_mission(SEED), mission_from_dict(d)):
        def walk(x, parent=None):
            if isinstance(x, dict):
                for k, v in x.items():
                    if parent == "optimizer" and k == "options":
                        keys.add(k)                 # the optimizer's own option names (IPOPT's), not the file's
                        continue
                    if not k.startswith("burn") and k not in ("stage1", "staging"):   # phase names
                        keys.add(k)
                    walk(v, k)
            elif isinstance(x, list):
                for v in x:
                    walk(v)
        walk(mission_to_dict(mission))
    missing = sorted(k for k in keys
                     if not any(form in text for form in (f"`{k}`", f"[{k}]", f".{k}]]", f"[{k}]]")))
    assert not missing, f"keys not in docs/mission-file.md: {missing}"
