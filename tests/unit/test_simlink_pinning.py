"""The simulator link is pinned (design.md §6.3): the autopilot's SimLink against a scripted plant
and a second, hostile socket on loopback (no processes)."""

from __future__ import annotations

import math
import socket
import time
from contextlib import contextmanager

import pytest
from sensor_frames import make_frame

from autopilot.mavlink.framing import WireParser, new_parser, pack
from autopilot.mavlink.hil_codec import HilCodec, mavlink
from autopilot.mavlink.sim_samples import MAX_SAMPLE_STEP_US
from autopilot.mavlink.simlink import SimLink
from autopilot.model.datatypes import ActuatorCommand
from autopilot.model.geo import Home

HOME = Home(51.0784, -114.1340, 1111.0)
STEP_US = 10_000


class Peer:
    """A MAVLink endpoint on its own loopback UDP port."""

    def __init__(self, sysid: int = 1, compid: int = 51) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = new_parser(sysid, compid)
        self.rx = WireParser(new_parser(9, 9))
        self.codec = HilCodec(HOME)

    def send(self, data: bytes, link: SimLink) -> None:
        self.sock.sendto(data, ("127.0.0.1", link.port))

    def heartbeat(self, link: SimLink) -> None:
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                               mavlink.MAV_STATE_ACTIVE, 3)
        self.send(pack(self.mav, hb), link)

    def step(self, link: SimLink, t_us: int, **fields) -> None:
        """One step datagram (fix, truth, HIL_SENSOR) at ``t_us``; ``fields`` overwrite HIL_SENSOR's."""
        msgs = self.codec.encode_frame(make_frame(t=t_us, with_gps=False, with_fix=t_us >= 10_000))
        for name, value in fields.items():
            setattr(msgs[-1], name, value)
        self.send(b"".join(pack(self.mav, m) for m in msgs), link)

    def answers(self, expect: int = 0, timeout_s: float = 0.1) -> list[int]:
        """time_usec of the HIL_ACTUATOR_CONTROLS received within ``timeout_s`` (``expect``: return
        as soon as that many came; 0: wait the whole time)."""
        out: list[int] = []
        deadline = time.monotonic() + (timeout_s if expect == 0 else 2.0)
        while (left := deadline - time.monotonic()) > 0 and (expect == 0 or len(out) < expect):
            self.sock.settimeout(left)
            try:
                data, _ = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                break
            msgs, _ = self.rx.parse(data)
            out += [m.time_usec for m in msgs if m.get_type() == "HIL_ACTUATOR_CONTROLS"]
        return out

    def close(self) -> None:
        self.sock.close()


@contextmanager
def pinned_link(**kw):
    """A SimLink with a plant pinned at its HEARTBEAT that has stepped 0, 10, 20 ms; and an attacker."""
    link = SimLink("127.0.0.1", 0, home=HOME, **kw)
    plant, attacker = Peer(), Peer()
    try:
        plant.heartbeat(link)
        deadline = time.monotonic() + 2.0
        while link.plant_address is None and time.monotonic() < deadline:
            assert link.poll(0.02) is None
        assert link.plant_address == ("127.0.0.1", plant.sock.getsockname()[1])
        for t in (0, STEP_US, 2 * STEP_US):
            plant.step(link, t)
            step = poll_step(link)
            assert step.is_new and step.frame.time_us == t
            link.send_actuators(ActuatorCommand(t, 0.5, 0.0, 0.5, 0.0, 0.0, True))
        assert plant.answers(3) == [0, STEP_US, 2 * STEP_US]
        yield link, plant, attacker
    finally:
        plant.close()
        attacker.close()
        link.close()


