"""The mission file's JSON Schema, from the pydantic file models (`ascent.AscentFile`, `reentry.ReentryFile`).

`mission_json_schema()` is what ``mdo_ascent/data/mission.schema.json`` holds (regenerate it with
``python -m mdo_ascent.mission.docs``); editors read it through the ``#:schema`` line at the top of a mission
file (Even Better TOML / taplo). Each key has a title, a description ending in its units and range, a
``units`` entry, and the range as ``minimum``/``exclusiveMinimum``/... . The schema checks single keys and
tables; the cross-table rules (drop order, propellant budget, ...) are the loader's.
"""
from __future__ import annotations

import copy
import functools
from typing import Optional, Union

from pydantic import TypeAdapter

from ._types import describe_fields
from .ascent import AscentFile
from .reentry import ReentryFile

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
#: The shipped schema, relative to the package (``mdo_ascent/data/mission.schema.json``).
SCHEMA_FILE = "data/mission.schema.json"
_KINDS = {"ascent": AscentFile, "reentry": ReentryFile}


def _is_reentry():
    """JSON Schema condition: ``[mission] type = "reentry"``."""
    return {"properties": {"mission": {"properties": {"type": {"const": "reentry"}}, "required": ["type"]}},
            "required": ["mission"]}


@functools.lru_cache(maxsize=None)
def _schema(kind):
    describe_fields(AscentFile, ReentryFile)          # the docstrings, read now and once
    if kind is not None:
        schema = _KINDS[kind].model_json_schema()
    else:
        schema = TypeAdapter(Union[AscentFile, ReentryFile]).json_schema()
        schema.pop("anyOf")
        schema.update({"title": "mdo_ascent mission file",
                       "description": "An ascent (the default) or, with [mission] type = \"reentry\", a reentry.",
                       "if": _is_reentry(), "then": {"$ref": "#/$defs/ReentryFile"},
                       "else": {"$ref": "#/$defs/AscentFile"}})
    return {"$schema": SCHEMA_DIALECT, **schema}


def mission_json_schema(kind: Optional[str] = None) -> dict:
    """The JSON Schema (a dict) of an ascent (``kind="ascent"``) or reentry (``"reentry"``) mission file, or
    with None of either (``if [mission] type = "reentry" then reentry else ascent``)."""
    if kind not in (None, *_KINDS):
        raise ValueError(f"kind = {kind!r}: expected 'ascent', 'reentry' or None")
    return copy.deepcopy(_schema(kind))
