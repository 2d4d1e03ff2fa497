"""The autopilot end of the lockstep simulator link (design.md §6.1).

The plant (``python -m sitl``) knows this end's address and speaks first: HEARTBEAT
(link.heartbeat_hz, 1 Hz) until our HEARTBEAT comes back, then one step at a time: the position
fix, GPS and ground truth of the step, and HIL_SENSOR last (the step trigger). We answer every HIL_SENSOR with
exactly one HIL_ACTUATOR_CONTROLS whose ``time_usec`` echoes it; the plant advances only
then. A sample the plant re-sends after a silence keeps its ``time_usec``: it is answered
again with the same command and never stepped twice.

Typical use by the process shell (``autopilot.app``: one ``select`` over this socket and the
ground-station sockets; the vehicle clock is ``step.frame.time_us``)::

    link = SimLink("0.0.0.0", 4560, sysid=1, compid=1, home=home)
    while running:
        select.select([link.fileno(), *gcs_fds], [], [], 0.02)
        link.heartbeat(time.monotonic())
        while (step := link.poll(0.0)) is not None:        # every step that has arrived
            if not step.is_new: ...                        # answer again, do not step (see below)
            if step.plant_restarted: ...                   # re-initialise estimator and vehicle
            cmd = ...                                      # estimate, vehicle, control: cmd.time_us
            link.send_actuators(cmd)                       # == step.frame.time_us
        if link.link_lost(time.monotonic()): ...           # failsafe + STATUSTEXT

With ``auto_answer_resends=True`` (the default) a re-sent sample that was already answered
is answered inside :meth:`SimLink.poll` with the identical packet and not returned; with
False it is returned with ``is_new=False`` and the caller must answer it again without
stepping.

The plant is pinned (design.md §6.3): the first valid sender of the session, its (address,
sysid, compid) at its first HEARTBEAT or valid HIL_SENSOR, is the plant; datagrams from any
other address, and messages from the plant's address with another identity, are dropped and
counted (:attr:`SimLink.foreign_packets`). Another sender can take the plant's place only once
the pinned plant has been silent for the link timeout (a restarted plant process, which binds a
new ephemeral port, comes back after the link was lost). Samples with non-finite fields or a
time step out of bounds (:mod:`autopilot.mavlink.sim_samples`) are dropped and counted
(:attr:`SimLink.rejected_samples`), never returned, never answered; time going back is a plant
restart only from the pinned plant and only to ``t = 0``, the plant's restart.
"""

from __future__ import annotations

import socket
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.mavlink import sim_samples
from autopilot.mavlink.actuator_telemetry import ESC_STATUS_SPEC_CLASSES, MAVLINK_MSG_ID_ESC_STATUS
from autopilot.mavlink.framing import SIM_LINK_MESSAGES, WireParser, fast_specs, new_parser, pack
from autopilot.mavlink.hil_codec import UNKNOWN_TRUTH, HilCodec, encode_actuators_bytes, mavlink
from autopilot.model.datatypes import ActuatorCommand, SensorFrame, TruthState
from autopilot.model.geo import Home

__all__ = ["SimStep", "SimLink", "DEFAULT_SIM_PORT", "MAX_SPEED_HINT"]

#: The simulation speed assumed for ``--speed max`` (unpaced: the plant runs as fast as
#: lockstep allows) where a vehicle-time timeout becomes a wall-clock window (``speed_factor``).
MAX_SPEED_HINT = 50.0
#: PX4's simulator port on the autopilot.
DEFAULT_SIM_PORT = 4560
_MAX_DATAGRAM = 65535
_ID_SENSOR = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
_ID_FIX = mavlink.MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE
_ID_GPS = mavlink.MAVLINK_MSG_ID_HIL_GPS
_ID_TRUTH = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
_ID_ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY
_ID_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_ID_ESC = MAVLINK_MSG_ID_ESC_STATUS
_ID_SERVO = mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
#: The parser's plans: the simulator-link messages and the actuator telemetry.
_SPECS = fast_specs(SIM_LINK_MESSAGES + ESC_STATUS_SPEC_CLASSES)


