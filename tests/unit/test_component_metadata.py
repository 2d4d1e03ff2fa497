"""The parameter set as param.pck, the parameter metadata JSON, COMPONENT_METADATA, the PX4 identity."""

from __future__ import annotations

import json
import struct

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import SYSID, Stack, params, wire

from autopilot.commander.modes import MODE_TABLE
from autopilot.mavlink.component_metadata import (
    GENERAL_PATH,
    MSG_ID_COMPONENT_METADATA,
    PARAMETERS_PATH,
    ComponentMetadata,
    ComponentMetadataMessage,
)
from autopilot.mavlink.ftp_files import ftp_crc32
from autopilot.mavlink.ftp_service import PARAM_FILE, ftp_files
from autopilot.mavlink.heartbeat import HeartbeatService
from autopilot.params import packed
from autopilot.params.metadata import parameter_metadata
from autopilot.params.store import load_schema

M = dev


def decode_pck(data: bytes):
    """An independent reader of the packed format (ArduPilot AP_Filesystem_Param / MAVProxy param_ftp)."""
    magic, n, total = struct.unpack_from("<HHH", data)
    pos, last, out = 6, b"", []
    while pos < len(data):
        if data[pos] == 0:
            pos += 1
            continue
        ptype, plen = data[pos], data[pos + 1]
        assert ptype & 0x0F == 4
        name_len, common = (plen >> 4) + 1, plen & 0x0F
        name = last[:common] + data[pos + 2:pos + 2 + name_len]
        pos += 2 + name_len
        (value,) = struct.unpack_from("<f", data, pos)
        pos += 4
        default = value
        if magic == packed.MAGIC_DEFAULTS and ptype >> 4 & 1:
            (default,) = struct.unpack_from("<f", data, pos)
            pos += 4
        out.append((name.decode(), value, default))
        last = name
    assert n == total == len(out)
    return magic, out


def test_param_pck_holds_every_parameter_with_its_value_and_default():
    store = params(MPC_TKO_SPEED=1.75)
    for with_defaults in (False, True):
        magic, entries = decode_pck(packed.encode(store, with_defaults))
        assert magic == (packed.MAGIC_DEFAULTS if with_defaults else packed.MAGIC)
        assert [e[0] for e in entries] == store.names()
        assert all(v == store[n] for n, v, _ in entries)
        if with_defaults:
            assert all(d == pytest.approx(store.specs[n].default, rel=1e-7) for n, _, d in entries)
    assert dict((n, d) for n, _, d in decode_pck(packed.encode(store, True))[1])["MPC_TKO_SPEED"] == \
        pytest.approx(store.specs["MPC_TKO_SPEED"].default)


def test_param_pck_decodes_with_mavproxys_own_decoder():
    param_ftp = pytest.importorskip("MAVProxy.modules.lib.param_ftp")
    store = params()
    pdata = param_ftp.ftp_param_decode(packed.encode(store, with_defaults=True))
    assert pdata is not None and [n.decode() for n, _, _ in pdata.params] == store.names()
    assert len(pdata.defaults) == len(store)


def test_the_ftp_tree_serves_param_pck_with_and_without_defaults():
    files = ftp_files(params())
    assert decode_pck(files.read(PARAM_FILE))[0] == packed.MAGIC
    assert decode_pck(files.read("/" + PARAM_FILE + "?withdefaults=1"))[0] == packed.MAGIC_DEFAULTS


def test_parameter_metadata_documents_every_parameter_from_the_schema():
    specs = load_schema()
    doc = parameter_metadata(specs)
    assert doc["version"] == 1  # the version QGroundControl's CompInfoParam accepts
    by_name = {p["name"]: p for p in doc["parameters"]}
    assert list(by_name) == sorted(specs)
    for name, s in specs.items():
        p = by_name[name]
        assert p["type"] == "Float" and p["shortDesc"] and p["longDesc"]
        assert p["min"] == s.min and p["max"] == s.max and p["default"] == s.default
        assert p["min"] <= p["default"] <= p["max"]
        assert len(p["shortDesc"]) <= 120 and p["group"] == s.group
        if s.values:
            assert [(v["value"], v["description"]) for v in p["values"]] == [(int(a), b) for a, b in s.values]
    allowed = {"name", "type", "shortDesc", "longDesc", "units", "default", "decimalPlaces", "min", "max",
               "increment", "rebootRequired", "group", "category", "volatile", "values", "bitmask"}
    assert all(set(p) <= allowed for p in doc["parameters"])  # parameter.schema.json: no other keys


