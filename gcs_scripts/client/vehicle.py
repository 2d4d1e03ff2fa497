"""A small flight-card library over pymavlink (STYLE habits 8 and 10; design.md §6.2).

Scripts read like ArduPilot autotest flight cards::

    v = connect("udpin:0.0.0.0:14540", timeout_s=10)
    v.arm(); v.takeoff(2.0); v.wait_altitude(1.9, 2.1, hold_s=3)
    v.change_mode("LAND"); v.wait_landed()

Conventions
-----------
* Everything on this API is **MAVLink NED / FRD**, as the messages are: positions and
  velocities NED [m, m/s], yaw about down, pitch nose-up positive [rad]. Scripts that think
  in the paper frames convert with :mod:`autopilot.model.frames` at their call site.
* Modes are PX4's custom-mode layout (``main << 16 | sub << 24``), named as PX4 names them.
* Every wait goes through :func:`gcs_scripts.client.waits.wait_and_maintain`: vehicle-time timeout
  (``time_boot_ms`` of the autopilot's messages, wall time before any arrives), optional hold,
  one progress line per vehicle second, :class:`WaitTimeout` with the last value. No sleeps.

The parameter and mission protocols are in :mod:`gcs_scripts.client.protocols` and mixed
into :class:`Vehicle`.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import socket
import time
from collections.abc import Callable, Sequence

os.environ.setdefault("MAVLINK20", "1")  # speak MAVLink 2 from the first packet

import numpy as np  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from autopilot.mavlink.sockets import RX_BUFFER_BYTES  # noqa: E402
from autopilot.mavlink.sockets import enlarge_receive_buffer as _enlarge  # noqa: E402
from gcs_scripts.client.protocols import MissionError, ParamMissionMixin, ParamRejected  # noqa: E402
from gcs_scripts.client.px4_modes import PX4_MODES, custom_mode_of, mode_name  # noqa: E402
from gcs_scripts.client.receive import FastReceiver  # noqa: E402
from gcs_scripts.client.waits import (  # noqa: E402
    DEFAULT_STALL_TIMEOUT_S,
    RetryTimer,
    VehicleClock,
    WaitTimeout,
    wait_and_maintain,
)

mavlink = mavutil.mavlink

__all__ = [
    "connect",
    "Vehicle",
    "NoVehicle",
    "CommandFailed",
    "WaitTimeout",
    "PX4_MODES",
    "mode_name",
    "custom_mode_of",
    "DEFAULT_CONNECT",
    "GCS_SYSID",
    "POLL_S",
    "MissionError",
    "ParamRejected",
]

#: The API port PX4 SITL sends to (design.md §6.2).
DEFAULT_CONNECT = "udpin:0.0.0.0:14540"
#: Our own system id (MAVSDK's convention for an API client; ground stations use 255).
GCS_SYSID = 245
#: How long one link pump blocks when nothing arrives [s, wall].
POLL_S = 0.02
#: Resend interval for commands and mode changes while no answer arrives [s, wall].
RESEND_S = 0.5
#: Largest datagram :meth:`Vehicle.batched` sends [bytes]: an Ethernet MTU less the IP and
#: UDP headers, as the autopilot batches its own (autopilot.mavlink.gcs_link.MAX_BATCH_BYTES).
MAX_BATCH_BYTES = 1472


class _Collector:
    """A stand-in for a pymavlink connection's ``file`` that keeps the packed frames."""

    def __init__(self):
        self.frames: list[bytes] = []

    def write(self, buf) -> None:
        self.frames.append(bytes(buf))

    def datagrams(self, limit: int) -> list[bytes]:
        """The frames joined in order into datagrams of at most ``limit`` bytes."""
        out: list[bytes] = []
        cur: list[bytes] = []
        size = 0
        for f in self.frames:
            if cur and size + len(f) > limit:
                out.append(b"".join(cur))
                cur, size = [], 0
            cur.append(f)
            size += len(f)
        if cur:
            out.append(b"".join(cur))
        return out


