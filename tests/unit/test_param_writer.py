"""The coalesced values-file writer: off the loop, last value per name wins, an echo only once on
disk (design.md §6.2, autopilot/params/writer.py)."""

from __future__ import annotations

import os
import time

import numpy as np
import yaml
from pymavlink.dialects.v20 import common as M

from autopilot.mavlink.params_service import ParamService
from autopilot.mavlink.service import Outbox
from autopilot.params.store import ParamStore
from autopilot.params.writer import CoalescedWriter

_gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
_rx = M.MAVLink(None)
PEER = ("127.0.0.1", 14550)


def _set(svc, name: str, value: float) -> None:
    msg = M.MAVLink_param_set_message(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    svc.handle(_rx.decode(bytearray(msg.pack(_gcs))), PEER, 0)


def _echoes(svc) -> list[tuple[str, float]]:
    return [(m.param_id, m.param_value) for _, m in svc.outbox.drain() if m.get_type() == "PARAM_VALUE"]


def _wait(cond, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.005)


def _store(tmp_path, period_s=0.1):
    store = ParamStore.load(values_path=tmp_path / "autopilot.yaml")
    store.attach_writer(CoalescedWriter(store, period_s=period_s))
    return store


def test_a_burst_is_coalesced_the_last_value_wins_and_each_echo_follows_the_write(tmp_path):
    store = _store(tmp_path, period_s=0.2)
    svc = ParamService(store, Outbox(), 1, 1, 10)
    values = [2.0 + 0.25 * i for i in range(40)]
    t0 = time.monotonic()
    for v in values:
        _set(svc, "MIS_TAKEOFF_ALT", v)
    took = time.monotonic() - t0
    assert store["MIS_TAKEOFF_ALT"] == values[-1]  # applied at once, live
    assert _echoes(svc) == []  # not yet on disk: no echo
    _wait(lambda: not store.writer.pending)
    svc.tick(0)
    assert [v for _, v in _echoes(svc)] == values  # every accepted set echoed, in order
    on_disk = yaml.safe_load((tmp_path / "autopilot.yaml").read_text())
    assert on_disk == {"MIS_TAKEOFF_ALT": values[-1]}
    assert store.writer.writes <= 2  # the first at once, the rest in one coalesced write
    assert took < 0.2  # the sets never waited on the disk
    store.writer.close()


def test_an_echoed_value_is_in_the_file(tmp_path):
    """What kill -9 can lose: only changes not yet echoed (design.md §6.2): at every echo the file
    holds the echoed value or one set after it."""
    store = _store(tmp_path, period_s=0.05)
    svc = ParamService(store, Outbox(), 1, 1, 10)
    sent: list[float] = []
    echoes = 0
    for i in range(200):
        # every value distinct: with repeats, the echo of an old set (its writer starved past the
        # repeat on a loaded machine) could not be told from the newest set of the same value
        v = float(np.float32(0.6 + 0.005 * i))
        _set(svc, "MPC_LAND_SPEED", v)
        sent.append(v)
        svc.tick(0)
        for _, echoed in _echoes(svc):
            echoes += 1
            on_disk = yaml.safe_load((tmp_path / "autopilot.yaml").read_text())["MPC_LAND_SPEED"]
            last = len(sent) - 1 - sent[::-1].index(echoed)
            assert on_disk in sent[last:]
        time.sleep(0.001)
    assert echoes > 0
    store.writer.close()


def test_a_failed_write_is_said_with_the_echo_and_retried(tmp_path, monkeypatch):
    store = _store(tmp_path, period_s=0.02)
    svc = ParamService(store, Outbox(), 1, 1, 10)
    real = os.replace
    calls = {"n": 0}

    def flaky(src, dst):
        calls["n"] += 1
        if calls["n"] == 1:
            raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    _set(svc, "MIS_TAKEOFF_ALT", 4.0)
    _wait(lambda: store.writer.settled_gen >= 1)
    svc.tick(0)
    out = svc.outbox.drain()
    texts = [m.text for _, m in out if m.get_type() == "STATUSTEXT"]
    assert any("not saved" in t for t in texts)
    assert [m.param_value for _, m in out if m.get_type() == "PARAM_VALUE"] == [4.0]
    _wait(lambda: store.writer.written_gen >= 1)  # retried after the period
    assert yaml.safe_load((tmp_path / "autopilot.yaml").read_text()) == {"MIS_TAKEOFF_ALT": 4.0}
    store.writer.close()


def test_close_writes_what_is_pending(tmp_path):
    store = _store(tmp_path, period_s=10.0)
    store.set("MIS_TAKEOFF_ALT", 3.0)  # written at once (first write)
    _wait(lambda: not store.writer.pending)
    store.set("MIS_TAKEOFF_ALT", 3.5)  # waits for the 10 s period
    store.writer.close()
    assert yaml.safe_load((tmp_path / "autopilot.yaml").read_text()) == {"MIS_TAKEOFF_ALT": 3.5}
    assert ParamStore.load(values_path=tmp_path / "autopilot.yaml")["MIS_TAKEOFF_ALT"] == 3.5
