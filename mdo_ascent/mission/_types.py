"""The building blocks of the mission-file models: one base model with the schema's policy, the strict key
types (`Finite`, `Int`, `Text`, `Name`, `Flag`, `Names`; choices are ``Literal``) and one factory per kind of
key (`number`, `integer`, `text`, `name`, `flag`, `choice`, `names`, `table`, `tables`), used as

    isp_s: Finite = number("a vacuum specific impulse in s", "s", gt=0, le=1e4, attr="isp_vac")

with the field's docstring below it (its description in the JSON Schema, read from the source when a
schema is first generated: `describe_fields`).

Each factory returns a pydantic ``Field`` (default, range) whose ``json_schema_extra`` is a `Key`. The Key
holds what pydantic does not: the wording of the error messages (``what``), the SI conversion (the `model`
dataclass attribute ``attr`` and the factor ``scale``: SI value = file value * scale), and, called by pydantic
while it writes the JSON Schema, it adds ``units`` and appends the units and range to the description.
`si` and `file_values` convert a validated table to dataclass keywords and back.
"""
from __future__ import annotations

import ast
import functools
import inspect
import sys
import types
import typing
from typing import Annotated, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, Strict
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_]*$"


def fmt(x):
    """A number as the messages write it (``1e+06``, ``0.5``), anything else as its repr."""
    return f"{x:g}" if isinstance(x, (int, float)) and not isinstance(x, bool) else repr(x)


def range_text(ge=None, gt=None, le=None, lt=None, fmt=fmt):
    """``[a, b]``, ``(a, b]``, ``> a``, ``<= b``, or "" (the messages' and the docs' notation)."""
    lo, hi = (gt if gt is not None else ge), (lt if lt is not None else le)
    if lo is not None and hi is not None:
        return f"{'(' if gt is not None else '['}{fmt(lo)}, {fmt(hi)}{')' if lt is not None else ']'}"
    if lo is not None:
        return f"{'>' if gt is not None else '>='} {fmt(lo)}"
    if hi is not None:
        return f"{'<' if lt is not None else '<='} {fmt(hi)}"
    return ""


def fmt_exact(x):
    """A bound in full, for the schema and the docs (`fmt` rounds 4294967295 to 4.29497e+09)."""
    if isinstance(x, int):
        return str(x)
    return next(t for p in (6, 10, 12, 15, 17) if float(t := f"{x:.{p}g}") == x)


def schema_range(schema):
    """The range of a JSON Schema property (or of the first branch of an ``anyOf`` that has one)."""
    for branch in [schema] + schema.get("anyOf", []):
        text = range_text(branch.get("minimum"), branch.get("exclusiveMinimum"), branch.get("maximum"),
                          branch.get("exclusiveMaximum"), fmt=fmt_exact)
        if text:
            return text
    return ""


class Key:
    """What pydantic does not know about a key: message wording and SI conversion (see the module docstring).

    A Key is the field's ``json_schema_extra`` (called by pydantic, it adds ``units`` and appends the units and
    range to the description). ``kind`` is "float", "int", "str", "name", "bool", "choice", "names", "list",
    "pair", "table" or "tables" (an array of tables); ``overrides`` maps a pydantic error type (``missing``,
    ``too_short``, ...) to the expected text for that error."""
    __slots__ = ("what", "kind", "attr", "scale", "range", "units", "choices", "overrides", "none")

    def __init__(self, what, kind, attr=None, scale=1.0, range="", units=None, overrides=None, none=None):
        self.what, self.kind, self.attr, self.scale = what, kind, attr, scale
        self.range, self.units, self.choices, self.overrides = range, units, (), dict(overrides or {})
        self.none = none            # the file's word for None (min_altitude_m = "off"), if any

    def expected(self):
        """The expected-value text of the messages (the old key tables' wording)."""
        if self.kind == "choice":
            return f"{self.what}: one of " + ", ".join(repr(c) for c in self.choices)
        rng = f"in {self.range}" if self.range[:1] in "[(" and self.range else self.range
        return ", ".join(p for p in (self.what, rng) if p)

    def __call__(self, schema):
        """json_schema_extra: ``units``, and the units and range appended to the field's description."""
        if self.units:
            schema["units"] = self.units
        rng = schema_range(schema)
        notes = [f"Units: {self.units}." if self.units else "", f"Range: {rng}." if rng else ""]
        text = " ".join(p for p in [" ".join(schema.get("description", "").split())] + notes if p)
        if text:
            schema["description"] = text
        if "default" in schema and schema["default"] is None:      # an optional key: TOML has no null
            del schema["default"]
        if "anyOf" in schema:                                       # Optional[...]: null is the `none` word
            schema["anyOf"] = [s if s.get("type") != "null" else {"const": self.none, "type": "string"}
                               for s in schema["anyOf"] if s.get("type") != "null" or self.none]


