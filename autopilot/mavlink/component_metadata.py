"""Component metadata: COMPONENT_METADATA and the metadata files it points to (design.md §6.2).

mavlink.io "Component Metadata Protocol": a ground station requests COMPONENT_METADATA (msg
397) with MAV_CMD_REQUEST_MESSAGE; it carries the MAVLink FTP URI and CRC32 of the *general*
metadata file, which lists the other metadata files, each with its URI and CRC (``fileCrc``,
the cache key). QGroundControl asks for COMPONENT_METADATA first and only then for the
deprecated COMPONENT_INFORMATION (395, not served here: its request is DENIED, as for any
message we do not provide). Files (served by :mod:`autopilot.mavlink.ftp_service`):

* ``component/general.json`` (COMP_METADATA_TYPE_GENERAL, schema ``general.schema.json``):
  version 1, vendor and model name, firmware version, and one ``metadataTypes`` entry,
* ``component/parameters.json`` (COMP_METADATA_TYPE_PARAMETER = 1): the parameter metadata
  generated from ``params/schema/`` (:mod:`autopilot.params.metadata`), so QGroundControl's
  parameter editor shows each parameter's description, unit, range, default and enum values.

URIs are ``mftp://[;comp=1]component/...``, the form QGroundControl's FTP manager parses (the
component the file lives on, then the path). CRCs are :func:`~autopilot.mavlink.ftp_files.ftp_crc32`,
what CalcFileCRC32 reports for the same file. Both files are pure functions of the schema and
the software version: built once.

pymavlink's dialects (2.4.x) lack message 397, so :class:`ComponentMetadataMessage` is defined
here from its common.xml definition (``time_boot_ms:u32, file_crc:u32, uri:char[100]``, CRC
extra 182), in pymavlink's generated form, so the links pack it like any other message.
"""

from __future__ import annotations

import json
import struct

from autopilot.mavlink.framing import DialectMessage
from autopilot.mavlink.ftp_files import FileTree, ftp_crc32
from autopilot.mavlink.messages import MessageRegistry
from autopilot.params.metadata import parameter_metadata_json
from autopilot.params.store import ParamSpec

__all__ = ["ComponentMetadataMessage", "MSG_ID_COMPONENT_METADATA", "ComponentMetadata", "GENERAL_PATH",
           "PARAMETERS_PATH", "COMP_METADATA_TYPE_GENERAL", "COMP_METADATA_TYPE_PARAMETER", "mftp_uri"]

MSG_ID_COMPONENT_METADATA = 397
COMP_METADATA_TYPE_GENERAL = 0
COMP_METADATA_TYPE_PARAMETER = 1
GENERAL_PATH = "component/general.json"
PARAMETERS_PATH = "component/parameters.json"
URI_LEN = 100


class ComponentMetadataMessage(DialectMessage):
    """COMPONENT_METADATA (397), as pymavlink's generator writes a message class."""

    id = MSG_ID_COMPONENT_METADATA
    msgname = "COMPONENT_METADATA"
    fieldnames = ["time_boot_ms", "file_crc", "uri"]
    ordered_fieldnames = ["time_boot_ms", "file_crc", "uri"]
    fieldtypes = ["uint32_t", "uint32_t", "char"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIc")
    orders = [0, 1, 2]
    lengths = [1, 1, 1]
    array_lengths = [0, 0, URI_LEN]
    crc_extra = 182
    unpacker = struct.Struct("<II100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, file_crc: int, uri: bytes):
        super().__init__(time_boot_ms, file_crc, uri.split(b"\x00", 1)[0].decode("ascii", errors="replace"))
        self._uri_raw = uri

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        body = self.unpacker.pack(self.time_boot_ms, self.file_crc, self._uri_raw)
        return self._pack(mav, self.crc_extra, body, force_mavlink1=force_mavlink1)


def mftp_uri(path: str, compid: int) -> str:
    """The MAVLink FTP URI of ``path`` on component ``compid``."""
    return f"mftp://[;comp={compid}]{path}"


class ComponentMetadata:
    """Builds the metadata files, adds them to ``files`` and answers COMPONENT_METADATA requests.

    Parameters
    ----------
    specs : the parameter schema.
    files : the FTP file tree the files are added to.
    registry : where the COMPONENT_METADATA provider is registered.
    compid : the component the files live on (the autopilot's).
    version : the software version (``major.minor.patch``).
    """

    def __init__(self, specs: dict[str, ParamSpec], files: FileTree, registry: MessageRegistry, compid: int,
                 version: str):
        self.parameters = parameter_metadata_json(specs)
        self.general = json.dumps({
            "version": 1, "vendorName": "Navig8", "modelName": "Navig8 SITL tilt-rotor tricopter",
            "firmwareVersion": version,
            "metadataTypes": [{"type": COMP_METADATA_TYPE_PARAMETER, "uri": mftp_uri(PARAMETERS_PATH, compid),
                               "fileCrc": ftp_crc32(self.parameters)}],
        }, separators=(",", ":")).encode()
        self.uri = mftp_uri(GENERAL_PATH, compid)
        if len(self.uri) > URI_LEN:
            raise ValueError(f"general metadata URI longer than {URI_LEN}: {self.uri}")
        files.add(GENERAL_PATH, lambda q: self.general)
        files.add(PARAMETERS_PATH, lambda q: self.parameters)
        registry.register_message_provider(MSG_ID_COMPONENT_METADATA, self._provide)

    def message(self, time_boot_ms: int) -> ComponentMetadataMessage:
        return ComponentMetadataMessage(time_boot_ms & 0xFFFFFFFF, ftp_crc32(self.general), self.uri.encode())

    def _provide(self, req) -> list:
        return [self.message(req.now_us // 1000)]
