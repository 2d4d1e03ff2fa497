"""The lockstep simulator link end to end: the real ``python -m sitl`` over loopback UDP, with a
test-side pymavlink peer (and the autopilot's own SimLink) as the autopilot (design.md §6.1)."""

from __future__ import annotations

import re
import time
from contextlib import contextmanager
from types import SimpleNamespace

import numpy as np
import pytest
from e2e_util import REPO_ROOT, UdpPeer, start_module, start_sitl
from sensor_frames import make_frame

from autopilot.mavlink.hil_codec import encode_actuators, mavlink
from autopilot.mavlink.simlink import SimLink
from autopilot.model.datatypes import ActuatorCommand
from autopilot.model.geo import Home
from sitl.link import HilServer
from sitl.truthlog import read_truth_log

pytestmark = pytest.mark.e2e

STEP_US = 10_000
HOME = Home(51.0784, -114.1340, 1111.0)  # params/sim.yaml
ZERO = ActuatorCommand(0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
_CMD_RX = re.compile(r"w1=(\S+) tail=(\S+) w3=(\S+) a1=(\S+) a3=(\S+)")


@pytest.fixture
def fast_sim(tmp_path):
    """params/sim.yaml with short link timeouts (re-send 0.2 s, autopilot silence 1 s)."""
    text = (REPO_ROOT / "params" / "sim.yaml").read_text()
    text = re.sub(r"resend_timeout_s: \{value: [0-9.]+", "resend_timeout_s: {value: 0.2", text)
    text = re.sub(r"autopilot_timeout_s: \{value: [0-9.]+", "autopilot_timeout_s: {value: 1.0", text)
    path = tmp_path / "sim_fast.yaml"
    path.write_text(text)
    return str(path)


def heartbeat_msg():
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_AUTOPILOT_GENERIC,
                                             0, 0, mavlink.MAV_STATE_ACTIVE, 3)


@contextmanager
def sitl_with_peer(*args: str):
    """A peer socket and ``python -m sitl`` aimed at it; yields (peer, proc, plant_addr)."""
    with UdpPeer() as peer:
        proc, addr = start_sitl(peer.port, args)
        with proc:
            yield peer, proc, addr


def trim_command(proc) -> ActuatorCommand:
    m = proc.wait_for_line(r"initial hover trim")
    vals = [float(v) for v in _CMD_RX.search(m.string).groups()]
    return ActuatorCommand(0, *vals, True)


def answer(peer, addr, t_us: int, cmd: ActuatorCommand = ZERO) -> None:
    c = cmd
    peer.send(encode_actuators(ActuatorCommand(t_us, c.w1, c.tail, c.w3, c.a1, c.a3, c.armed)), addr)


def run_steps(peer, addr, n: int, cmd: ActuatorCommand = ZERO, timeout_s: float = 5.0):
    """Answer n HIL_SENSORs; return every message received, in order."""
    seen = []
    sensors = 0
    while sensors < n:
        got = peer.recv(timeout_s)
        assert got is not None, f"plant stopped after {sensors} steps"
        seen.append(got[0])
        if got[0].get_type() == "HIL_SENSOR":
            sensors += 1
            answer(peer, got[1], got[0].time_usec, cmd)
    return seen


def start_stepping(peer, addr) -> None:
    peer.wait_for("HEARTBEAT", timeout_s=10)
    peer.send(heartbeat_msg(), addr)


def test_plant_only_heartbeats_until_the_autopilot_heartbeat_then_steps_from_zero():
    with sitl_with_peer("--duration", "5") as (peer, proc, addr):
        peer.wait_for("HEARTBEAT", timeout_s=10)
        t_end = time.monotonic() + 1.3
        types = []
        while time.monotonic() < t_end:
            got = peer.recv(t_end - time.monotonic())
            if got:
                types.append(got[0].get_type())
        assert types and set(types) == {"HEARTBEAT"}, types
        assert len(types) <= 2  # 1 Hz
        peer.send(heartbeat_msg(), addr)
        first, _ = peer.wait_for("HIL_SENSOR", timeout_s=5)
        assert first.time_usec == 0
        proc.wait_for_line(r"autopilot HEARTBEAT from .*: stepping")


