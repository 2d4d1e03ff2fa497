"""The viewer end to end (design.md §7.5): a recorded flight read back (entities, time span,
events), served and rendered in a real browser (headless Debian Chromium, never skipped), the
live viewer of ``navig8 fly --view``, and a UDP flight's recording and its ULog replayed."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from e2e_util import REPO_ROOT

pytestmark = pytest.mark.e2e

NAVIG8 = [sys.executable, "-m", "gcs_scripts.navig8"]
PATH_S = 20.0


def _entities(rrd: Path) -> dict[str, dict]:
    """entity path -> {rows, t0, t1 (sim_time [s], None if static only)} of a recording."""
    from rerun.chunk import RrdReader

    out: dict[str, dict] = {}
    reader = RrdReader(rrd)
    for ch in reader.stream(store=reader.recordings()[0]):
        e = out.setdefault(ch.entity_path, {"rows": 0, "t0": None, "t1": None, "chunks": []})
        e["rows"] += ch.num_rows
        e["chunks"].append(ch)
        if "sim_time" in ch.timeline_names:
            t = ch.to_record_batch().column("sim_time").cast("int64").to_numpy() * 1e-9
            e["t0"] = t.min() if e["t0"] is None else min(e["t0"], t.min())
            e["t1"] = t.max() if e["t1"] is None else max(e["t1"], t.max())
    return out


def _texts(entity: dict) -> list[str]:
    texts = []
    for ch in entity["chunks"]:
        rb = ch.to_record_batch()
        col = next(n for n in rb.schema.names if n.endswith(":text"))
        texts += [v[0] for v in rb.column(col).to_pylist() if v]
    return texts


@pytest.fixture(scope="module")
def paper_rrd(tmp_path_factory) -> Path:
    """20 s of the paper path in process, paper wind, recorded with ``navig8 fly --rrd``."""
    tmp = tmp_path_factory.mktemp("view")
    rrd = tmp / "paper.rrd"
    cmd = NAVIG8 + ["fly", "paper", "--in-process", "--wind", "paper", "--duration", str(PATH_S),
                    "--rrd", str(rrd), "--no-plots", "--json", str(tmp / "r.json")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"recording: {rrd}" in out.stdout
    return rrd


def test_the_recording_holds_the_vehicle_paths_errors_actuators_and_events_over_the_flight(paper_rrd):
    ents = _entities(paper_rrd)
    for path in ("/world/vehicle", "/world/vehicle/rotor1", "/world/vehicle/rotor3", "/world/vehicle/thrust",
                 "/world/path/trail", "/world/path/flown", "/world/path/setpoint", "/errors/position",
                 "/errors/attitude", "/actuators/omega", "/actuators/alpha", "/events"):
        assert ents.get(path, {}).get("t1") is not None, (path, sorted(ents))
    for path in ("/world/path/desired", "/world/vehicle/frame", "/world/vehicle/rotor1/disc"):
        assert path in ents, path  # static
    pose = ents["/world/vehicle"]
    # the path starts when the 1 s alignment ends (sim time), and runs PATH_S of path time
    assert pose["t0"] == pytest.approx(1.0, abs=0.02)
    assert pose["t1"] - pose["t0"] == pytest.approx(PATH_S, abs=0.06)
    assert pose["rows"] == pytest.approx(20 * PATH_S, abs=2)  # 20 samples per simulated second
    texts = _texts(ents["/events"])
    assert texts[0].startswith("aligned, armed: paper path starts"), texts
    assert texts[-1] == "end of flight: outcome ok", texts
    # the errors are the flight's: at most the start's 0.26 m transient in x (README), never metres
    err = []
    for ch in ents["/errors/position"]["chunks"]:
        rb = ch.to_record_batch()
        for col in (n for n in rb.schema.names if n.endswith(":scalars")):
            err += [v for row in rb.column(col).to_pylist() if row for v in row]
    assert len(err) == 3 * pose["rows"]
    assert np.nanmax(np.abs(np.array(err, dtype=float))) < 0.3


def test_the_browser_renders_the_served_recording_in_3d_with_its_plots(paper_rrd, tmp_path):
    from gcs_scripts.view.screenshot import CHROMIUM, capture

    assert Path(CHROMIUM).exists(), "Debian's chromium is missing: apt-get install -y chromium (README)"
    proc = subprocess.Popen(NAVIG8 + ["view", str(paper_rrd)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        line = proc.stdout.readline()
        m = re.match(r"viewer: (http://127\.0\.0\.1:\d+/\S+)", line)
        assert m, line
        png, chk, blocked = capture(m.group(1), tmp_path / "shot.png", timeout_s=240)
        assert chk.ok, chk
        assert (tmp_path / "shot.png").stat().st_size > 10_000
        # nothing went out but the page's two static assets (design.md §7.5), and they were blocked
        for url in blocked:
            assert url.startswith(("https://fonts.googleapis.com/", "https://app.rerun.io/version/")), blocked
        os.killpg(proc.pid, signal.SIGINT)
        rest, _ = proc.communicate(timeout=30)
        assert proc.returncode == 0, rest
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_fly_view_serves_the_live_viewer_on_loopback_until_ctrl_c(tmp_path):
    cmd = NAVIG8 + ["fly", "hover", "--in-process", "--duration", "3", "--view", "--no-plots",
                    "--json", str(tmp_path / "r.json")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True, cwd=tmp_path)
    try:
        lines = []
        while not any("serving until Ctrl-C" in ln for ln in lines):
            ln = proc.stdout.readline()
            assert ln, "".join(lines)
            lines.append(ln)
        url = next(re.match(r"viewer: (\S+)", ln).group(1) for ln in lines if ln.startswith("viewer: http"))
        assert url.startswith("http://127.0.0.1:") and "analytics=off" in url
        assert "outcome: ok" in "".join(lines)
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read(4096).lower()
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=30)
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_a_udp_flight_records_its_telemetry_and_its_ulog_replays(tmp_path):
    from gcs_scripts.view.feeds import replay_ulog
    from gcs_scripts.view.stream import FlightView

    rrd, logs = tmp_path / "hover.rrd", tmp_path / "logs"
    cmd = NAVIG8 + ["fly", "hover", "--duration", "4", "--rrd", str(rrd), "--log-dir", str(logs),
                    "--no-plots", "--json", str(tmp_path / "r.json")]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    ents = _entities(rrd)
    for path in ("/world/vehicle", "/errors/position", "/actuators/omega", "/actuators/alpha", "/events"):
        assert ents.get(path, {}).get("t1") is not None, (path, sorted(ents))
    texts = _texts(ents["/events"])
    assert "armed" in texts and "mode OFFBOARD" in texts and "disarmed" in texts, texts
    ulg = next(logs.glob("*.ulg"))
    view = FlightView(rrd_path=tmp_path / "replay.rrd", note=lambda s: None)
    t0, t1 = replay_ulog(ulg, view)
    view.close()
    rep = _entities(tmp_path / "replay.rrd")
    assert rep["/world/vehicle"]["t0"] == pytest.approx(t0, abs=0.06)
    assert rep["/world/vehicle"]["t1"] == pytest.approx(t1, abs=0.06)
    assert t1 - t0 > 4.0
    assert "armed" in _texts(rep["/events"])
    assert rep.get("/actuators/omega", {}).get("t1") is not None


def test_navig8_view_attaches_to_a_running_sim_as_a_ground_station_peer(tmp_path):
    from gcs_scripts.flight.launch import SitlPair
    from gcs_scripts.flight.processes import free_px4_instance

    n = free_px4_instance()
    rrd = tmp_path / "live.rrd"
    with SitlPair(ports="px4", instance=n, speed="1", params_values={}):
        proc = subprocess.Popen(NAVIG8 + ["view", f"udp:127.0.0.1:{18570 + n}", "--rrd", str(rrd)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                start_new_session=True)
        try:
            lines: list[str] = []
            while not any("attached to system" in ln for ln in lines) and len(lines) < 20:
                ln = proc.stdout.readline()
                assert ln, lines
                lines.append(ln)
            assert any(ln.startswith("viewer: http://127.0.0.1:") for ln in lines), lines
            assert any(f"attached to system {n + 1}" in ln for ln in lines), lines
            # the static part (geometry, blueprint) alone is ~100 kB: wait for samples to follow it,
            # flushed every wall second, so the file grows past its size one second after the attach
            time.sleep(1.0)
            base = rrd.stat().st_size if rrd.exists() else 0
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and (not rrd.exists() or rrd.stat().st_size < base + 5_000):
                time.sleep(0.5)
            time.sleep(2.0)  # two more flushes of samples
            os.killpg(proc.pid, signal.SIGINT)
            rest, _ = proc.communicate(timeout=30)
            assert proc.returncode == 0, "".join(lines) + rest
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
    ents = _entities(rrd)
    assert ents["/world/vehicle"]["rows"] > 10, sorted(ents)       # the estimate, at 20 Hz
    assert any(t.startswith("mode ") for t in _texts(ents["/events"]))


def test_navig8_view_refuses_a_missing_file_with_one_line():
    out = subprocess.run(NAVIG8 + ["view", str(REPO_ROOT / "no-such.rrd")], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and "no such recording" in out.stderr, out.stderr