class NoVehicle(ConnectionError):
    """No autopilot heartbeat arrived within the connection timeout."""


class CommandFailed(RuntimeError):
    """A COMMAND_LONG was answered with a result other than ACCEPTED (or never answered)."""

    def __init__(self, command: int, result: int | None):
        self.command, self.result = command, result
        cname = (
            mavlink.enums["MAV_CMD"][command].name if command in mavlink.enums["MAV_CMD"] else str(command)
        )
        rname = "no answer" if result is None else mavlink.enums["MAV_RESULT"][result].name
        super().__init__(f"{cname} failed: {rname}")


def connect(
    conn_str: str = DEFAULT_CONNECT,
    timeout_s: float = 10.0,
    *,
    source_system: int = GCS_SYSID,
    progress: Callable[[str], None] | None = print,
    signing_key: bytes | None = None,
) -> Vehicle:
    """Open ``conn_str`` (any pymavlink connection string, or a .tlog path) and wait for a vehicle.

    ``signing_key``: the 32-byte MAVLink 2 signing secret of a vehicle started with a signing key
    (:func:`autopilot.mavlink.signing_setup.key_from_text` of its key text); every frame sent is
    then signed, and unsigned frames received are dropped (pymavlink's signing).

    Raises
    ------
    NoVehicle
        If no autopilot HEARTBEAT arrives within ``timeout_s`` wall seconds.
    """
    try:
        conn = mavutil.mavlink_connection(
            conn_str, source_system=source_system, source_component=190, dialect="common"
        )
    except OSError as err:
        raise NoVehicle(f"cannot open {conn_str!r}: {err}") from err
    enlarge_receive_buffer(conn)
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True)
    vehicle = Vehicle(conn, progress=progress)
    vehicle.send_heartbeats = not isinstance(conn, mavutil.mavlogfile)  # a log replay is read-only
    try:
        vehicle.wait_heartbeat(timeout_s)
    except NoVehicle:
        conn.close()
        raise
    return vehicle


def link_socket(conn) -> socket.socket | None:
    """The UDP/TCP socket under a pymavlink connection, or None (serial port, log file)."""
    sock = getattr(conn, "port", None)
    return sock if isinstance(sock, socket.socket) else None


def enlarge_receive_buffer(conn, size: int = RX_BUFFER_BYTES) -> int | None:
    """Ask for a ``size``-byte receive buffer on ``conn``'s socket (at ``--speed max`` the
    telemetry runs at many times its vehicle-time rate: :mod:`autopilot.mavlink.sockets`);
    return what the kernel granted, None without a socket. Never fails."""
    sock = link_socket(conn)
    return None if sock is None else _enlarge(sock, size)


