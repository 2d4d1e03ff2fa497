"""The ground side of the log protocol (``navig8 logs``, gcs_scripts/tools/logs.py) against the
vehicle's LogService in process: list, download byte for byte with lost LOG_DATA re-requested,
and the missing-range arithmetic."""

from __future__ import annotations

import random
import types

import pytest
from pymavlink.dialects.v20 import common as M
from vehicle_sim import wire

from autopilot.flightlog.store import LogDirectory, log_name
from autopilot.mavlink.log_service import LogService
from autopilot.mavlink.service import Outbox
from gcs_scripts.tools import logs as tool

UTC = 1_766_370_000


class _Link:
    """A pymavlink-like connection wired to a LogService: sends go to its handle(), each
    recv_match ticks it on a fake wall clock; ``loss`` drops that share of LOG_DATA."""

    def __init__(self, svc: LogService, box: Outbox, loss: float = 0.0, seed: int = 1):
        self.svc, self.box, self.loss, self.rng = svc, box, loss, random.Random(seed)
        self.t_us = 0
        self.inbox: list = []
        self.mav = types.SimpleNamespace(
            log_request_list_send=lambda ts, tc, a, b: self._send(
                M.MAVLink_log_request_list_message(ts, tc, a, b)),
            log_request_data_send=lambda ts, tc, i, o, c: self._send(
                M.MAVLink_log_request_data_message(ts, tc, i, o, c)),
            log_request_end_send=lambda ts, tc: self._send(M.MAVLink_log_request_end_message(ts, tc)))

    def _send(self, msg):
        self.svc.handle(wire(msg), ("127.0.0.1", 14550), self.t_us)

    def wait_heartbeat(self, timeout):
        return wire(M.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3), src=(1, 1))

    def recv_match(self, type, blocking, timeout):
        for _ in range(50):
            if self.inbox:
                return self.inbox.pop(0)
            self.t_us += 20_000
            self.svc.tick(self.t_us)
            for _, m in self.box.drain():
                if m.get_type() == "LOG_DATA" and m.count and self.rng.random() < self.loss:
                    continue
                if m.get_type() == type:
                    self.inbox.append(wire(m, src=(1, 1)))
        return None

    def close(self):
        pass


def _client(tmp_path, sizes, loss=0.0):
    d = tmp_path / "logs"
    d.mkdir()
    for i, n in enumerate(sizes):
        (d / log_name(i + 1, UTC + 60 * i)).write_bytes(random.Random(i).randbytes(n))
    logger = types.SimpleNamespace(dir=LogDirectory(d), path=None, flights=len(sizes))
    box = Outbox()
    svc = LogService(logger, box, 1, 1)
    return tool.LogClient(_Link(svc, box, loss), timeout_s=5.0), d


def test_list_returns_every_log_by_id(tmp_path):
    client, _ = _client(tmp_path, [10, 2000, 30])
    assert client.list() == [tool.LogInfo(0, 10, UTC), tool.LogInfo(1, 2000, UTC + 60),
                             tool.LogInfo(2, 30, UTC + 120)]
    assert client.target == (1, 1)


def test_list_of_no_logs_is_empty(tmp_path):
    client, _ = _client(tmp_path, [])
    assert client.list() == []


@pytest.mark.parametrize("loss", [0.0, 0.2])
def test_download_rebuilds_the_file_even_when_log_data_are_lost(tmp_path, loss):
    client, d = _client(tmp_path, [0, 25_000], loss=loss)
    logs = client.list()
    for entry in logs:
        path = client.download(entry, tmp_path / "out")
        assert path.name == entry.file_name
        assert path.read_bytes() == sorted(d.glob("*.ulg"))[entry.id].read_bytes()


def test_missing_ranges_cover_exactly_the_bins_not_received():
    have = bytearray([1, 0, 0, 1, 0])
    assert tool._missing(have, 4 * 90 + 7) == [(90, 180), (360, 7)]
    assert tool._missing(bytearray([1, 1]), 100) == []


def test_file_names_carry_the_id_and_the_arming_time():
    assert tool.LogInfo(3, 10, UTC).file_name == "log_3_2025-12-22T02-20-00Z.ulg"
    assert tool.LogInfo(4, 10, 0).file_name == "log_4_unknown.ulg"