def test_steps_advance_by_exactly_one_step_with_fix_and_truth_before_hil_sensor():
    with sitl_with_peer("--duration", "5") as (peer, proc, addr):
        start_stepping(peer, addr)
        seen = run_steps(peer, addr, 60)
    sensor_t = [m.time_usec for m in seen if m.get_type() == "HIL_SENSOR"]
    assert sensor_t == [i * STEP_US for i in range(60)]
    # every step: ground truth (and the fix when due), then the actuator telemetry (rotor speeds
    # as ESC_STATUS, id 291, tilts as ACTUATOR_OUTPUT_STATUS), HIL_SENSOR last, same time stamp
    step_msgs: list = []
    fixes = 0
    for m in seen:
        if m.get_type() == "HEARTBEAT":
            continue
        if m.get_type() != "HIL_SENSOR":
            step_msgs.append(m)
            continue
        kinds = [x.get_type() for x in step_msgs]
        assert kinds[-3:] == ["HIL_STATE_QUATERNION", "UNKNOWN_291", "ACTUATOR_OUTPUT_STATUS"], kinds
        hsq, servo = step_msgs[-3], step_msgs[-1]
        assert hsq.time_usec == m.time_usec and servo.time_usec == m.time_usec
        for x in step_msgs:
            if x.get_type() == "VISION_POSITION_ESTIMATE":
                fixes += 1
                assert x.usec <= m.time_usec  # stamped at measurement time (latency)
        assert m.fields_updated & 0b111111 == 0b111111
        step_msgs = []
    assert 25 <= fixes <= 31  # 50 Hz fix over 60 steps at 100 Hz


def test_lockstep_holds_a_withheld_reply_gets_the_same_sample_again(fast_sim):
    with sitl_with_peer("--duration", "10", "--sim", fast_sim) as (peer, proc, addr):
        start_stepping(peer, addr)
        run_steps(peer, addr, 5)                                # t = 0 .. 40 ms answered
        fresh, src = peer.wait_for("HIL_SENSOR", timeout_s=3)   # t = 50 ms: withheld
        t0 = time.monotonic()
        assert fresh.time_usec == 5 * STEP_US
        again, _ = peer.wait_for("HIL_SENSOR", timeout_s=3)     # re-sent, same time stamp
        waited = time.monotonic() - t0
        assert again.time_usec == 5 * STEP_US
        assert again.get_payload() == fresh.get_payload()
        assert 0.1 < waited < 1.0  # resend_timeout_s = 0.2
        # a stale answer (wrong time) does not step the plant either
        answer(peer, src, 4 * STEP_US)
        again2, _ = peer.wait_for("HIL_SENSOR", timeout_s=3)
        assert again2.time_usec == 5 * STEP_US
        answer(peer, src, 5 * STEP_US)
        nxt, _ = peer.wait_for("HIL_SENSOR", timeout_s=3)
        assert nxt.time_usec == 6 * STEP_US


def test_malformed_and_unrelated_packets_are_counted_and_ignored():
    with sitl_with_peer("--duration", "10") as (peer, proc, addr):
        start_stepping(peer, addr)
        run_steps(peer, addr, 3)
        peer.send_raw(b"\xfd\x09garbage-not-mavlink", addr)
        peer.send_raw(b"\x00" * 300, addr)
        peer.send(mavlink.MAVLink_statustext_message(6, b"hello"), addr)
        seen = run_steps(peer, addr, 20)
        assert [m.time_usec for m in seen if m.get_type() == "HIL_SENSOR"][-1] == 22 * STEP_US
        proc.wait_for_line(r"malformed packet")
        assert proc.popen.poll() is None


def _flight(tmp_path, name: str, speed: str, n_steps: int):
    log = tmp_path / f"{name}.csv"
    args = ("--seed", "7", "--wind", "dryden", "--initial", "hover:0,0,5", "--speed", speed,
            "--duration", str(n_steps * STEP_US / 1e6), "--truth-log", str(log))
    with sitl_with_peer(*args) as (peer, proc, addr):
        cmd = trim_command(proc)
        start_stepping(peer, addr)
        seen = run_steps(peer, addr, n_steps, cmd)
        assert proc.wait_exit(10) == 0
    truth_payloads = [m.get_payload() for m in seen if m.get_type() == "HIL_STATE_QUATERNION"]
    return log.read_bytes(), truth_payloads


def test_two_runs_are_bit_identical_whatever_the_pacing(tmp_path):
    log_a, hsq_a = _flight(tmp_path, "a", "max", 150)
    log_b, hsq_b = _flight(tmp_path, "b", "5", 150)
    assert hsq_a == hsq_b and len(hsq_a) == 150
    assert log_a == log_b
    tr = read_truth_log(tmp_path / "a.csv")
    assert len(tr) == 151 and tr.time_s[-1] == pytest.approx(1.5)  # t = 0 .. the state after the last step
    assert np.all(np.abs(tr.pos_W[:, 2] - 5.0) < 0.1)   # the trim holds against light turbulence
    assert np.any(tr.wind_speed > 0)


