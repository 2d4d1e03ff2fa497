"""Flight logs over MAVLink: list, download, plot (mavlink.io log protocol; design.md §6.4).

    navig8 logs list                              # or: python -m gcs_scripts.tools.logs list
    navig8 logs download [ID|last] [--out DIR]    # default: last, into the current directory
    navig8 logs plot FILE.ulg [--out DIR]         # position, attitude, actuators PNGs (pyulog)

``--connect`` takes any pymavlink connection string; the default is the ground-station port the
vehicle sends to (``udpin:0.0.0.0:14550``, where QGroundControl and MAVProxy listen: stop them
first, or use the API port ``udpin:0.0.0.0:14540``). ``list`` prints one line per log: id, size,
UTC start time. ``download`` rebuilds the file from LOG_DATA, re-requesting the missing ranges
when the stream pauses, checks the size against LOG_ENTRY and writes
``log_ID_YYYY-MM-DDTHH-MM-SSZ.ulg`` (the flight's arming time); it gives up when no new data came
for ``--timeout`` seconds. ``plot`` needs no vehicle.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs_scripts.cli import add_connection_args, guarded
from gcs_scripts.client.vehicle import NoVehicle, WaitTimeout

__all__ = ["LogInfo", "LogClient", "main", "add_subcommands", "run", "GCS_CONNECT", "LOG_DATA_LEN"]

#: Where a PX4-style vehicle sends ground-station telemetry.
GCS_CONNECT = "udpin:0.0.0.0:14550"
LOG_DATA_LEN = 90
#: Silence after which a listing or a download asks again [s wall].
RETRY_S = 0.5
#: Missing ranges asked for per retry.
RETRY_RANGES = 16
_SYSID, _COMPID = 255, mavlink.MAV_COMP_ID_MISSIONPLANNER


@dataclass(frozen=True)
class LogInfo:
    """One LOG_ENTRY: ``id``, ``size`` [bytes], ``time_utc`` [s since 1970, 0 unknown]."""

    id: int
    size: int
    time_utc: int

    @property
    def file_name(self) -> str:
        if not self.time_utc:
            return f"log_{self.id}_unknown.ulg"
        stamp = time.strftime("%Y-%m-%dT%H-%M-%SZ", time.gmtime(self.time_utc))
        return f"log_{self.id}_{stamp}.ulg"


class LogClient:
    """The log protocol's ground side over a pymavlink connection (``mavutil.mavlink_connection``)."""

    def __init__(self, conn, timeout_s: float = 10.0):
        self.conn = conn
        self.timeout_s = float(timeout_s)
        hb = conn.wait_heartbeat(timeout=timeout_s)
        if hb is None:
            raise NoVehicle(f"no HEARTBEAT in {timeout_s:g} s")
        self.target = (hb.get_srcSystem(), hb.get_srcComponent())

    @classmethod
    def connect(cls, connect_str: str, timeout_s: float = 10.0) -> LogClient:
        conn = mavutil.mavlink_connection(connect_str, source_system=_SYSID, source_component=_COMPID,
                                          dialect="common")
        try:
            return cls(conn, timeout_s)
        except Exception:
            conn.close()
            raise

    def close(self) -> None:
        self.conn.close()

    def _recv(self, kinds, timeout_s: float):
        return self.conn.recv_match(type=kinds, blocking=True, timeout=timeout_s)

    def list(self) -> list[LogInfo]:
        """Every log the vehicle has, by id."""
        mav, (ts, tc) = self.conn.mav, self.target
        found: dict[int, LogInfo] = {}
        total = None
        deadline = time.monotonic() + self.timeout_s
        mav.log_request_list_send(ts, tc, 0, 0xFFFF)
        while time.monotonic() < deadline:
            m = self._recv("LOG_ENTRY", RETRY_S)
            if m is None:
                mav.log_request_list_send(ts, tc, 0, 0xFFFF)
                continue
            if m.num_logs == 0:
                return []
            total = m.num_logs
            found[m.id] = LogInfo(m.id, m.size, m.time_utc)
            if len(found) >= total:
                return [found[k] for k in sorted(found)]
        raise WaitTimeout(f"log list: {len(found)} of {total if total is not None else '?'} entries "
                          f"in {self.timeout_s:g} s")

    def download(self, entry: LogInfo, out_dir: Path, progress=None) -> Path:
        """Fetch log ``entry`` into ``out_dir``; returns the file written."""
        mav, (ts, tc) = self.conn.mav, self.target
        size = entry.size
        data = bytearray(size)
        nbins = -(-size // LOG_DATA_LEN)
        have = bytearray(nbins)
        got = 0
        last_new = time.monotonic()
        if nbins:
            mav.log_request_data_send(ts, tc, entry.id, 0, 0xFFFFFFFF)
        while got < nbins:
            m = self._recv("LOG_DATA", RETRY_S)
            now = time.monotonic()
            if m is not None and m.id == entry.id and m.count and m.ofs % LOG_DATA_LEN == 0:
                b = m.ofs // LOG_DATA_LEN
                end = m.ofs + m.count
                if b < nbins and end <= size and not have[b]:
                    data[m.ofs:end] = bytes(m.data[:m.count])
                    have[b] = 1
                    got += 1
                    last_new = now
                    if progress is not None and got % 500 == 0:
                        progress(got * LOG_DATA_LEN, size)
                continue
            if now - last_new > self.timeout_s:
                raise WaitTimeout(f"log {entry.id}: {got} of {nbins} chunks, no new data for "
                                  f"{self.timeout_s:g} s")
            if m is None:
                for ofs, count in _missing(have, size)[:RETRY_RANGES]:
                    mav.log_request_data_send(ts, tc, entry.id, ofs, count)
        mav.log_request_end_send(ts, tc)
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / entry.file_name
        path.write_bytes(bytes(data))
        return path


def _missing(have: bytearray, size: int) -> list[tuple[int, int]]:
    """(ofs, count) of each run of missing 90-byte bins."""
    out, b, n = [], 0, len(have)
    while b < n:
        if have[b]:
            b += 1
            continue
        e = b
        while e < n and not have[e]:
            e += 1
        out.append((b * LOG_DATA_LEN, min(e * LOG_DATA_LEN, size) - b * LOG_DATA_LEN))
        b = e
    return out


def _human(n: int) -> str:
    return f"{n / 1e6:.2f} MB" if n >= 1e6 else f"{n / 1e3:.1f} kB"


def run(args) -> int:
    """Run one parsed ``logs`` sub-command."""
    if args.logs_command == "plot":
        from gcs_scripts.analysis.ulog_plots import write_all

        for p in write_all(Path(args.file), Path(args.out) if args.out else None):
            print(p)
        return 0
    client = LogClient.connect(args.connect, args.timeout)
    try:
        logs = client.list()
        if args.logs_command == "list":
            if not logs:
                print("no logs")
            for e in logs:
                when = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(e.time_utc)) if e.time_utc else "-"
                print(f"{e.id:5d}  {_human(e.size):>10}  {when}")
            return 0
        if not logs:
            raise ValueError("the vehicle has no logs")
        if args.id == "last":
            entry = logs[-1]
        else:
            wanted = int(args.id)
            by_id = {e.id: e for e in logs}
            if wanted not in by_id:
                raise ValueError(f"no log {wanted} (ids {logs[0].id}..{logs[-1].id})")
            entry = by_id[wanted]
        t0 = time.monotonic()
        path = client.download(entry, Path(args.out))
        dt = max(time.monotonic() - t0, 1e-6)
        print(f"{path} ({entry.size} bytes, {dt:.1f} s, {entry.size / dt / 1e3:.0f} kB/s)")
        return 0
    finally:
        client.close()


