"""PX4 custom-mode encoding and the standard-modes microservice."""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import development as dev
from vehicle_sim import SYSID, Stack, wire

from autopilot.commander.modes import (
    MODE_TABLE,
    FlightMode,
    base_mode_flags,
    decode_custom_mode,
    encode_custom_mode,
    mode_from_custom_mode,
    mode_from_standard,
)

M = dev


def test_custom_mode_encoding_matches_px4():
    # px4_custom_mode.h: union { struct { uint16_t reserved; uint8_t main_mode; uint8_t sub_mode; };
    #                            uint32_t data; }
    for mode in FlightMode:
        data, = struct.unpack("<I", struct.pack("<HBB", 0, mode.main, mode.sub))
        assert mode.custom_mode == data
    assert FlightMode.OFFBOARD.custom_mode == 6 << 16 == 393216
    assert FlightMode.LOITER.custom_mode == (4 << 16) | (3 << 24) == 50593792
    assert FlightMode.POSCTL.custom_mode == 3 << 16
    assert FlightMode.TAKEOFF.custom_mode == (4 << 16) | (2 << 24)
    assert FlightMode.LAND.custom_mode == (4 << 16) | (6 << 24)
    assert FlightMode.RTL.custom_mode == (4 << 16) | (5 << 24)
    assert FlightMode.MISSION.custom_mode == (4 << 16) | (4 << 24)


def test_custom_mode_round_trips():
    for mode in FlightMode:
        assert decode_custom_mode(mode.custom_mode) == (mode.main, mode.sub)
        assert mode_from_custom_mode(mode.custom_mode) is mode
    assert encode_custom_mode(4, 3) == FlightMode.LOITER.custom_mode


def test_modes_not_flown_decode_to_none():
    assert mode_from_custom_mode(encode_custom_mode(1, 0)) is None  # MANUAL
    assert mode_from_custom_mode(encode_custom_mode(4, 1)) is None  # AUTO.READY
    assert mode_from_custom_mode(encode_custom_mode(3, 1)) is None  # POSCTL.ORBIT


def test_base_mode_carries_custom_mode_enabled_and_safety_armed():
    for mode in FlightMode:
        for armed in (False, True):
            b = base_mode_flags(mode, armed)
            assert b & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            assert bool(b & M.MAV_MODE_FLAG_SAFETY_ARMED) == armed
            assert bool(b & M.MAV_MODE_FLAG_AUTO_ENABLED) == mode.is_auto


def test_standard_modes_map_both_ways():
    for info in MODE_TABLE:
        if info.standard_mode != M.MAV_STANDARD_MODE_NON_STANDARD:
            assert mode_from_standard(info.standard_mode) is info.mode
    assert mode_from_standard(M.MAV_STANDARD_MODE_SAFE_RECOVERY) is FlightMode.RTL
    std = [i.standard_mode for i in MODE_TABLE if i.standard_mode]
    assert len(std) == len(set(std))  # one mode per standard mode


def test_heartbeat_identity_and_mode():
    s = Stack()
    s.step()
    hb = next(m for m in s.drain() if m.get_type() == "HEARTBEAT")
    assert hb.type == M.MAV_TYPE_TRICOPTER and hb.autopilot == M.MAV_AUTOPILOT_PX4
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == FlightMode.LOITER.custom_mode and hb.system_status == M.MAV_STATE_STANDBY
    assert hb.mavlink_version == 3
    wire(hb)
    s.v.arm(s.plant.t)
    s.run(1.0)
    hb = next(m for m in s.drain() if m.get_type() == "HEARTBEAT")
    assert hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == M.MAV_STATE_ACTIVE


def test_heartbeat_is_sent_at_1_hz_vehicle_time():
    s = Stack()
    s.drain()
    s.run(5.0)
    assert sum(m.get_type() == "HEARTBEAT" for m in s.drain()) == 5


def test_available_modes_lists_every_mode_with_index_from_1():
    s = Stack()
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AVAILABLE_MODES, 0) == M.MAV_RESULT_ACCEPTED
    modes = [m for m in s.last if m.get_type() == "AVAILABLE_MODES"]
    assert [m.mode_index for m in modes] == list(range(1, len(MODE_TABLE) + 1))
    assert all(m.number_modes == len(MODE_TABLE) for m in modes)
    assert {m.custom_mode for m in modes} == {f.custom_mode for f in FlightMode}
    for m in modes:
        wire(m)
        name = m.mode_name.rstrip(b"\0") if isinstance(m.mode_name, bytes) else m.mode_name
        assert (len(name) > 0) == (m.standard_mode == M.MAV_STANDARD_MODE_NON_STANDARD)
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AVAILABLE_MODES, 2) == M.MAV_RESULT_ACCEPTED
    one = [m for m in s.last if m.get_type() == "AVAILABLE_MODES"]
    assert len(one) == 1 and one[0].mode_index == 2
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AVAILABLE_MODES, 99) == M.MAV_RESULT_DENIED


def test_current_mode_is_sent_on_mode_change_with_intended_mode():
    s = Stack()
    s.step()
    s.drain()
    s.send(M.MAVLink_command_long_message(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                          M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 6, 0, 0, 0, 0))
    s.step()
    cm = [m for m in s.drain() if m.get_type() == "CURRENT_MODE"]
    assert cm and cm[-1].custom_mode == FlightMode.LAND.custom_mode
    assert cm[-1].standard_mode == M.MAV_STANDARD_MODE_LAND
    assert cm[-1].intended_custom_mode == FlightMode.LAND.custom_mode
    wire(cm[-1])


def test_gcs_heartbeat_is_tracked_only_from_ground_stations():
    s = Stack()
    s.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, 0, 0, 0, 3))
    assert s.heartbeat.gcs_peers == {}
    s.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    assert len(s.heartbeat.gcs_peers) == 1


def test_docs_modes_table_matches_the_encoding():
    from pathlib import Path
    doc = (Path(__file__).resolve().parents[2] / "docs" / "mavlink.md").read_text()
    rows = [r for r in doc.splitlines() if r.startswith("| ") and r.count("|") >= 7]
    found = {}
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        if len(cells) >= 4 and cells[1].isdigit() and cells[2].isdigit() and cells[3].isdigit():
            found[(int(cells[1]), int(cells[2]))] = int(cells[3])
    assert found == {(m.main, m.sub): m.custom_mode for m in FlightMode}