def test_speed_one_never_lets_simulation_time_run_ahead_of_the_wall_clock():
    """The real process at ``--speed 1``: 99 paced steps cover 0.99 s of simulation time (the time
    stamps come from the step counter) and take at least the 0.98 s the pacing schedules after
    the first paced step. The plant re-bases its schedule on the first paced step (after our
    first answer, i.e. after ``t0``) and only ever sends a step at or after its scheduled time, so
    the bound holds however loaded the machine is (load only makes the run slower; an unpaced
    plant takes a few milliseconds). That the schedule itself is exact (no over-sleeping) is
    :func:`test_pacing_sleeps_exactly_to_the_schedule_and_re_bases_after_a_stall`."""
    with sitl_with_peer("--speed", "1", "--duration", "1.0") as (peer, proc, addr):
        start_stepping(peer, addr)
        first, _ = peer.wait_for("HIL_SENSOR", timeout_s=5)
        assert first.time_usec == 0  # the initial frame: sent unpaced, the schedule starts after it
        t0 = time.monotonic()
        answer(peer, addr, first.time_usec)
        seen = run_steps(peer, addr, 99)
        elapsed = time.monotonic() - t0
    stamps = [m.time_usec for m in seen if m.get_type() == "HIL_SENSOR"]
    assert stamps == [first.time_usec + k * STEP_US for k in range(1, 100)]
    assert elapsed >= (stamps[-1] - stamps[0]) / 1e6


def test_pacing_sleeps_exactly_to_the_schedule_and_re_bases_after_a_stall():
    """The pacing of :class:`sitl.link.HilServer` on an injected clock (no wall clock involved):
    at speed f each step sleeps until ``wall0 + t_sim / f``, never longer, so on an idle machine
    simulation time runs at exactly f times wall time; a step that is late by less than the
    re-send timeout is sent at once (the schedule holds), a longer stall re-bases the schedule
    instead of sprinting to catch up."""
    now = [100.0]
    slept = []

    def sleep(dt):
        slept.append(dt)
        now[0] += dt

    for speed in (1.0, 5.0):
        now[0], slept[:] = 100.0, []
        srv = SimpleNamespace(speed=speed, _clock=lambda: now[0], _sleep=sleep, _wall0=None,
                              cfg=SimpleNamespace(resend_timeout_s=0.2))
        HilServer._pace(srv, 1 * STEP_US)  # first paced step: the schedule starts now
        for k in range(2, 101):
            now[0] += 0.001  # 1 ms of work per step
            HilServer._pace(srv, k * STEP_US)
            assert now[0] == pytest.approx(100.0 + (k - 1) * STEP_US / 1e6 / speed)  # on schedule
        assert sum(slept) == pytest.approx(99 * (STEP_US / 1e6 / speed - 0.001))
        # a 0.1 s hiccup (< re-send timeout): the next steps go out at once until back on schedule
        t_sched = now[0]
        now[0] += 0.1
        slept[:] = []
        HilServer._pace(srv, 101 * STEP_US)
        assert slept == [] and srv._wall0 == pytest.approx(t_sched - 100 * STEP_US / 1e6 / speed)
        # a 1 s stall (> re-send timeout): re-based at the late step, no sprint afterwards
        now[0] += 1.0
        HilServer._pace(srv, 102 * STEP_US)
        assert slept == [] and srv._wall0 == pytest.approx(now[0] - 102 * STEP_US / 1e6 / speed)
        HilServer._pace(srv, 103 * STEP_US)
        assert slept == [pytest.approx(STEP_US / 1e6 / speed)]


def _payloads(seen, kind: str) -> list[bytes]:
    return [m.get_payload() for m in seen if m.get_type() == kind]


@pytest.mark.parametrize("mode", ["reset", "continue"])
def test_plant_survives_an_autopilot_restart_and_says_what_it_did(mode, fast_sim):
    args = ("--on-reconnect", mode, "--duration", "20", "--sim", fast_sim, "--wind", "dryden",
            "--initial", "hover:0,0,5", "--seed", "3")
    with sitl_with_peer(*args) as (peer, proc, addr):
        cmd = trim_command(proc)
        start_stepping(peer, addr)
        before = run_steps(peer, addr, 30, cmd)         # t = 0 .. 0.29 s answered
        proc.wait_for_line(r"autopilot silent", timeout_s=6)
        with UdpPeer() as new_peer:                     # a new autopilot, elsewhere
            new_peer.send(heartbeat_msg(), addr)
            if mode == "reset":
                proc.wait_for_line(r"plant reset to its initial state")
                after = run_steps(new_peer, addr, 30, cmd)
                assert [m.time_usec for m in after if m.get_type() == "HIL_SENSOR"][0] == 0
                # a fresh start: truth, wind and sensor noise exactly as the first time
                assert _payloads(after, "HIL_SENSOR") == _payloads(before, "HIL_SENSOR")
                assert _payloads(after, "HIL_STATE_QUATERNION") == _payloads(before, "HIL_STATE_QUATERNION")
            else:
                proc.wait_for_line(r"continuing from t = 0.300 s")
                first, _ = new_peer.wait_for("HIL_SENSOR", timeout_s=5)
                assert first.time_usec == 30 * STEP_US
                answer(new_peer, addr, first.time_usec, cmd)
                nxt, _ = new_peer.wait_for("HIL_SENSOR", timeout_s=5)
                assert nxt.time_usec == first.time_usec + STEP_US


