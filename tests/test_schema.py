"""The mission file's JSON Schema (mdo_ascent.mission.schema): the shipped schema file and docs/mission-file.md
are what the models generate, the schema accepts every shipped mission file and rejects bad ones as the loader
does, and the file models' defaults are the SI dataclasses' defaults."""
import ast
import copy
import dataclasses
import inspect
import json
import math
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from mdo_ascent import mission as M
from mdo_ascent.mission import _toml as tomllib
from mdo_ascent.mission import ascent as A
from mdo_ascent.mission import common, docs
from mdo_ascent.mission import reentry as R
from mdo_ascent.mission._types import si
from mdo_ascent.mission.files import _resolve_extends

from .test_mission import DELETE, _set

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.toml"))
SCHEMA_PATH = ROOT / "mdo_ascent" / "data" / "mission.schema.json"
REGENERATE = "regenerate with `python -m mdo_ascent.mission.docs`"


def test_shipped_schema_file_is_current():
    assert SCHEMA_PATH.read_text() == docs.schema_text(), f"{SCHEMA_PATH} is stale: {REGENERATE}"


def test_mission_file_docs_are_current():
    doc = ROOT / docs.DOC_FILE
    assert doc.read_text() == docs.mission_file_markdown(), f"{doc} is stale: {REGENERATE}"


def test_docs_have_a_row_for_every_key():
    text = docs.mission_file_markdown()
    schema = M.mission_json_schema()
    for name, d in schema["$defs"].items():
        if name in ("AscentFile", "ReentryFile"):         # their keys are the tables: a section each
            continue
        for key, prop in d.get("properties", {}).items():
            assert f"| `{key}` |" in text, f"{name}.{key} not in the generated docs"
            assert prop.get("description"), f"{name}.{key} has no description (a docstring under the field)"


def test_kinds_and_bad_kind():
    ascent, reentry, either = (M.mission_json_schema(k) for k in ("ascent", "reentry", None))
    assert ascent["title"] == "AscentFile" and reentry["title"] == "ReentryFile"
    assert either["then"] == {"$ref": "#/$defs/ReentryFile"} and either["else"] == {"$ref": "#/$defs/AscentFile"}
    isp = ascent["$defs"]["EngineTable"]["properties"]["isp_s"]
    assert (isp["units"], isp["exclusiveMinimum"], isp["maximum"]) == ("s", 0, 1e4)
    assert isp["description"].endswith("Units: s. Range: (0, 10000].")
    either["title"] = "changed"                           # a copy: the next call is unchanged
    assert M.mission_json_schema()["title"] == "mdo_ascent mission file"
    with pytest.raises(ValueError, match="kind = 'orbit'"):
        M.mission_json_schema("orbit")


def test_a_field_docstring_is_its_description():
    """The text under a field is its description (then what Key appends); here read from the source directly."""
    tree = ast.parse(inspect.getsource(A.EngineTable))
    body = tree.body[0].body
    at = next(i for i, s in enumerate(body) if isinstance(s, ast.AnnAssign) and s.target.id == "isp_s")
    doc = inspect.cleandoc(body[at + 1].value.value)
    assert doc and A.EngineTable.model_fields["isp_s"].description in (None, doc)
    isp = M.mission_json_schema("ascent")["$defs"]["EngineTable"]["properties"]["isp_s"]
    assert isp["description"] == " ".join(doc.split()) + " Units: s. Range: (0, 10000]."
    assert A.EngineTable.model_fields["isp_s"].description == doc
    # inherited: ReentryHead's name is MissionHead's; an explicit description (the reentry `type`) is kept
    head = M.mission_json_schema("reentry")["$defs"]["ReentryHead"]["properties"]
    assert head["name"]["description"] == R.ReentryHead.model_fields["name"].description == \
        common.MissionHead.model_fields["name"].description == "Mission name (results, plots)."
    assert head["type"]["description"] == '`"reentry"` (required).'


