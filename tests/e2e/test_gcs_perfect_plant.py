"""The ground-station flight cards against the autopilot's real services over UDP, with a
perfect plant (tests/vehicle_sim.py: the vehicle is where its reference says).

No controller, no estimator, no second process: this isolates the scripts' side of every
microservice (commands, modes, offboard scheduling ahead of the vehicle clock, parameters,
missions) and runs in a couple of seconds. The real-process flights are in test_gcs_e2e.py.
"""

from __future__ import annotations

import select
import threading
import time

import numpy as np
import pytest
from vehicle_sim import HOME, SYSID, Stack

from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.mission_service import MissionService
from autopilot.mavlink.params_service import ParamService
from autopilot.mavlink.schedule_gate import ScheduleGate
from autopilot.navigation.mission import MissionExecutor, MissionStore
from autopilot.navigation.trajectory import make_trajectory
from gcs_scripts.analysis.recording import TelemetryRecorder, flight_from_telemetry
from gcs_scripts.analysis.scoring import score_flight
from gcs_scripts.client import vehicle as client
from gcs_scripts.client.protocols import same_item
from gcs_scripts.flight.plan import FlightPlan, fly_case
from gcs_scripts.flight.processes import free_udp_port

STEP_US = 10_000  # the Stack's vehicle step


class UdpStack(threading.Thread):
    """Vehicle + services + one GcsLink, stepped as fast as it goes (lockstep-free 'speed max')."""

    def __init__(self, gcs_port: int, disarm_at_us: int | None = None):
        super().__init__(daemon=True)
        self.disarm_at_us = disarm_at_us  # force a disarm then (an in-flight failsafe)
        self.store = MissionStore()
        self.stack = Stack()
        self.stack.v.navigator.mission = MissionExecutor(self.store, HOME, self.stack.params)
        self.mission_svc = MissionService(self.store, self.stack.outbox, SYSID, 1, HOME)
        self.params_svc = ParamService(self.stack.params, self.stack.outbox, SYSID, 1, 25)
        self.services = [self.mission_svc, self.params_svc, *self.stack.services]
        self.link = GcsLink("api", ("127.0.0.1", 0), ("127.0.0.1", gcs_port), SYSID, 1)
        self.stop_event = threading.Event()

    def _dispatch(self, msg, peer):
        for s in self.services:
            if s.handle(msg, peer, self.stack.plant.t):
                break

    def run(self):
        # the setpoint-gated lockstep of autopilot.loop, per source as there
        gate = ScheduleGate(self.stack.v, lambda: self.stack.offboard.owner)
        held_since = None
        while not self.stop_event.is_set():
            select.select([self.link.sock], [], [], 0.0005)
            for msg, peer in self.link.receive():
                if not gate.defer(msg, peer, self.stack.plant.t):
                    self._dispatch(msg, peer)
            t_next = self.stack.plant.t + STEP_US
            for msg, peer in gate.due(t_next):
                self._dispatch(msg, peer)
            if gate.holding(t_next):
                held_since = held_since or time.monotonic()
                if time.monotonic() - held_since < 1.0:
                    for peer, msg in self.stack.outbox.drain():
                        self.link.send(msg, peer)
                    continue
                gate.give_up()
            held_since = None
            if (
                self.disarm_at_us is not None
                and self.stack.plant.t >= self.disarm_at_us
                and self.stack.v.armed
            ):
                self.stack.v.disarm(self.stack.plant.t, force=True, reason="test failsafe")
            out = self.stack.step()
            step = out.mission_step
            for seq in getattr(step, "reached", ()) or ():
                self.mission_svc.item_reached(seq)
            for s in (self.mission_svc, self.params_svc):
                s.tick(out.time_us)
            for peer, msg in self.stack.outbox.drain():
                self.link.send(msg, peer)
        self.link.close()


@pytest.fixture
def vehicle():
    port = free_udp_port()
    ap = UdpStack(port)
    ap.start()
    v = client.connect(f"udpin:127.0.0.1:{port}", timeout_s=5, progress=None)
    yield v, ap
    ap.stop_event.set()
    ap.join(2.0)
    v.close()


def test_arm_takeoff_hold_land_and_auto_disarm(vehicle):
    v, _ = vehicle
    v.arm()
    v.takeoff(2.0)
    v.wait_altitude(1.95, 2.05, hold_s=1.0, timeout_s=30)
    v.change_mode("LAND")
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=30)
    assert not v.armed


