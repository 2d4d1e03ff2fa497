"""The client's parameter and mission protocols against the autopilot's own services.

A minimal loopback shell (one GcsLink, the ParamService and MissionService, a fake vehicle
clock) in a thread: no plant, no controller. It checks that both sides of each microservice
agree before the full processes fly.
"""

from __future__ import annotations

import threading

import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.mission_service import MissionService
from autopilot.mavlink.params_service import ParamService
from autopilot.mavlink.service import Outbox
from autopilot.model.geo import Home
from autopilot.navigation.mission import MissionStore
from autopilot.navigation.mission_items import MissionItem
from autopilot.params.store import ParamStore
from gcs_scripts.client import vehicle as client
from gcs_scripts.client.protocols import same_item
from gcs_scripts.flight.processes import free_udp_port


class _MiniShell(threading.Thread):
    def __init__(self, gcs_port: int):
        super().__init__(daemon=True)
        self.outbox = Outbox()
        self.params = ParamStore.load(persist=False)
        self.link = GcsLink("api", ("127.0.0.1", 0), ("127.0.0.1", gcs_port), 1, 1)
        home = Home(51.0, -114.0, 1111.0)
        self.services = [ParamService(self.params, self.outbox, 1, 1, 25),
                         MissionService(MissionStore.from_params(self.params), self.outbox, 1, 1, home)]
        self.stop = threading.Event()
        self.now_us = 0

    def run(self):
        import select

        while not self.stop.is_set():
            select.select([self.link.sock], [], [], 0.002)
            self.now_us += 10_000
            if self.now_us % 200_000 == 0:
                self.link.send(M.MAVLink_heartbeat_message(13, 0, 1, 3 << 16, 3, 3))
                self.link.send(M.MAVLink_attitude_message(self.now_us // 1000, 0, 0, 0, 0, 0, 0))
            for msg, peer in self.link.receive():
                for s in self.services:
                    if s.handle(msg, peer, self.now_us):
                        break
            for s in self.services:
                s.tick(self.now_us)
            for peer, msg in self.outbox.drain():
                self.link.send(msg, peer)
        self.link.close()


@pytest.fixture
def vehicle():
    port = free_udp_port()
    conn = client.mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, dialect="common")
    shell = _MiniShell(port)
    shell.start()
    v = client.Vehicle(conn, progress=None)
    v.wait_heartbeat(5.0)
    yield v, shell
    shell.stop.set()
    shell.join(2.0)
    conn.close()


def test_all_parameters_arrive_and_set_get_round_trip(vehicle):
    v, shell = vehicle
    values = v.fetch_all_params(timeout_s=10)
    assert list(values) == shell.params.names()  # complete and in index order
    assert "MIS_TAKEOFF_ALT" in values
    new = values["MIS_TAKEOFF_ALT"] + 0.5
    assert v.set_param("MIS_TAKEOFF_ALT", new) == pytest.approx(new)
    assert v.get_param("MIS_TAKEOFF_ALT") == pytest.approx(new)
    with pytest.raises(client.ParamRejected):
        v.set_param("MIS_TAKEOFF_ALT", 1e9)


def test_a_mission_uploads_downloads_identically_and_clears(vehicle):
    v, _ = vehicle
    rel, loc, nan = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_LOCAL_NED, float("nan")
    items = [MissionItem(0, rel, M.MAV_CMD_NAV_TAKEOFF, 0, 1, 0, 0, 0, nan, 0, 0, 3.0),
             MissionItem(1, loc, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0.5, 0, nan, 30000, 0, -3.0),
             MissionItem(2, rel, M.MAV_CMD_NAV_LAND, 0, 1, 0, 0, 0, nan, 0, 0, 0.0)]
    v.upload_mission(items)
    got = v.download_mission()
    assert len(got) == 3 and all(same_item(a, b) for a, b in zip(items, got))
    v.clear_mission()
    assert v.download_mission() == []
