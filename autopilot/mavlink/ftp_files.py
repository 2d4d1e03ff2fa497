"""The read-only file tree the MAVLink FTP server serves (design.md §6.2).

There is no disk behind it: each file is a name and a function that builds its bytes when it
is opened (so ``@PARAM/param.pck`` holds the values of that moment) from the query string the
client appended (``?withdefaults=1``). Directories are implied by the paths. Paths are
relative to the root; a leading ``/`` is ignored, ``.``/``..`` segments and empty names never
match, so no request reaches outside the tree.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from urllib.parse import parse_qs

__all__ = ["FileTree", "ftp_crc32", "FileBuilder"]

#: Builds a file's bytes from the query parameters (name -> first value).
FileBuilder = Callable[[dict[str, str]], bytes]


def ftp_crc32(data: bytes) -> int:
    """The CRC32 MAVLink FTP servers report for CalcFileCRC32 (PX4's and ArduPilot's ``crc32``:
    the reflected 0xEDB88320 table from a zero seed, no final inversion; not ``zlib.crc32``)."""
    return zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF


def _split(path: str) -> tuple[tuple[str, ...] | None, dict[str, str]]:
    name, _, query = path.partition("?")
    parts = tuple(p for p in name.strip().split("/") if p)
    if any(p in (".", "..") for p in parts):
        return None, {}
    try:
        q = {k: v[0] for k, v in parse_qs(query, max_num_fields=8).items()}
    except ValueError:
        q = {}
    return parts, q


class FileTree:
    """Named read-only files (module doc)."""

    def __init__(self):
        self._files: dict[tuple[str, ...], FileBuilder] = {}

    def add(self, path: str, build: FileBuilder) -> None:
        parts, _ = _split(path)
        if not parts:
            raise ValueError(f"bad file path {path!r}")
        self._files[parts] = build

    def read(self, path: str) -> bytes | None:
        """The file's bytes, or None if there is no such file."""
        parts, query = _split(path)
        build = self._files.get(parts) if parts else None
        return None if build is None else build(query)

    def listing(self, path: str) -> list[tuple[str, str, int]] | None:
        """The directory's entries as (kind "F"/"D", name, size; 0 for a directory), sorted by
        name, or None if ``path`` is no directory."""
        parts, _ = _split(path)
        if parts is None:
            return None
        n = len(parts)
        entries: dict[str, tuple[str, str, int]] = {}
        found = n == 0
        for fparts, build in self._files.items():
            if len(fparts) <= n or fparts[:n] != parts:
                continue
            found = True
            name = fparts[n]
            if len(fparts) == n + 1:
                entries[name] = ("F", name, len(build({})))
            else:
                entries.setdefault(name, ("D", name, 0))
        return [entries[k] for k in sorted(entries)] if found else None
