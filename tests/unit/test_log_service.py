"""The MAVLink log protocol (mavlink.io/en/services/log.html; design.md §6.4), message by message.

LOG_REQUEST_LIST → LOG_ENTRY (0-based ids, oldest first, paced; "no logs" answered by id 0 /
num_logs 0), LOG_REQUEST_DATA → LOG_DATA chunks that rebuild the file byte for byte at a bounded
rate, LOG_ERASE, LOG_REQUEST_END, and requests that name nothing (bad ids, offsets past the
end, other targets) answered as the spec and PX4 do; any sequence of requests (hypothesis) gets
only well-formed answers whose data are the files' bytes.
"""

from __future__ import annotations

import types

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as M
from vehicle_sim import wire

from autopilot.flightlog.store import LogDirectory, log_name
from autopilot.mavlink.log_service import BURST_MESSAGES, DATA_RATE_BPS, LOG_DATA_LEN, LogService
from autopilot.mavlink.service import Outbox

SYSID = 1
GCS = ("127.0.0.1", 14550)
OTHER = ("127.0.0.1", 14551)
UTC = 1_766_370_000
TICK_US = 20_000


def _logs(tmp_path, sizes, active=None):
    d = tmp_path / "logs"
    d.mkdir(exist_ok=True)
    paths = []
    for i, n in enumerate(sizes):
        p = d / log_name(i + 1, UTC + 60 * i)
        p.write_bytes(bytes((i * 7 + k) % 251 for k in range(n)))
        paths.append(p)
    logger = types.SimpleNamespace(dir=LogDirectory(d), path=active, flights=len(sizes))
    return logger, paths


def _service(logger):
    box = Outbox()
    return LogService(logger, box, SYSID, 1), box


def _send(svc, msg, peer=GCS, now_us=0):
    return svc.handle(wire(msg), peer, now_us)


def _run(svc, box, seconds=2.0, t0_us=0):
    """Tick on a 20 ms wall clock; the messages sent, with their destination."""
    out = []
    for k in range(int(seconds * 1e6 / TICK_US) + 1):
        svc.tick(t0_us + k * TICK_US)
        out += box.drain()
    return out


def _data(items):
    return [m for _, m in items if m.get_type() == "LOG_DATA"]


def test_no_logs_is_answered_by_one_log_entry_with_id_0_and_num_logs_0(tmp_path):
    logger, _ = _logs(tmp_path, [])
    svc, box = _service(logger)
    assert _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    items = box.drain() + _run(svc, box, 0.1)
    assert [(p, m.get_type(), m.id, m.num_logs, m.last_log_num) for p, m in items] == [
        (GCS, "LOG_ENTRY", 0, 0, 0)]


def test_the_list_is_every_closed_log_oldest_first_with_0_based_ids_sizes_and_times(tmp_path):
    logger, paths = _logs(tmp_path, [100, 200, 300, 50], active=None)
    logger.path = paths[-1]  # being written: not listed
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    entries = [m for p, m in _run(svc, box, 0.1) if p == GCS]
    assert [(m.id, m.num_logs, m.last_log_num, m.size, m.time_utc) for m in entries] == [
        (0, 3, 2, 100, UTC), (1, 3, 2, 200, UTC + 60), (2, 3, 2, 300, UTC + 120)]


def test_the_list_honours_start_and_end_and_is_paced(tmp_path):
    logger, _ = _logs(tmp_path, [10] * (BURST_MESSAGES + 10))
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 2, 4))
    svc.tick(0)
    assert [m.id for _, m in box.drain()] == [2, 3, 4]
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    svc.tick(TICK_US)
    assert len(box.drain()) == BURST_MESSAGES  # the rest on the next tick
    svc.tick(2 * TICK_US)
    assert [m.id for _, m in box.drain()] == list(range(BURST_MESSAGES, BURST_MESSAGES + 10))


