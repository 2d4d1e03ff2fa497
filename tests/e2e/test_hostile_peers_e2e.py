"""Hostile peers on the API link, the real processes (design.md §6.3).

* A second peer schedules offboard setpoints far ahead (now and now + 1e9 ms): the setpoint
  beyond COM_OF_AHEAD_MAX is dropped, and the peer's schedule (the part within the bound)
  defers none of the real ground station's commands; its LAND is acknowledged at once and
  the vehicle lands and disarms.
* Hundreds of peers that each send one HEARTBEAT: the peer table stays at its bound (only the
  most recently heard get the link's broadcasts) and a parameter read is still answered.
"""

from __future__ import annotations

import select
import socket
import time

from e2e_util import UdpPeer
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.peers import MAX_PEERS, PEER_TIMEOUT_S
from gcs_scripts.client.vehicle import Vehicle
from gcs_scripts.flight.processes import free_udp_port

ALT_M = 2.0
HOSTILE_SYSID = 77
POS_ONLY = 0b110111111000


def _hover(v: Vehicle) -> None:
    v.arm()
    v.takeoff(ALT_M)
    v.wait_altitude(ALT_M - 0.15, ALT_M + 0.15, hold_s=1.0, timeout_s=30)


def _setpoint(t_ms: int) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_set_position_target_local_ned_message(
        int(t_ms), 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, 0.0, 0.0, -ALT_M, 0, 0, 0, 0, 0, 0, 0, 0)


def test_a_second_peers_far_schedule_neither_defers_nor_blocks_the_gcs_land(start_pair):
    api = ("127.0.0.1", free_udp_port())     # the autopilot's API link port (it sends to the client's)
    pair = start_pair(autopilot_args=["--api-bind", str(api[1])])
    v = pair.connect()
    _hover(v)
    with UdpPeer(sysid=HOSTILE_SYSID, compid=190) as hostile:
        now = v.time_boot_ms
        hostile.send(_setpoint(now), api)
        hostile.send(_setpoint(now + 20_000), api)          # within COM_OF_AHEAD_MAX: a schedule
        hostile.send(_setpoint(now + 1_000_000_000), api)   # beyond it: dropped
        # the real GCS's commands are its own: answered now, not at the end of the peer's schedule
        assert v.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE,
                              [mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION]) == mavlink.MAV_RESULT_ACCEPTED
        v.land(timeout_s=10.0)
        v.wait_landed(timeout_s=30)
        v.wait_disarmed(timeout_s=15)
    assert any("too far ahead" in t for t in v.statustexts), v.statustexts
    v.close()


def _drain(socks: list[socket.socket]) -> set[int]:
    """Indices of the sockets that had any datagram queued (read them empty)."""
    heard = set()
    for i, s in enumerate(socks):
        while True:
            try:
                s.recv(65535)
            except BlockingIOError:
                break
            heard.add(i)
    return heard


def test_hundreds_of_one_heartbeat_peers_keep_the_table_at_its_bound(start_pair):
    api = ("127.0.0.1", free_udp_port())     # the autopilot's API link port (it sends to the client's)
    pair = start_pair(autopilot_args=["--api-bind", str(api[1])])
    v = pair.connect()
    enc = mavlink.MAVLink(None, srcSystem=200, srcComponent=190)
    hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    socks = []
    try:
        for _ in range(300):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            s.sendto(hb.pack(enc), api)
            socks.append(s)
        sent_at = time.monotonic()
        v.wait_vehicle_time(1.0, "telemetry after the heartbeats")
        # a parameter read is still answered (the link is not choked by 300 destinations)
        assert v.get_param("MPC_LAND_SPEED") > 0
        _drain(socks)                          # what went out while the table filled
        heard: set[int] = set()                # then: who still gets the broadcasts?
        t_end = time.monotonic() + 1.5
        in_time = t_end < sent_at + PEER_TIMEOUT_S  # (later, the crowd has expired altogether)
        while time.monotonic() < t_end:
            select.select(socks[-MAX_PEERS:], [], [], 0.05)
            v.pump(0.0)
            heard |= _drain(socks)
        assert len(heard) <= MAX_PEERS, sorted(heard)
        assert heard or not in_time
        assert heard <= set(range(len(socks) - MAX_PEERS, len(socks)))   # the most recently heard
        assert v.get_param("MPC_LAND_SPEED") > 0
    finally:
        for s in socks:
            s.close()
        v.close()