class Vehicle(ParamMissionMixin):
    """One autopilot over one pymavlink connection: state cache, clock, commands and waits.

    Parameters
    ----------
    conn : an open ``mavutil`` connection.
    progress : sink for progress lines (None: silent).
    stall_timeout_s : wall seconds without vehicle-time progress before a wait gives up.
    """

    def __init__(
        self,
        conn,
        progress: Callable[[str], None] | None = print,
        stall_timeout_s: float = DEFAULT_STALL_TIMEOUT_S,
    ):
        self.conn = conn
        #: the lazy telemetry receive path (gcs_scripts.client.receive), for UDP links
        self._rx = FastReceiver(conn) if FastReceiver.usable(conn) else None
        self.progress = progress
        self.stall_timeout_s = stall_timeout_s
        self.clock = VehicleClock()
        self.target_system = 0
        self.target_component = 0
        self.messages: dict[str, object] = {}
        self.time_boot_ms: int | None = None
        self.statustexts: list[str] = []
        #: each STATUSTEXT with the vehicle time it arrived at (``time_boot_ms`` last heard, None
        #: before any): when a failure was reported, to the telemetry's resolution (design.md §7.1)
        self.statustext_log: list[tuple[int | None, str]] = []
        self.listeners: list[Callable[[object], None]] = []
        #: called after every pump (e.g. a setpoint stream that must keep flowing during waits)
        self.pump_hooks: list[Callable[[], None]] = []
        #: send a GCS HEARTBEAT at 1 Hz (wall), as a ground station does
        self.send_heartbeats = True
        self._last_heartbeat_sent = -math.inf

    # --- link ---------------------------------------------------------------------------------

    def close(self) -> None:
        """Close the connection."""
        self.conn.close()

    def pump(self, timeout_s: float = POLL_S):
        """Receive and absorb one message (blocking up to ``timeout_s`` wall); return it or None.

        The :attr:`pump_hooks` run after every pump, message or not.
        """
        now = time.monotonic()
        if self.send_heartbeats and self.target_system and now - self._last_heartbeat_sent >= 1.0:
            self._last_heartbeat_sent = now
            self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        rx = self._rx
        if rx is not None and (rx.pending or self.conn.mav.signing.secret_key is None):
            msg = rx.recv(timeout_s)
        else:
            msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is not None and msg.get_type() != "BAD_DATA":
            self._absorb(msg)
        else:
            msg = None
        for hook in self.pump_hooks:
            hook()
        return msg

    def _absorb(self, msg) -> None:
        if self.target_system and msg.get_srcSystem() != self.target_system:
            return
        self.messages[msg.get_type()] = msg
        t_ms = getattr(msg, "time_boot_ms", None)
        if t_ms is not None and msg.get_srcComponent() == (self.target_component or msg.get_srcComponent()):
            self.time_boot_ms = int(t_ms)
            self.clock.observe(t_ms / 1000.0)
        if msg.get_type() == "STATUSTEXT":
            self.statustexts.append(msg.text)
            self.statustext_log.append((self.time_boot_ms, msg.text))
            if self.progress is not None:
                self.progress(f"vehicle: {msg.text}")
        for listener in self.listeners:
            listener(msg)

    def latest(self, msg_type: str):
        """Pump once, then return the latest ``msg_type`` message seen (or None)."""
        self.pump()
        return self.messages.get(msg_type)

    def wait(
        self,
        getter: Callable[[], object],
        validator: Callable[[object], bool],
        *,
        timeout_s: float,
        description: str,
        hold_s: float = 0.0,
        quiet: bool = False,
    ):
        """:func:`wait_and_maintain` on this vehicle's clock and progress sink (``quiet``: no
        per-second progress lines, for waits that report their own progress)."""
        return wait_and_maintain(
            getter,
            validator,
            timeout_s=timeout_s,
            description=description,
            clock=self.clock.now,
            minimum_duration_s=hold_s,
            progress=None if quiet else self.progress,
            stall_timeout_s=self.stall_timeout_s,
            backlog=self.backlog,
        )

    def backlog(self) -> bool:
        """True while received bytes wait to be read: parsed-but-unread data in pymavlink or
        datagrams queued on the socket (a log replay has none: it is read at its own pace)."""
        if self._rx is not None and self._rx.backlog():
            return True  # frames split off a datagram, not yet handed out
        mav = getattr(self.conn, "mav", None)
        if mav is not None and hasattr(mav, "buf_len") and mav.buf_len() >= max(mav.expected_length, 1):
            return True  # a whole message already buffered by pymavlink
        sock = link_socket(self.conn)
        if sock is None:
            return False
        ready, _, _ = select.select([sock], [], [], 0.0)
        return bool(ready)

    def wait_heartbeat(self, timeout_s: float) -> None:
        """Wait (wall time) for an autopilot HEARTBEAT and adopt its system/component ids."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(
                type="HEARTBEAT", blocking=True, timeout=min(0.25, max(deadline - time.monotonic(), 0.01))
            )
            if msg is not None and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
                self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
                self.messages["HEARTBEAT"] = msg
                if hasattr(self.conn, "target_system"):
                    self.conn.target_system, self.conn.target_component = (
                        self.target_system,
                        self.target_component,
                    )
                return
        raise NoVehicle(
            f"no vehicle heartbeat on {getattr(self.conn, 'address', '?')} within {timeout_s:g} s"
        )

    # --- state --------------------------------------------------------------------------------

    @property
    def armed(self) -> bool:
        hb = self.messages.get("HEARTBEAT")
        return bool(hb is not None and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str:
        hb = self.messages.get("HEARTBEAT")
        return "UNKNOWN" if hb is None else mode_name(hb.custom_mode)

    def position_ned(self) -> np.ndarray | None:
        """Latest LOCAL_POSITION_NED position [m] (None before any)."""
        m = self.messages.get("LOCAL_POSITION_NED")
        return None if m is None else np.array([m.x, m.y, m.z])

    # --- commands -----------------------------------------------------------------------------

    def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 5.0,
        accept_in_progress: bool = False,
    ) -> int:
        """Send COMMAND_LONG (re-sent with a rising confirmation while unanswered) and await its ACK.

        Returns the MAV_RESULT; raises :class:`CommandFailed` unless ACCEPTED (or IN_PROGRESS
        when ``accept_in_progress``).
        """
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        state = {"confirmation": 0}
        # re-sent on wall or vehicle time (RetryTimer): a repeat (confirmation > 0) is answered
        # from the vehicle's cache, never executed twice (the command protocol)
        retry = RetryTimer(self.clock.now, RESEND_S)

        def getter():
            if retry.due():
                self.conn.mav.command_long_send(
                    self.target_system, self.target_component, command, min(state["confirmation"], 255), *p
                )
                retry.sent()
                state["confirmation"] += 1
            msg = self.pump()
            if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == command:
                return msg
            return None

        ok = {mavlink.MAV_RESULT_ACCEPTED} | (
            {mavlink.MAV_RESULT_IN_PROGRESS} if accept_in_progress else set()
        )
        try:
            ack = self.wait(
                getter,
                lambda m: m.result != mavlink.MAV_RESULT_IN_PROGRESS or accept_in_progress,
                timeout_s=timeout_s,
                description=f"COMMAND_ACK of command {command}",
            )
        except WaitTimeout as err:
            raise CommandFailed(command, None) from err
        if ack.result not in ok:
            raise CommandFailed(command, ack.result)
        return ack.result

    # Getters for the waits: pump once, return a readable value (None before any message),
    # so progress lines and WaitTimeout.last_value say what the vehicle reports.
    def _arming_state(self) -> str | None:
        hb = self.latest("HEARTBEAT")
        return (
            None
            if hb is None
            else ("armed" if hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED else "disarmed")
        )

    def _mode_now(self) -> str | None:
        hb = self.latest("HEARTBEAT")
        return None if hb is None else mode_name(hb.custom_mode)

    def _altitude(self) -> float | None:
        m = self.latest("LOCAL_POSITION_NED")
        return None if m is None else round(-m.z, 3)

    def _position(self) -> np.ndarray | None:
        m = self.latest("LOCAL_POSITION_NED")
        return None if m is None else np.array([m.x, m.y, m.z])

    def landed_state(self) -> str | None:
        """The latest EXTENDED_SYS_STATE's landed state by name (``"MAV_LANDED_STATE_ON_GROUND"``
        ...), None before the first."""
        m = self.latest("EXTENDED_SYS_STATE")
        return None if m is None else mavlink.enums["MAV_LANDED_STATE"][m.landed_state].name

    def arm(self, timeout_s: float = 10.0) -> None:
        """Arm (MAV_CMD_COMPONENT_ARM_DISARM) and wait until the heartbeat shows it."""
        self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1], timeout_s=timeout_s)
        self.wait(self._arming_state, lambda s: s == "armed", timeout_s=timeout_s, description="armed")

    def disarm(self, timeout_s: float = 10.0, force: bool = False) -> None:
        """Disarm and wait until the heartbeat shows it (``force``: also in the air)."""
        self.command_long(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [0, 21196 if force else 0], timeout_s=timeout_s
        )
        self.wait_disarmed(timeout_s)

    def wait_disarmed(self, timeout_s: float = 30.0) -> None:
        """Wait until the heartbeat shows the vehicle disarmed (e.g. after a landing)."""
        self.wait(self._arming_state, lambda s: s == "disarmed", timeout_s=timeout_s, description="disarmed")

    def takeoff(self, alt_m: float, timeout_s: float = 10.0) -> None:
        """MAV_CMD_NAV_TAKEOFF to ``alt_m`` above the takeoff point (param7); does not wait for the climb."""
        self.command_long(
            mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, math.nan, math.nan, math.nan, alt_m], timeout_s=timeout_s
        )

    def land(self, timeout_s: float = 10.0) -> None:
        """MAV_CMD_NAV_LAND here; does not wait for touchdown."""
        self.command_long(
            mavlink.MAV_CMD_NAV_LAND, [0, 0, 0, math.nan, math.nan, math.nan, math.nan], timeout_s=timeout_s
        )

    def change_mode(self, name: str, timeout_s: float = 10.0) -> None:
        """Request a PX4 mode by name, re-sending DO_SET_MODE until the heartbeat shows it."""
        want = custom_mode_of(name)
        main, sub = (want >> 16) & 0xFF, (want >> 24) & 0xFF
        state = {"sent": -math.inf}

        def getter():
            if time.monotonic() - state["sent"] > RESEND_S:
                self.conn.mav.command_long_send(
                    self.target_system,
                    self.target_component,
                    mavlink.MAV_CMD_DO_SET_MODE,
                    0,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    main,
                    sub,
                    0,
                    0,
                    0,
                    0,
                )
                state["sent"] = time.monotonic()
            return self._mode_now()

        self.wait(
            getter, lambda m: m == mode_name(want), timeout_s=timeout_s, description=f"mode {name.upper()}"
        )

    def set_message_interval(self, msg_id: int, rate_hz: float, timeout_s: float = 5.0) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL (rate 0 stops the stream)."""
        interval_us = -1 if rate_hz <= 0 else 1e6 / rate_hz
        self.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [msg_id, interval_us], timeout_s=timeout_s)

    # --- waits --------------------------------------------------------------------------------

    def wait_altitude(self, lo_m: float, hi_m: float, hold_s: float = 0.0, timeout_s: float = 30.0) -> float:
        """Wait until the altitude above home (−z of LOCAL_POSITION_NED) is in [lo, hi] for hold_s."""
        return self.wait(
            self._altitude,
            lambda a: lo_m <= a <= hi_m,
            timeout_s=timeout_s,
            hold_s=hold_s,
            description=f"altitude in [{lo_m:g}, {hi_m:g}] m",
        )

    def wait_position(
        self, target_ned: Sequence[float], tolerance_m: float, hold_s: float = 0.0, timeout_s: float = 30.0
    ) -> np.ndarray:
        """Wait until LOCAL_POSITION_NED is within ``tolerance_m`` of ``target_ned`` for ``hold_s``."""
        target = np.asarray(target_ned, dtype=float)
        return self.wait(
            self._position,
            lambda p: float(np.linalg.norm(p - target)) <= tolerance_m,
            timeout_s=timeout_s,
            hold_s=hold_s,
            description=f"position within {tolerance_m:g} m of NED {np.round(target, 3).tolist()}",
        )

    def wait_landed(self, timeout_s: float = 60.0) -> None:
        """Wait until EXTENDED_SYS_STATE reports MAV_LANDED_STATE_ON_GROUND."""
        self.wait(
            self.landed_state,
            lambda s: s == "MAV_LANDED_STATE_ON_GROUND",
            timeout_s=timeout_s,
            description="landed",
        )

    def wait_vehicle_time(self, seconds: float, reason: str) -> None:
        """Let ``seconds`` of vehicle time pass (autotest's delay_sim_time: a reason is required)."""
        if not reason:
            raise ValueError("wait_vehicle_time needs a reason")
        t_end = self.clock.now() + seconds
        self.wait(
            lambda: self.pump() or True,
            lambda _: self.clock.now() >= t_end,
            timeout_s=seconds + 1.0,
            description=reason,
        )

    def wait_message(
        self, msg_type: str, timeout_s: float = 5.0, condition: Callable[[object], bool] | None = None
    ):
        """Wait for the next ``msg_type`` message (satisfying ``condition``) and return it."""

        def getter():
            msg = self.pump()
            return msg if msg is not None and msg.get_type() == msg_type else None

        return self.wait(getter, condition or (lambda _m: True), timeout_s=timeout_s, description=msg_type)

    # --- offboard -----------------------------------------------------------------------------

    @contextlib.contextmanager
    def batched(self):
        """Collect what is sent inside the block and send it on leaving, whole frames packed into
        datagrams of at most MAX_BATCH_BYTES (a frame is never split; the receiver parses a
        datagram's frames in order, as from the stream). One datagram instead of one per
        message: a setpoint stream sent ahead in bursts costs the autopilot one wake-up per
        burst, not two per step. Sequence numbers advance per message, as unbatched."""
        mav = self.conn.mav
        real = mav.file
        if isinstance(real, _Collector):  # nested: the outer block sends
            yield
            return
        box = _Collector()
        mav.file = box
        try:
            yield
        finally:
            mav.file = real
            for chunk in box.datagrams(MAX_BATCH_BYTES):
                real.write(chunk)

    def send_position_target(
        self,
        time_boot_ms: int,
        pos_ned: Sequence[float],
        vel_ned: Sequence[float],
        acc_ned: Sequence[float],
        yaw_rad: float,
        *,
        yaw_rate_rad_s: float | None = None,
        pitch_rad: float | None = None,
        pitch_rate_rad_s: float | None = None,
    ) -> None:
        """Stream one offboard setpoint, all NED / FRD (design.md §6.2; docs/mavlink.md "Offboard").

        SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED) with position [m], velocity [m/s]
        and acceleration [m/s²] feed-forward, yaw [rad] and, if given, the yaw rate [rad/s]
        as its feed-forward. When ``pitch_rad`` (MAVLink pitch, nose up positive) is given, also
        SET_ATTITUDE_TARGET carrying that pitch (and ``pitch_rate_rad_s`` as body pitch rate);
        the autopilot ignores its roll, yaw and thrust. A ``time_boot_ms`` ahead of the vehicle
        clock schedules the setpoint for that instant.

        The pitch goes first: the position setpoint closes a grid point (the autopilot holds
        its clock until a scheduled stream covers the step, and counts position setpoints),
        so both are in before the step they apply to runs (docs/mavlink.md "Offboard").
        """
        if pitch_rad is not None:
            # the same ZYX convention on the FRD/NED side
            from autopilot.model.frames import quat_from_euler
            q = quat_from_euler(0.0, float(pitch_rad), float(yaw_rad))
            att_mask = (
                mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
                | mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
            )
            if pitch_rate_rad_s is None:
                att_mask |= mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            self.conn.mav.set_attitude_target_send(
                int(time_boot_ms),
                self.target_system,
                self.target_component,
                att_mask,
                [float(c) for c in q],
                0.0,
                0.0 if pitch_rate_rad_s is None else float(pitch_rate_rad_s),
                0.0,
                0.0,
            )
        mask = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE if yaw_rate_rad_s is None else 0
        self.conn.mav.set_position_target_local_ned_send(
            int(time_boot_ms),
            self.target_system,
            self.target_component,
            mavlink.MAV_FRAME_LOCAL_NED,
            mask,
            *(float(v) for v in pos_ned),
            *(float(v) for v in vel_ned),
            *(float(v) for v in acc_ned),
            float(yaw_rad),
            0.0 if yaw_rate_rad_s is None else float(yaw_rate_rad_s),
        )
