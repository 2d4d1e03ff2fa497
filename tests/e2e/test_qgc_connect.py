"""The sequence QGroundControl runs on connect, replayed with pymavlink against the real autopilot.

QGroundControl's InitialConnectStateMachine, per vehicle: HEARTBEAT -> AUTOPILOT_VERSION
(MAV_CMD_REQUEST_MESSAGE) -> the standard modes (AVAILABLE_MODES by index, from 1) ->
component metadata (COMPONENT_METADATA, then the general and the parameter metadata JSON
over MAVLink FTP) -> the parameters (PARAM_REQUEST_LIST) -> mission, fence and rally download.
Each answer is checked against its mavlink.io spec within QGroundControl's timeouts: a command
ACK within 3 s (its command retry interval), an FTP reply within 1 s (FTPManager's
ack-or-nak timeout), a mission-protocol reply within 1 s, the parameter list with no gap over
1 s. At the end pymavlink changes the mode by name (``px4_map``, what ``mavutil.set_mode``
sends for a PX4 vehicle) and reads it back by name from the HEARTBEAT.
"""

from __future__ import annotations

import json
import socket
import struct
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import development as dev

from autopilot.commander.modes import MODE_TABLE
from autopilot.mavlink.component_metadata import MSG_ID_COMPONENT_METADATA, ComponentMetadataMessage
from autopilot.mavlink.ftp_protocol import Err, Op, parse
from autopilot.params.store import load_schema

M = dev
ACK_TIMEOUT_S = 3.0
FTP_TIMEOUT_S = 1.0
MISSION_TIMEOUT_S = 1.0
PARAM_GAP_S = 1.0
SYSID, COMPID = 1, 1


@pytest.fixture
def gcs_socket_closed():
    """Every Gcs a test makes, closed at its end."""
    made: list[Gcs] = []
    yield made
    for g in made:
        g.sock.close()


@pytest.fixture
def knows_component_metadata():
    """pymavlink 2.4.x has no message 397: teach this test's parser the autopilot's definition."""
    M.mavlink_map[MSG_ID_COMPONENT_METADATA] = ComponentMetadataMessage
    yield
    M.mavlink_map.pop(MSG_ID_COMPONENT_METADATA, None)


