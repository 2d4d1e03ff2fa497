"""The flight-card client: the one wait loop's semantics, and no hang without a vehicle."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from gcs_scripts.client import vehicle as client
from gcs_scripts.client.waits import RetryTimer, VehicleClock, WaitTimeout, wait_and_maintain
from gcs_scripts.flight.processes import free_udp_port


class FakeTime:
    """A clock that advances by ``dt`` every time the getter is called."""

    def __init__(self, dt: float = 0.1):
        self.t = 0.0
        self.dt = dt

    def now(self) -> float:
        return self.t

    def tick(self) -> None:
        self.t += self.dt


def _getter_from(values, clock: FakeTime):
    it = iter(values)

    def getter():
        clock.tick()
        return next(it, values[-1])

    return getter


def test_wait_returns_the_first_value_that_validates():
    ft = FakeTime()
    got = wait_and_maintain(
        _getter_from([1, 2, 3, 4], ft),
        lambda v: v >= 3,
        timeout_s=10,
        description="v>=3",
        clock=ft.now,
        progress=None,
    )
    assert got == 3


def test_wait_requires_the_condition_to_hold_for_the_minimum_duration():
    ft = FakeTime(dt=0.1)
    # true for 0.3 s, breaks, then true for good: the hold must restart after the break
    values = [5, 5, 5, 0] + [5] * 100
    lines = []
    got = wait_and_maintain(
        _getter_from(values, ft),
        lambda v: v == 5,
        timeout_s=20,
        description="five",
        clock=ft.now,
        minimum_duration_s=1.0,
        progress=lines.append,
    )
    assert got == 5
    assert ft.t == pytest.approx(0.5 + 1.0, abs=1e-9)  # restarted at the 5th sample (t=0.5)


def test_wait_timeout_is_typed_and_carries_the_last_value():
    ft = FakeTime(dt=0.5)
    with pytest.raises(WaitTimeout) as info:
        wait_and_maintain(
            _getter_from(list(range(100)), ft),
            lambda v: v < 0,
            timeout_s=3,
            description="negative",
            clock=ft.now,
            progress=None,
        )
    assert info.value.last_value == 5  # the value read at t = 3.0 s
    assert not info.value.stalled
    assert "negative" in str(info.value)


def test_wait_ignores_none_as_no_new_value():
    ft = FakeTime()
    calls = []
    got = wait_and_maintain(
        _getter_from([None, None, 7], ft),
        lambda v: calls.append(v) or True,
        timeout_s=5,
        description="x",
        clock=ft.now,
        progress=None,
    )
    assert got == 7 and calls == [7]


def test_wait_prints_progress_once_per_clock_second():
    ft = FakeTime(dt=0.1)
    lines: list[str] = []
    with pytest.raises(WaitTimeout):
        wait_and_maintain(
            _getter_from([0], ft),
            lambda v: False,
            timeout_s=5,
            description="never",
            clock=ft.now,
            progress=lines.append,
        )
    assert 4 <= len(lines) <= 5


def test_wait_gives_up_when_the_vehicle_clock_stalls():
    wall = [0.0]

    def getter():
        wall[0] += 0.5
        return 1

    t0 = time.monotonic()
    with pytest.raises(WaitTimeout) as info:
        wait_and_maintain(
            getter,
            lambda v: False,
            timeout_s=1000,
            description="frozen",
            clock=lambda: 42.0,
            progress=None,
            stall_timeout_s=2.0,
            wall=lambda: wall[0],
        )
    assert info.value.stalled
    assert time.monotonic() - t0 < 1.0


def test_a_spent_budget_waits_for_the_backlog_to_be_read():
    # A ground station that was descheduled reads a clock stamp past the deadline first
    # (the clock jumps), then, still queued, the answer the vehicle sent before it.
    def run(**kw):
        script = iter([(0, 0.0), (0, 20.0), (1, 20.0)])  # (value, vehicle time) per read
        clock = {"t": 0.0}

        def getter():
            v, clock["t"] = next(script)
            return v

        return wait_and_maintain(getter, lambda v: v == 1, timeout_s=10, description="answer",
                                 clock=lambda: clock["t"], progress=None, **kw)

    queued = iter([True, False])
    assert run(backlog=lambda: next(queued)) == 1
    # without a backlog reader the same jump ends the wait before the answer is read
    with pytest.raises(WaitTimeout):
        run()


def test_a_backlog_that_never_drains_defers_the_timeout_only_for_the_grace():
    wall = [0.0]

    def getter():
        wall[0] += 0.25
        return 0

    with pytest.raises(WaitTimeout) as info:
        wait_and_maintain(getter, lambda v: False, timeout_s=1, description="never",
                          clock=lambda: wall[0], progress=None, backlog=lambda: True,
                          backlog_grace_s=2.0, wall=lambda: wall[0])
    assert not info.value.stalled
    assert 3.0 <= wall[0] <= 3.5  # 1 s budget + 2 s grace (+ one read)


def test_wait_rejects_bad_arguments():
    with pytest.raises(ValueError):
        wait_and_maintain(lambda: 1, bool, timeout_s=0, description="x", clock=lambda: 0.0)


def test_vehicle_clock_is_continuous_and_monotone_across_the_switch_and_a_reboot():
    wall = [100.0]
    c = VehicleClock(wall=lambda: wall[0])
    wall[0] = 102.0
    assert c.now() == pytest.approx(2.0)
    c.observe(50.0)  # vehicle heard: no jump
    assert c.now() == pytest.approx(2.0)
    c.observe(51.5)
    assert c.now() == pytest.approx(3.5)
    wall[0] = 500.0  # wall time no longer matters
    assert c.now() == pytest.approx(3.5)
    c.observe(51.4)  # reordered packet: ignored
    assert c.now() == pytest.approx(3.5)
    c.observe(0.2)  # reboot: re-anchored, still monotone
    assert c.now() == pytest.approx(3.5)
    c.observe(1.2)
    assert c.now() == pytest.approx(4.5)


def test_px4_mode_words_round_trip():
    assert client.custom_mode_of("OFFBOARD") == 6 << 16
    assert client.custom_mode_of("posctl") == 3 << 16
    assert client.custom_mode_of("LAND") == (4 << 16) | (6 << 24)
    assert client.custom_mode_of("HOLD") == client.custom_mode_of("LOITER")
    for name in client.PX4_MODES:
        assert client.mode_name(client.custom_mode_of(name)) == name
    with pytest.raises(ValueError):
        client.custom_mode_of("WARP")


def test_connect_without_a_vehicle_fails_fast_with_a_clear_error():
    port = free_udp_port()
    t0 = time.monotonic()
    with pytest.raises(client.NoVehicle, match="no vehicle heartbeat"):
        client.connect(f"udpin:127.0.0.1:{port}", timeout_s=0.5, progress=None)
    assert time.monotonic() - t0 < 3.0


class _FakeAutopilot(threading.Thread):
    """Just enough PX4-like autopilot for the client: heartbeat, clock, arm, modes, params."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        from pymavlink import mavutil

        self.mav = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=1, source_component=1, dialect="common"
        )
        self.stop = threading.Event()
        self.armed = False
        self.custom_mode = client.custom_mode_of("POSCTL")
        self.params = {"MPC_XY_P": 1.0}
        self.t_ms = 0

    def run(self):
        m = self.mav.mav
        last_hb = 0
        while not self.stop.is_set():
            self.t_ms += 10
            if self.t_ms - last_hb >= 200:
                last_hb = self.t_ms
                m.heartbeat_send(13, 0, 1 | (128 if self.armed else 0), self.custom_mode, 3)
            m.local_position_ned_send(self.t_ms, 0, 0, -2.0, 0, 0, 0)
            msg = self.mav.recv_match(blocking=True, timeout=0.005)
            if msg is None:
                continue
            t = msg.get_type()
            if t == "COMMAND_LONG":
                if msg.command == 400:
                    self.armed = msg.param1 == 1
                elif msg.command == 176:
                    self.custom_mode = (int(msg.param2) << 16) | (int(msg.param3) << 24)
                m.command_ack_send(msg.command, 0 if msg.command in (400, 176) else 3)
            elif t == "PARAM_SET":
                if msg.param_id in self.params and msg.param_value < 100:
                    self.params[msg.param_id] = msg.param_value
                m.param_value_send(msg.param_id.encode(), self.params.get(msg.param_id, 0.0), 9, 1, 0)
            elif t == "PARAM_REQUEST_READ":
                m.param_value_send(msg.param_id.encode(), self.params[msg.param_id], 9, 1, 0)


