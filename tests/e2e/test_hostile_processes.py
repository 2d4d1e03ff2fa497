"""Hostile input against the real processes (design.md §6.3): the benches, in small.

``bench/fuzz.py`` and ``bench/param_kill.py`` are the full runs (≥ 100 000 datagrams per port,
100 kills); here each runs briefly, so the suite proves the harness and the properties on
every change.
"""

from __future__ import annotations

import json
import sys

import pytest
from e2e_util import REPO_ROOT

from gcs_scripts.flight.processes import Proc

pytestmark = pytest.mark.e2e


def _bench(tmp_path, script: str, *args: str, timeout_s: float = 300.0) -> dict:
    out = tmp_path / f"{script}.json"
    proc = Proc([sys.executable, str(REPO_ROOT / "bench" / f"{script}.py"), *args, "--out", str(out)],
                cwd=tmp_path, name=script)
    try:
        rc = proc.wait_exit(timeout_s)
    finally:
        proc.stop()
    assert out.exists(), proc.tail()
    return {"rc": rc, **json.loads(out.read_text())}


def test_fuzzing_the_ground_station_ports_crashes_hangs_and_corrupts_nothing(tmp_path):
    r = _bench(tmp_path, "fuzz", "--packets", "4000", "--ports", "gcs,api", "--rate", "4000")
    for port in ("gcs", "api"):
        rep = r["ports"][port]
        assert rep["packets"] == 4000
        assert (rep["crashes"], rep["hangs"], rep["bad_states"]) == (0, 0, 0), rep
    assert r["rc"] == 0


def test_kill_9_during_param_set_bursts_never_corrupts_or_loses_an_acknowledged_value(tmp_path):
    r = _bench(tmp_path, "param_kill", "--kills", "3", "--dir", str(tmp_path / "pk"))
    assert r["kills"] == 3 and r["acknowledged"] > 0
    assert (r["corrupt"], r["lost"], r["temp_files"], r["mode_changes"]) == (0, 0, 0, 0), r
    assert r["rc"] == 0
