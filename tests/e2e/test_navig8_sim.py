"""``navig8 sim``: both processes on PX4-style ports (shifted by --instance), paced, Ctrl-C stops.

The instance number is one whose PX4 ports are all free now (picked at random), so parallel
runs and a ground-station setup on the default ports are left alone.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from gcs_scripts.flight.processes import free_px4_instance

pytestmark = pytest.mark.e2e


def test_navig8_sim_serves_a_ground_station_on_px4_ports_and_stops_cleanly_on_ctrl_c():
    n = free_px4_instance()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_scripts.navig8", "sim", "--speed", "5", "--instance", str(n)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    conn = None
    try:
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{14540 + n}", source_system=245)
        hb = conn.wait_heartbeat(timeout=60)
        assert hb is not None, "no HEARTBEAT on the API port"
        assert conn.target_system == n + 1  # PX4's instance convention: sysid N + 1
        t_end = time.monotonic() + 30
        pos = None
        while pos is None and time.monotonic() < t_end:  # the plant is stepping: telemetry flows
            pos = conn.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
        assert pos is not None, "no LOCAL_POSITION_NED: the pair is not flying the plant"
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 0, out
        assert f"udpin:0.0.0.0:{14550 + n}" in out and f"udpin://0.0.0.0:{14540 + n}" in out
        assert "navig8 sim: stopped" in out
    finally:
        if conn is not None:
            conn.close()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