def key_of(metadata) -> Optional[Key]:
    """The Key among Annotated metadata (itself, or a Field's json_schema_extra)."""
    for m in metadata:
        if isinstance(m, Key):
            return m
        if isinstance(m, FieldInfo) and isinstance(m.json_schema_extra, Key):
            return m.json_schema_extra
    return None


def unwrap(ann):
    """(origin, args, Key, bare annotation) of an annotation, looking through Annotated and Optional."""
    key = None
    if typing.get_origin(ann) is typing.Annotated:
        key = key_of(ann.__metadata__)
        ann = typing.get_args(ann)[0]
    origin, args = typing.get_origin(ann), typing.get_args(ann)
    if origin in (typing.Union, types.UnionType) and len(args) == 2 and type(None) in args:
        _, _, inner, ann = unwrap(next(a for a in args if a is not type(None)))
        key = key or inner
        origin, args = typing.get_origin(ann), typing.get_args(ann)
    if key is not None and key.kind == "choice" and origin is Literal:
        key.choices = args
    return origin, args, key, ann


def field_key(field: FieldInfo) -> Optional[Key]:
    key = field.json_schema_extra if isinstance(field.json_schema_extra, Key) else None
    _, args, inner, ann = unwrap(field.annotation)
    key = key or inner
    if key is not None and key.kind == "choice" and typing.get_origin(ann) is Literal:
        key.choices = args
    return key


@functools.lru_cache(maxsize=None)
def field_keys(model) -> tuple:
    """((field name, Key), ...) of a model class's fields that carry a Key."""
    return tuple((fname, key) for fname, f in model.model_fields.items() if (key := field_key(f)) is not None)


def si(table) -> dict:
    """{dataclass attribute: SI value} of a validated table's scalar keys (absent optional keys left out).
    Keys of one quantity in alternative units (``altitude_m``, ``altitude_ft``): the one given wins."""
    out = {}
    given = table.model_fields_set
    for only_given in (False, True):
        for fname, key in field_keys(type(table)):
            value = getattr(table, fname)
            if key.kind in ("table", "tables") or value is None or (only_given and fname not in given):
                continue
            out[key.attr or fname] = _si_value(key, value)
    return out


def _si_value(key, value):
    if key.kind == "float":
        return value * key.scale
    if key.kind == "pair":                      # a number or [start, end] -> [start, end]
        return [float(x) * key.scale for x in (value if isinstance(value, list) else [value, value])]
    return list(value) if key.kind in ("names", "list") else value


def file_values(model, obj) -> dict:
    """The inverse of `si`: {file key: value in file units} of dataclass `obj` for `model`'s scalar keys
    (None left out; of alternative keys for one attribute, the first)."""
    out, done = {}, set()
    for fname, key in field_keys(model):
        attr = key.attr or fname
        if key.kind in ("table", "tables") or attr in done:
            continue
        done.add(attr)
        value = getattr(obj, attr)
        if value is not None:
            out[fname] = (value / key.scale if key.kind == "float" else
                          list(value) if key.kind in ("names", "list") else value)
    return out


# The types of the keys (strict: a bool or a string is never a number, 2.0 is not an integer)
Finite = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Int = Annotated[int, Strict()]
Text = Annotated[str, Strict()]
Name = Annotated[str, Strict(), Field(pattern=NAME_PATTERN)]
Flag = Annotated[bool, Strict()]
Names = list[Annotated[str, Strict()]]
_REQUIRED = PydanticUndefined


def number(what, units=None, *, default=_REQUIRED, ge=None, gt=None, le=None, lt=None, scale=1.0, attr=None,
           none=None):
    """A `Finite` key: ``what`` in ``units``, within the bounds; SI value = file value * ``scale``. ``none``: the
    string that stands for None (the annotation is then ``Optional[Finite]`` with a before-validator)."""
    rng = range_text(ge, gt, le, lt)
    return Field(default, ge=ge, gt=gt, le=le, lt=lt,
                 json_schema_extra=Key(what, "float", attr, scale, rng, units, none=none))


def integer(what, *, default=_REQUIRED, ge=None, le=None, attr=None):
    """An `Int` key."""
    return Field(default, ge=ge, le=le, json_schema_extra=Key(what, "int", attr, range=range_text(ge=ge, le=le)))


def text(what, *, default=_REQUIRED, attr=None):
    """A `Text` key."""
    return Field(default, json_schema_extra=Key(what, "str", attr))


def name(what, *, default=_REQUIRED, attr=None):
    """A `Name` key: an identifier, a letter then letters, digits or underscores."""
    return Field(default, json_schema_extra=Key(what, "name", attr))


def flag(what, *, default=_REQUIRED, attr=None):
    """A `Flag` key."""
    return Field(default, json_schema_extra=Key(what, "bool", attr))


def choice(what, *, default=_REQUIRED, attr=None):
    """A ``Literal[...]`` key (the choices are the annotation's)."""
    return Field(default, json_schema_extra=Key(what, "choice", attr))


def names(what, *, default=_REQUIRED, attr=None, max_length=None):
    """A `Names` key: a list of strings (engine names, a command line)."""
    return Field(default, max_length=max_length, json_schema_extra=Key(what, "names", attr))


