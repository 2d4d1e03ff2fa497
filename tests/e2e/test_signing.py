"""MAVLink 2 signing as README "Security" describes it: with ``--signing-key``, a pymavlink
client set up with the same secret is answered; an unsigned client's request is dropped, but
its HEARTBEAT is allowed but does not make it a telemetry peer (design.md §6.3)."""

from __future__ import annotations

import hashlib
import time

import pytest
from e2e_util import start_module
from pymavlink import mavutil

pytestmark = pytest.mark.e2e

PASSPHRASE = "navig8 test passphrase"


def _param(conn, timeout_s: float):
    conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    conn.mav.param_request_read_send(1, 1, b"MPC_LAND_SPEED", -1)
    deadline = time.monotonic() + timeout_s
    heard = set()
    while time.monotonic() < deadline:
        m = conn.recv_match(blocking=True, timeout=0.2)
        if m is not None:
            heard.add(m.get_type())
            if m.get_type() == "PARAM_VALUE":
                return m, heard
    return None, heard


@pytest.mark.parametrize("how", ["option", "file"])
def test_a_signed_client_is_answered_and_an_unsigned_request_is_dropped(tmp_path, how):
    args = ["--params", str(tmp_path / "ap.yaml"), "--sim-port", "0", "--gcs", "none", "--api", "none",
            "--gcs-bind", "0", "--api-bind", "0"]
    if how == "option":
        args += ["--signing-key", PASSPHRASE]
    else:  # kept off the process list; mode 0600: no warning
        key = tmp_path / "key"
        key.write_text(PASSPHRASE + "\n")
        key.chmod(0o600)
        args += ["--signing-key-file", str(key)]
    with start_module("autopilot", args) as proc:
        port = int(proc.wait_for_line(r"API link: udp 127\.0\.0\.1:(\d+)", 120).group(1))
        proc.wait_for_line(r"ready", 120)
        unsigned = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254)
        signed = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
        try:
            signed.setup_signing(hashlib.sha256(PASSPHRASE.encode()).digest(), sign_outgoing=True)
            msg, _ = _param(signed, 20.0)
            assert msg is not None and msg.param_id == "MPC_LAND_SPEED"
            msg, heard = _param(unsigned, 3.0)
            assert msg is None  # dropped: unsigned
            assert not heard  # its unsigned HEARTBEAT is allowed but makes it no peer: no telemetry
            assert "warning" not in proc.stderr, proc.stderr
        finally:
            signed.close()
            unsigned.close()


def test_setup_signing_from_loopback_rotates_the_key_and_stores_it_0600(tmp_path):
    """SETUP_SIGNING (design.md §6.3), signed with the current key, from loopback, disarmed: the
    new key is used from then on and replaces the key file's content, mode 0600."""
    key = tmp_path / "key"
    key.write_text(PASSPHRASE + "\n")
    key.chmod(0o600)
    new_key = bytes(range(7, 39))
    args = ["--params", str(tmp_path / "ap.yaml"), "--sim-port", "0", "--gcs", "none", "--api", "none",
            "--gcs-bind", "0", "--api-bind", "0", "--signing-key-file", str(key)]
    with start_module("autopilot", args) as proc:
        port = int(proc.wait_for_line(r"API link: udp 127\.0\.0\.1:(\d+)", 120).group(1))
        proc.wait_for_line(r"ready", 120)
        old = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
        new = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=253)
        try:
            old.setup_signing(hashlib.sha256(PASSPHRASE.encode()).digest(), sign_outgoing=True)
            assert _param(old, 20.0)[0] is not None
            old.mav.setup_signing_send(1, 1, new_key, int(time.time() * 1e5))
            deadline = time.monotonic() + 10.0
            while key.read_text().strip() != new_key.hex() and time.monotonic() < deadline:
                time.sleep(0.05)
            assert key.read_text().strip() == new_key.hex()
            assert key.stat().st_mode & 0o777 == 0o600
            new.setup_signing(new_key, sign_outgoing=True)
            msg, _ = _param(new, 20.0)
            assert msg is not None and msg.param_id == "MPC_LAND_SPEED"
        finally:
            old.close()
            new.close()