@pytest.fixture
def fake_vehicle():
    port = free_udp_port()
    conn = client.mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, dialect="common")
    ap = _FakeAutopilot(port)
    ap.start()
    v = client.Vehicle(conn, progress=None)
    v.wait_heartbeat(5.0)
    yield v, ap
    ap.stop.set()
    ap.join(2.0)
    conn.close()


def test_flight_card_arm_mode_and_params_against_a_fake_autopilot(fake_vehicle):
    v, ap = fake_vehicle
    assert v.target_system == 1
    v.arm()
    assert v.armed and ap.armed
    v.change_mode("OFFBOARD")
    assert v.mode == "OFFBOARD"
    assert v.wait_altitude(1.9, 2.1, hold_s=0.2) == pytest.approx(2.0)
    assert v.set_param("MPC_XY_P", 2.5) == pytest.approx(2.5)
    assert v.get_param("MPC_XY_P") == pytest.approx(2.5)
    with pytest.raises(client.ParamRejected):
        v.set_param("MPC_XY_P", 500.0)
    with pytest.raises(client.CommandFailed, match="UNSUPPORTED"):
        v.command_long(31000)
    assert v.clock.has_vehicle_time


def test_mode_words_match_the_documented_autopilot_table():
    # docs/mavlink.md "Modes": the numbers the autopilot sends and MAVSDK/QGC decode
    documented = {
        "POSCTL": 196608,
        "LOITER": 50593792,
        "TAKEOFF": 33816576,
        "LAND": 100925440,
        "RTL": 84148224,
        "MISSION": 67371008,
        "OFFBOARD": 393216,
    }
    for name, word in documented.items():
        assert client.custom_mode_of(name) == word
        assert client.mode_name(word) == name