def add_subcommands(p: argparse.ArgumentParser) -> None:
    """The ``list`` / ``download`` / ``plot`` sub-commands on ``p`` (``navig8 logs`` and this module)."""
    sub = p.add_subparsers(dest="logs_command", required=True)
    ls = sub.add_parser("list", help="list the vehicle's flight logs")
    dl = sub.add_parser("download", help="download a flight log (default: the last)")
    dl.add_argument("id", nargs="?", default="last", help="log id, or last (default)")
    dl.add_argument("--out", default=".", metavar="DIR", help="directory to write into (default .)")
    for q in (ls, dl):
        add_connection_args(q, timeout_default=10.0)
        q.set_defaults(connect=GCS_CONNECT)
        for action in q._actions:  # the default shown in the help is the GCS port
            if action.dest == "connect":
                action.help = f"pymavlink connection string (default {GCS_CONNECT}, the GCS port)"
    pl = sub.add_parser("plot", help="position, attitude and actuator PNGs of a .ulg file")
    pl.add_argument("file", help="a .ulg file")
    pl.add_argument("--out", default=None, metavar="DIR",
                    help="directory for the PNGs (default: beside FILE)")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="navig8 logs",
                                description="Flight logs over MAVLink: list, download, plot.")
    add_subcommands(p)
    args = p.parse_args(argv)
    if args.logs_command == "download" and args.id != "last" and not args.id.isdigit():
        p.error(f"download: ID must be a number or last, got {args.id!r}")
    return guarded(lambda: run(args), "navig8 logs")


if __name__ == "__main__":
    sys.exit(main())
