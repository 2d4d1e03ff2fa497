"""Hostile single packets and a flood against the real processes while hovering (design.md §6.3).

* Non-finite command parameters (SET_MESSAGE_INTERVAL with an infinite interval for the
  messages whose conversion used to overflow, REQUEST_MESSAGE AVAILABLE_MODES with an infinite
  index) get a COMMAND_ACK that is not ACCEPTED; the vehicle keeps hovering, armed, in its mode.
* A PARAM_SET inside the schema's range that breaks a cross-constraint (NI_FILT_HZ 60 at a 100 Hz
  loop) is answered with the old value and nothing is saved.
* A flood of datagrams on the GCS port of a real-time pair: the lockstep keeps real time (the
  link reads at most its budget per step; the rest waits in, or overflows, the socket), the API
  link answers its parameter reads, and the vehicle keeps its hover.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time

import pytest
import yaml
from e2e_util import UdpPeer
from pymavlink.dialects.v20 import common as mavlink

from gcs_scripts.client.vehicle import Vehicle
from gcs_scripts.flight.processes import free_udp_port

pytestmark = pytest.mark.e2e

ALT_M = 2.0
HOSTILE_SYSID = 77
#: The messages whose interval conversion overflowed on +inf (SET_MESSAGE_INTERVAL param2).
OVERFLOWING_IDS = (30, 32, 245)
AVAILABLE_MODES_ID = 435  # not in pymavlink's common dialect


def _hover(v: Vehicle) -> None:
    v.arm()
    v.takeoff(ALT_M)
    v.wait_altitude(ALT_M - 0.15, ALT_M + 0.15, hold_s=1.0, timeout_s=30)


def _command(cmd: int, *params: float) -> mavlink.MAVLink_message:
    p = [*params, *[0.0] * (7 - len(params))]
    return mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p)


def _still_hovering(v: Vehicle, custom_mode: int) -> None:
    v.wait_altitude(ALT_M - 0.2, ALT_M + 0.2, hold_s=1.0, timeout_s=10)
    hb = v.latest("HEARTBEAT")
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == custom_mode


def test_non_finite_command_parameters_and_a_constraint_breaking_param_set_change_nothing(start_pair):
    api = ("127.0.0.1", free_udp_port())
    pair = start_pair(autopilot_args=["--api-bind", str(api[1])])
    v = pair.connect()
    _hover(v)
    mode = v.latest("HEARTBEAT").custom_mode
    filt_before = v.get_param("NI_FILT_HZ")
    with UdpPeer(sysid=HOSTILE_SYSID, compid=190) as hostile:
        attacks = [(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(i), math.inf)) for i in OVERFLOWING_IDS]
        attacks += [(mavlink.MAV_CMD_REQUEST_MESSAGE, (float(AVAILABLE_MODES_ID), x))
                    for x in (math.inf, -math.inf)]
        for cmd, params in attacks:
            hostile.send(_command(cmd, *params), api)
            ack, _ = hostile.wait_for("COMMAND_ACK", 10.0, lambda m, c=cmd: m.command == c)
            assert ack.result == mavlink.MAV_RESULT_DENIED, (cmd, params, ack.result)
        hostile.send(mavlink.MAVLink_param_set_message(1, 1, b"NI_FILT_HZ", 60.0,
                                                       mavlink.MAV_PARAM_TYPE_REAL32), api)
        echo, _ = hostile.wait_for("PARAM_VALUE", 10.0, lambda m: m.param_id == "NI_FILT_HZ")
        assert echo.param_value == pytest.approx(filt_before)
    _still_hovering(v, mode)
    assert v.get_param("NI_FILT_HZ") == pytest.approx(filt_before)
    assert "NI_FILT_HZ" not in (yaml.safe_load(pair.params_path.read_text()) or {})
    assert any("NI_FILT_HZ" in t for t in v.statustexts), v.statustexts
    assert pair.autopilot.popen.poll() is None
    v.land(timeout_s=10.0)
    v.wait_landed(timeout_s=30)
    v.close()


FLOOD = r"""
import socket, sys, time
from pymavlink.dialects.v20 import common as mavlink
enc = mavlink.MAVLink(None, srcSystem=66, srcComponent=190)
hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                       0, 0, 0, 3).pack(enc)
junk = bytes(range(256)) * 2
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
dst = ("127.0.0.1", int(sys.argv[1]))
n, t_end = 0, time.monotonic() + float(sys.argv[2])
while time.monotonic() < t_end:
    for _ in range(200):
        try:
            s.sendto(hb, dst)
            s.sendto(junk, dst)
        except OSError:
            pass
    n += 400
print(n)
"""


def _vehicle_rate(v: Vehicle, wall_s: float) -> float:
    """Vehicle seconds per wall second over ``wall_s``, as the client hears them."""
    v.pump(0.0)
    t0, w0 = v.time_boot_ms, time.monotonic()
    while time.monotonic() - w0 < wall_s:
        v.pump(0.05)
    return (v.time_boot_ms - t0) / 1000.0 / (time.monotonic() - w0)


def test_a_flood_on_the_gcs_port_slows_the_gcs_not_the_flight(start_pair):
    gcs_port = free_udp_port()
    # real time: the flight's own pace is what the flood must not break
    pair = start_pair(autopilot_args=["--gcs-bind", str(gcs_port), "--speed", "1"],
                      sitl_args=["--speed", "1"])
    v = pair.connect()  # on the API link
    _hover(v)
    mode = v.latest("HEARTBEAT").custom_mode
    calm = _vehicle_rate(v, 2.0)
    assert calm == pytest.approx(1.0, abs=0.1)
    flooder = subprocess.Popen([sys.executable, "-c", FLOOD, str(gcs_port), "6"],
                               stdout=subprocess.PIPE, text=True)
    try:
        time.sleep(0.5)
        answered, probes = 0, 0
        t0 = v.time_boot_ms
        w0 = time.monotonic()
        while time.monotonic() - w0 < 4.0:  # one-second health probes on the API link
            probes += 1
            try:
                v.get_param("MPC_LAND_SPEED", timeout_s=1.0)
                answered += 1
            except Exception:  # a missed probe is what is counted here
                pass
        flooded = (v.time_boot_ms - t0) / 1000.0 / (time.monotonic() - w0)
        sent = int(flooder.communicate(timeout=30)[0])
    finally:
        flooder.kill()
        flooder.wait()
    assert sent > 10_000
    assert answered >= probes - 1, (answered, probes)
    assert flooded >= 0.9 * calm, (flooded, calm)
    _still_hovering(v, mode)
    v.land(timeout_s=10.0)
    v.wait_landed(timeout_s=30)
    v.close()
