"""The plant end of the lockstep simulator link: a HIL server over UDP (design.md §6.1).

The plant knows the autopilot's address (``--autopilot``, PX4's 127.0.0.1:4560) and speaks
first. It sends from its own bound port (ephemeral unless ``--port``)::

    WAITING   HEARTBEAT every 1/heartbeat_hz wall seconds (no simulation time flows yet)
              until the autopilot's HEARTBEAT arrives; then
    STEPPING  per step: position fix, GPS and ground truth first, HIL_SENSOR last (the step
              trigger), in one datagram; wait for the HIL_ACTUATOR_CONTROLS whose time_usec equals that
              HIL_SENSOR's (stale replies are dropped); no reply within resend_timeout_s
              (wall) -> re-send the same packets, same time_usec; only then Plant.step(cmd).
              Autopilot silent for autopilot_timeout_s (wall) -> say so, back to WAITING;
              when a HEARTBEAT returns: reset the plant to its initial state ("reset") or
              carry on from where it stopped ("continue"), and say which.

Lockstep path: between the autopilot's answer and the next HIL_SENSOR the plant only decodes,
steps and encodes. The rest of a step waits until that datagram is out (it then overlaps the
autopilot's work): the truth log row of the step just sent and the wind of the next step
(``Plant.prepare``); rows and wind calls are the same as if done in line.

Pacing: ``speed=None`` never sleeps; a factor f sleeps so that simulation time runs at f
times wall time (re-based after a stall, so it never sprints to catch up).

Determinism: simulation time comes only from the plant's step counter, and the wall clock
only decides *when* packets go out, never *what* they contain; so the same seed and the
same actuator stream give bit-identical truth whatever the pacing and the machine load.

Robustness: malformed packets are counted and logged (rate-limited), other messages are
ignored, nothing the network delivers can raise out of :meth:`HilServer.run`.

The autopilot is pinned (design.md §6.3): the plant answers only its configured autopilot
(``--autopilot``; with the wildcard host 0.0.0.0, the first address that sends a HEARTBEAT).
Datagrams from any other address are dropped unparsed and counted (``LinkStats.foreign_packets``;
the first few logged). Another address is accepted only once the pinned autopilot has been
silent for autopilot_timeout_s (the plant says so and waits): then the first HEARTBEAT, from
wherever it comes (a restarted autopilot), pins its sender.
"""

from __future__ import annotations

import math
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from autopilot.mavlink.framing import WireParser, new_parser, pack
from autopilot.mavlink.hil_codec import HilCodec, decode_actuators, decode_actuators_raw, mavlink
from autopilot.model.airframe import ConfigError
from autopilot.model.datatypes import ActuatorCommand, SensorFrame
from sitl.config import section_to_kwargs
from sitl.faults import specs_from_mavlink
from sitl.truthlog import TruthLog

__all__ = ["LinkConfig", "LinkStats", "HilServer", "RECONNECT_MODES"]

RECONNECT_MODES = ("reset", "continue")
#: The simulator's MAVLink identity (jMAVSim's component id).
SIM_SYSID = 1
SIM_COMPID = 51
US_PER_S = 1_000_000
_MAX_DATAGRAM = 65535
#: Log the first few malformed packets, then one in this many.
_BAD_LOG_FIRST = 5
_BAD_LOG_EVERY = 1000
#: Longest single blocking wait [s], so a stop request (SIGTERM) is honoured promptly.
_MAX_WAIT_S = 0.1
_ID_ACT = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS
_ID_HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
_ID_COMMAND_LONG = mavlink.MAVLINK_MSG_ID_COMMAND_LONG
#: ``--autopilot`` hosts that mean "whoever speaks first" (design.md §6.3).
_WILDCARD_HOSTS = ("0.0.0.0", "")


@dataclass(frozen=True)
class LinkConfig:
    """The ``link`` section of params/sim.yaml (rates in Hz, timeouts in wall seconds)."""

    imu_rate_hz: float
    heartbeat_hz: float
    truth_rate_hz: float
    resend_timeout_s: float
    autopilot_timeout_s: float

    @classmethod
    def from_section(cls, section: dict) -> LinkConfig:
        kw = section_to_kwargs(section, cls, "link")
        for k, v in kw.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"sim config [link]: {k} must be a positive number, got {v!r}")
        cfg = cls(**{k: float(v) for k, v in kw.items()})
        if cfg.truth_rate_hz > cfg.imu_rate_hz or cfg.imu_rate_hz % cfg.truth_rate_hz:
            raise ConfigError("sim config [link]: truth_rate_hz must divide imu_rate_hz")
        if cfg.autopilot_timeout_s <= cfg.resend_timeout_s:
            raise ConfigError("sim config [link]: autopilot_timeout_s must exceed resend_timeout_s")
        return cfg

    @property
    def truth_every(self) -> int:
        """Send HIL_STATE_QUATERNION every this many steps."""
        return int(round(self.imu_rate_hz / self.truth_rate_hz))