def test_fly_case_tracks_the_scheduled_reference_exactly(vehicle, tmp_path):
    from gcs_scripts.analysis.logs import load_flight
    from gcs_scripts.analysis.tlog import TlogWriter

    v, _ = vehicle
    rec = TelemetryRecorder()
    tlog = TlogWriter(tmp_path / "f.tlog")
    v.listeners += [rec, tlog]
    traj = make_trajectory("sidestep", (0.0, 0.0, 3.0), distance_m=2.0, start_s=1.0, move_s=3.0)
    plan = FlightPlan(hover_height_m=3.0, transfer_s=2.0, settle_s=1.0, lead_s=1.0)
    times = fly_case(v, traj, plan, timeout_s=30)
    assert times.path_end_ms - times.path_start_ms == pytest.approx(traj.duration_s * 1000, abs=10)
    assert times.path_start_ms % 10_000 == 0  # on the start grid (FlightPlan.start_grid_s)
    assert times.late_setpoints == 0  # every setpoint went out ahead of its time
    # the perfect plant is where the applied setpoint says: with setpoints applied at their
    # time_boot_ms the estimate equals the reference up to float32 and one 10 ms step
    record = flight_from_telemetry(
        rec,
        "estimate",
        path_start_s=times.path_start_ms / 1000,
        reference_at=traj.reference,
        duration_s=traj.duration_s,
    )
    s = score_flight(record)
    assert s.max_abs_error["y"] < 2.0 * 0.01 * 1.0  # |v_max| (1 m/s) over one step, with margin
    assert s.rmse["x"] < 1e-4 and s.rmse["z"] < 1e-4
    assert record.pos_W[-1, 1] == pytest.approx(2.0, abs=1e-3)
    assert not v.armed  # landed and auto-disarmed
    tlog.close()
    replay = load_flight(tmp_path / "f.tlog")  # desired from the autopilot's target telemetry
    assert len(replay) > 100 and np.isfinite(replay.pos_d_W).all()
    assert replay.pos_W[:, 1].max() == pytest.approx(2.0, abs=1e-3)


def test_params_round_trip_against_the_service(vehicle):
    v, ap = vehicle
    values = v.fetch_all_params(timeout_s=10)
    assert list(values) == ap.stack.params.names()
    assert v.set_param("MIS_TAKEOFF_ALT", 3.25) == pytest.approx(3.25)
    assert ap.stack.params["MIS_TAKEOFF_ALT"] == pytest.approx(3.25)


def test_a_mission_is_flown_with_every_item_reached_in_order(vehicle, tmp_path):
    from gcs_scripts.tools import mission

    f = tmp_path / "m.yaml"
    f.write_text(
        "items:\n"
        "  - {cmd: takeoff, alt: 3}\n"
        "  - {cmd: waypoint, frame: local, north: 3, east: 0, alt: 3, radius: 0.3}\n"
        "  - {cmd: waypoint, frame: local, north: 3, east: 3, alt: 3, radius: 0.3}\n"
        "  - {cmd: land}\n"
    )
    v, _ = vehicle
    items = mission.load_items(str(f))
    v.clear_mission()
    v.upload_mission(items)
    report = mission.fly_mission(v, items, timeout_s=60, progress=lambda _s: None)
    assert list(report.reached) == [0, 1, 2, 3] and report.landed
    got = v.download_mission()
    assert all(same_item(a, b) for a, b in zip(items, got))
    assert np.allclose(v.position_ned()[:2], [3.0, 3.0], atol=0.5)


def test_record_writes_a_tlog_that_mavlogdump_reads(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from gcs_scripts.tools import record

    port = free_udp_port()
    ap = UdpStack(port)
    ap.start()
    try:
        tlog = tmp_path / "flight.tlog"
        assert (
            record.run(
                connect_str=f"udpin:127.0.0.1:{port}",
                timeout_s=5,
                tlog=str(tlog),
                csv=None,
                duration_s=2.0,
                until_disarmed=False,
                progress=lambda _s: None,
            )
            == 0
        )
    finally:
        ap.stop_event.set()
        ap.join(2.0)
    dump = Path(sys.executable).parent / "mavlogdump.py"
    r = subprocess.run(
        [sys.executable, str(dump), "--types", "HEARTBEAT", str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("HEARTBEAT") >= 2


def test_run_case_writes_the_result_json_plots_and_csv(tmp_path):
    import json

    from gcs_scripts.analysis.scoring import RESULT_KEYS
    from gcs_scripts.flight.cases import run_case

    port = free_udp_port()
    ap = UdpStack(port)
    ap.start()
    try:
        plan = FlightPlan(hover_height_m=2.0, transfer_s=1.0, settle_s=0.5, lead_s=1.0)
        r = run_case(
            "hover",
            connect_str=f"udpin:127.0.0.1:{port}",
            timeout_s=20,
            plan=plan,
            duration_s=3.0,
            json_path=str(tmp_path / "r.json"),
            plots_dir=str(tmp_path / "png"),
            csv_path=str(tmp_path / "f.csv"),
            progress=None,
        )
    finally:
        ap.stop_event.set()
        ap.join(2.0)
    data = json.loads((tmp_path / "r.json").read_text())
    assert all(k in data for k in RESULT_KEYS) and data["transport"] == "udp" and data["case"] == "hover"
    assert data["truth_source"] == "estimate"  # the perfect plant forwards no ground truth
    assert r.score.rmse["z"] < 1e-3
    assert len(list((tmp_path / "png").glob("*.png"))) >= 4 and (tmp_path / "f.csv").stat().st_size > 0


def test_a_disarm_in_flight_aborts_the_flight_card_instead_of_scoring_a_fall():
    from gcs_scripts.flight.plan import FlightAborted

    port = free_udp_port()
    # fly_case arms at 11 s (start grid 10 s + 1 s) and takes off at 12 s: disarm at 16 s, in the climb
    ap = UdpStack(port, disarm_at_us=16_000_000)
    ap.start()
    v = client.connect(f"udpin:127.0.0.1:{port}", timeout_s=5, progress=None)
    try:
        traj = make_trajectory("hover", (0.0, 0.0, 3.0), duration_s=20.0)
        with pytest.raises(FlightAborted, match="disarmed"):
            fly_case(v, traj, FlightPlan(hover_height_m=3.0, transfer_s=1.0, settle_s=1.0), timeout_s=30)
    finally:
        ap.stop_event.set()
        ap.join(2.0)
        v.close()
