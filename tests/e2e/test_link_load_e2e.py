"""The link under load, the real processes (design.md §6.2, §6.3).

* A PARAM_SET flood on the GCS port, every set a change, keeps the vehicle clock of a pair paced
  at real time within 0.8 of real time, measured beside a flood of same-value sets (which never
  wrote the file); the port answers a parameter read within 1 s after the flood, and the values
  file holds the last value echoed.
* A ground station on an ephemeral port keeps its telemetry while 64 heartbeat-only ports come
  and go (about 190 HEARTBEAT/s): it has sent parameter traffic, so they never evict it.
"""

from __future__ import annotations

import re
import socket
import threading
import time

import yaml
from e2e_util import UdpPeer
from pymavlink.dialects.v20 import common as mavlink

from gcs_scripts.client.vehicle import connect
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.processes import free_udp_port

FLOOD_S = 4.0
FLOOD_RATE = 4000.0  # PARAM_SET per second (the link reads 64 datagrams per loop iteration)


def _gcs_port(pair: SitlPair) -> int:
    return int(pair.autopilot.wait_for_line(r"GCS link: udp [^ ]*?:(\d+) ").group(1))


def _flood(port: int, values: list[float], seconds: float, rate: float) -> int:
    enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    frames = [enc.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", v, mavlink.MAV_PARAM_TYPE_REAL32).pack(enc)
              for v in values]
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        t0 = time.monotonic()
        while (now := time.monotonic()) < t0 + seconds:
            for _ in range(50):
                try:
                    s.sendto(frames[sent % len(frames)], ("127.0.0.1", port))
                except OSError:
                    pass
                sent += 1
            ahead = t0 + sent / rate - now
            if ahead > 0:
                time.sleep(ahead)
    return sent


def _clock_ratio(v, port: int, values: list[float]) -> float:
    """Vehicle seconds per wall second while ``values`` flood the GCS port."""
    th = threading.Thread(target=_flood, args=(port, values, FLOOD_S, FLOOD_RATE), daemon=True)
    v.pump(0.2)
    t0_wall, t0_ms = time.monotonic(), v.time_boot_ms
    th.start()
    while th.is_alive():
        v.pump(0.05)
    t1_wall, t1_ms = time.monotonic(), v.time_boot_ms
    return (t1_ms - t0_ms) / 1e3 / (t1_wall - t0_wall)


def _read_answered_s(port: int, timeout_s: float = 3.0) -> float | None:
    """Seconds until a PARAM_REQUEST_READ on ``port`` is answered (None: not within the timeout)."""
    enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    dec = mavlink.MAVLink(None)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        s.settimeout(0.05)
        t0 = time.monotonic()
        s.sendto(enc.param_request_read_encode(1, 1, b"MPC_LAND_SPEED", -1).pack(enc), ("127.0.0.1", port))
        while time.monotonic() < t0 + timeout_s:
            try:
                data = s.recv(65535)
            except TimeoutError:
                continue
            for m in dec.parse_buffer(bytearray(data)) or []:
                if m.get_type() == "PARAM_VALUE" and m.param_id == "MPC_LAND_SPEED":
                    return time.monotonic() - t0
    return None


def test_a_param_set_flood_keeps_the_vehicle_clock_and_the_port_answers_after_it():
    with SitlPair(speed="1", params_values={}, gcs=False) as pair:
        port = _gcs_port(pair)
        v = connect(pair.api_connect, timeout_s=30, progress=None)
        v.wait(lambda: v.pump() and v.time_boot_ms, lambda t: t is not None and t > 2000,
               timeout_s=60, description="the pair stepping")
        same = _clock_ratio(v, port, [2.5])            # the default: never a change, never a write
        assert (_read_answered_s(port) or 9.0) < 1.0
        changing = _clock_ratio(v, port, [2.0, 3.0])   # every set a change
        after = _read_answered_s(port)
        print(f"vehicle clock / real time: same-value flood {same:.2f}, changing flood {changing:.2f}; "
              f"read answered {after} s after it")
        assert changing >= 0.8, (same, changing)
        assert after is not None and after < 1.0, after
        v.close()
        pair.autopilot.stop()  # SIGTERM: what is pending is written
        on_disk = yaml.safe_load(pair.params_path.read_text()) or {}
        assert on_disk.get("MIS_TAKEOFF_ALT") in (2.0, 3.0)
        assert re.search(r"Traceback", pair.autopilot.stderr) is None


def _count(peer: UdpPeer, seconds: float, hb, api, during=None) -> dict[str, int]:
    """Messages of each type the ground station ``peer`` receives in ``seconds`` of wall time
    (it sends its HEARTBEAT at 1 Hz; ``during`` is called every 0.05 s)."""
    counts: dict[str, int] = {}
    t_end = time.monotonic() + seconds
    next_hb = 0.0
    while (now := time.monotonic()) < t_end:
        if now >= next_hb:
            peer.send(hb, api)
            next_hb = now + 1.0
        if during is not None:
            during()
        got = peer.recv(0.05)
        while got is not None:
            kind = got[0].get_type()
            counts[kind] = counts.get(kind, 0) + 1
            got = peer.recv(0.0)
    return counts


def test_a_ground_station_keeps_its_telemetry_while_64_heartbeat_ports_come_and_go(start_pair):
    api = ("127.0.0.1", free_udp_port())
    pair = start_pair(autopilot_args=["--api-bind", str(api[1])])
    pair.connect().close()  # the pair stepping, pre-arm checks healthy
    hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    crowd_enc = mavlink.MAVLink(None, srcSystem=201, srcComponent=190)
    crowd_hb = hb.pack(crowd_enc)
    crowd: list[socket.socket] = []
    state = {"next": 0.0}

    def churn():
        """64 ports, each a HEARTBEAT about 3 times a second, replaced by new ports every second."""
        now = time.monotonic()
        if now >= state["next"]:
            state["next"] = now + 1.0
            for s in crowd:
                s.close()
            crowd[:] = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(64)]
        for s in crowd[int(now * 20) % 4::4]:   # a quarter of them every 0.05 s
            s.sendto(crowd_hb, api)

    with UdpPeer(sysid=255, compid=190) as gcs:
        gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, b"MPC_LAND_SPEED", -1), api)
        gcs.wait_for("PARAM_VALUE", 5.0)
        before = _count(gcs, 2.0, hb, api)
        try:
            during = _count(gcs, 4.0, hb, api, churn)
        finally:
            for s in crowd:
                s.close()
    rate = {k: (before.get(k, 0) / 2.0, during.get(k, 0) / 4.0) for k in ("HEARTBEAT", "ATTITUDE")}
    print(f"per wall second, before / during the crowd: {rate}")
    assert rate["HEARTBEAT"][1] > 0 and rate["ATTITUDE"][1] >= 0.5 * rate["ATTITUDE"][0], rate