def test_connect_asks_for_a_large_receive_buffer():
    port = free_udp_port()
    conn = client.mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, dialect="common")
    try:
        before = conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        granted = client.enlarge_receive_buffer(conn)
        assert granted == conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        assert granted >= before
    finally:
        conn.close()
    assert client.enlarge_receive_buffer(object()) is None  # no socket: nothing to do


def test_a_descheduled_client_still_sees_the_answer_behind_its_backlog():
    # What a ground station finds after being descheduled at --speed max: 3 vehicle seconds of
    # telemetry queued, then the ACK, then more. Waiting for the ACK with a 1 s budget, it reads
    # stamps past its budget before it reaches the ACK; the answer must still count.
    port = free_udp_port()
    conn = client.mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=245, dialect="common")
    client.enlarge_receive_buffer(conn)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = client.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    try:
        def send(msg):
            tx.sendto(msg.pack(enc), ("127.0.0.1", port))

        send(client.mavlink.MAVLink_heartbeat_message(13, 0, 0, 0, 3, 3))
        v = client.Vehicle(conn, progress=None)
        v.wait_heartbeat(5.0)
        for t_ms in range(0, 3000, 10):
            send(client.mavlink.MAVLink_local_position_ned_message(t_ms, 0, 0, -2, 0, 0, 0))
        send(client.mavlink.MAVLink_command_ack_message(400, 0))
        for t_ms in range(3000, 3100, 10):
            send(client.mavlink.MAVLink_local_position_ned_message(t_ms, 0, 0, -2, 0, 0, 0))
        time.sleep(0.1)
        v.send_heartbeats = False
        assert v.backlog()

        def ack():
            m = v.pump()
            return m if m is not None and m.get_type() == "COMMAND_ACK" else None

        got = v.wait(ack, lambda m: m.command == 400, timeout_s=1.0, description="ACK")
        assert got.result == 0 and v.clock.vehicle_s == pytest.approx(2.99)
    finally:
        tx.close()
        conn.close()


def test_batched_sends_whole_frames_in_mtu_sized_datagrams_in_order_with_advancing_sequence_numbers():
    from pymavlink import mavutil

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{rx.getsockname()[1]}", source_system=245)
    try:
        v = client.Vehicle(conn, progress=None)
        v.target_system, v.target_component = 1, 1
        with v.batched():
            for k in range(40):  # 40 setpoints with pitch: 80 frames, ~4.4 kB
                v.send_position_target(1000 + 10 * k, [k, 0, -5], [0, 0, 0], [0, 0, 0], 0.0, pitch_rad=0.1)
            with v.batched():  # nested blocks send with the outer one
                v.send_position_target(2000, [0, 0, -5], [0, 0, 0], [0, 0, 0], 0.0)
        sizes, frames = [], []
        parser = mavutil.mavlink.MAVLink(None)
        while len(frames) < 81:
            data = rx.recv(65535)
            sizes.append(len(data))
            frames += parser.parse_buffer(data) or []
        assert max(sizes) <= client.MAX_BATCH_BYTES and len(sizes) == 4
        assert [m.get_type() for m in frames[:2]] == ["SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED"]
        pos = [m.time_boot_ms for m in frames if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        assert pos == [1000 + 10 * k for k in range(40)] + [2000]
        seqs = [m.get_seq() for m in frames]
        assert seqs == [(seqs[0] + i) % 256 for i in range(81)]
        rx.settimeout(0.2)
        with pytest.raises(socket.timeout):
            rx.recv(65535)  # nothing else: the frames went out once
        v.send_position_target(3000, [0, 0, -5], [0, 0, 0], [0, 0, 0], 0.0)  # unbatched again
        rx.settimeout(2.0)
        assert parser.parse_buffer(rx.recv(65535))[0].time_boot_ms == 3000
    finally:
        conn.close()
        rx.close()


def test_a_request_is_retried_after_the_interval_on_either_clock():
    """An unpaced vehicle clock can outrun the wall clock: the retry follows whichever is first."""
    t = {"wall": 0.0, "vehicle": 100.0}
    retry = RetryTimer(lambda: t["vehicle"], 0.5, wall=lambda: t["wall"])
    assert retry.due()
    retry.sent()
    assert not retry.due()
    t["vehicle"] += 0.6  # vehicle time only
    assert retry.due()
    retry.sent()
    t["wall"] += 0.6  # wall time only
    assert retry.due()
    retry.sent()
    t["wall"] += 0.4
    t["vehicle"] += 0.4
    assert not retry.due()
