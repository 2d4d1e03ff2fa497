"""MAVLink 2 signing as docs/security.md describes it: with ``--signing-key``, a pymavlink
client set up with the same secret is answered; an unsigned client's request is dropped, but
its HEARTBEAT is allowed but does not make it a telemetry peer (design.md §6.3).

A signed session flies the client library's flows (parameters, mission upload and download, arm,
takeoff, hold, land, disarm) while an unsigned sender's ARM and force-DISARM are refused; MAVProxy
(``signing key PASSPHRASE``) fetches every parameter signed; ``navig8 sim --signing-key FILE``
answers only signed clients. MAVSDK has no MAVLink signing: it is used without a key."""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from e2e_util import UdpPeer, start_module
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.signing_setup import key_from_text
from autopilot.model.sim_config import load_sim_config
from autopilot.navigation.mission_items import MissionItem
from autopilot.params.store import load_schema
from gcs_scripts.client.protocols import same_item
from gcs_scripts.flight.processes import Proc, free_px4_instance, free_udp_port

pytestmark = pytest.mark.e2e

PASSPHRASE = "navig8 test passphrase"


def _param(conn, timeout_s: float, sysid: int = 1):
    conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    conn.mav.param_request_read_send(sysid, 1, b"MPC_LAND_SPEED", -1)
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


def _key_file(tmp_path: Path, passphrase: str = PASSPHRASE) -> Path:
    key = tmp_path / "key"
    key.write_text(passphrase + "\n")
    key.chmod(0o600)
    return key


def _no_ack(peer: UdpPeer, dst, cmd: int, params: list[float], wait_s: float = 2.0) -> bool:
    """True if ``cmd`` from the unsigned ``peer`` gets no COMMAND_ACK within ``wait_s``."""
    p = [*params, *[0.0] * (7 - len(params))]
    peer.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p), dst)
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        got = peer.recv(deadline - time.monotonic())
        if got is not None and got[0].get_type() == "COMMAND_ACK" and got[0].command == cmd:
            return False
    return True


def test_a_signed_session_flies_the_client_flows_and_unsigned_commands_are_refused(start_pair, tmp_path):
    api = ("127.0.0.1", free_udp_port())
    pair = start_pair(autopilot_args=["--signing-key-file", str(_key_file(tmp_path)),
                                      "--api-bind", str(api[1])])
    v = pair.connect(signing_key=key_from_text(PASSPHRASE))
    assert v.set_param("MPC_LAND_SPEED", 0.9) == pytest.approx(0.9)
    h = load_sim_config()["home"]
    lat, lon = float(h["lat_deg"]), float(h["lon_deg"])
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items = [MissionItem(0, rel, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 1, 0.0, 0.0, 0.0, math.nan,
                         round(lat * 1e7), round(lon * 1e7), 2.0),
             MissionItem(1, rel, mavlink.MAV_CMD_NAV_LAND, 0, 1, 0.0, 0.0, 0.0, math.nan,
                         round(lat * 1e7), round(lon * 1e7), 0.0)]
    v.upload_mission(items)
    assert all(same_item(a, b) for a, b in zip(items, v.download_mission(), strict=True))
    with UdpPeer(sysid=201, compid=190) as unsigned:
        assert _no_ack(unsigned, api, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1.0])
        assert not v.armed
        v.arm()
        v.takeoff(2.0)
        v.wait_altitude(1.85, 2.15, hold_s=1.0, timeout_s=30)
        assert _no_ack(unsigned, api, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [0.0, 21196.0])
        v.wait_vehicle_time(0.5, "the refused disarm would have landed by now")
        assert v.armed
    v.land()
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=15)
    v.close()


def test_mavproxy_with_the_passphrase_fetches_every_parameter_signed(start_pair, tmp_path):
    passphrase = "navig8_mavproxy_passphrase"  # MAVProxy splits its commands at spaces
    pair = start_pair(autopilot_args=["--signing-key-file", str(_key_file(tmp_path, passphrase))])
    home_dir = tmp_path / "home"
    home_dir.mkdir()
    mavproxy = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
    argv = [mavproxy] if mavproxy else [sys.executable, "-m", "MAVProxy.mavproxy"]
    cmds = f"signing key {passphrase}; module unload ftp; param fetch"
    proc = Proc([*argv, f"--master=udpin:127.0.0.1:{pair.api_port}", "--daemon", "--non-interactive",
                 "--source-system=250", "--state-basedir", str(tmp_path), "--nowait", f"--cmd={cmds}"],
                env={"HOME": str(home_dir), "MPLCONFIGDIR": str(tmp_path / "mpl")}, cwd=tmp_path)
    with proc:
        proc.wait_for_line(rf"Received {len(load_schema())} parameters", timeout_s=60)


def test_navig8_sim_with_a_signing_key_answers_only_signed_clients(tmp_path):
    n = free_px4_instance()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_scripts.navig8", "sim", "--speed", "5", "--instance", str(n),
         "--signing-key", str(_key_file(tmp_path))],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    signed = unsigned = None
    try:
        signed = mavutil.mavlink_connection(f"udpin:127.0.0.1:{14540 + n}", source_system=255)
        signed.setup_signing(key_from_text(PASSPHRASE), sign_outgoing=True)
        assert signed.wait_heartbeat(timeout=60) is not None
        msg, _ = _param(signed, 20.0, sysid=n + 1)
        assert msg is not None and msg.param_id == "MPC_LAND_SPEED"
        (ap_addr,) = signed.clients  # the autopilot's API link (PX4's port convention)
        unsigned = mavutil.mavlink_connection(f"udpout:127.0.0.1:{ap_addr[1]}", source_system=254)
        msg, _ = _param(unsigned, 3.0, sysid=n + 1)
        assert msg is None
    finally:
        for c in (signed, unsigned):
            if c is not None:
                c.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
