"""Command protocol: one COMMAND_ACK per command with the right MAV_RESULT (mavlink.io)."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import HOME, SYSID, Stack, wire

from autopilot.commander.modes import FlightMode
from autopilot.commander.vehicle import FORCE_MAGIC

M = dev
ACC, TMP, DEN, FAIL = (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_TEMPORARILY_REJECTED, M.MAV_RESULT_DENIED,
                         M.MAV_RESULT_FAILED)


def test_unknown_command_is_answered_unsupported():
    s = Stack()
    for cmd in (M.MAV_CMD_DO_SET_SERVO, M.MAV_CMD_PREFLIGHT_CALIBRATION, 31999, M.MAV_CMD_DO_SET_HOME):
        assert s.command(cmd) == M.MAV_RESULT_UNSUPPORTED


def test_ack_goes_to_the_sender_with_its_ids():
    s = Stack()
    s.send(M.MAVLink_command_long_message(SYSID, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0),
           peer=("10.0.0.2", 5000), src=(42, 7))
    (peer, ack), = s.outbox.drain()
    assert peer == ("10.0.0.2", 5000)
    assert (ack.target_system, ack.target_component) == (42, 7)
    wire(ack)  # encodes


def test_command_for_another_system_or_component_is_ignored():
    s = Stack()
    assert not s.send(M.MAVLink_command_long_message(2, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0))
    assert not s.send(M.MAVLink_command_long_message(SYSID, 100, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0))
    assert s.drain() == []
    assert s.send(M.MAVLink_command_long_message(0, 0, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0))


def test_arm_takeoff_land_sequence_is_accepted():
    s = Stack()
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACC
    assert s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0) == ACC
    s.run(8.0)
    assert s.v.mode is FlightMode.LOITER and abs(s.plant.pos[2] - 2.0) < 0.05
    assert s.command(M.MAV_CMD_NAV_LAND) == ACC
    s.run(10.0)
    assert not s.v.armed


def test_arm_is_temporarily_rejected_when_estimator_not_converged():
    s = Stack()
    s.plant.estimator_ok = False
    s.step()
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == TMP
    s.step()
    texts = [m.text for m in s.drain() if m.get_type() == "STATUSTEXT"]
    assert any("estimator" in t for t in texts)


def test_arm_disarm_with_a_bad_param1_is_denied():
    s = Stack()
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 2) == DEN


def test_force_disarm_magic_disarms_in_the_air():
    s = Stack()
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
    s.run(4.0)
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == TMP
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_MAGIC) == ACC
    assert not s.v.armed


def test_takeoff_nan_altitude_uses_mis_takeoff_alt():
    s = Stack(MIS_TAKEOFF_ALT=1.5)
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert s.command(M.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7)) == ACC
    s.run(8.0)
    assert abs(s.plant.pos[2] - 1.5) < 0.05


def test_takeoff_negative_altitude_is_denied():
    s = Stack()
    assert s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, -3.0) == DEN


def test_do_set_mode_px4_form_switches_modes():
    s = Stack()
    flag = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert s.command(M.MAV_CMD_DO_SET_MODE, flag, 4, 6) == ACC
    assert s.v.mode is FlightMode.LAND
    assert s.command(M.MAV_CMD_DO_SET_MODE, flag | M.MAV_MODE_FLAG_SAFETY_ARMED, 3, 0) == ACC
    assert s.v.mode is FlightMode.POSCTL
    assert s.command(M.MAV_CMD_DO_SET_MODE, flag, 1, 0) == DEN  # MANUAL not flown
    assert s.command(M.MAV_CMD_DO_SET_MODE, 0, 4, 3) == DEN  # no custom-mode flag


def test_offboard_mode_is_rejected_without_a_setpoint_stream():
    s = Stack()
    flag = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert s.command(M.MAV_CMD_DO_SET_MODE, flag, 6, 0) == TMP


def test_legacy_set_mode_message_is_acked_as_do_set_mode():
    s = Stack()
    s.send(M.MAVLink_set_mode_message(SYSID, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, (4 << 16) | (5 << 24)))
    ack, = s.drain()
    assert ack.command == M.MAV_CMD_DO_SET_MODE and ack.result == ACC
    assert s.v.mode is FlightMode.RTL


def test_do_set_standard_mode_maps_and_unsupported_fails():
    s = Stack()
    assert s.command(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_LAND) == ACC
    assert s.v.mode is FlightMode.LAND
    assert s.command(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_POSITION_HOLD) == ACC
    assert s.v.mode is FlightMode.POSCTL
    assert s.command(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_ORBIT) == FAIL
    assert s.command(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_NON_STANDARD) == FAIL


def test_set_message_interval_changes_a_stream_rate():
    s = Stack()
    s.drain()
    assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 100_000) == ACC
    s.run(2.0)
    n = sum(m.get_type() == "ATTITUDE" for m in s.drain())
    assert n == 20
    assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1) == ACC
    s.run(1.0)
    assert not any(m.get_type() == "ATTITUDE" for m in s.drain())
    assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 0) == ACC
    s.run(1.0)
    assert sum(m.get_type() == "ATTITUDE" for m in s.drain()) == int(s.params["SR_ATTITUDE"])


def test_set_message_interval_of_an_unknown_stream_is_denied():
    s = Stack()
    assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_BATTERY_STATUS, 1e5) == DEN
    assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 1e5) == DEN


def test_request_message_is_acked_then_answered_once():
    s = Stack()
    s.step()
    s.drain()
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION) == ACC
    types = [m.get_type() for m in s.last]
    assert types.index("COMMAND_ACK") < types.index("HOME_POSITION") and types.count("HOME_POSITION") == 1
    home = s.last[types.index("HOME_POSITION")]
    assert home.latitude == round(HOME.lat_deg * 1e7) and home.altitude == round(HOME.alt_m * 1000)


def test_request_message_of_an_unknown_message_is_denied():
    s = Stack()
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_BATTERY_STATUS) == DEN


def test_autopilot_version_reports_honest_capabilities():
    s = Stack()
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ACC
    ver = next(m for m in s.last if m.get_type() == "AUTOPILOT_VERSION")
    want = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET)
    assert ver.capabilities == want
    assert s.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == ACC
    assert any(m.get_type() == "AUTOPILOT_VERSION" for m in s.last)
    wire(ver)


def test_reposition_flies_to_a_global_point():
    s = Stack()
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
    s.run(8.0)
    lat, lon, alt = HOME.to_global(5.0, 3.0, -4.0)  # 5 m north, 3 m east, 4 m up
    s.drain()
    s.send(M.MAVLink_command_int_message(SYSID, 1, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                         -1, 0, 0, math.nan, round(lat * 1e7), round(lon * 1e7), alt))
    ack, = s.drain()
    assert ack.result == ACC
    s.run(15.0)
    np.testing.assert_allclose(s.plant.pos, [5.0, -3.0, 4.0], atol=0.02)  # W: y west


def test_reposition_in_an_unsupported_frame_is_denied():
    s = Stack()
    s.send(M.MAVLink_command_int_message(SYSID, 1, M.MAV_FRAME_BODY_FRD, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                         -1, 0, 0, math.nan, 0, 0, 0))
    assert s.drain()[0].result == DEN


def test_every_command_gets_exactly_one_ack():
    s = Stack()
    for cmd in range(0, 600, 7):
        s.send(M.MAVLink_command_long_message(SYSID, 1, cmd, 0, 0, 0, 0, 0, 0, 0, 0))
        acks = [m for m in s.drain() if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == cmd


def test_legacy_get_home_position_is_answered():
    s = Stack()
    assert s.command(M.MAV_CMD_GET_HOME_POSITION) == ACC
    assert [m.get_type() for m in s.last].count("HOME_POSITION") == 1


def test_registered_handler_answers_its_command():
    s = Stack()
    seen = []
    s.commands.register_command_handler(M.MAV_CMD_DO_SET_MISSION_CURRENT,
                                        lambda r: seen.append((r.param1, r.param2)) or ACC)
    assert s.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 3, 1) == ACC
    assert seen == [(3.0, 1.0)]


def test_retransmitted_command_is_answered_with_the_first_result_not_redone():
    s = Stack()
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    takeoff = (0, 0, 0, math.nan, math.nan, math.nan, 2.0)
    s.send(M.MAVLink_command_long_message(SYSID, 1, M.MAV_CMD_NAV_TAKEOFF, 0, *takeoff))
    s.run(3.0)  # the vehicle is climbing: a fresh takeoff would be rejected
    s.drain()
    s.send(M.MAVLink_command_long_message(SYSID, 1, M.MAV_CMD_NAV_TAKEOFF, 1, *takeoff))
    acks = [m for m in s.drain() if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].result == ACC
    assert s.command(M.MAV_CMD_NAV_TAKEOFF, *takeoff) == TMP  # a new command (confirmation 0) is judged anew


def test_takeoff_param7_at_or_above_home_amsl_is_read_as_amsl_as_px4_and_qgroundcontrol_send_it():
    """QGroundControl's PX4 plugin sends NAV_TAKEOFF param7 as AMSL (home + height); a value
    below the home altitude stays a height above the takeoff point (pymavlink, MAVProxy)."""
    s = Stack()
    home_alt = HOME.alt_m
    assert home_alt > 100.0  # the sim's home (1111 m): the two readings cannot meet
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, home_alt + 1.5) == ACC
    s.run(8.0)
    assert abs(s.plant.pos[2] - 1.5) < 0.05
    assert s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, home_alt + 500.0) == DEN
