"""SETUP_SIGNING (design.md §6.3): accepted only while disarmed and from a loopback address;
on a link that signs already it must itself be signed with the current key (the parser drops it
otherwise). Accepted: every ground link signs with the new key and timestamp from then on, the
key is stored 0600 in ``--signing-key-file`` if given, a STATUSTEXT says so. Refused (armed, not
loopback, the all-zero "disable signing" key): one STATUSTEXT, nothing changes."""

from __future__ import annotations

import socket
import stat
import time
from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.service import Outbox
from autopilot.mavlink.signing_setup import SigningSetup, store_key

KEY = bytes(range(1, 33))
LOCAL = ("127.0.0.1", 45000)


def _setup(key: bytes = KEY, ts: int = 123456, target=(1, 1)):
    return mavlink.MAVLink_setup_signing_message(target[0], target[1], key, ts)


def _texts(outbox: Outbox) -> list[tuple[object, str]]:
    return [(p, m.text) for p, m in outbox.drain() if m.get_type() == "STATUSTEXT"]


@pytest.fixture
def stack(tmp_path):
    links = [GcsLink("gcs", ("127.0.0.1", 0), None, 1, 1), GcsLink("api", ("127.0.0.1", 0), None, 1, 1)]
    vehicle = SimpleNamespace(armed=False)
    outbox = Outbox()
    key_file = tmp_path / "key"
    svc = SigningSetup(outbox, vehicle, links, 1, 1, key_file)
    yield SimpleNamespace(links=links, vehicle=vehicle, outbox=outbox, svc=svc, key_file=key_file)
    for link in links:
        link.close()


def test_accepted_while_disarmed_from_loopback_every_link_signs_and_the_key_is_stored_0600(stack):
    assert stack.svc.handle(_setup(), LOCAL, 0)
    for link in stack.links:
        sig = link.encoder.signing
        assert sig.secret_key == KEY and sig.sign_outgoing and sig.timestamp >= 123456
        assert link.pack_key() is None  # signed frames from now on
    assert stack.key_file.read_text().strip() == KEY.hex()
    assert stat.S_IMODE(stack.key_file.stat().st_mode) == 0o600
    texts = _texts(stack.outbox)
    assert len(texts) == 1 and texts[0][0] == LOCAL and "Signing on" in texts[0][1]


def test_without_a_key_file_the_key_is_kept_in_memory_only(stack, tmp_path):
    svc = SigningSetup(stack.outbox, stack.vehicle, stack.links, 1, 1, None)
    assert svc.handle(_setup(), ("127.3.4.5", 1), 0)
    assert stack.links[0].encoder.signing.secret_key == KEY
    assert list(tmp_path.iterdir()) == []
    assert "memory" in _texts(stack.outbox)[0][1]


@pytest.mark.parametrize("case", ["armed", "not loopback", "all-zero key"])
def test_refused_is_one_statustext_and_nothing_changes(stack, case):
    msg, peer = _setup(), LOCAL
    if case == "armed":
        stack.vehicle.armed = True
    elif case == "not loopback":
        peer = ("192.168.1.20", 14550)
    else:
        msg = _setup(bytes(32), 0)
    assert stack.svc.handle(msg, peer, 0)
    for link in stack.links:
        assert link.pack_key() is not None and link.encoder.signing.secret_key is None
    assert not stack.key_file.exists()
    texts = _texts(stack.outbox)
    assert len(texts) == 1 and texts[0][0] == peer and "refused" in texts[0][1]


def test_not_addressed_to_us_or_other_messages(stack):
    assert stack.svc.handle(_setup(target=(7, 1)), LOCAL, 0)
    assert stack.links[0].pack_key() is not None and not _texts(stack.outbox)
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    assert not stack.svc.handle(hb, LOCAL, 0)


def test_over_loopback_a_new_key_then_only_signed_frames_are_taken(stack):
    """A real link: the unsigned SETUP_SIGNING over loopback turns signing on; afterwards an
    unsigned request is dropped and an unsigned one with another key cannot re-key it."""
    link = stack.links[1]
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    try:
        def exchange(buf: bytes) -> list:
            client.sendto(buf, ("127.0.0.1", link.port))
            deadline = time.monotonic() + 2.0
            got: list = []
            while not got and time.monotonic() < deadline:
                got = link.receive()
                time.sleep(0.005)
            for m, peer in got:
                stack.svc.handle(m, peer, 0)
            return got
        assert [m.get_type() for m, _ in exchange(_setup().pack(mav))] == ["SETUP_SIGNING"]
        assert link.encoder.signing.secret_key == KEY
        other = bytes(range(100, 132))
        assert exchange(_setup(other).pack(mav)) == []  # unsigned: dropped by the signing parser
        assert link.encoder.signing.secret_key == KEY
    finally:
        client.close()


def test_a_key_file_that_cannot_be_written_refuses_and_changes_nothing(stack, tmp_path):
    svc = SigningSetup(stack.outbox, stack.vehicle, stack.links, 1, 1, tmp_path / "missing" / "key")
    assert svc.handle(_setup(), LOCAL, 0)
    assert all(link.pack_key() is not None for link in stack.links)
    assert [t for _, t in _texts(stack.outbox)] == ["SETUP_SIGNING refused: key file not writable"]


def test_a_stale_temporary_key_file_is_removed_at_start_and_a_symlink_is_never_followed(stack, tmp_path):
    """A write killed between create and rename leaves ``key.tmp``: gone when the service starts;
    a symbolic link planted there is replaced, never written through."""
    key_file = tmp_path / "k2"
    (tmp_path / "k2.tmp").write_text("half a key")
    SigningSetup(stack.outbox, stack.vehicle, stack.links, 1, 1, key_file)
    assert not (tmp_path / "k2.tmp").exists()
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (tmp_path / "k2.tmp").symlink_to(victim)
    store_key(key_file, KEY)
    assert victim.read_text() == "precious\n"
    assert key_file.read_text().strip() == KEY.hex()
    assert not (tmp_path / "k2.tmp").exists()


def test_a_failed_key_write_leaves_no_temporary_file(stack, tmp_path, monkeypatch):
    key_file = tmp_path / "k3"

    def refuse(*_args):
        raise OSError("disk full")

    monkeypatch.setattr("autopilot.mavlink.signing_setup.os.replace", refuse)
    with pytest.raises(OSError):
        store_key(key_file, KEY)
    assert not (tmp_path / "k3.tmp").exists() and not key_file.exists()