@dataclass(slots=True)
class SimStep:
    """One sensor step from the plant.

    frame : the decoded step (paper frames); ``frame.truth`` is the latest ground truth
        (``time_us == -1`` and NaN before the first HIL_STATE_QUATERNION, and throughout when
        :attr:`SimLink.decode_truth` is False), at float32 precision when the plant also sends
        it as ODOMETRY (``--precise-truth``), else with HIL_STATE_QUATERNION's quantisation
        (about 1 cm, 1 cm/s).
    is_new : False for a re-sent sample already delivered (answer again, do not step).
    plant_restarted : the sample's time went backwards: the plant was reset or restarted.
    """

    frame: SensorFrame
    is_new: bool
    plant_restarted: bool


class SimLink:
    """UDP endpoint the plant steps in lockstep (design.md §6.1).

    Parameters
    ----------
    bind_host, port : str, int
        Where to listen (PX4 default 4560). ``port=0`` picks a free port (see :attr:`port`).
    sysid, compid : int
        Our MAVLink identity on this link.
    home : Home
        The plant's home, for decoding HIL_STATE_QUATERNION into the W frame.
    link_timeout_s : float
        Vehicle-time silence after which the link counts as lost [s].
    speed_factor : float
        Expected simulation speed (sim s per wall s). The wall-clock timeout is
        ``link_timeout_s / speed_factor``.
    heartbeat_hz : float
        HEARTBEAT rate towards the plant [Hz] (wall clock).
    auto_answer_resends : bool
        Answer re-sent samples inside :meth:`poll` (see the module docstring).
    clock : callable
        Wall clock [s] (``time.monotonic``); injectable for tests.
    report : callable
        One-line printer for the first foreign packet and the first refused sample of the
        session (default: standard error).

    Attributes
    ----------
    decode_truth : bool
        Decode each step's HIL_STATE_QUATERNION into ``frame.truth`` (default). When False
        (an autopilot flying on its estimate) the frame carries ``UNKNOWN_TRUTH`` and the truth
        is decoded only on demand, :meth:`truth_from_raw` of :attr:`truth_raw`.
    """

    def __init__(self, bind_host: str = "0.0.0.0", port: int = DEFAULT_SIM_PORT, sysid: int = 1,
                 compid: int = 1, *, home: Home, link_timeout_s: float = 1.0, speed_factor: float = 1.0,
                 heartbeat_hz: float = 1.0, auto_answer_resends: bool = True,
                 clock: Callable[[], float] = time.monotonic,
                 report: Callable[[str], None] | None = None) -> None:
        if link_timeout_s <= 0 or speed_factor <= 0 or heartbeat_hz <= 0:
            raise ValueError("link_timeout_s, speed_factor and heartbeat_hz must be > 0")
        self.codec = HilCodec(home)
        self.link_timeout_s = link_timeout_s
        self.speed_factor = speed_factor
        self.auto_answer_resends = auto_answer_resends
        self._hb_period = 1.0 / heartbeat_hz
        self._clock = clock
        self._report = report if report is not None else _stderr
        self._mav = new_parser(sysid, compid)
        # HIL_SENSOR, the fix and the truth come as raw payload tuples (the codec's *_raw decoders)
        self._rx = WireParser(new_parser(sysid, compid),
                              raw_ids=frozenset((_ID_SENSOR, _ID_FIX, _ID_TRUTH, _ID_ESC, _ID_SERVO)),
                              specs=_SPECS, with_source=True)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((bind_host, port))
        self._queue: deque = deque()
        self._plant: tuple[str, int] | None = None
        self._pinned: tuple | None = None     # (address, sysid, compid) of the plant
        self._buffer_src: tuple | None = None  # the sender of the buffered fix/GPS/truth before the pin
        self._last_heard: float | None = None  # wall time of the plant's last HEARTBEAT or sample
        self._fix = None
        self._gps = None
        self._esc = None    # the step's ESC_STATUS and ACTUATOR_OUTPUT_STATUS payload tuples
        self._servo = None
        self._truth: TruthState | None = None
        self._truth_raw: tuple | None = None
        self.decode_truth = True
        self._last_time_us: int | None = None
        self._step_us: int | None = None  # the plant's step, learnt from two samples in cadence
        self._held_us: int | None = None  # an off-cadence sample waiting for the plant's re-send
        self._answered_time_us: int | None = None
        self._answer: bytes | None = None
        self._last_sensor_wall: float | None = None
        self._next_hb = 0.0
        #: Counters: bad/truncated packets, unrelated messages, re-sends answered or returned,
        #: plant restarts seen, answers dropped for want of a plant address; datagrams (and
        #: messages) from a source other than the pinned plant; HIL_SENSOR samples refused
        #: (non-finite fields, time out of bounds); fix/GPS/truth messages refused (non-finite).
        self.foreign_packets = 0
        self.rejected_samples = 0
        self.rejected_messages = 0
        self.bad_packets = 0
        self.ignored_messages = 0
        self.resends = 0
        self.restarts = 0
        self.unsent_answers = 0
        #: Off-cadence samples held (counted in rejected_samples too), and those the plant then
        #: re-sent, taken as its clock (design.md §6.3).
        self.held_samples = 0
        self.resyncs = 0

    # --- properties -------------------------------------------------------------------------
    @property
    def port(self) -> int:
        """The bound UDP port."""
        return self._sock.getsockname()[1]

    def fileno(self) -> int:
        """The socket's descriptor, for ``select``/``selectors`` with the ground-station sockets
        (then call ``poll(0)`` when it is readable)."""
        return self._sock.fileno()

    @property
    def pending(self) -> bool:
        """Messages already read from the socket and not yet handled (the rest of a datagram
        after a HIL_SENSOR): ``select`` on :meth:`fileno` does not see them."""
        return bool(self._queue)

    @property
    def plant_address(self) -> tuple[str, int] | None:
        """Where the plant speaks from (learnt from its packets), or None before it has."""
        return self._plant

    @property
    def plant_identity(self) -> tuple | None:
        """The pinned plant, ((host, port), sysid, compid), or None before it is pinned."""
        return self._pinned

    @property
    def truth_raw(self) -> tuple | None:
        """The latest HIL_STATE_QUATERNION's raw payload tuple (None before the first)."""
        return self._truth_raw

    def truth_from_raw(self, raw: tuple | None) -> TruthState:
        """The ground truth of a :attr:`truth_raw` (``UNKNOWN_TRUTH`` for None)."""
        return UNKNOWN_TRUTH if raw is None else self.codec.decode_truth_raw(raw)

    @property
    def last_time_us(self) -> int | None:
        """Simulation time of the last delivered sample [µs]."""
        return self._last_time_us

    def hold_alive(self, now_wall: float) -> None:
        """The caller is holding the plant on purpose (a step waiting for the ground station):
        that silence is not a lost link."""
        if self._last_sensor_wall is not None:
            self._last_sensor_wall = max(self._last_sensor_wall, now_wall)
        if self._last_heard is not None:
            self._last_heard = max(self._last_heard, now_wall)

    def _may_pin(self) -> bool:
        """A new sender may become the plant: none yet, or the pinned one silent for the link
        timeout (``link_timeout_s / speed_factor`` wall seconds, as :meth:`link_lost`)."""
        if self._pinned is None:
            return True
        if self._last_heard is None:
            return True
        return (self._clock() - self._last_heard) * self.speed_factor > self.link_timeout_s

    def link_lost(self, now_wall: float | None = None) -> bool:
        """True when samples had been flowing and none came for ``link_timeout_s`` vehicle
        seconds (``link_timeout_s / speed_factor`` wall seconds). False before the first."""
        if self._last_sensor_wall is None:
            return False
        now = self._clock() if now_wall is None else now_wall
        return (now - self._last_sensor_wall) * self.speed_factor > self.link_timeout_s

    # --- receiving --------------------------------------------------------------------------
    def poll(self, timeout_s: float) -> SimStep | None:
        """Wait up to ``timeout_s`` wall seconds for the next sensor step (0: do not block).

        Gathers the fix, GPS and truth messages of the step, returns at its HIL_SENSOR.
        HEARTBEATs teach the plant address; anything else is counted and ignored; malformed
        packets are counted in :attr:`bad_packets`, never raised.
        """
        deadline = self._clock() + timeout_s
        while True:
            while self._queue:
                msg, addr = self._queue.popleft()
                step = self._handle(msg, addr)
                if step is not None:
                    return step
            remaining = deadline - self._clock()
            try:
                if remaining <= 0:
                    if self._sock.gettimeout() != 0.0:  # (a syscall only when the mode changes)
                        self._sock.setblocking(False)
                else:
                    self._sock.settimeout(remaining)
                data, addr = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, TimeoutError, InterruptedError):
                return None
            except ConnectionResetError:  # ICMP port unreachable surfaced on some platforms
                continue
            if addr != self._plant and self._plant is not None and not self._may_pin():
                self._foreign(addr)  # not the pinned plant (design.md §6.3): not even parsed
                continue
            msgs, bad = self._rx.parse(data)
            self.bad_packets += bad
            self._queue.extend((m, addr) for m in msgs)

    def _handle(self, msg, addr) -> SimStep | None:
        if type(msg) is tuple:  # (msg_id, raw payload, sysid, compid) of HIL_SENSOR, the fix or the truth
            mid, raw, sysid, compid = msg
            src = (addr, sysid, compid)
            if src != self._pinned and not self._candidate(src, mid, raw):
                return None
            if mid == _ID_SENSOR:
                return self._on_sensor(raw, src)
            if mid == _ID_TRUTH:
                if not sim_samples.truth_ok(raw):
                    self.rejected_messages += 1
                    return None
                self._truth_raw = raw
                self._truth = self.codec.decode_truth_raw(raw) if self.decode_truth else None
            elif mid == _ID_ESC or mid == _ID_SERVO:
                if not (sim_samples.esc_ok(raw) if mid == _ID_ESC else sim_samples.servo_ok(raw)):
                    self.rejected_messages += 1
                elif mid == _ID_ESC:
                    self._esc = raw
                else:
                    self._servo = raw
            elif sim_samples.fix_ok(raw):
                self._fix = raw
            else:
                self.rejected_messages += 1
            return None
        mid = msg.get_msgId()  # not .id: HIL_SENSOR and HIL_GPS have an "id" field
        src = (addr, msg.get_srcSystem(), msg.get_srcComponent())
        if src != self._pinned and not self._candidate(src, mid, None):
            return None
        if mid == _ID_GPS:
            if sim_samples.gps_ok(msg):
                self._gps = msg
            else:
                self.rejected_messages += 1
        elif mid == _ID_ODOMETRY:
            # precise truth: follows the step's HIL_STATE_QUATERNION, which gives the acceleration
            t = self._truth
            if t is None and self._truth_raw is not None:
                t = self.codec.decode_truth_raw(self._truth_raw)
            if not sim_samples.odometry_ok(msg):
                self.rejected_messages += 1
            elif t is not None and t.time_us == msg.time_usec:
                self._truth = self.codec.decode_truth_odometry(msg, t.accel_W)
            else:
                self.ignored_messages += 1
        elif mid == _ID_HEARTBEAT:
            self._pin(src)
            self._last_heard = self._clock()
        else:
            self.ignored_messages += 1
        return None

    def _candidate(self, src: tuple, mid: int, raw: tuple | None) -> bool:
        """A message from ``src``, not the pinned plant: True to handle it (a sender that may
        become the plant, design.md §6.3), False when it was dropped and counted. Its HEARTBEAT
        or valid HIL_SENSOR pins it (the sample is checked again as a step); its fix/GPS/truth
        are kept for its own step only."""
        if not self._may_pin():
            self._foreign(src[0])
            return False
        if mid == _ID_HEARTBEAT or (mid == _ID_SENSOR and sim_samples.sensor_ok(raw)):
            self._pin(src)
        elif mid != _ID_SENSOR and src != self._buffer_src:
            # another sender's step
            self._fix = self._gps = self._truth = self._truth_raw = self._esc = self._servo = None
            self._buffer_src = src
        return True

    def _foreign(self, addr) -> None:
        self.foreign_packets += 1
        if self.foreign_packets == 1:
            self._report(f"simlink: packets from {addr[0]}:{addr[1]} dropped: the plant is pinned at "
                         f"{self._plant[0]}:{self._plant[1]} (counted, reported once)")

    def _pin(self, src: tuple) -> None:
        """``src`` = (address, sysid, compid) is the plant from now on."""
        if src == self._pinned:
            return
        if src != self._buffer_src:  # what an earlier sender left is not this plant's
            self._fix = self._gps = self._truth = self._truth_raw = self._esc = self._servo = None
        self._pinned = self._buffer_src = src
        self._last_heard = self._clock()
        if src[0] != self._plant:
            self._plant = src[0]
            self._next_hb = 0.0  # greet a new plant at once: it waits for our HEARTBEAT

    def _on_sensor(self, msg: tuple, src: tuple) -> SimStep | None:
        """``msg``: the raw HIL_SENSOR payload (time_usec first) from ``src``."""
        t = msg[0]
        fix, gps = self._fix, self._gps
        esc, servo = self._esc, self._servo
        self._fix = self._gps = self._esc = self._servo = None
        if esc is not None and (servo is None or servo[0] != esc[0]):
            esc = servo = None  # the two halves of one actuator sample, or none
        last = self._last_time_us
        verdict = sim_samples.step_ok(t, last) if sim_samples.sensor_ok(msg) else "bad"
        if verdict in ("new", "restart") and src == self._pinned and last is not None:
            verdict = self._cadence(t, last, verdict)
        if verdict == "bad" or src != self._pinned:  # never integrated, never answered (design.md §6.3)
            self.rejected_samples += 1
            if self.rejected_samples == 1:
                self._report(f"simlink: HIL_SENSOR t = {t} us refused (non-finite field or time step out of "
                             f"bounds after {last}); counted, not answered")
            return None
        if verdict == "new" and last is not None and self._held_us is None:
            self._step_us = t - last  # the plant's step (a re-synchronised jump teaches nothing)
        self._held_us = None
        self._last_sensor_wall = self._last_heard = self._clock()
        if verdict == "resend":
            self.resends += 1
            if self.auto_answer_resends:
                if self._answered_time_us == t and self._answer is not None:
                    self._sock.sendto(self._answer, self._plant)
                return None
            return SimStep(self.codec.decode_frame_raw(msg, fix, gps, self._truth, esc, servo), False, False)
        restarted = verdict == "restart"
        if restarted:
            self.restarts += 1
            self._answered_time_us = None
            self._answer = None
        self._last_time_us = t
        return SimStep(self.codec.decode_frame_raw(msg, fix, gps, self._truth, esc, servo), True, restarted)

    def _cadence(self, t: int, last: int, verdict: str) -> str:
        """``verdict`` ("new" or "restart", within the bounds) kept for a sample on the plant's
        cadence; for one off it (a jump ahead, or t = 0) while samples flow: "bad" until the
        plant re-sends that very time, which makes it the plant's clock (a resynchronisation;
        the plant knows its own step, a glitch is not repeated). A lost link (a new or
        restarted plant) takes it at once."""
        if verdict == "new" and sim_samples.in_cadence(t, last, self._step_us):
            return verdict
        if self.link_lost():
            self._step_us = None
            return verdict
        if self._held_us == t:
            self.resyncs += 1
            self._step_us = None  # learnt again from the next two samples
            self._report(f"simlink: HIL_SENSOR t = {t} us re-sent by the plant after a jump from {last} us: "
                         f"taken as its clock")
            return verdict
        self._held_us = t
        self.held_samples += 1
        return "bad"

    # --- sending ----------------------------------------------------------------------------
    def send_actuators(self, cmd: ActuatorCommand) -> None:
        """Answer the step ``cmd.time_us`` with HIL_ACTUATOR_CONTROLS (lockstep flag set)."""
        packet = encode_actuators_bytes(self._mav, cmd)
        self._answered_time_us = cmd.time_us
        self._answer = packet
        if self._plant is None:
            self.unsent_answers += 1
            return
        self._sock.sendto(packet, self._plant)

    def send_failure(self, unit: int, ftype: int, instance: int) -> bool:
        """Relay a failure injection to the plant: MAV_CMD_INJECT_FAILURE in a COMMAND_LONG
        (param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance; design.md §3.9, docs/mavlink.md).
        False (nothing sent) before the plant has been heard from."""
        if self._plant is None:
            return False
        ident = self._pinned
        sys_id, comp_id = (ident[1], ident[2]) if ident is not None else (0, 0)
        msg = mavlink.MAVLink_command_long_message(sys_id, comp_id, mavlink.MAV_CMD_INJECT_FAILURE, 0,
                                                   float(unit), float(ftype), float(instance), 0, 0, 0, 0)
        self._sock.sendto(pack(self._mav, msg), self._plant)
        return True

    def heartbeat(self, now_wall: float, msg: mavlink.MAVLink_heartbeat_message | None = None) -> bool:
        """Send HEARTBEAT to the plant when one is due (``heartbeat_hz``, wall clock).

        ``msg`` is the vehicle's own HEARTBEAT (default: a generic tricopter). Returns True
        if one was sent. Nothing is sent before the plant has been heard from.
        """
        if self._plant is None or now_wall < self._next_hb:
            return False
        self._next_hb = now_wall + self._hb_period
        if msg is None:
            msg = mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0,
                mavlink.MAV_STATE_ACTIVE, 3)
        self._sock.sendto(pack(self._mav, msg), self._plant)
        return True

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> SimLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
