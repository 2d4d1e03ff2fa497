"""The parameter metadata file ground stations read, generated from ``params/schema/`` (design.md §6.2).

The component-information parameter schema (mavlink ``component_metadata/parameter.schema.json``)
as QGroundControl parses it (``CompInfoParam::setJson``: ``version`` must be 1; each entry goes
through ``FactMetaData::createFromJsonObject``): ``name``, ``type`` ("Float": every parameter is
REAL32 on the wire, integer-like ones included, so the type matches what PARAM_VALUE says),
``shortDesc`` (the description's first sentence), ``longDesc`` (the whole description),
``units`` (none for the schema's ``-``, ``enum``, ``bool``), ``default``, ``min``, ``max``,
``decimalPlaces`` (0 for integer-like parameters),
``group`` (the schema file's group), ``category`` ("Standard"), ``rebootRequired`` for a
parameter that applies only after a restart, and, for enums, ``values``
(value and meaning). It is served over MAVLink FTP and announced through the general metadata
file (:mod:`autopilot.mavlink.component_metadata`). The file is a pure function of the schema,
so its CRC is fixed for a build: ground stations cache it by that CRC.
"""

from __future__ import annotations

import json
import re

from autopilot.params.store import ParamSpec

__all__ = ["parameter_metadata", "parameter_metadata_json", "METADATA_VERSION"]

#: The file format version QGroundControl accepts.
METADATA_VERSION = 1
_SENTENCE = re.compile(r"^(.+?[.;])(\s|$)")
_SHORT_MAX = 120
#: Schema units that are no unit (a ground station shows ``units`` next to the value).
_NO_UNIT = {"-", "enum", "bool", ""}


def _short(description: str) -> str:
    text = " ".join(description.split())
    m = _SENTENCE.match(text)
    short = m.group(1).rstrip(".;") if m else text
    return short if len(short) <= _SHORT_MAX else short[:_SHORT_MAX - 3].rstrip() + "..."


def _number(x: float) -> float | int:
    return int(x) if float(x).is_integer() and abs(x) < 2**53 else float(x)


def _entry(s: ParamSpec) -> dict:
    e = {"name": s.name, "type": "Float", "shortDesc": _short(s.description),
         "longDesc": " ".join(s.description.split()), "units": "" if s.unit in _NO_UNIT else s.unit,
         "default": _number(s.default),
         "min": _number(s.min), "max": _number(s.max), "decimalPlaces": 0 if s.type == "int" else 3,
         "group": s.group, "category": "Standard"}
    if s.reboot:
        e["rebootRequired"] = True  # QGroundControl's FactMetaData key: applies after a restart
    if s.values:
        e["values"] = [{"value": int(v), "description": str(d)} for v, d in s.values]
    return e


def parameter_metadata(specs: dict[str, ParamSpec]) -> dict:
    """The metadata document for ``specs`` (sorted by name, the parameter protocol's order)."""
    return {"version": METADATA_VERSION, "parameters": [_entry(specs[n]) for n in sorted(specs)]}


def parameter_metadata_json(specs: dict[str, ParamSpec]) -> bytes:
    """:func:`parameter_metadata` as compact UTF-8 JSON (stable bytes for a given schema)."""
    return json.dumps(parameter_metadata(specs), separators=(",", ":"), ensure_ascii=False).encode()