def test_component_metadata_points_to_the_general_file_which_points_to_the_parameters():
    s = Stack()
    files = ftp_files(s.params)
    meta = ComponentMetadata(s.params.specs, files, s.registry, 1, "0.1.0")
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, MSG_ID_COMPONENT_METADATA) == M.MAV_RESULT_ACCEPTED
    msg = next(m for m in s.last if m.get_msgId() == MSG_ID_COMPONENT_METADATA)
    buf = msg.pack(dev.MAVLink(None, srcSystem=SYSID, srcComponent=1))
    assert len(buf) <= 12 + 108 and buf[7:10] == bytes([397 & 0xFF, 397 >> 8, 0])
    assert msg.uri == "mftp://[;comp=1]" + GENERAL_PATH
    general = files.read(GENERAL_PATH)
    assert msg.file_crc == ftp_crc32(general)
    g = json.loads(general)
    assert g["version"] == 1 and g["firmwareVersion"] == "0.1.0"
    (entry,) = g["metadataTypes"]
    assert entry["type"] == 1 and entry["uri"] == "mftp://[;comp=1]" + PARAMETERS_PATH
    assert entry["fileCrc"] == ftp_crc32(files.read(PARAMETERS_PATH)) == ftp_crc32(meta.parameters)
    assert json.loads(files.read(PARAMETERS_PATH)) == parameter_metadata(s.params.specs)


def test_component_metadata_message_round_trips_through_a_parser_that_knows_it():
    mav = dev.MAVLink(None, srcSystem=SYSID, srcComponent=1)
    buf = ComponentMetadataMessage(1234, 0xDEADBEEF, b"mftp://x").pack(mav)
    dev.mavlink_map.setdefault(MSG_ID_COMPONENT_METADATA, ComponentMetadataMessage)
    try:
        m = dev.MAVLink(None).decode(bytearray(buf))
        assert (m.time_boot_ms, m.file_crc, m.uri) == (1234, 0xDEADBEEF, "mftp://x")
    finally:
        if dev.mavlink_map.get(MSG_ID_COMPONENT_METADATA) is ComponentMetadataMessage:
            del dev.mavlink_map[MSG_ID_COMPONENT_METADATA]


def test_pymavlink_names_every_mode_from_the_heartbeat():
    s = Stack()
    for info in MODE_TABLE:
        s.v.mode = info.mode  # what the HEARTBEAT reports; the mode's own rules are tested elsewhere
        hb = wire(s.heartbeat.heartbeat())
        name = mavutil.mode_string_v10(hb)
        assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and name != "UNKNOWN" and not name.startswith("Mode(")
        base, main, sub = mavutil.px4_map[name]  # MAVProxy's "mode NAME" sends these
        assert main << 16 | sub << 24 == info.mode.custom_mode


def test_autopilot_version_reports_the_px4_interface_version_and_ours():
    s = Stack()
    hb = HeartbeatService(s.outbox, s.registry, s.v, s.params, SYSID, version="0.1.0",
                          capabilities=M.MAV_PROTOCOL_CAPABILITY_FTP)
    v = hb.autopilot_version()
    assert v.flight_sw_version >> 8 == (1 << 16 | 15 << 8 | 0)  # 1.15.0
    assert v.middleware_sw_version >> 8 == (0 << 16 | 1 << 8 | 0)  # 0.1.0
    assert v.capabilities & M.MAV_PROTOCOL_CAPABILITY_FTP
    wire(v)