class Gcs:
    """A ground station listening where the autopilot sends (as QGroundControl on 14550), answering
    the address it hears from; pymavlink packing and parsing, bounded waits."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.dest = None
        self.mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = M.MAVLink(None)
        self.rx.robust_parsing = True
        self.pending: list = []
        self.ftp_seq = 0

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.dest)

    def wait(self, kind: str, timeout_s: float, pred=lambda m: True):
        deadline = time.monotonic() + timeout_s
        while True:
            while self.pending:
                m = self.pending.pop(0)
                if m.get_type() == kind and pred(m):
                    return m
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {kind} within {timeout_s} s")
            self.sock.settimeout(left)
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            self.dest = addr
            self.pending.extend(m for m in (self.rx.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")

    def command(self, cmd: int, *params: float):
        p = (list(params) + [0.0] * 7)[:7]
        self.send(M.MAVLink_command_long_message(SYSID, COMPID, cmd, 0, *p))
        return self.wait("COMMAND_ACK", ACK_TIMEOUT_S, lambda a: a.command == cmd)

    def request(self, msg_id: int, kind: str, *params: float, pred=lambda m: True):
        ack = self.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id, *params)
        assert ack.result == M.MAV_RESULT_ACCEPTED, (kind, ack)
        return self.wait(kind, ACK_TIMEOUT_S, pred)

    def ftp(self, opcode: int, session: int = 0, size: int = 0, offset: int = 0, data: bytes = b"") -> list:
        """One FTP request; its replies (a burst gives several, the last flagged burst_complete)."""
        seq = self.ftp_seq
        hdr = struct.pack("<HBBBBBBI", seq, session, opcode, size or len(data), 0, 0, 0, offset) + data
        self.send(M.MAVLink_file_transfer_protocol_message(0, SYSID, COMPID, list(hdr.ljust(251, b"\x00"))))
        replies = []
        while True:
            m = self.wait("FILE_TRANSFER_PROTOCOL", FTP_TIMEOUT_S)
            assert (m.target_system, m.target_component) == (255, 190)
            r = parse(m.payload)
            assert r.req_opcode == opcode and r.session == session and r.seq == seq + 1 + len(replies)
            replies.append(r)
            if opcode != Op.BURST_READ_FILE or r.opcode == Op.NAK or r.burst_complete:
                self.ftp_seq = r.seq + 1
                return replies

    def download(self, path: str) -> bytes:
        (ack,) = self.ftp(Op.OPEN_FILE_RO, data=path.encode())
        assert ack.opcode == Op.ACK and ack.size == 4, (path, ack)
        size = struct.unpack("<I", ack.data)[0]
        data = bytearray()
        while True:
            replies = self.ftp(Op.BURST_READ_FILE, size=239, offset=len(data))
            for r in replies:
                if r.opcode == Op.NAK:
                    assert r.data[0] == Err.EOF and len(data) == size
                    (done,) = self.ftp(Op.TERMINATE_SESSION)
                    assert done.opcode == Op.ACK
                    return bytes(data)
                assert r.offset == len(data)
                data += r.data


def test_qgroundcontrol_connect_sequence_gets_every_answer_per_spec_in_time(
        start_pair, knows_component_metadata, gcs_socket_closed):
    pair = start_pair()
    gcs = Gcs(pair.api_port)
    gcs_socket_closed.append(gcs)
    hb = gcs.wait("HEARTBEAT", 30.0, lambda m: m.get_srcComponent() == COMPID)
    gcs.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and hb.type == M.MAV_TYPE_TRICOPTER
    assert mavutil.mode_string_v10(hb) == "LOITER"  # the boot mode, Hold

    ver = gcs.request(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, "AUTOPILOT_VERSION")
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    assert ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert ver.flight_sw_version >> 24 == 1 and (ver.flight_sw_version >> 16) & 0xFF >= 15  # PX4 >= 1.15

    first = gcs.request(M.MAVLINK_MSG_ID_AVAILABLE_MODES, "AVAILABLE_MODES", 1,
                        pred=lambda m: m.mode_index == 1)
    modes = {first.custom_mode}
    for i in range(2, first.number_modes + 1):
        modes.add(gcs.request(M.MAVLINK_MSG_ID_AVAILABLE_MODES, "AVAILABLE_MODES", i,
                              pred=lambda m, i=i: m.mode_index == i).custom_mode)
    assert modes == {info.mode.custom_mode for info in MODE_TABLE}

    meta = gcs.request(MSG_ID_COMPONENT_METADATA, "COMPONENT_METADATA")
    assert meta.uri.startswith("mftp://[;comp=1]")
    general_path = meta.uri.removeprefix("mftp://[;comp=1]")
    general = gcs.download(general_path)
    (crc,) = gcs.ftp(Op.CALC_FILE_CRC32, data=general_path.encode())
    assert struct.unpack("<I", crc.data)[0] == meta.file_crc
    (entry,) = json.loads(general)["metadataTypes"]
    assert entry["type"] == 1
    param_meta = json.loads(gcs.download(entry["uri"].removeprefix("mftp://[;comp=1]")))
    schema = load_schema()
    assert param_meta["version"] == 1 and [p["name"] for p in param_meta["parameters"]] == sorted(schema)

    gcs.send(M.MAVLink_param_request_list_message(SYSID, COMPID))
    seen: dict[int, str] = {}
    while len(seen) < len(schema):
        pv = gcs.wait("PARAM_VALUE", PARAM_GAP_S)
        assert pv.param_count == len(schema) and pv.param_type == M.MAV_PARAM_TYPE_REAL32
        seen[pv.param_index] = pv.param_id
    assert sorted(seen.values()) == sorted(schema)

    for mtype in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        gcs.send(M.MAVLink_mission_request_list_message(SYSID, COMPID, mtype))
        count = gcs.wait("MISSION_COUNT", MISSION_TIMEOUT_S, lambda m, t=mtype: m.mission_type == t)
        assert count.count == 0 and (count.target_system, count.target_component) == (255, 190)

    base, main, sub = mavutil.px4_map["POSCTL"]  # mavutil.set_mode("POSCTL") on a PX4 vehicle
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, base, main, sub).result == M.MAV_RESULT_ACCEPTED
    gcs.wait("HEARTBEAT", 3.0,
             lambda m: m.get_srcComponent() == COMPID and mavutil.mode_string_v10(m) == "POSCTL")