@pytest.mark.parametrize("size", [0, 1, 89, 90, 91, 900, 12345])
def test_log_data_rebuilds_the_file_byte_for_byte_and_ends_on_a_short_message(tmp_path, size):
    logger, paths = _logs(tmp_path, [size])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    _run(svc, box, 0.05)
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 0, 0, 0xFFFFFFFF))
    msgs = _data(box.drain() + _run(svc, box, 1.0))
    rebuilt = bytearray()
    for m in msgs:
        assert m.id == 0 and m.ofs == len(rebuilt) and 0 <= m.count <= LOG_DATA_LEN
        rebuilt += bytes(m.data[:m.count])
    assert bytes(rebuilt) == paths[0].read_bytes()
    assert msgs[-1].count < LOG_DATA_LEN  # MAVProxy and QGroundControl stop on it
    assert all(m.count == LOG_DATA_LEN for m in msgs[:-1])
    assert not svc.transferring


def test_a_range_request_gets_exactly_that_range(tmp_path):
    logger, paths = _logs(tmp_path, [1000, 2000])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 1, 180, 100))  # no listing first: one is taken
    msgs = _data(_run(svc, box, 0.2))
    assert [(m.id, m.ofs, m.count) for m in msgs] == [(1, 180, 90), (1, 270, 10)]
    assert bytes(msgs[1].data[:10]) == paths[1].read_bytes()[270:280]


def test_an_offset_at_or_past_the_end_gets_one_empty_log_data(tmp_path):
    logger, _ = _logs(tmp_path, [500])
    svc, box = _service(logger)
    for ofs in (500, 501, 0xFFFFFFFF):
        _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 0, ofs, 0xFFFFFFFF))
        msgs = _data(box.drain() + _run(svc, box, 0.1))
        assert [(m.ofs, m.count) for m in msgs] == [(ofs, 0)]


def test_data_go_at_the_bounded_rate_to_the_requester_only(tmp_path):
    logger, _ = _logs(tmp_path, [1_000_000])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 0, 0, 0xFFFFFFFF))
    items = _run(svc, box, 1.0)
    sent = sum(m.count for m in _data(items))
    assert DATA_RATE_BPS * 0.8 <= sent <= DATA_RATE_BPS + BURST_MESSAGES * LOG_DATA_LEN
    assert {p for p, _ in items} == {GCS}
    svc.tick(10**9)  # a long silence: the budget does not pile up
    assert len(box.drain()) <= BURST_MESSAGES


def test_log_request_end_stops_the_transfer(tmp_path):
    logger, _ = _logs(tmp_path, [100_000])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 0, 0, 0xFFFFFFFF))
    _run(svc, box, 0.1)
    _send(svc, M.MAVLink_log_request_end_message(SYSID, 1))
    assert not svc.transferring and _data(_run(svc, box, 0.5, t0_us=200_000)) == []


def test_a_new_request_replaces_the_current_one(tmp_path):
    logger, _ = _logs(tmp_path, [100_000, 100_000])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 0, 0, 0xFFFFFFFF))
    _run(svc, box, 0.1)
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 1, 900, 180), peer=OTHER)
    items = _run(svc, box, 0.5, t0_us=200_000)
    assert [(p, m.id, m.ofs) for p, m in items] == [(OTHER, 1, 900), (OTHER, 1, 990)]


def test_unknown_ids_and_other_targets_get_nothing(tmp_path):
    logger, _ = _logs(tmp_path, [100])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    _run(svc, box, 0.05)
    for log_id in (1, 7, 0xFFFF):
        assert _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, log_id, 0, 90))
    assert not _send(svc, M.MAVLink_log_request_data_message(SYSID + 1, 1, 0, 0, 90))
    assert not _send(svc, M.MAVLink_log_request_list_message(SYSID, 42, 0, 0xFFFF))
    assert _run(svc, box, 0.2) == []
    assert not svc.handle(wire(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), GCS, 0)


