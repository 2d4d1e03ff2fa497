"""The parameter set as ArduPilot's packed parameter file, ``@PARAM/param.pck`` (design.md §6.2).

MAVProxy's ``param fetch`` first reads ``@PARAM/param.pck?withdefaults=1`` over MAVLink FTP
(ArduPilot's ``AP_Filesystem_Param``; decoded by MAVProxy's ``lib/param_ftp.py``). The format:

* a 6-byte header ``<HHH``: magic (0x671b; 0x671c when defaults follow the values), the number
  of parameters in the file, the total number of parameters;
* one entry per parameter: a type byte (low nibble the type, 4 = float; high nibble flags,
  bit 0 = "a default follows"), a length byte (high nibble the name length − 1 of the part
  that differs from the previous name, low nibble the length of the prefix shared with it,
  at most 15), that differing part of the name, the value (little-endian float32) and, when
  flagged, the default;
* zero bytes between entries are padding (a reader skips them); none are written here.

Every parameter here is REAL32, so every entry has type 4. With defaults, an entry carries its
default only when it differs from the value (ArduPilot's rule; a reader takes the value as the
default otherwise).
"""

from __future__ import annotations

import struct

from autopilot.params.store import ParamStore

__all__ = ["MAGIC", "MAGIC_DEFAULTS", "encode", "PARAM_TYPE_FLOAT"]

MAGIC = 0x671B
MAGIC_DEFAULTS = 0x671C
PARAM_TYPE_FLOAT = 4
_MAX_NAME = 16  # a MAVLink parameter name
_MAX_COMMON = 15  # the low nibble of the length byte


def _common_prefix(a: bytes, b: bytes) -> int:
    n = 0
    for x, y in zip(a, b):
        if x != y:
            break
        n += 1
    return n


def encode(store: ParamStore, with_defaults: bool = False) -> bytes:
    """The packed file of ``store``'s current values (its index order), with the defaults if
    ``with_defaults``."""
    names = store.names()
    out = bytearray(struct.pack("<HHH", MAGIC_DEFAULTS if with_defaults else MAGIC, len(names), len(names)))
    last = b""
    for name in names:
        raw = name.encode("ascii")[:_MAX_NAME]
        common = min(_common_prefix(last, raw), _MAX_COMMON, len(raw) - 1)  # at least one byte differs
        rest = raw[common:]
        value = store[name]
        default = store.specs[name].default
        flags = 1 if with_defaults and struct.pack("<f", value) != struct.pack("<f", default) else 0
        out += struct.pack("<BB", PARAM_TYPE_FLOAT | flags << 4, (len(rest) - 1) << 4 | common)
        out += rest + struct.pack("<f", value)
        if flags:
            out += struct.pack("<f", default)
        last = raw
    return bytes(out)