@dataclass
class LinkStats:
    """Counters of one server run."""

    steps: int = 0
    resends: int = 0
    stale_replies: int = 0
    bad_packets: int = 0
    ignored_messages: int = 0
    reconnects: int = 0
    foreign_packets: int = 0
    refused_failures: int = 0   # MAV_CMD_INJECT_FAILURE that meant nothing (design.md §3.9)


class HilServer:
    """Lockstep HIL server driving a :class:`sitl.plant.Plant` (module docstring).

    Parameters
    ----------
    plant : the plant (``frame()``, ``step(cmd)``, ``reset(state0)``, ``time_us``, ``truth``,
        ``actuator_state``, ``wind_velocity_W``, ``wind_force_B``).
    cfg : link settings.
    codec : the message codec (its home must be the autopilot's).
    autopilot : (host, port) of the autopilot, the only sender answered (host 0.0.0.0: the first
        that sends a HEARTBEAT); another only after it fell silent (module docstring).
    bind : (host, port) to bind; port 0 = ephemeral.
    speed : None (as fast as possible) or the real-time factor (> 0).
    on_reconnect : "reset" or "continue".
    state0 : initial plant state for resets (None = the plant's resting state).
    plant_factory : optional; builds a fresh plant (same seed, same initial state) for a
        reset, so a run after a reconnect is bit-identical to a fresh start (wind and
        sensor noise streams included). Without it, ``plant.reset(state0)`` is used.
    truth_log : optional :class:`sitl.truthlog.TruthLog`, one row per simulated step.
    precise_truth : also send the truth as ODOMETRY (float32; see :mod:`autopilot.mavlink.hil_codec`).
    out : one-line status printer.
    clock, sleep : wall clock and sleeper (injectable for tests).
    """

    def __init__(self, plant, cfg: LinkConfig, codec: HilCodec, autopilot: tuple[str, int],
                 bind: tuple[str, int] = ("127.0.0.1", 0), speed: float | None = None,
                 on_reconnect: str = "reset", state0=None, plant_factory: Callable[[], object] | None = None,
                 truth_log: TruthLog | None = None, precise_truth: bool = False,
                 out: Callable[[str], None] = print, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if on_reconnect not in RECONNECT_MODES:
            raise ValueError(f"on_reconnect must be one of {RECONNECT_MODES}")
        if speed is not None and not (speed > 0 and math.isfinite(speed)):
            raise ValueError("speed must be a positive finite factor or None (max)")
        self.plant = plant
        self.cfg = cfg
        self.codec = codec
        self.speed = speed
        self.on_reconnect = on_reconnect
        self.state0 = state0
        self.plant_factory = plant_factory
        self.truth_log = truth_log
        self.precise_truth = precise_truth
        self.stats = LinkStats()
        self._out = out
        self._clock = clock
        self._sleep = sleep
        self._mav = new_parser(SIM_SYSID, SIM_COMPID)
        self._rx = WireParser(new_parser(SIM_SYSID, SIM_COMPID), raw_ids=frozenset((_ID_ACT,)))
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(bind)
        self._sock.setblocking(False)  # waits are select()s (_receive)
        self._peer = autopilot
        self._pinned = autopilot[0] not in _WILDCARD_HOSTS  # False: the first HEARTBEAT pins its sender
        self._hb_period = 1.0 / cfg.heartbeat_hz
        self._next_hb = 0.0
        self._last_rx = -math.inf
        self._stop = False
        self._step_index = 0
        self._wall0: float | None = None
        self._reply: ActuatorCommand | None = None
        self._heard = False
        self._truth_every = cfg.truth_every
        self._log_frame: SensorFrame | None = None  # encoded, its truth log row not yet written

    # --- properties ---------------------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """(host, port) this server listens on and sends from."""
        return self._sock.getsockname()

    @property
    def autopilot(self) -> tuple[str, int]:
        """Where the plant sends (the configured address, or where the autopilot spoke from)."""
        return self._peer

    def request_stop(self) -> None:
        """Ask :meth:`run` to return at its next wake-up (signal-handler safe)."""
        self._stop = True

    def close(self) -> None:
        self._sock.close()

    # --- main loop ----------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> LinkStats:
        """Serve until ``duration_s`` simulated seconds have passed or :meth:`request_stop`."""
        end_us = None if duration_s is None else int(round(duration_s * US_PER_S))
        frame = self.plant.frame()
        self._wait_for_autopilot(first=True)
        packets = self._encode(frame)
        while not self._stop:
            if end_us is not None and frame.time_us >= end_us:
                break
            cmd = self._exchange(frame, packets)
            if cmd is None:          # stop requested, or the autopilot went silent
                if self._stop:
                    break
                if not self._wait_for_autopilot(first=False):
                    break
                if self.on_reconnect == "reset":
                    if self.plant_factory is not None:
                        self.plant = self.plant_factory()
                    else:
                        self.plant.reset(self.state0)
                    self._step_index = 0
                    frame = self.plant.frame()
                    packets = self._encode(frame)
                    self._out(f"sitl: autopilot back at {_fmt(self._peer)}: plant reset to its initial "
                              f"state, t = {frame.time_us / US_PER_S:.3f} s")
                else:               # the pending step is sent again as it was
                    self._out(f"sitl: autopilot back at {_fmt(self._peer)}: continuing from "
                              f"t = {frame.time_us / US_PER_S:.3f} s")
                self._wall0 = None
                continue
            frame = self.plant.step(cmd)
            self._step_index += 1
            self.stats.steps += 1
            packets = self._encode(frame)
            self._pace(frame.time_us)
        self._write_log_row()  # the last frame's row (encoded, maybe never sent)
        return self.stats

    # --- phases -------------------------------------------------------------------------------
    def _wait_for_autopilot(self, first: bool) -> bool:
        """HEARTBEAT at heartbeat_hz until the autopilot's HEARTBEAT; False if stopped."""
        if first:
            self._out(f"sitl: waiting for the autopilot at {_fmt(self._peer)} "
                      f"(HEARTBEAT at {self.cfg.heartbeat_hz:g} Hz)")
        self._heard = False
        while not self._stop:
            now = self._clock()
            self._heartbeat_if_due(now)
            self._receive(max(0.0, self._next_hb - now), want_time_us=None)
            if self._heard:
                if first:
                    self._out(f"sitl: autopilot HEARTBEAT from {_fmt(self._peer)}: stepping")
                return True
        return False

    def _exchange(self, frame: SensorFrame, packets: list[bytes]) -> ActuatorCommand | None:
        """Send the step, wait for its answer, re-sending on silence (module docstring)."""
        self._send_all(packets)
        self._off_lockstep_path()
        resend_at = self._clock() + self.cfg.resend_timeout_s
        self._reply = None
        while not self._stop:
            now = self._clock()
            self._heartbeat_if_due(now)
            if now >= resend_at:
                if now - self._last_rx > self.cfg.autopilot_timeout_s:
                    self.stats.reconnects += 1
                    self._pinned = False  # silent: a restarted autopilot may speak from elsewhere
                    self._out(f"sitl: autopilot silent for {now - self._last_rx:.1f} s at "
                              f"t = {frame.time_us / US_PER_S:.3f} s; waiting for its HEARTBEAT "
                              f"(on reconnect: {self.on_reconnect})")
                    return None
                self.stats.resends += 1
                self._send_all(packets)
                resend_at = now + self.cfg.resend_timeout_s
                self._wall0 = None
            self._receive(min(resend_at, self._next_hb) - now, want_time_us=frame.time_us)
            if self._reply is not None:
                return self._reply
        return None

    def _receive(self, timeout_s: float, want_time_us: int | None) -> None:
        """Read one datagram (waiting up to ``timeout_s``) and handle its messages."""
        try:
            # the socket stays non-blocking (no mode switch per call; a send on a socket with a
            # timeout would poll for writability first): wait with select, then read
            if timeout_s > 0 and not select.select([self._sock], [], [], min(timeout_s, _MAX_WAIT_S))[0]:
                return
            data, addr = self._sock.recvfrom(_MAX_DATAGRAM)
        except (BlockingIOError, TimeoutError, InterruptedError):
            return
        except OSError:  # e.g. ICMP port unreachable reported as ConnectionRefused/Reset
            return
        if addr != self._peer and self._pinned:
            self._count_foreign(addr)  # not our autopilot (design.md §6.3): not even parsed
            return
        msgs, bad = self._rx.parse(data)
        if bad:
            self._count_bad(bad, addr)
        for m in msgs:
            raw = None
            if type(m) is tuple:  # (HIL_ACTUATOR_CONTROLS id, raw payload: time_usec first)
                mid, raw = m
            else:
                mid = m.get_msgId()
            if addr != self._peer:  # not pinned: only a HEARTBEAT pins its sender
                if mid != _ID_HEARTBEAT:
                    self._count_foreign(addr)
                    continue
                self._peer = addr
            if mid == _ID_ACT:
                self._last_rx = self._clock()
                t_us = raw[0] if raw is not None else m.time_usec
                if want_time_us is not None and t_us == want_time_us and self._reply is None:
                    self._reply = decode_actuators_raw(raw) if raw is not None else decode_actuators(m)
                else:
                    self.stats.stale_replies += 1
            elif mid == _ID_HEARTBEAT:
                self._last_rx = self._clock()
                self._pinned = True
                self._heard = True
            elif mid == _ID_COMMAND_LONG and m.command == mavlink.MAV_CMD_INJECT_FAILURE:
                self._inject_failure(m)
            else:
                self.stats.ignored_messages += 1

    def _inject_failure(self, m) -> None:
        """MAV_CMD_INJECT_FAILURE relayed by the autopilot (design.md §3.9, docs/mavlink.md): the
        failure starts now (the next step); one that means nothing is refused, counted, said."""
        faults = getattr(self.plant, "faults", None)
        t0 = faults.t0_us if faults is not None else 0
        t_s = max(0.0, (self.plant.time_us - t0) / US_PER_S)
        try:
            specs = specs_from_mavlink(m.param1, m.param2, m.param3, t_s)
        except (ConfigError, ValueError, TypeError, OverflowError) as exc:
            self.stats.refused_failures += 1
            self._out(f"sitl: failure refused: {' '.join(str(exc).split())}")
            return
        inject = getattr(self.plant, "inject_fault", None)
        if inject is None:
            self.stats.refused_failures += 1
            return
        for spec in specs:
            inject(spec)
            self._out(f"sitl: failure injected: {spec}")

    # --- helpers ------------------------------------------------------------------------------
    def _off_lockstep_path(self) -> None:
        """What a step needs that the autopilot does not wait for, once its datagram is out
        (module docstring): the pending truth log row, then the wind of the next step."""
        self._write_log_row()
        prepare = getattr(self.plant, "prepare", None)  # optional in the plant interface
        if prepare is not None:
            prepare()

    def _write_log_row(self) -> None:
        """The truth log row of the last encoded frame, if not yet written (the plant has not
        stepped since, so its actuator and wind read-outs are that frame's)."""
        frame, self._log_frame = self._log_frame, None
        if frame is not None:
            self.truth_log.write(frame.truth, self.plant.actuator_state, self.plant.wind_velocity_W,
                                 self.plant.wind_force_B)

    def _encode(self, frame: SensorFrame) -> list[bytes]:
        """Packets of one step (HIL_SENSOR last); its truth log row is written once, after the send.

        They go out as one datagram (MAVLink allows several messages per datagram; the order
        is kept): one send and one receive per step instead of three of each, which is most
        of the link's cost on loopback.
        """
        if self.truth_log is not None:
            self._log_frame = frame
        with_truth = self._step_index % self._truth_every == 0
        airspeed = _norm(frame.truth.vel_W, self.plant.wind_velocity_W)
        return [self.codec.encode_frame_bytes(self._mav, frame, airspeed, with_truth, self.precise_truth)]

    def _send_all(self, packets: list[bytes]) -> None:
        for p in packets:
            try:
                self._sock.sendto(p, self._peer)
            except OSError:  # the autopilot's port is not open (yet): the re-send logic copes
                pass

    def _heartbeat_if_due(self, now: float) -> None:
        if now < self._next_hb:
            return
        self._next_hb = now + self._hb_period
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID,
                                               0, 0, mavlink.MAV_STATE_ACTIVE, 3)
        self._send_all([pack(self._mav, hb)])

    def _pace(self, time_us: int) -> None:
        if self.speed is None:
            return
        now = self._clock()
        sim_s = time_us / US_PER_S
        if self._wall0 is None:
            self._wall0 = now - sim_s / self.speed
            return
        delay = self._wall0 + sim_s / self.speed - now
        if delay > 0:
            self._sleep(delay)
        elif -delay > self.cfg.resend_timeout_s:   # stalled: re-base instead of sprinting
            self._wall0 = now - sim_s / self.speed

    def _count_foreign(self, addr) -> None:
        self.stats.foreign_packets += 1
        k = self.stats.foreign_packets
        if k <= _BAD_LOG_FIRST or k % _BAD_LOG_EVERY == 0:
            self._out(f"sitl: packet from {_fmt(addr)}, not the autopilot at {_fmt(self._peer)} "
                      f"({k} so far), dropped")

    def _count_bad(self, n: int, addr) -> None:
        self.stats.bad_packets += n
        k = self.stats.bad_packets
        if k <= _BAD_LOG_FIRST or k % _BAD_LOG_EVERY == 0:
            self._out(f"sitl: malformed packet from {_fmt(addr)} ({k} so far), ignored")


def _norm(v, w) -> float:
    """|v - w| of two 3-vectors, in floats."""
    vx, vy, vz = v.tolist()
    wx, wy, wz = w.tolist()
    dx, dy, dz = vx - wx, vy - wy, vz - wz
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _fmt(addr) -> str:
    return f"{addr[0]}:{addr[1]}"