def table(what, missing=None, *, default_factory=None):
    """A sub-table (``what``: "a table [launch]"; ``missing``: the text when a required one is absent)."""
    key = Key(what, "table", overrides={"missing": missing} if missing else None)
    if default_factory is None:
        return Field(json_schema_extra=key)
    return Field(default_factory=default_factory, json_schema_extra=key)


def tables(what, missing=None, *, default=_REQUIRED, min_length=None, **overrides):
    """An array of tables (``[[phases]]``); ``overrides``: expected text per pydantic error type."""
    key = Key(what, "tables", overrides=dict(overrides, **({"missing": missing} if missing else {})))
    return Field(default, min_length=min_length, json_schema_extra=key)


class MissionModel(BaseModel):
    """One table of a mission file: the key names are the file's (unit-suffixed), unknown keys are errors,
    instances are frozen, and each field's docstring is its description in the JSON Schema (set by
    `describe_fields` when a schema is first generated, not at import)."""
    # Not use_attribute_docstrings=True: pydantic would read and parse every table class's source when the
    # class is created (at `import mdo_ascent.mission`, about 80 ms of it), for descriptions that only the
    # JSON Schema (and the docs made from it) uses.
    model_config = ConfigDict(extra="forbid", frozen=True, field_title_generator=lambda name, info: name,
                              defer_build=True)

    @classmethod
    def model_json_schema(cls, *args, **kwargs):
        """pydantic's, with the field docstrings as descriptions (`describe_fields`) as for the whole file."""
        describe_fields(cls)
        return super().model_json_schema(*args, **kwargs)


_DESCRIBED: set = set()       # the models whose fields `describe_fields` has done


def _models_under(roots) -> list:
    """The MissionModel classes reachable from `roots` through their fields' annotations, each after the tables
    it holds (so a table's core schema is rebuilt before those of the tables that hold it)."""
    order, seen = [], set()

    def models_in(ann):
        if isinstance(ann, type) and issubclass(ann, MissionModel):
            yield ann
        for arg in typing.get_args(ann):
            yield from models_in(arg)

    def visit(model):
        if model in seen:
            return
        seen.add(model)
        for f in model.model_fields.values():
            for sub in models_in(f.annotation):
                visit(sub)
        order.append(model)

    for root in roots:
        visit(root)
    return order


@functools.lru_cache(maxsize=None)
def _module_docstrings(module) -> dict:
    """{class qualname: {field: docstring}} of the classes of a module (one parse of its source, none if the
    source cannot be read). A field's docstring is a string statement right after its annotated assignment
    in the class body, cleaned by ``inspect.cleandoc``: pydantic's rule for ``use_attribute_docstrings``.

    Our own reading, not pydantic's (``pydantic._internal._docs_extraction.extract_docstrings_from_cls``):
    that is private, and after class creation it can only find a class's source through
    ``inspect.getsourcelines``, which below Python 3.13 parses the whole module again for every class (about
    0.25 s for the mission tables, four times the schema itself). tests/test_schema.py holds the result to the
    shipped schema, which pydantic's own extraction wrote."""
    try:
        tree = ast.parse(inspect.getsource(sys.modules[module]))
    except (KeyError, OSError, TypeError, SyntaxError):
        return {}
    out = {}

    def visit(body, prefix):
        for node in body:
            if isinstance(node, ast.ClassDef):          # of two classes of one name, the later (the module's)
                qualname = prefix + node.name
                out[qualname] = {a.target.id: inspect.cleandoc(b.value.value)
                                 for a, b in zip(node.body, node.body[1:])
                                 if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
                                 and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)
                                 and isinstance(b.value.value, str)}
                visit(node.body, qualname + ".")
    visit(tree.body, "")
    return out


def describe_fields(*roots) -> None:
    """Set each field's description to its docstring (the text below the field in the class body), as
    ``use_attribute_docstrings=True`` would have at class creation, for every MissionModel reachable from the
    `roots` (`ascent.AscentFile`, `reentry.ReentryFile`); called before a JSON Schema is generated. A field
    with an explicit description keeps it; an inherited field gets the docstring of the class that declares
    it (the nearest in the MRO), as pydantic copies the parent's field. Models already built (a mission file
    was loaded) are rebuilt so that the schema sees the descriptions. Idempotent: a model is done once."""
    models = _models_under(roots)
    todo = [m for m in models if m not in _DESCRIBED]
    if not todo:
        return
    for model in todo:
        for fname, field in model.model_fields.items():
            if field.description is not None:
                continue
            owner = next((c for c in model.__mro__ if fname in c.__dict__.get("__annotations__", {})), model)
            doc = _module_docstrings(owner.__module__).get(owner.__qualname__, {}).get(fname)
            if doc is not None:
                field.description = doc
    for model in models:              # tables before the tables that hold them
        if model.__pydantic_complete__:
            model.model_rebuild(force=True)
    _DESCRIBED.update(todo)