def test_log_erase_deletes_every_closed_log_but_the_one_being_written(tmp_path):
    logger, paths = _logs(tmp_path, [100, 200, 300])
    logger.path = paths[2]
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_erase_message(SYSID, 1))
    texts = [m.text for _, m in box.drain() if m.get_type() == "STATUSTEXT"]
    assert texts == ["Logs erased: 2"]
    assert [p.exists() for p in paths] == [False, False, True]
    logger.path = None
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    assert [(m.id, m.num_logs, m.size) for _, m in _run(svc, box, 0.05)] == [(0, 1, 300)]


def test_a_log_deleted_under_a_transfer_ends_it_without_an_error(tmp_path):
    logger, paths = _logs(tmp_path, [50_000])
    svc, box = _service(logger)
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    _run(svc, box, 0.05)
    paths[0].unlink()
    _send(svc, M.MAVLink_log_request_data_message(SYSID, 1, 0, 0, 0xFFFFFFFF))  # listed, now gone
    assert _run(svc, box, 0.1) == [] and not svc.transferring


def test_a_flood_of_list_requests_scans_the_directory_once(tmp_path, monkeypatch):
    logger, _ = _logs(tmp_path, [100, 200])
    svc, box = _service(logger)
    scans = []
    real = logger.dir.entries
    monkeypatch.setattr(logger.dir, "entries", lambda exclude=None: scans.append(1) or real(exclude))
    for _ in range(500):
        _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    assert len(scans) == 1
    logger.flights += 1  # a log was closed: the next request sees it
    _send(svc, M.MAVLink_log_request_list_message(SYSID, 1, 0, 0xFFFF))
    assert len(scans) == 2
    assert [m.id for _, m in _run(svc, box, 0.05)] == [0, 1]  # the last request's answer, once


# --- any request sequence (hypothesis) ----------------------------------------------------------

_U16 = st.one_of(st.sampled_from([0, 1, 2, 3, 0xFFFF]), st.integers(0, 0xFFFF))
_U32 = st.one_of(st.sampled_from([0, 1, 89, 90, 91, 179, 4096, 0xFFFFFFFF]), st.integers(0, 0xFFFFFFFF))
_REQUESTS = st.one_of(
    st.builds(M.MAVLink_log_request_list_message, st.just(SYSID), st.sampled_from([0, 1]), _U16, _U16),
    st.builds(M.MAVLink_log_request_data_message, st.just(SYSID), st.sampled_from([0, 1]), _U16, _U32, _U32),
    st.builds(M.MAVLink_log_request_end_message, st.just(SYSID), st.sampled_from([0, 1])),
    st.builds(M.MAVLink_log_erase_message, st.just(SYSID), st.sampled_from([0, 1])),
)
_SIZES = (0, 90, 1000, 5000)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(batch=st.lists(st.tuples(_REQUESTS, st.integers(0, 3)), min_size=1, max_size=12))
def test_any_request_sequence_gets_only_well_formed_answers_from_the_files(tmp_path_factory, batch):
    tmp = tmp_path_factory.mktemp("logs")
    logger, paths = _logs(tmp, list(_SIZES))
    content = {i: p.read_bytes() for i, p in enumerate(paths)}
    svc, box = _service(logger)
    t = 0
    for msg, ticks in batch:
        _send(svc, msg, now_us=t)
        for _ in range(ticks):
            t += TICK_US
            svc.tick(t)
        for _, m in box.drain():
            wire(m, src=(1, 1))  # every answer packs
            if m.get_type() == "LOG_DATA":
                data = content[m.id]
                assert 0 <= m.count <= LOG_DATA_LEN and m.ofs + m.count <= max(len(data), m.ofs)
                assert bytes(m.data[:m.count]) == data[m.ofs:m.ofs + m.count]
            elif m.get_type() == "LOG_ENTRY":
                assert (m.num_logs == 0 and m.id == 0) or m.id <= m.last_log_num < m.num_logs
    assert len(box.items) == 0 and (svc._to_list is None or svc._to_list[1] <= svc._to_list[2])
