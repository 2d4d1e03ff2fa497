"""Ground-station flight cards against the real processes: ``python -m sitl`` + ``python -m autopilot``.

Loopback UDP on free ports (parallel-safe), lockstep as fast as it goes, a temporary params file,
every process stopped by the fixture (tests/e2e_util.py).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from e2e_util import REPO_ROOT, start_module

from gcs_scripts.client import vehicle as client
from gcs_scripts.flight.cases import run_case
from gcs_scripts.flight.launch import sim_timeout_for
from gcs_scripts.flight.plan import FlightPlan
from gcs_scripts.flight.processes import free_udp_port

pytestmark = pytest.mark.e2e


class Pair:
    """The two processes and the API connection string a script uses."""

    def __init__(self, tmp_path, wind: str = "none", seed: int = 1):
        self.api_port = free_udp_port()
        self.truth = tmp_path / "truth.csv"
        self.params = tmp_path / "autopilot.yaml"
        src = REPO_ROOT / "params" / "autopilot.yaml"
        if src.exists():
            shutil.copy(src, self.params)
        else:
            self.params.write_text("{}\n")
        self.autopilot = start_module(
            "autopilot",
            [
                "--sim-port",
                "0",  # the autopilot binds a free port itself and prints it: no race for it
                "--gcs",
                "none",
                "--api",
                f"127.0.0.1:{self.api_port}",
                "--api-bind",
                "0",
                "--gcs-bind",
                "0",
                "--params",
                str(self.params),
                # the plant is unpaced (sitl's default), so the autopilot is told so (--speed max,
                # as navig8 and SitlPair do): its wall-clock link timeouts (GCS heartbeat loss,
                # pre-flight auto-disarm) are scaled by the speed. Told a speed of 1, a client
                # stalled past a schedule hold by a loaded machine saw the vehicle clock race
                # through them and auto-disarm before its takeoff command. In lockstep the plant
                # falls silent only when this shared machine stalls: 5 wall seconds of
                # simulator-link silence before the link is declared lost and a flight aborted.
                "--speed",
                "max",
                "--sim-timeout",
                repr(sim_timeout_for("max", 5.0)),
            ],
        )
        try:
            line = self.autopilot.wait_for_line(r"simulator link: listening on udp [\d.]+:(\d+)")
        except BaseException:
            self.autopilot.stop()
            raise
        self.sim_port = int(line.group(1))
        self.sitl = start_module(
            "sitl",
            [
                "--autopilot",
                f"127.0.0.1:{self.sim_port}",
                "--wind",
                wind,
                "--seed",
                str(seed),
                "--truth-log",
                str(self.truth),
            ],
        )
        self.connect = f"udpin:127.0.0.1:{self.api_port}"

    def stop(self):
        for p in (self.sitl, self.autopilot):
            p.stop()

    def tails(self) -> str:
        return f"autopilot:\n{self.autopilot.tail()}\nsitl:\n{self.sitl.tail()}"


@pytest.fixture
def pair(tmp_path):
    p = Pair(tmp_path)
    try:
        yield p
    except Exception:
        print(p.tails())
        raise
    finally:
        p.stop()


def test_flight_card_arm_takeoff_hold_land_disarm(pair):
    v = client.connect(pair.connect, timeout_s=20, progress=None)
    try:
        from gcs_scripts.flight.plan import arm_when_ready

        arm_when_ready(v, timeout_s=30)
        v.takeoff(2.0)
        v.wait_altitude(1.9, 2.1, hold_s=3, timeout_s=30)
        v.change_mode("LAND")
        v.wait_landed(timeout_s=60)
        v.wait_disarmed(timeout_s=30)
    finally:
        v.close()


def test_sidestep_script_flies_and_scores_against_the_truth_log(pair, tmp_path):
    plan = FlightPlan(hover_height_m=3.0, transfer_s=3.0, settle_s=2.0, lead_s=2.0)
    r = run_case(
        "sidestep",
        connect_str=pair.connect,
        timeout_s=30,
        plan=plan,
        truth_csv=str(pair.truth),
        json_path=str(tmp_path / "r.json"),
        progress=None,
    )
    assert r.truth_source in ("truth-csv", "hil-state")
    assert r.json["transport"] == "udp"
    # the 2 m minimum-jerk step (2 s to 7 s of path time) is flown and x, y, z hold to
    # centimetres, over UDP as in-process (y RMSE about 0.007 m in both)
    rec = r.record
    after_move = (rec.t_s > 7.5) & (rec.t_s < 8.5)
    assert abs(np.mean(rec.pos_W[after_move, 1]) - 2.0) < 0.3
    assert r.score.rmse["x"] < 0.05 and r.score.rmse["y"] < 0.05 and r.score.rmse["z"] < 0.05
    assert np.isfinite(list(r.score.rmse.values())).all()


def test_params_script_set_get_diff(pair, tmp_path, capsys):
    from gcs_scripts.tools import params

    args = ["--connect", pair.connect, "--timeout", "20"]
    assert params.main([*args, "set", "MIS_TAKEOFF_ALT", "3.5"]) == 0
    assert params.main([*args, "get", "MIS_TAKEOFF_ALT"]) == 0
    assert "MIS_TAKEOFF_ALT 3.5" in capsys.readouterr().out
    saved = tmp_path / "saved.yaml"
    assert params.main([*args, "save", str(saved)]) == 0
    assert params.main([*args, "diff", str(saved), "--exit-code"]) == 0
    assert params.main([*args, "set", "MIS_TAKEOFF_ALT", "4"]) == 0
    assert params.main([*args, "diff", str(saved), "--exit-code"]) == 1
    assert "MIS_TAKEOFF_ALT: vehicle 4, file 3.5" in capsys.readouterr().out
    assert params.main([*args, "load", str(saved)]) == 0
    assert params.main([*args, "diff", str(saved), "--exit-code"]) == 0


def test_mission_script_uploads_flies_and_downloads(pair, tmp_path):
    from gcs_scripts.tools import mission

    f = tmp_path / "m.yaml"
    f.write_text(
        "items:\n"
        "  - {cmd: takeoff, alt: 3}\n"
        "  - {cmd: waypoint, frame: local, north: 3, east: 0, alt: 3, radius: 0.3}\n"
        "  - {cmd: waypoint, frame: local, north: 3, east: 3, alt: 3, radius: 0.3}\n"
        "  - {cmd: land}\n"
    )
    report = mission.run(str(f), connect_str=pair.connect, timeout_s=60, progress=lambda _s: None)
    assert report.downloaded_matches and report.landed
    assert report.reached[-1] == 3 and list(report.reached) == sorted(report.reached)


# The paper flights over UDP against Table 4 are tests/e2e/test_flights_e2e.py (navig8 fly paper, which
# runs gcs_scripts.flight.cases.run_case): not repeated here, to keep the suite inside its time budget.
