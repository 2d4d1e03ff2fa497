"""Every service survives any message a peer can send (design.md §6.3), property-based.

hypothesis builds messages of every type the ground-station ports handle (FTP requests mostly
with a real header: every opcode, edge sizes and offsets, served paths and escapes), each field drawn
from its whole wire type (float32 with NaN/±inf/huge values, every integer of the field's
width, any bytes in a string), packs them as a ground station would and hands the parsed
message to the services the way the loop does (the mission, parameter and log services first,
then heartbeat, offboard, commands, telemetry). Required: no exception, every answer packs,
and the vehicle's state stays finite; on the ground, with the state-changing commands and
SET_MODE left out, nothing arms or changes mode. The process-level fuzz (every port, ≥ 100 000
datagrams, hovering) is ``bench/fuzz.py``.
"""

from __future__ import annotations

import atexit
import copy
import functools
import math
import shutil
import struct
import tempfile
import types
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import GCS, HOME, SYSID, Stack, wire

from autopilot.flightlog.store import LogDirectory, log_name
from autopilot.mavlink.component_metadata import ComponentMetadata
from autopilot.mavlink.ftp_service import FtpService, ftp_files
from autopilot.mavlink.log_service import LogService
from autopilot.mavlink.mission_service import MissionService
from autopilot.mavlink.params_service import ParamService
from autopilot.navigation.mission import MissionStore

M = dev
HANDLED = ("HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ",
           "PARAM_SET", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
           "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
           "MISSION_SET_CURRENT",
           "SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET", "FILE_TRANSFER_PROTOCOL",
           "LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_ERASE", "LOG_REQUEST_END")
#: Valid forms of these change the arming or the mode: left out of the "nothing changes" property.
STATE_COMMANDS = {M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
                  M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_DO_SET_STANDARD_MODE,
                  M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_MISSION_START, M.MAV_CMD_DO_SET_MISSION_CURRENT}
_INT = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
        "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
        "uint64_t": (0, 2**64 - 1)}
FLOAT_EDGES = [math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4028235e38, 0.0, -0.0, 1.0, -1.0, 2.0**31, 1e-45]


def _field(name: str, kind: str, length: int):
    if kind == "char":
        return st.binary(max_size=length or 1)
    if kind in ("float", "double"):
        one = st.one_of(st.sampled_from(FLOAT_EDGES), st.floats(width=32))
    elif name == "target_system":
        one = st.one_of(st.just(SYSID), st.integers(0, 255))
    elif name == "target_component":
        one = st.one_of(st.sampled_from([1, 0]), st.integers(0, 255))
    elif name == "command":
        one = st.one_of(st.sampled_from([400, 176, 21, 20, 22, 511, 512, 520, 410, 192, 300, 224, 185]),
                        st.integers(0, 65535))
    elif name == "payload" and length == 251:  # FILE_TRANSFER_PROTOCOL: mostly a real FTP request
        return st.one_of(_ftp_payload, st.lists(st.integers(0, 255), min_size=251, max_size=251))
    else:
        lo, hi = _INT[kind]
        one = st.one_of(st.sampled_from([lo, hi, 0, 1]), st.integers(lo, hi))
    return st.lists(one, min_size=length, max_size=length) if length else one


_FTP_PATHS = [b"@PARAM/param.pck?withdefaults=1", b"component/general.json", b"/component/parameters.json",
              b"/", b"../x", b""]
_ftp_payload = st.builds(
    lambda seq, session, op, size, offset, data: list(
        (struct.pack("<HBBBBBBI", seq, session, op, size, 0, 0, 0, offset) + data)[:251].ljust(251, b"\x00")),
    st.integers(0, 65535), st.sampled_from([0, 1, 255]), st.one_of(st.integers(0, 17), st.integers(0, 255)),
    st.sampled_from([0, 1, 239, 240, 255]), st.sampled_from([0, 239, 2**31, 2**32 - 1]),
    st.one_of(st.sampled_from(_FTP_PATHS), st.binary(max_size=239)))


def _message(name: str):
    cls = M.mavlink_map[getattr(M, f"MAVLINK_MSG_ID_{name}")]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    fields = {f: _field(f, t, lengths[f]) for f, t in zip(cls.fieldnames, cls.fieldtypes)}
    return st.fixed_dictionaries(fields).map(lambda kw: cls(**kw))


messages = st.one_of(*[_message(n) for n in HANDLED])


#: The flight logs the log service serves (two small files, rewritten when a LOG_ERASE took them).
LOG_DIR = Path(tempfile.mkdtemp(prefix="navig8-fuzz-logs-"))
atexit.register(shutil.rmtree, LOG_DIR, True)
LOG_FILES = {LOG_DIR / log_name(1, 1.7e9): bytes(range(256)) * 3,
             LOG_DIR / log_name(2, 1.7e9 + 60): b"x" * 900}


class _Vehicle(Stack):
    """The Stack with the parameter, mission, FTP and log services in front, as the loop orders them."""

    def __init__(self):
        super().__init__()
        self.params_svc = ParamService(self.params, self.outbox, SYSID, 1, 25)
        self.mission_svc = MissionService(MissionStore.from_params(self.params), self.outbox, SYSID, 1, HOME)
        files = ftp_files(self.params)
        ComponentMetadata(self.params.specs, files, self.registry, 1, "0.1.0")
        self.ftp_svc = FtpService(files, self.outbox, SYSID, 1)
        logger = types.SimpleNamespace(dir=LogDirectory(LOG_DIR), path=None, flights=2)
        self.log_svc = LogService(logger, self.outbox, SYSID, 1)
        self.services = [self.params_svc, self.mission_svc, self.ftp_svc, self.log_svc] + self.services


@functools.cache
def _template(flying: bool) -> _Vehicle:
    s = _Vehicle()
    s.params.persist = False
    if flying:
        s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
        s.run(0.5)
        s.drain()
    return s


def _feed(s: _Vehicle, batch) -> None:
    for path, data in LOG_FILES.items():
        if not path.exists():
            path.write_bytes(data)
    for k, msg in enumerate(batch):
        s.send(msg, peer=GCS, src=(255, 190))
        for svc in (s.params_svc, s.mission_svc, s.ftp_svc, s.log_svc):
            svc.tick(s.plant.t + 20_000 * k)
        for m in s.drain():
            wire(m)  # every answer packs
    s.run(0.05)
    for m in s.drain():
        wire(m)
    nav = s.v.navigator
    assert nav._target is None or np.all(np.isfinite(nav._target))
    assert all(math.isfinite(v) for v in s.params.snapshot().values())


_SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_SETTINGS
@given(batch=st.lists(messages, min_size=1, max_size=6), flying=st.booleans())
def test_no_message_of_any_handled_type_raises_or_leaves_a_non_finite_state(batch, flying):
    _feed(copy.deepcopy(_template(flying)), batch)


def _harmless(msg) -> bool:
    kind = msg.get_type()
    if kind == "SET_MODE":
        return False
    return not (kind in ("COMMAND_LONG", "COMMAND_INT") and msg.command in STATE_COMMANDS)


@_SETTINGS
@given(batch=st.lists(messages.filter(_harmless), min_size=1, max_size=6))
def test_on_the_ground_no_message_that_is_not_a_mode_or_arming_command_arms_or_changes_the_mode(batch):
    s = copy.deepcopy(_template(False))
    armed, mode = s.v.armed, s.v.mode
    _feed(s, batch)
    assert (s.v.armed, s.v.mode) == (armed, mode)
