"""Parameter microservice (mavlink.io parameter protocol) on pymavlink messages, no sockets."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.mavlink.params_service import ParamService, decode_param_id, param_value_msg
from autopilot.mavlink.service import Outbox
from autopilot.params.store import ParamSpec, ParamStore, load_schema

SYSID, COMPID = 1, 1
GCS = ("127.0.0.1", 14550)
_gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
_rx = M.MAVLink(None)


def wire(msg):
    """Pack as the ground station would and decode, so the message is what the shell hands us."""
    return _rx.decode(bytearray(msg.pack(_gcs)))


def spec(name, default, lo, hi, type_="float"):
    return ParamSpec(name=name, group="test", default=float(np.float32(default)), min=lo, max=hi, unit="",
                     description=f"{name} for tests", type=type_)


@pytest.fixture
def store(tmp_path):
    specs = {s.name: s for s in [spec(f"TST_P{i:03d}", 0.1 * i, -100.0, 100.0) for i in range(123)]}
    specs["TST_LONG_NAME_16"] = spec("TST_LONG_NAME_16", 1.0, 0.0, 10.0)
    specs["TST_MODE"] = spec("TST_MODE", 1, 0, 3, "int")
    return ParamStore(specs, tmp_path / "values.yaml")


@pytest.fixture
def svc(store):
    return ParamService(store, Outbox(), SYSID, COMPID, rate_per_tick=25)


def drain(svc):
    return [m for _, m in svc.outbox.drain()]


def values(msgs):
    return [m for m in msgs if m.get_type() == "PARAM_VALUE"]


def statustexts(msgs):
    return [m for m in msgs if m.get_type() == "STATUSTEXT"]


def test_list_is_complete_indexed_0_to_n_minus_1_with_count_and_arrives_paced(svc, store):
    assert svc.handle(wire(M.MAVLink_param_request_list_message(SYSID, 0)), GCS, 0)
    assert drain(svc) == []  # nothing until ticked: output is paced
    got, ticks = [], 0
    while svc.streaming:
        svc.tick(ticks * 10_000)
        batch = values(drain(svc))
        assert 0 < len(batch) <= 25
        got += [wire(m) for m in batch]
        ticks += 1
    n = len(store)
    assert ticks == math.ceil(n / 25)
    assert [m.param_index for m in got] == list(range(n))
    assert all(m.param_count == n for m in got)
    assert all(m.param_type == M.MAV_PARAM_TYPE_REAL32 for m in got)
    assert [m.param_id for m in got] == store.names()
    assert [m.param_value for m in got] == [store[name] for name in store.names()]
    assert got[store.index("TST_LONG_NAME_16")].param_id == "TST_LONG_NAME_16"  # 16 chars, no NUL


def test_list_is_answered_for_our_component_and_for_comp_id_all_only(svc):
    assert svc.handle(wire(M.MAVLink_param_request_list_message(SYSID, COMPID)), GCS, 0)
    assert svc.handle(wire(M.MAVLink_param_request_list_message(0, 0)), GCS, 0)
    svc._next_index = None
    assert not svc.handle(wire(M.MAVLink_param_request_list_message(SYSID, 99)), GCS, 0)
    assert not svc.handle(wire(M.MAVLink_param_request_list_message(7, 0)), GCS, 0)
    svc.tick(0)
    assert drain(svc) == []


def test_a_new_list_request_restarts_the_stream_from_index_0(svc):
    svc.handle(wire(M.MAVLink_param_request_list_message(SYSID, 0)), GCS, 0)
    svc.tick(0)
    drain(svc)
    svc.handle(wire(M.MAVLink_param_request_list_message(SYSID, 0)), GCS, 0)
    svc.tick(1)
    assert values(drain(svc))[0].param_index == 0


def test_read_by_name_and_by_index(svc, store):
    svc.handle(wire(M.MAVLink_param_request_read_message(SYSID, COMPID, b"TST_P007", -1)), GCS, 0)
    (m,) = values(drain(svc))
    assert (m.param_id, m.param_index, m.param_count) == ("TST_P007", store.index("TST_P007"), len(store))
    assert m.param_value == store["TST_P007"]
    svc.handle(wire(M.MAVLink_param_request_read_message(SYSID, COMPID, b"IGNORED", 3)), GCS, 0)
    (m,) = values(drain(svc))
    assert (m.param_id, m.param_index) == (store.name_at(3), 3)


def test_read_of_an_unknown_name_or_index_gets_a_statustext_and_no_value(svc, store):
    svc.handle(wire(M.MAVLink_param_request_read_message(SYSID, COMPID, b"NO_SUCH", -1)), GCS, 0)
    out = drain(svc)
    assert values(out) == [] and len(statustexts(out)) == 1
    assert statustexts(out)[0].severity == M.MAV_SEVERITY_ERROR and "NO_SUCH" in statustexts(out)[0].text
    svc.handle(wire(M.MAVLink_param_request_read_message(SYSID, COMPID, b"", len(store))), GCS, 0)
    out = drain(svc)
    assert values(out) == [] and len(statustexts(out)) == 1


def test_set_then_get_echoes_exactly_the_stored_float32_value(svc, store, tmp_path):
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"TST_P010", 0.1 + 1e-9,
                                                M.MAV_PARAM_TYPE_REAL32)), GCS, 0)
    (echo,) = [wire(m) for m in values(drain(svc))]
    assert echo.param_id == "TST_P010" and echo.param_value == store["TST_P010"]
    assert store["TST_P010"] == float(np.float32(0.1 + 1e-9))
    svc.handle(wire(M.MAVLink_param_request_read_message(SYSID, COMPID, b"TST_P010", -1)), GCS, 0)
    (got,) = [wire(m) for m in values(drain(svc))]
    assert got.param_value == echo.param_value
    assert ParamStore(store.specs, tmp_path / "values.yaml")["TST_P010"] == echo.param_value  # persisted


def test_setting_the_same_value_still_echoes_once(svc, store):
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"TST_P002", store["TST_P002"], 9)), GCS, 0)
    assert len(values(drain(svc))) == 1


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e6, -101.0])
def test_bad_values_are_refused_with_nothing_changed_a_statustext_and_the_unchanged_value(svc, store, value):
    before = store.snapshot()
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"TST_P005", value,
                                                M.MAV_PARAM_TYPE_REAL32)), GCS, 0)
    out = drain(svc)
    assert store.snapshot() == before
    (text,) = statustexts(out)
    assert text.severity == M.MAV_SEVERITY_ERROR and "TST_P005" in text.text
    (echo,) = values(out)
    assert echo.param_id == "TST_P005" and echo.param_value == before["TST_P005"]
    assert not store.values_path.exists()


def test_a_fractional_value_for_an_integer_parameter_is_refused(svc, store):
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"TST_MODE", 1.5, 9)), GCS, 0)
    out = drain(svc)
    assert store["TST_MODE"] == 1.0 and len(statustexts(out)) == 1 and values(out)[0].param_value == 1.0


def test_set_of_an_unknown_name_gets_a_statustext_only_and_changes_nothing(svc, store):
    before = store.snapshot()
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"NO_SUCH", 1.0, 9)), GCS, 0)
    out = drain(svc)
    assert store.snapshot() == before and values(out) == [] and len(statustexts(out)) == 1
    assert [m.get_type() for m in out] == ["STATUSTEXT", "PARAM_ERROR"]


def test_refusals_also_get_a_param_error_to_the_requester_before_the_echo(svc, store):
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"NO_SUCH", 1.0, 9)), GCS, 0)
    ((peer, err),) = [(p, m) for p, m in svc.outbox.drain() if m.get_type() == "PARAM_ERROR"]
    assert peer == GCS and err.error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST and err.param_id == "NO_SUCH"
    assert (err.target_system, err.target_component) == (255, 190)
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"TST_P001", 1e6, 9)), GCS, 0)
    kinds = [m.get_type() for _, m in svc.outbox.drain()]
    assert kinds.index("PARAM_ERROR") < kinds.index("PARAM_VALUE")
    svc.handle(wire(M.MAVLink_param_request_read_message(SYSID, COMPID, b"NO_SUCH", -1)), GCS, 0)
    errors = [m.error for m in drain(svc) if m.get_type() == "PARAM_ERROR"]
    assert errors == [M.MAV_PARAM_ERROR_DOES_NOT_EXIST]


def test_param_error_can_be_turned_off(store):
    svc = ParamService(store, Outbox(), SYSID, COMPID, 10, param_error=False)
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"NO_SUCH", 1.0, 9)), GCS, 0)
    assert [m.get_type() for m in drain(svc)] == ["STATUSTEXT"]


def test_an_integer_param_type_is_decoded_bytewise(svc, store):
    as_float = struct.unpack("<f", struct.pack("<i", 3))[0]
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"TST_MODE", as_float,
                                                M.MAV_PARAM_TYPE_INT32)), GCS, 0)
    (echo,) = values(drain(svc))
    assert store["TST_MODE"] == 3.0 and echo.param_value == 3.0 and echo.param_type == M.MAV_PARAM_TYPE_REAL32


def test_set_addressed_to_another_component_is_ignored(svc, store):
    before = store.snapshot()
    assert not svc.handle(wire(M.MAVLink_param_set_message(SYSID, 42, b"TST_P001", 5.0, 9)), GCS, 0)
    assert store.snapshot() == before and drain(svc) == []


def test_a_change_by_another_path_is_broadcast(svc, store):
    store.set("TST_P001", 7.0)
    (m,) = values(drain(svc))
    assert m.param_id == "TST_P001" and m.param_value == 7.0


def test_param_id_is_decoded_from_str_or_nul_padded_bytes():
    assert decode_param_id(b"ABC\x00\x00garbage") == "ABC"
    assert decode_param_id("ABC\x00") == "ABC"
    assert decode_param_id(b"ABCDEFGHIJKLMNOP") == "ABCDEFGHIJKLMNOP"


def test_param_value_helper_builds_the_message_for_index_i(store):
    m = wire(param_value_msg(store, 5))
    assert (m.param_id, m.param_index, m.param_count, m.param_type) == (store.name_at(5), 5, len(store), 9)


def test_list_of_the_real_schema_fits_in_a_few_ticks_at_the_default_pace():
    store = ParamStore.load(values_path=None, persist=False)
    svc = ParamService(store, Outbox(), SYSID, COMPID, rate_per_tick=25)
    svc.handle(wire(M.MAVLink_param_request_list_message(SYSID, 0)), GCS, 0)
    idx = []
    for t in range(1000):
        svc.tick(t)
        idx += [m.param_index for m in values(drain(svc))]
        if not svc.streaming:
            break
    assert idx == list(range(len(store)))


def test_param_set_of_a_filter_cut_off_at_or_above_the_loop_nyquist_rate_is_refused(tmp_path):
    """NI_FILT_HZ 60 lies inside its range (0.5-200 Hz) but at a 100 Hz loop the filter cannot
    be built: PARAM_SET refuses it with the old value echoed, and nothing is saved (an accepted
    60 used to be saved and then raised in every control step and on every restart)."""

    store = ParamStore(load_schema(), tmp_path / "values.yaml", context={"LOOP_HZ": 100.0})
    svc = ParamService(store, Outbox(), SYSID, COMPID, rate_per_tick=25)
    before = store["NI_FILT_HZ"]
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"NI_FILT_HZ", 60.0,
                                                M.MAV_PARAM_TYPE_REAL32)), GCS, 0)
    out = drain(svc)
    assert store["NI_FILT_HZ"] == before and not store.values_path.exists()
    (echo,) = values(out)
    assert echo.param_value == before
    (text,) = statustexts(out)
    assert "NI_FILT_HZ" in text.text
    svc.handle(wire(M.MAVLink_param_set_message(SYSID, COMPID, b"NI_FILT_HZ", 40.0,
                                                M.MAV_PARAM_TYPE_REAL32)), GCS, 0)
    assert store["NI_FILT_HZ"] == 40.0 and values(drain(svc))[0].param_value == 40.0
