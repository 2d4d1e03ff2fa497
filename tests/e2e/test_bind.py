"""Secure by default (design.md §6.3): every UDP socket of the autopilot and the plant binds
127.0.0.1 unless a bind host is given explicitly, and an exposed port is announced on stderr.

The sockets of a process are read from the kernel: the inodes of its ``socket:[N]`` file
descriptors, looked up in ``/proc/<pid>/net/udp`` (local address in hex, little-endian).
"""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from e2e_util import REPO_ROOT, start_module

from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.processes import free_px4_instance

pytestmark = pytest.mark.e2e

EXPOSED = "is exposed to the network"


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """The local (address, port) of every IPv4 UDP socket process ``pid`` holds."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            hex_addr, hex_port = fields[1].split(":")
            addr = socket.inet_ntoa(struct.pack("<I", int(hex_addr, 16)))
            out.append((addr, int(hex_port, 16)))
    return sorted(out)


def children(pid: int) -> list[int]:
    """The direct children of ``pid`` (from /proc/<pid>/task/*/children)."""
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            kids += [int(k) for k in (task / "children").read_text().split()]
        except OSError:
            continue
    return kids


def test_a_default_pair_binds_every_udp_socket_to_loopback_only():
    n = free_px4_instance()
    with SitlPair(ports="px4", instance=n, speed="5", cwd=REPO_ROOT) as pair:
        pair.sitl.wait_for_line(r"stepping", 60)
        ap = udp_sockets(pair.autopilot.popen.pid)
        plant = udp_sockets(pair.sitl.popen.pid)
        assert len(ap) == 3 and len(plant) == 1, (ap, plant)  # simulator, GCS and API links; the plant
        assert {port for _, port in ap} == {4560 + n, 18570 + n, 14580 + n}
        assert all(addr == "127.0.0.1" for addr, _ in ap + plant), (ap, plant)
        assert EXPOSED not in pair.autopilot.stderr + pair.sitl.stderr


def test_an_explicit_bind_host_exposes_only_that_port_and_warns_on_stderr(tmp_path):
    args = ["--params", str(tmp_path / "ap.yaml"), "--sim-port", "0", "--gcs", "none", "--api", "none",
            "--gcs-bind", "0.0.0.0:0", "--api-bind", "0"]
    with start_module("autopilot", args) as proc:
        proc.wait_for_line(r"ready", 120)
        socks = udp_sockets(proc.popen.pid)
        warn = proc.wait_for_line(EXPOSED, 5, stream="stderr")
        assert "GCS" in warn.string and "0.0.0.0" in warn.string
        assert sum(EXPOSED in line for line in proc.stderr_lines) == 1, proc.stderr
    assert sorted(addr for addr, _ in socks) == ["0.0.0.0", "127.0.0.1", "127.0.0.1"], socks


def test_a_non_loopback_destination_without_a_bind_host_is_refused_in_one_line(tmp_path):
    args = ["--params", str(tmp_path / "ap.yaml"), "--sim-port", "0", "--api", "none",
            "--gcs", "192.0.2.1:14550", "--gcs-bind", "0", "--api-bind", "0"]
    with start_module("autopilot", args) as proc:
        assert proc.wait_exit(60) == 2
        assert "--bind" in proc.stderr and len(proc.stderr_lines) == 1, proc.stderr
    with start_module("sitl", ["--autopilot", "192.0.2.1:4560", "--duration", "1"]) as proc:
        assert proc.wait_exit(60) == 2
        assert "--bind" in proc.stderr, proc.stderr


def test_navig8_sim_bind_passes_the_host_down_to_both_processes_and_warns():
    n = free_px4_instance()
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs_scripts.navig8", "sim", "--speed", "5", "--instance", str(n),
         "--bind", "0.0.0.0"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True, cwd=REPO_ROOT,
    )
    watchdog = threading.Timer(120, lambda: os.killpg(proc.pid, signal.SIGKILL))
    watchdog.start()
    try:
        lines = []
        for line in proc.stdout:  # up to "running": both processes have bound and reported
            lines.append(line)
            if "navig8 sim: running" in line:
                break
        socks = [s for kid in children(proc.pid) for s in udp_sockets(kid)]
        assert len(socks) == 4 and all(addr == "0.0.0.0" for addr, _ in socks), (socks, lines)
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        out = "".join(lines) + out
        assert out.count(EXPOSED) == 4, out  # the simulator, GCS and API links, the plant
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
