"""The log directory (design.md §6.4): which flight logs exist, their ids, sizes and start times,
and the oldest-first deletion that keeps it bounded.

A log is a file ``log_NNNNN_YYYY-MM-DDTHH-MM-SSZ.ulg``: NNNNN a sequence number that grows by one
per flight (the next is one past the highest present), then the UTC wall-clock time the flight
was armed. Files that do not match the pattern are never listed or deleted. Log ids, as the MAVLink
log protocol numbers them, are 0..n−1 in sequence order (oldest first; PX4 also counts from 0),
so the newest log has the highest id.
"""

from __future__ import annotations

import calendar
import re
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["LogEntry", "LogDirectory", "log_name"]

_NAME = re.compile(r"^log_(\d{5,9})_(\d{4})-(\d\d)-(\d\d)T(\d\d)-(\d\d)-(\d\d)Z\.ulg$")


def log_name(seq: int, utc_s: float) -> str:
    """The file name of flight ``seq`` armed at ``utc_s`` (seconds since 1970, UTC)."""
    return f"log_{seq:05d}_{time.strftime('%Y-%m-%dT%H-%M-%SZ', time.gmtime(utc_s))}.ulg"


@dataclass(frozen=True)
class LogEntry:
    """One log file: ``seq`` from its name, ``time_utc`` [s since 1970] when it was armed, ``size``
    [bytes]."""

    seq: int
    path: Path
    time_utc: int
    size: int


def _parse(path: Path) -> tuple[int, int] | None:
    m = _NAME.match(path.name)
    if m is None:
        return None
    seq, *ymdhms = (int(g) for g in m.groups())
    try:
        return seq, int(calendar.timegm((*ymdhms, 0, 0, 0)))
    except (ValueError, OverflowError):
        return None


class LogDirectory:
    """The logs in ``path`` (which may not exist yet)."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def entries(self, exclude: Path | None = None) -> list[LogEntry]:
        """Every log, oldest first (by sequence number); ``exclude`` (the file being written) is left
        out. An unreadable directory lists nothing."""
        out = []
        try:
            files = list(self.path.iterdir())
        except OSError:
            return []
        for p in files:
            parsed = _parse(p)
            if parsed is None or (exclude is not None and p == exclude):
                continue
            try:
                size = p.stat().st_size
            except OSError:
                continue
            out.append(LogEntry(parsed[0], p, parsed[1], size))
        out.sort(key=lambda e: e.seq)
        return out

    def next_seq(self) -> int:
        entries = self.entries()
        return entries[-1].seq + 1 if entries else 1

    def prune(self, keep_files: int, max_bytes: int) -> list[Path]:
        """Delete the oldest logs until at most ``keep_files`` remain and they total at most
        ``max_bytes``; returns what was deleted (a file that cannot be deleted is skipped)."""
        entries = self.entries()
        total = sum(e.size for e in entries)
        gone = []
        while entries and (len(entries) > keep_files or total > max_bytes):
            e = entries.pop(0)
            try:
                e.path.unlink()
            except OSError:
                continue
            total -= e.size
            gone.append(e.path)
        return gone

    def erase_all(self, exclude: Path | None = None) -> int:
        """Delete every log except ``exclude``; returns how many were deleted."""
        n = 0
        for e in self.entries(exclude=exclude):
            try:
                e.path.unlink()
                n += 1
            except OSError:
                pass
        return n