_LAZY = """
import inspect, json, sys
reads = []                      # every reading of a mission module's source (inspect.getsource or pydantic's)
real_findsource = inspect.findsource
def findsource(obj, *args, **kwargs):
    module = obj.f_globals.get("__name__") if inspect.isframe(obj) else getattr(obj, "__module__", None)
    module = obj.__name__ if inspect.ismodule(obj) else module
    if str(module).startswith("mdo_ascent"):
        reads.append(str(module))
    return real_findsource(obj, *args, **kwargs)
inspect.findsource = findsource
from pydantic._internal import _docs_extraction, _fields
def extract(cls, *args, **kwargs):
    raise AssertionError(f"pydantic reads the docstrings of {cls.__name__}")
_docs_extraction.extract_docstrings_from_cls = _fields.extract_docstrings_from_cls = extract

import mdo_ascent.mission as M
from mdo_ascent.mission import ascent, docs, schema
from mdo_ascent.mission._types import MissionModel
assert not reads, reads
assert "use_attribute_docstrings" not in MissionModel.model_config, MissionModel.model_config
assert ascent.EngineTable.model_fields["isp_s"].description is None
M.load_mission(sys.argv[1])                      # the models are built (validators, core schemas) before
M.load_reentry_mission(sys.argv[2])
assert not reads, reads
engine = ascent.EngineTable.model_json_schema()    # one table's own schema has its descriptions too
doc = " ".join(ascent.EngineTable.model_fields["isp_s"].description.split())
assert reads and doc and engine["properties"]["isp_s"]["description"] == doc + " Units: s. Range: (0, 10000]."
first = docs.schema_text()                          # then the whole file's (the other tables described now)
n = len(reads)
schema._schema.cache_clear()                     # a second generation: the sources are not read again
second = docs.schema_text()
assert len(reads) == n and second == first, (reads, n)
M.load_mission(sys.argv[1])
print(json.dumps(first))
"""


def test_import_does_not_read_docstrings():
    """Importing the mission models reads no class source (use_attribute_docstrings did, at class creation: a
    startup cost); the first schema does, once, and is the shipped one even after loading built the models."""
    out = subprocess.run([sys.executable, "-c", _LAZY, str(SEED), str(SHUTTLE)], capture_output=True, text=True,
                         check=False, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == SCHEMA_PATH.read_text()


def _data(path):
    """A shipped file as the schema sees it: `extends` resolved (the file alone is a partial mission)."""
    return _resolve_extends(tomllib.loads(path.read_text()), str(path))


@pytest.fixture(scope="module")
def validator():
    schema = M.mission_json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.name for p in PROBLEMS])
def test_schema_accepts_every_shipped_mission(validator, path):
    assert path.read_text().startswith("#:schema ../mdo_ascent/data/mission.schema.json\n")
    errors = [e.message for e in validator.iter_errors(_data(path))]
    assert not errors, errors
    assert M.load_mission(path).name                      # and the loader reads it past the #:schema line


SEED = ROOT / "problems" / "seed_two_stage.toml"
SHUTTLE = ROOT / "problems" / "shuttle_reentry.toml"


def _edit(path, keys, value):
    d = _data(path)
    _set(d, ".".join(map(str, keys)), DELETE if value is None else value)
    return d


BAD = [   # (file, key path, new value or None to delete, what the loader's message names)
    (SEED, ("vehicle", "engines", 0, "isp"), 300.0, "vehicle.engines[0].isp: unknown key (did you mean 'isp_s'?)"),
    (SEED, ("vehicle", "engines", 1, "isp_s"), "300", "vehicle.engines[1].isp_s = '300': expected a number"),
    (SEED, ("vehicle", "engines", 1, "count"), 2.5, "vehicle.engines[1].count = 2.5: expected an integer"),
    (SEED, ("physics", "wind"), "yes", "physics.wind = 'yes': expected true or false"),
    (SEED, ("launch", "latitude_deg"), 91.0, "launch.latitude_deg = 91.0: expected a latitude in deg, in [-90, 90]"),
    (SEED, ("grid", "num_segments"), 0, "grid.num_segments = 0: expected a number of segments per phase, in [1, "),
    (SEED, ("optimizer", "name"), "snopt", "optimizer.name = 'snopt': expected the optimizer: one of 'ipopt'"),
    (SEED, ("target", "kind"), "hyperbolic", "target.kind = 'hyperbolic': expected the target kind: one of"),
    (SEED, ("target", "e"), 0.0, "target.e: unknown key for kind = 'circular'"),
    (SEED, ("vehicle", "payload_kg"), None, "vehicle.payload_kg: missing; expected a payload mass in kg"),
    (SEED, ("launch",), None, "launch: missing; expected a table [launch] with latitude_deg, longitude_deg"),
    (SEED, ("constraints", "min_altitude_m"), "of", "constraints.min_altitude_m = 'of': expected a number"),
    (SHUTTLE, ("entry", "flight_path_angle_deg"), -90.0, "entry.flight_path_angle_deg = -90.0: expected a "
                                                          "flight-path angle in deg, in (-90, 90)"),
    (SHUTTLE, ("vehicle", "cl_coeffs"), None, "vehicle.cl_coeffs: missing"),
    (SHUTTLE, ("vehicle", "cd_coeffs"), [], "vehicle.cd_coeffs = []: expected a non-empty list of finite numbers"),
    (SHUTTLE, ("objective", "kind"), "range", "objective.kind = 'range': expected the objective: one of"),
    (SHUTTLE, ("mission", "type"), None, "mission.type = '(missing)': expected \"reentry\" for a reentry mission"),
    (SHUTTLE, ("model", "states"), 3, "model.states = 3: expected a string: the reentry state variables"),
]


