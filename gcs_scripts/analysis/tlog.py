"""Telemetry logs (.tlog) written from a live connection, readable by pymavlink's mavlogdump.py."""

from __future__ import annotations

import struct
import time
from pathlib import Path

__all__ = ["TlogWriter"]


class TlogWriter:
    """A :attr:`Vehicle.listeners` callback writing each message as a tlog record: the 8-byte
    big-endian wall time [µs] then the message's wire bytes (what mavlogdump.py reads).
    pymavlink's own ``setup_logfile`` does not log on UDP links, hence this."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb")
        self.count = 0

    def __call__(self, msg) -> None:
        if not self._f.closed:
            self._f.write(struct.pack(">Q", int(time.time() * 1e6) & ~3) + bytes(msg.get_msgbuf()))
            self.count += 1

    def close(self) -> None:
        self._f.close()