def poll_step(link: SimLink, timeout_s: float = 1.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        step = link.poll(0.05)
        if step is not None:
            return step
    return None


def test_a_foreign_sender_is_dropped_and_counted_and_the_plant_steps_on():
    with pinned_link() as (link, plant, attacker):
        attacker.heartbeat(link)
        attacker.step(link, 1)                             # row 5: "time went back" from another port
        attacker.step(link, 2 * STEP_US + 1_000_000_000)   # row 4: vehicle time + 1e9 µs
        attacker.step(link, 3 * STEP_US)                   # even a plausible next step
        assert poll_step(link, 0.1) is None
        assert link.foreign_packets == 4 and link.restarts == 0 and link.rejected_samples == 0
        assert link.plant_address[1] == plant.sock.getsockname()[1]
        assert attacker.answers() == []                 # never answered, never greeted
        plant.step(link, 3 * STEP_US)
        step = poll_step(link)
        assert step.is_new and not step.plant_restarted and step.frame.time_us == 3 * STEP_US


def test_a_foreign_identity_from_the_plant_address_is_dropped():
    with pinned_link() as (link, plant, attacker):
        other = new_parser(7, 7)
        msgs = plant.codec.encode_frame(make_frame(t=3 * STEP_US, with_gps=False))
        plant.send(b"".join(pack(other, m) for m in msgs), link)
        assert poll_step(link, 0.1) is None
        assert link.foreign_packets == len(msgs)


@pytest.mark.parametrize("field", ["xacc", "zgyro", "xmag", "abs_pressure"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_non_finite_sample_from_the_plant_is_rejected_never_answered(field, value):
    with pinned_link() as (link, plant, attacker):
        plant.step(link, 3 * STEP_US, **{field: value})
        assert poll_step(link, 0.1) is None and plant.answers() == []
        assert link.rejected_samples == 1 and link.last_time_us == 2 * STEP_US
        plant.step(link, 3 * STEP_US)                      # the good sample of that time still steps
        assert poll_step(link).frame.time_us == 3 * STEP_US


def test_an_unflagged_non_finite_field_is_not_read_and_does_not_reject():
    with pinned_link() as (link, plant, attacker):
        plant.step(link, 3 * STEP_US, fields_updated=0b111111, xmag=math.nan, abs_pressure=math.nan)
        step = poll_step(link)
        assert step.is_new and step.frame.mag is None and step.frame.baro is None


@pytest.mark.parametrize("dt_us", [1_000_000_000, MAX_SAMPLE_STEP_US + 1])
def test_a_sample_too_far_ahead_is_rejected_even_from_the_plant(dt_us):
    with pinned_link() as (link, plant, attacker):
        plant.step(link, 2 * STEP_US + dt_us)
        assert poll_step(link, 0.1) is None and plant.answers() == []
        assert link.rejected_samples == 1 and link.last_time_us == 2 * STEP_US
        # the bound itself is accepted once the plant confirms it (a jump off its cadence is held
        # until the plant re-sends that time, design.md §6.3)
        plant.step(link, 2 * STEP_US + MAX_SAMPLE_STEP_US)
        assert poll_step(link, 0.1) is None
        plant.step(link, 2 * STEP_US + MAX_SAMPLE_STEP_US)
        assert poll_step(link).is_new and link.resyncs == 1


def test_time_back_to_zero_from_the_pinned_plant_is_its_restart():
    """While samples flow, t = 0 is the plant's restart once the plant re-sends it (a restarted
    plant re-sends its unanswered first step after 0.5 s): one t = 0 alone is a glitch."""
    with pinned_link() as (link, plant, attacker):
        plant.step(link, 0)
        assert poll_step(link, 0.1) is None and link.restarts == 0 and plant.answers() == []
        plant.step(link, 0)
        step = poll_step(link)
        assert step.is_new and step.plant_restarted and link.restarts == 1 and link.resyncs == 1


@pytest.mark.parametrize("glitch_us", [0, 2 * STEP_US + 400_000, 2 * STEP_US + 2 * STEP_US])
def test_one_sample_off_the_cadence_from_the_plant_is_held_and_the_plant_steps_on(glitch_us):
    """A sample at t = 0 or up to 0.5 s ahead from the plant's own address (a clock glitch, or
    anything between the processes), not re-sent: never stepped, never answered, no restart; the
    plant's next step follows on its cadence (was: every real sample after it refused as behind,
    or a restart)."""
    with pinned_link() as (link, plant, attacker):
        plant.step(link, glitch_us)
        assert poll_step(link, 0.1) is None and plant.answers() == []
        assert link.held_samples == 1 and link.last_time_us == 2 * STEP_US
        for t in (3 * STEP_US, 4 * STEP_US, 5 * STEP_US):
            plant.step(link, t)
            step = poll_step(link)
            assert step.is_new and not step.plant_restarted and step.frame.time_us == t
            link.send_actuators(ActuatorCommand(t, 0.5, 0.0, 0.5, 0.0, 0.0, True))
        assert plant.answers(3) == [3 * STEP_US, 4 * STEP_US, 5 * STEP_US]
        assert link.restarts == 0 and link.resyncs == 0


def test_a_restart_after_the_link_was_lost_is_taken_at_once():
    now = [100.0]
    with pinned_link(link_timeout_s=1.0, clock=lambda: now[0]) as (link, plant, attacker):
        now[0] += 1.1
        assert link.link_lost()
        plant.step(link, 0)
        step = poll_step(link)
        assert step.is_new and step.plant_restarted and link.resyncs == 0


def test_time_back_to_other_than_zero_is_rejected_even_from_the_plant():
    with pinned_link() as (link, plant, attacker):
        plant.step(link, 1)
        assert poll_step(link, 0.1) is None
        assert link.rejected_samples == 1 and link.restarts == 0 and link.last_time_us == 2 * STEP_US


def test_a_new_plant_port_is_pinned_only_after_the_link_was_lost():
    now = [100.0]
    with pinned_link(link_timeout_s=1.0, clock=lambda: now[0]) as (link, plant, attacker):
        successor = attacker                               # a restarted plant process: a new port
        now[0] += 0.5                                      # the old plant is still within the timeout
        successor.heartbeat(link)
        successor.step(link, 0)
        assert poll_step(link, 0.1) is None and link.foreign_packets == 2
        now[0] += 0.6                                      # silent 1.1 s > link_timeout_s: lost
        assert link.link_lost()
        successor.heartbeat(link)
        assert poll_step(link, 0.1) is None
        assert link.plant_address[1] == successor.sock.getsockname()[1]
        successor.step(link, 0)
        step = poll_step(link)
        assert step.is_new and step.plant_restarted and link.restarts == 1
        link.send_actuators(ActuatorCommand(0, 0.5, 0.0, 0.5, 0.0, 0.0, True))
        assert successor.answers(1) == [0]
        plant.step(link, 3 * STEP_US)                      # the old port is foreign now
        assert poll_step(link, 0.1) is None and link.foreign_packets == 3


def test_the_first_valid_sender_is_pinned_an_invalid_first_sample_pins_nothing():
    link = SimLink("127.0.0.1", 0, home=HOME)
    plant, attacker = Peer(), Peer()
    try:
        attacker.step(link, 5_000, xacc=math.nan)          # invalid: does not pin
        assert poll_step(link, 0.1) is None and link.plant_address is None and link.rejected_samples == 1
        plant.step(link, STEP_US)                          # the first valid sample pins its sender
        step = poll_step(link)
        assert step.is_new and step.frame.time_us == STEP_US and step.frame.fix is not None
        assert link.plant_address[1] == plant.sock.getsockname()[1]
        assert link.plant_identity[1:] == (1, 51)
    finally:
        plant.close()
        attacker.close()
        link.close()


def test_non_finite_fix_and_truth_are_dropped_the_step_goes_on():
    with pinned_link() as (link, plant, attacker):
        msgs = plant.codec.encode_frame(make_frame(t=3 * STEP_US, with_gps=False))
        msgs[0].x = math.nan                               # VISION_POSITION_ESTIMATE
        msgs[1].attitude_quaternion = [math.nan, 0.0, 0.0, 0.0]  # HIL_STATE_QUATERNION
        plant.send(b"".join(pack(plant.mav, m) for m in msgs), link)
        step = poll_step(link)
        assert step.is_new and step.frame.fix is None and step.frame.truth.time_us == 2 * STEP_US
        assert link.rejected_messages == 2