@pytest.mark.parametrize("path, keys, value, message", BAD, ids=[".".join(map(str, b[1])) for b in BAD])
def test_schema_rejects_what_the_loader_rejects(validator, path, keys, value, message):
    d = _edit(path, keys, value)
    assert not validator.is_valid(d), f"the schema accepts {keys} = {value!r}"
    from_dict = M.reentry_mission_from_dict if path == SHUTTLE else M.mission_from_dict
    with pytest.raises(M.MissionError) as err:
        from_dict(copy.deepcopy(d), source="x.toml")
    assert str(err.value).startswith(f"x.toml: {message}"), str(err.value)


def test_off_is_the_only_word_for_no_minimum_altitude(validator):
    assert validator.is_valid(_edit(SEED, ("constraints", "min_altitude_m"), "off"))
    assert M.mission_from_dict(_edit(SEED, ("constraints", "min_altitude_m"), "off")).constraints.min_altitude is None


DEFAULTS = [   # (file model, SI dataclass, required values)
    (common.PlanetTable, M.Planet, {}), (common.PhysicsTable, M.Physics, {}),
    (common.AtmosphereTable, M.ExponentialAtmosphere, {}), (common.MsisTable, M.MsisOptions, {}),
    (A.WindTable, M.WindOptions, {}), (common.GridTable, M.Grid, {}), (common.OptimizerTable, M.Optimizer, {}),
    (A.AeroSurrogateTable, M.AeroSurrogateOptions, {}), (A.WindSurrogateTable, M.WindSurrogateOptions, {}),
    (A.AdaptiveTable, M.AdaptiveOptions, {}), (A.ConstraintsTable, M.Constraints, {}),
    (A.LevelTable, M.FidelityLevel, {"name": "x"}), (A.PhaseTable, M.Phase, {"name": "x", "engines": ["e"]}),
    (R.ControlsTable, M.EntryControls, {}), (R.TimeTable, M.EntryTime, {}), (R.GuessTable, M.EntryGuess, {}),
    (R.HeatingTable, M.EntryHeating, {}), (R.TerminalTable, M.TerminalState, {}),
    (R.EntryConstraintsTable, M.EntryConstraints, {}), (R.ModelTable, M.ReentryMission, {}),
]


@pytest.mark.parametrize("table, cls, given", DEFAULTS, ids=[d[0].__name__ for d in DEFAULTS])
def test_file_defaults_are_the_dataclass_defaults(table, cls, given):
    """A default is stated twice (the file model in file units, the dataclass in SI): they must agree."""
    values = si(table(**given))
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for attr, value in values.items():
        if attr in given:
            continue
        f = fields[attr]
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if isinstance(value, float):
            assert math.isclose(value, default, rel_tol=1e-15, abs_tol=0.0), (attr, value, default)
        elif isinstance(value, list) and value and isinstance(value[0], float):
            assert value == pytest.approx(default, rel=1e-15), (attr, value, default)
        else:
            assert value == default, (attr, value, default)


# ---- the command: mdo-ascent schema ------------------------------------------------------------------------

def test_schema_command_prints_the_shipped_schema(capsys):
    from mdo_ascent import cli
    assert cli.main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def test_schema_command_kind_reentry_rejects_an_ascent_file(capsys):
    from mdo_ascent import cli
    assert cli.main(["schema", "--kind", "reentry"]) == 0
    schema = json.loads(capsys.readouterr().out)
    jsonschema.validate(_data(ROOT / "problems" / "shuttle_reentry.toml"), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(_data(ROOT / "problems" / "seed_two_stage.toml"), schema)


def test_schema_command_out_never_replaces_a_file_unasked(tmp_path, capsys):
    from mdo_ascent import cli
    out = tmp_path / "mission.schema.json"
    out.write_text("mine", encoding="utf-8")
    assert cli.main(["schema", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_text(encoding="utf-8") == "mine"
    assert cli.main(["schema", "--out", str(out), "--force"]) == 0
    assert json.loads(out.read_text(encoding="utf-8")) == json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
