"""The flight logger: each armed flight, from arm to disarm, as one ULog file (design.md §6.4).

Called by the loop once per vehicle step, after the step's answer has gone to the plant and its
telemetry to the ground (:meth:`FlightLogger.step`), with what the step computed; it never touches
the flight: nothing it does feeds back into the estimator, the vehicle or the controller, so a
flight is the same bit for bit with logging on or off.

* **When.** A log opens at the first step armed (``SDLOG_MODE`` 0) and closes at the first step
  disarmed, that step included; ``SDLOG_MODE`` −1 logs nothing. The STATUSTEXTs of the arming step
  (e.g. "Armed") and of the disarming step are in it.
* **Where.** ``--log-dir`` (default: ``logs/`` beside the parameter values file), file names as
  :mod:`autopilot.flightlog.store` gives them. Before a log opens, the oldest logs are deleted
  until, with the new one, at most ``SDLOG_FILES_MAX`` remain and the older ones total at most
  half of ``SDLOG_DIR_MB``; a flight's log stops at the other half (a logged string and one
  STATUSTEXT say so), so the directory never holds more than ``SDLOG_DIR_MB`` of logs.
* **How.** Messages are packed into an in-memory buffer (:class:`autopilot.flightlog.topics.StepPacker`:
  steps in flight are queued and packed 50 at a time, one struct call each) and written in chunks
  of :data:`CHUNK_BYTES` with one ``write`` call each, so the loop pays a few struct packs per step
  and a 64 KiB write every few seconds of flight (bench/logging_cost.py). A parameter change first
  packs the queued steps, so it lands after the data logged before it.
* **What.** The definitions (flag bits, system info, every topic's format, every parameter's
  value), then the topics, STATUSTEXTs as logged strings at their severity, parameter changes
  as they happen, a sync message every second.
* **Failure.** Logging never raises into the flight loop. An I/O error (directory not creatable,
  disk full, file removed) or any other error is reported once through ``report`` (the loop
  prints it and sends a STATUSTEXT) and logging stops for the rest of the process; the flight
  goes on. A step with a value that cannot be packed (a float beyond float32) loses that
  step's remaining messages and is counted (:attr:`FlightLogger.unpackable_steps`).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.flightlog import ulog
from autopilot.flightlog.store import LogDirectory, log_name
from autopilot.flightlog.topics import TOPICS, StepPacker

__all__ = ["FlightLogger", "CHUNK_BYTES", "SYNC_PERIOD_US", "SYS_NAME"]

#: Buffered bytes written per ``write`` call.
CHUNK_BYTES = 64 * 1024
#: Sync message period [µs vehicle time].
SYNC_PERIOD_US = 1_000_000
SYS_NAME = "Navig8"
#: The logged string that ends a log cut at its size limit.
LIMIT_TEXT = "Log size limit reached: logging stopped"
_STATUSTEXT = mavlink.MAVLink_statustext_message
#: STATUSTEXTs kept for the next step's log at most (the rest of a burst is not logged).
MAX_PENDING_TEXTS = 64
_MB = 1024 * 1024
_MAX_CHUNKS = 8


def _text(raw) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = bytes(raw).split(b"\x00", 1)[0].decode("utf-8", "replace")
    return str(raw).split("\x00", 1)[0]


class FlightLogger:
    """Writes one ULog file per armed flight into ``log_dir`` (module doc).

    Parameters
    ----------
    log_dir : directory of the logs (created when the first log opens); None: no logging.
    params : the ParamStore (SDLOG_* read at each arming; every parameter logged, changes too).
    report : called once with a one-line reason when logging stops on an error.
    info : extra 'I' messages (key -> str/int/float), e.g. the software version.
    clock : UTC wall clock [s] for the file name (time.time).
    """

    def __init__(self, log_dir: Path | None, params, report: Callable[[str], None], *,
                 info: dict | None = None, clock: Callable[[], float] = time.time):
        self.dir = LogDirectory(log_dir) if log_dir is not None else None
        self.params = params
        self.report = report
        self.info = {"sys_name": SYS_NAME, "ver_hw": "SITL", **(info or {})}
        self.clock = clock
        self.path: Path | None = None  # the file being written (armed), else None
        self.failed = False
        self._lost_steps = 0  # steps whose unqueued messages could not be packed
        self._packed_lost = 0  # the same, of the queued messages of earlier logs
        self.flights = 0
        self._file = None
        self._buf = bytearray()
        self._written = 0
        self._max_bytes = 0
        self._packer: StepPacker | None = None
        self._pending: list[tuple[int, str]] = []
        self._chunks: dict[int, list[str]] = {}
        self._next_sync_us = 0
        self._last_t = 0
        self._capped = False  # this flight's log reached SDLOG_DIR_MB
        params.on_change(self._on_param)

    @property
    def active(self) -> bool:
        return self._file is not None

    # --- input from the loop ---------------------------------------------------------------------
    def outgoing(self, items) -> None:
        """The messages the loop is about to send (its outbox items): STATUSTEXTs are kept for the
        log of this step."""
        for _, m in items:
            if type(m) is _STATUSTEXT:
                text = _text(m.text)
                if m.id:  # a chunk of a longer text (mavlink.io STATUSTEXT): joined at its last chunk
                    if len(self._chunks) > _MAX_CHUNKS and m.id not in self._chunks:
                        self._chunks.clear()  # texts whose last chunk never came
                    parts = self._chunks.setdefault(m.id, [])
                    if len(parts) < _MAX_CHUNKS:
                        parts.append(text)
                    if len(text) == 50:
                        continue
                    text = "".join(self._chunks.pop(m.id))
                if len(self._pending) < MAX_PENDING_TEXTS:  # bounded, whatever a flood makes us say
                    self._pending.append((int(m.severity), text))

    def step(self, frame, nav, vout, out, status) -> None:
        """One vehicle step (SensorFrame, NavState or None, VehicleOutput, CoreOutput, EkfStatus or
        None). Never raises."""
        try:
            self._step(frame, nav, vout, out, status)
        except Exception as exc:  # noqa: BLE001 - logging must never stop the flight
            self._fail(f"Logging stopped: {exc.__class__.__name__}: {exc}")

    def close(self) -> None:
        """Finish the open log (process exit). Never raises."""
        try:
            if self._file is not None:
                self._close()
        except Exception as exc:  # noqa: BLE001
            self._fail(f"Logging stopped: {exc.__class__.__name__}: {exc}")

    # --- the log --------------------------------------------------------------------------------
    def _step(self, frame, nav, vout, out, status) -> None:
        if self._file is None:
            if not vout.armed:
                self._capped = False
            off = self.failed or self.dir is None or self.params["SDLOG_MODE"] < 0
            if not vout.armed or self._capped or off:
                self._pending.clear()
                return
            self._open(vout.time_us)
            if self._file is None:
                return
        t = self._last_t = vout.time_us
        buf = self._buf
        if self._pending:
            for severity, text in self._pending:
                buf += ulog.logging(severity, t, text)
            self._pending.clear()
        try:
            self._packer.pack(buf, frame, nav, vout, out, status)
        except (OverflowError, struct.error):
            self._lost_steps += 1
        if t >= self._next_sync_us:
            self._next_sync_us = t + SYNC_PERIOD_US
            buf += ulog.sync()
        if not vout.armed:
            self._close()
        elif len(buf) >= CHUNK_BYTES:
            self._write()
            if self._file is not None and self._written >= self._max_bytes:
                name = self.path_name
                buf += ulog.logging(mavlink.MAV_SEVERITY_WARNING, t, LIMIT_TEXT)
                self._close()
                self._capped = True  # until disarmed
                self.report(f"Log size limit reached (SDLOG_DIR_MB): {name} stopped")

    @property
    def unpackable_steps(self) -> int:
        """Steps that lost messages to a value beyond float32 (this process)."""
        return self._lost_steps + self._packed_lost + (self._packer.unpackable_steps if self._packer else 0)

    @property
    def path_name(self) -> str:
        return self.path.name if self.path is not None else "-"

    def _open(self, t_us: int) -> None:
        p = self.params
        self._max_bytes = int(p["SDLOG_DIR_MB"] * _MB) // 2  # older logs + this one <= SDLOG_DIR_MB
        try:
            self.dir.path.mkdir(parents=True, exist_ok=True)
            seq = self.dir.next_seq()  # before pruning: numbers are never reused while logs remain
            self.dir.prune(int(p["SDLOG_FILES_MAX"]) - 1, self._max_bytes)
            while True:
                path = self.dir.path / log_name(seq, self.clock())
                try:
                    self._file = open(path, "xb", buffering=0)  # noqa: SIM115 - closed at disarm
                    break
                except FileExistsError:
                    seq += 1
        except OSError as exc:
            self._fail(f"Logging stopped: {self.dir.path}: {exc.strerror or exc}")
            return
        self.path = path
        self.flights += 1
        self._written = 0
        if self._packer is not None:
            self._packed_lost += self._packer.unpackable_steps
        self._packer = StepPacker(high_rate=p["SDLOG_HIGH_RATE"] >= 1)
        self._next_sync_us = 0
        buf = self._buf
        buf.clear()
        buf += ulog.file_header(t_us)
        buf += ulog.flag_bits()
        for key, value in self.info.items():
            buf += ulog.info(key, value)
        for topic in TOPICS:
            buf += ulog.format_message(topic)
        specs = p.specs
        for name, value in p.snapshot().items():
            buf += ulog.parameter(name, value, specs[name].type == "int")
        for msg_id, topic in enumerate(TOPICS):
            buf += ulog.add_logged(msg_id, topic.name)

    def _on_param(self, name: str, value: float) -> None:
        if self._file is not None:
            try:
                self._packer.drain(self._buf)  # the change lands after the data before it
                self._buf += ulog.parameter(name, value, self.params.specs[name].type == "int")
            except Exception as exc:  # noqa: BLE001
                self._fail(f"Logging stopped: {exc.__class__.__name__}: {exc}")

    def _write(self) -> None:
        data = bytes(self._buf)
        self._buf.clear()
        try:
            view = memoryview(data)
            while view:
                n = self._file.write(view)
                if not n:
                    raise OSError("short write")
                view = view[n:]
        except OSError as exc:
            self._fail(f"Logging stopped: {self.path_name}: {exc.strerror or exc}")
            return
        self._written += len(data)

    def _close(self) -> None:
        if self._packer is not None:
            self._packer.drain(self._buf)
        if self._buf:
            self._write()
        f, self._file = self._file, None
        if f is not None:
            try:
                f.close()
            except OSError as exc:
                self._fail(f"Logging stopped: {self.path_name}: {exc.strerror or exc}")
        self.path = None
        self._pending.clear()
        self._chunks.clear()

    def _fail(self, why: str) -> None:
        """Stop logging for good, reporting ``why`` once."""
        f, self._file = self._file, None
        self._buf.clear()
        self.path = None
        if f is not None:
            try:
                f.close()
            except OSError:
                pass
        if not self.failed:
            self.failed = True
            self.report(why)
