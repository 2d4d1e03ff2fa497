"""SETUP_SIGNING: a new MAVLink 2 signing key over the link (design.md §6.3).

The key travels in the clear, so the signing specification asks for it over a secure link only;
PX4 additionally refuses it while armed. Here SETUP_SIGNING is taken only

* while the vehicle is disarmed,
* from a loopback sender (127.0.0.0/8): the same machine, never the network an exposed
  (``--gcs-bind``/``--api-bind`` HOST) port listens on,
* and, on a link that signs already, signed with the current key: its signing parser drops an
  unsigned one (SETUP_SIGNING is not on the unsigned allow-list) before it gets here. On a link
  without a key any loopback sender may set the first one, as PX4 does with no key provisioned.

Accepted, every ground link (GCS and API: one key per process, as ``--signing-key``) signs with
the new key and timestamp from then on, its peers must speak signed again, and the key is stored
(64 hex digits, mode 0600, written to a temporary file and renamed) in ``--signing-key-file`` if
the autopilot was given one, else kept in memory only; a STATUSTEXT tells the sender. Refused
(armed, not loopback, the all-zero key that by the specification disables signing: turning
signing off takes a restart without the key, never a packet; a key file that cannot be written):
one STATUSTEXT to the sender, nothing changes.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
from pathlib import Path

from autopilot.mavlink.heartbeat import statustext
from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink

__all__ = ["SigningSetup", "key_from_text", "read_key_text", "store_key", "remove_stale_tmp"]

_LOOPBACK = ipaddress.ip_network("127.0.0.0/8")


def _is_loopback(peer: Peer) -> bool:
    try:
        return ipaddress.ip_address(peer[0]) in _LOOPBACK
    except (TypeError, ValueError, IndexError):
        return False


def key_from_text(text: str) -> bytes:
    """The 32-byte secret of a key text: 64 hex digits are the secret itself; anything else is a
    passphrase whose SHA-256 is the secret (what MAVProxy's ``signing key PASSPHRASE`` uses)."""
    try:
        key = bytes.fromhex(text)
        if len(key) == 32:
            return key
    except ValueError:
        pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def read_key_text(path: Path) -> str:
    """The key text of a key file: its first line, stripped; ValueError (one line) if the file
    cannot be read or that line is empty. After a SETUP_SIGNING the file holds the new key as
    64 hex digits, whatever it held before (a passphrase is not recoverable from its hash)."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read it ({exc})") from None
    if not lines or not lines[0].strip():
        raise ValueError(f"{path}: empty")
    return lines[0].strip()


def _tmp_path(path: Path) -> Path:
    return path.with_name(path.name + ".tmp")


def remove_stale_tmp(path: Path) -> bool:
    """Remove the temporary file a write of ``path`` killed half-way left behind (True if one was)."""
    try:
        _tmp_path(path).unlink()
    except FileNotFoundError:
        return False
    return True


def store_key(path: Path, key: bytes) -> None:
    """Write ``key`` as 64 hex digits to ``path``, mode 0600, atomically (OSError if it cannot).

    The temporary file is created exclusively and never through a symbolic link (a stale one is
    removed first), and removed again if the write fails.
    """
    tmp = _tmp_path(path)
    remove_stale_tmp(path)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    try:
        try:
            os.fchmod(fd, 0o600)
            os.write(fd, (key.hex() + "\n").encode())
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError:
        remove_stale_tmp(path)
        raise


class SigningSetup:
    """Handles SETUP_SIGNING for ``links`` (the GcsLinks); ``key_file`` is ``--signing-key-file``."""

    def __init__(self, outbox: Outbox, vehicle, links, sysid: int, compid: int, key_file: Path | None):
        self.outbox, self.vehicle, self.links = outbox, vehicle, links
        self.sysid, self.compid = sysid, compid
        self.key_file = key_file
        if key_file is not None:
            try:
                remove_stale_tmp(key_file)  # left by a write that was killed (design.md §6.3)
            except OSError:
                pass  # reported when a SETUP_SIGNING cannot store its key

    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        if msg.get_msgId() != mavlink.MAVLINK_MSG_ID_SETUP_SIGNING:
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return True
        key = bytes(msg.secret_key)
        why = self._refusal(key, peer)
        if why is None and self.key_file is not None:
            try:
                store_key(self.key_file, key)
            except OSError:
                why = "key file not writable"
        if why is not None:
            self._tell(peer, f"SETUP_SIGNING refused: {why}", mavlink.MAV_SEVERITY_WARNING)
            return True
        for link in self.links:
            link.set_signing_key(key, int(msg.initial_timestamp))
        where = "key stored" if self.key_file is not None else "key in memory only"
        self._tell(peer, f"Signing on: new key set, {where}", mavlink.MAV_SEVERITY_NOTICE)
        return True

    def _refusal(self, key: bytes, peer: Peer) -> str | None:
        if self.vehicle.armed:
            return "armed"
        if not _is_loopback(peer):
            return "not from loopback"
        if len(key) != 32 or not any(key):
            return "all-zero key"  # disabling takes a restart
        return None

    def _tell(self, peer: Peer, text: str, severity: int) -> None:
        for m in statustext(text, severity):
            self.outbox.reply(peer, m)

    def tick(self, now_us: int) -> None:
        pass