def test_simlink_flies_the_real_plant_in_lockstep(tmp_path):
    sim = tmp_path / "sim_gps.yaml"
    text = (REPO_ROOT / "params" / "sim.yaml").read_text()
    sim.write_text(re.sub(r"gps_enabled: +\{value: false", "gps_enabled: {value: true", text))
    with SimLink("127.0.0.1", 0, sysid=1, compid=1, home=HOME, auto_answer_resends=True) as link, \
            start_module("sitl", ["--autopilot", f"127.0.0.1:{link.port}", "--initial", "hover:1,2,5",
                                  "--duration", "1.0", "--noiseless", "--sim", str(sim), "--precise-truth",
                                  "--truth-log", str(tmp_path / "truth.csv")]) as proc:
        cmd = trim_command(proc)
        frames = []
        deadline = time.monotonic() + 20
        while len(frames) < 100 and time.monotonic() < deadline:
            step = link.poll(0.2)
            link.heartbeat(time.monotonic())
            if step is None:
                continue
            assert step.is_new and not step.plant_restarted
            frames.append(step.frame)
            link.send_actuators(ActuatorCommand(step.frame.time_us, cmd.w1, cmd.tail, cmd.w3, cmd.a1, cmd.a3,
                                                True))
        assert proc.wait_exit(10) == 0
        assert link.bad_packets == 0 and link.plant_address is not None
    assert [f.time_us for f in frames] == [i * STEP_US for i in range(100)]
    last = frames[-1]
    assert last.truth.time_us == last.time_us
    np.testing.assert_allclose(last.truth.pos_W, [1.0, 2.0, 5.0], atol=0.02)   # the trim holds
    log = read_truth_log(tmp_path / "truth.csv")                                # precise truth = log
    k = int(np.argmin(np.abs(log.time_s - last.time_us / 1e6)))
    np.testing.assert_allclose(last.truth.pos_W, log.pos_W[k], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(last.truth.vel_W, log.vel_W[k], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(last.imu.accel_B, [0, 0, 9.81], atol=0.05)      # hovering: ~ +g in B
    fixes = [f.fix for f in frames if f.fix is not None]
    assert len(fixes) >= 45
    np.testing.assert_allclose(fixes[-1].pos_W, [1.0, 2.0, 5.0], atol=0.02)
    assert sum(f.mag is not None for f in frames) == 100
    gps = [f.gps for f in frames if f.gps is not None]
    assert 9 <= len(gps) <= 11                                                  # 10 Hz
    north, east, down = HOME.to_local(gps[-1].lat_deg, gps[-1].lon_deg, gps[-1].alt_m)
    np.testing.assert_allclose([north, -east, -down], [1.0, 2.0, 5.0], atol=0.02)  # W = (N, -E, -D)
    assert 45 <= sum(f.baro is not None for f in frames) <= 51


# --- the autopilot end against a scripted plant (no processes) ------------------------------

def _scripted_frame(t_us: int):
    return make_frame(t=t_us, with_gps=False, with_fix=t_us >= 10_000)  # fix stamped 10 ms earlier


@contextmanager
def simlink_and_fake_plant(**kw):
    from autopilot.mavlink.hil_codec import HilCodec

    with SimLink("127.0.0.1", 0, home=HOME, **kw) as link, UdpPeer(compid=51) as plant:
        codec = HilCodec(HOME)
        to_link = ("127.0.0.1", link.port)

        def send_step(t_us: int) -> None:
            for m in codec.encode_frame(_scripted_frame(t_us)):
                plant.send(m, to_link)

        plant.send(heartbeat_msg(), to_link)
        yield link, plant, send_step


def test_simlink_greets_the_plant_and_answers_each_step_once_with_its_time():
    with simlink_and_fake_plant() as (link, plant, send_step):
        assert link.poll(0.5) is None and link.plant_address == ("127.0.0.1", plant.port)
        assert link.heartbeat(time.monotonic())           # due at once for a new plant
        assert not link.heartbeat(time.monotonic())       # then 1 Hz
        plant.wait_for("HEARTBEAT", timeout_s=2)
        send_step(20_000)
        step = link.poll(1.0)
        assert step.is_new and not step.plant_restarted and step.frame.time_us == 20_000
        assert step.frame.fix.time_us == 10_000 and step.frame.truth.time_us == 20_000
        link.send_actuators(ActuatorCommand(20_000, 0.5, 0.1, 0.5, 0.0, 0.0, True))
        ans, _ = plant.wait_for("HIL_ACTUATOR_CONTROLS", timeout_s=2)
        assert ans.time_usec == 20_000 and ans.flags & 1 and ans.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def test_simlink_without_truth_decoding_gives_the_same_truth_on_demand():
    from autopilot.mavlink.hil_codec import UNKNOWN_TRUTH

    with simlink_and_fake_plant() as (link, plant, send_step):
        send_step(20_000)
        eager = link.poll(1.0).frame.truth
        link.decode_truth = False                          # an autopilot flying on its estimate
        send_step(30_000)
        step = link.poll(1.0)
    assert step.frame.truth is UNKNOWN_TRUTH and eager.time_us == 20_000
    lazy = link.truth_from_raw(link.truth_raw)
    assert lazy.time_us == 30_000
    want = link.codec.decode_truth_raw(link.truth_raw)
    for f in ("pos_W", "vel_W", "q_WB", "omega_B", "accel_W"):
        assert np.array_equal(getattr(lazy, f), getattr(want, f))
    assert link.truth_from_raw(None) is UNKNOWN_TRUTH


def test_simlink_answers_a_resend_again_without_a_new_step():
    with simlink_and_fake_plant() as (link, plant, send_step):
        send_step(10_000)
        step = link.poll(1.0)
        link.send_actuators(ActuatorCommand(step.frame.time_us, 0.5, 0.0, 0.5, 0.0, 0.0, True))
        first, _ = plant.wait_for("HIL_ACTUATOR_CONTROLS", timeout_s=2)
        send_step(10_000)                                  # the plant did not hear us: re-send
        assert link.poll(0.3) is None                      # not a new step ...
        again, _ = plant.wait_for("HIL_ACTUATOR_CONTROLS", timeout_s=2)
        assert again.get_payload() == first.get_payload()  # ... the same answer again
        assert link.resends == 1


def test_simlink_without_auto_answer_returns_the_resend_as_not_new():
    with simlink_and_fake_plant(auto_answer_resends=False) as (link, plant, send_step):
        send_step(0)
        assert link.poll(1.0).is_new
        send_step(0)
        step = link.poll(1.0)
        assert step is not None and not step.is_new


def test_simlink_reports_a_plant_restart_when_time_goes_back():
    with simlink_and_fake_plant() as (link, plant, send_step):
        for t in (0, 10_000, 20_000):
            send_step(t)
            step = link.poll(1.0)
            link.send_actuators(ActuatorCommand(t, 0, 0, 0, 0, 0, False))
        send_step(0)  # while samples flow, t = 0 is held until the plant re-sends it (design.md §6.3)
        assert link.poll(0.2) is None and link.restarts == 0
        send_step(0)  # the restarted plant's re-send of its unanswered first step
        step = link.poll(1.0)
        assert step.is_new and step.plant_restarted and link.restarts == 1


def test_simlink_flags_link_loss_in_vehicle_time_scaled_by_the_speed_factor():
    now = [100.0]
    with simlink_and_fake_plant(link_timeout_s=1.0, speed_factor=10.0, clock=lambda: now[0]) as (
            link, plant, send_step):
        assert not link.link_lost()                         # never connected: not lost
        send_step(0)
        while link.poll(0.0) is None:
            time.sleep(0.01)
        now[0] += 0.09
        assert not link.link_lost()                         # 0.9 s of vehicle time
        now[0] += 0.02
        assert link.link_lost()                             # 1.1 s of vehicle time


def test_simlink_counts_malformed_packets_and_ignores_other_messages():
    with simlink_and_fake_plant() as (link, plant, send_step):
        to_link = ("127.0.0.1", link.port)
        plant.send_raw(b"\xfd\x30\x00garbage", to_link)
        plant.send(mavlink.MAVLink_statustext_message(6, b"hi"), to_link)
        send_step(0)
        assert link.poll(1.0).frame.time_us == 0
        assert link.bad_packets >= 1 and link.ignored_messages == 1
