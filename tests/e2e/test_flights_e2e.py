"""End-to-end flights of the two processes over UDP in lockstep, EKF in the loop (CI).

Each flight starts ``python -m autopilot`` and ``python -m sitl`` as a
:class:`gcs_scripts.flight.launch.SitlPair` on free ports (parallel-safe, pytest-xdist), with a
private copy of the parameter values (the user's params/autopilot.yaml is never written), the
plant's ground-truth CSV in ``tmp_path``, at ``--speed max``; the fixture stops both processes
however the test ends, and prints their last lines when it fails.

* Paper Test 1 (no wind) and Test 2 (paper wind, seed 1), the full 150 s path of design.md §7,
  flown by the one command ``navig8 fly paper`` (the ground-station script over MAVLink):
  every RMSE of the path phase at or below paper Table 4, the result JSON says
  ``"transport": "udp"``, and the paper-style plots are written.
* A waypoint mission (takeoff, two waypoints, land) uploaded, downloaded back, flown in
  MISSION mode: every item reached in order, the ground truth passes every waypoint, the
  vehicle lands there and disarms.
* A controller gain set over MAVLink (PARAM_SET) changes the flight measurably, by much more
  than two flights with the same parameters differ from each other.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from autopilot.navigation.trajectory import make_trajectory
from autopilot.params.store import DEFAULT_VALUES_PATH
from gcs_scripts import navig8
from gcs_scripts.analysis.recording import TelemetryRecorder
from gcs_scripts.analysis.scoring import PAPER_TABLE4_RMSE, Score, score_flight
from gcs_scripts.client import vehicle as client
from gcs_scripts.client.protocols import same_item
from gcs_scripts.flight.cases import score_source
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.plan import FlightPlan, arm_when_ready, fly_case
from gcs_scripts.tools.mission import load_items
from sitl.truthlog import read_truth_log

pytestmark = pytest.mark.e2e

#: Wall seconds to wait for the vehicle's first heartbeat.
CONNECT_TIMEOUT_S = 30.0
#: Vehicle seconds any single wait of a flight card may take.
WAIT_TIMEOUT_S = 60.0
#: The short manoeuvre of the parameter test: 3 m hover height, brief transfer and settle, no
#: landing (the score needs only the path; the pair is stopped right after it).
SHORT_PLAN = FlightPlan(hover_height_m=3.0, transfer_s=2.0, settle_s=2.0, lead_s=1.0, land=False)
#: The sidestep's path time: the 2 m minimum-jerk step from 2 s to 7 s, then 10 s of hold, in
#: which a soft lateral gain shows as a slow creep onto the new position [s].
SIDESTEP_S = 17.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _tails(pair: SitlPair, n: int = 15) -> str:
    return "\n".join(f"--- {p.name}:\n" + "\n".join(p.lines[-n:]) for p in pair.procs)


@pytest.fixture
def start_pair(tmp_path):
    """``start_pair(name)``: a started pair (no wind, seed 1) with its truth CSV in tmp_path.

    Every pair is stopped at teardown (both process groups, SIGTERM then SIGKILL), and the
    processes' last output lines are printed (pytest shows them when the test failed).
    """
    pairs: list[SitlPair] = []

    def start(name: str) -> SitlPair:
        pair = SitlPair(wind="none", seed=1, speed="max", feedback="ekf", params_values={},
                        truth_log=tmp_path / f"{name}-truth.csv")
        pairs.append(pair)
        return pair.start()

    try:
        yield start
    finally:
        for pair in pairs:
            pair.stop()
            print(_tails(pair))


@pytest.fixture
def user_params_untouched():
    """Asserts after the test that the user's parameter values file was not written."""
    before = DEFAULT_VALUES_PATH.read_bytes() if DEFAULT_VALUES_PATH.exists() else None
    yield
    after = DEFAULT_VALUES_PATH.read_bytes() if DEFAULT_VALUES_PATH.exists() else None
    assert after == before, f"{DEFAULT_VALUES_PATH} was modified by the flight"


def fly_case_scored(pair: SitlPair, case: str, plan: FlightPlan, *, params: dict[str, float] | None = None,
                    duration_s: float | None = None) -> Score:
    """Flight card: connect, set ``params`` over MAVLink (each echoed back), fly ``case``
    (:func:`gcs_scripts.flight.plan.fly_case`), stop the pair at once (a pair left running keeps
    stepping at --speed max and eats the CPU); the path phase's score against the truth CSV."""
    trajectory = make_trajectory(case, (0.0, 0.0, plan.hover_height_m), duration_s=duration_s)
    v = client.connect(pair.api_connect, timeout_s=CONNECT_TIMEOUT_S, progress=None)
    try:
        for name, value in (params or {}).items():
            assert v.set_param(name, value) == pytest.approx(value, rel=1e-6)
            assert v.get_param(name) == pytest.approx(value, rel=1e-6)
        times = fly_case(v, trajectory, plan, timeout_s=WAIT_TIMEOUT_S)
    finally:
        v.close()
        pair.stop()  # also closes the truth log
    record, source = score_source(TelemetryRecorder(), times, trajectory, pair.truth_log, case)
    assert source == "truth-csv", f"scored against {source}, not the plant's ground truth"
    return score_flight(record)


# --- paper Test 1 and Test 2 -------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("wind", ["none", "paper"], ids=["test1-no-wind", "test2-paper-wind"])
def test_navig8_fly_paper_over_udp_with_the_ekf_beats_paper_table4(wind, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # navig8 fly keeps its scratch output under ./out
    result_path, plots_dir = tmp_path / "paper.json", tmp_path / "plots"
    rc = navig8.main(["fly", "paper", "--wind", wind, "--seed", "1", "--feedback", "ekf", "--speed", "max",
                      "--json", str(result_path), "--plots", str(plots_dir)])
    out, err = capsys.readouterr()
    print(out)
    assert rc == 0, f"navig8 fly paper failed: {err}"
    assert "scored against" not in err, err  # the plant's truth CSV, not forwarded telemetry
    assert "RMSE over 15001 samples" in out  # the whole 150 s path at 100 Hz, nothing else

    result = json.loads(result_path.read_text())
    assert (result["case"], result["transport"], result["feedback"], result["wind"], result["seed"]) == (
        "paper", "udp", "ekf", wind, 1)
    assert result["sim_time_s"] > 150.0
    rmse = result["rmse"]
    over = {k: (rmse[k], ref) for k, ref in PAPER_TABLE4_RMSE.items() if not rmse[k] <= ref}
    assert not over, (f"path phase (150 s, scored against truth): RMSE above paper Table 4 {over}; "
                      f"RMSE {rmse}, max |error| {result['max_abs_error']}")

    expected = {"fig05_position.png", "fig06_attitude.png", "fig07_path3d.png", "fig12_errors.png",
                "fig09_wind.png", "fig11_wind_forces.png", "actuators.png"}
    written = {p.name: p for p in plots_dir.glob("*.png")}
    assert expected <= set(written), f"plots missing: {sorted(expected - set(written))}"
    for p in written.values():
        assert p.read_bytes()[:8] == PNG_MAGIC and p.stat().st_size > 10_000, p


# --- a mission ---------------------------------------------------------------------------------

MISSION_YAML = """\
items:
  - {cmd: takeoff, alt: 3}
  - {cmd: waypoint, frame: local, north: 4, east: 0, alt: 3, radius: 0.3}
  - {cmd: waypoint, frame: local, north: 4, east: -3, alt: 4, radius: 0.3}
  - {cmd: land}
"""
#: The waypoints above in the paper's W frame (x north, y west, z up) [m], and their radius.
WAYPOINTS_W = np.array([[4.0, 0.0, 3.0], [4.0, 3.0, 4.0]])
WAYPOINT_RADIUS_M = 0.3
#: Slack on the truth's closest approach: the autopilot judges "reached" on its estimate [m].
ESTIMATE_SLACK_M = 0.1


def test_a_mission_uploaded_over_udp_is_flown_item_by_item_and_lands_disarmed(start_pair, tmp_path):
    pair = start_pair("mission")
    plan_file = tmp_path / "mission.yaml"
    plan_file.write_text(MISSION_YAML)
    items = load_items(str(plan_file))
    reached: list[int] = []

    def on_message(msg) -> None:
        if msg.get_type() == "MISSION_ITEM_REACHED" and (not reached or reached[-1] != msg.seq):
            reached.append(msg.seq)

    v = client.connect(pair.api_connect, timeout_s=CONNECT_TIMEOUT_S, progress=None)
    v.listeners.append(on_message)
    try:
        v.clear_mission(timeout_s=WAIT_TIMEOUT_S)
        v.upload_mission(items, timeout_s=WAIT_TIMEOUT_S)
        downloaded = v.download_mission(timeout_s=WAIT_TIMEOUT_S)
        assert len(downloaded) == len(items) and all(same_item(a, b) for a, b in zip(items, downloaded))
        arm_when_ready(v, WAIT_TIMEOUT_S)
        v.change_mode("MISSION", timeout_s=WAIT_TIMEOUT_S)
        v.wait(lambda: (v.pump(), list(reached))[1], lambda seen: len(items) - 1 in seen,
               timeout_s=WAIT_TIMEOUT_S * len(items), description=f"MISSION_ITEM_REACHED {len(items) - 1}")
        v.wait_landed(timeout_s=WAIT_TIMEOUT_S)
        v.wait_disarmed(timeout_s=WAIT_TIMEOUT_S)
        v.wait_vehicle_time(1.0, reason="the rotors to spin down (motor time constant 0.03 s)")
    finally:
        v.close()
    pair.stop()  # closes the truth log

    assert reached == list(range(len(items))), f"items reached {reached} of {len(items)}"
    truth = read_truth_log(pair.truth_log)
    for wp in WAYPOINTS_W:
        closest = float(np.min(np.linalg.norm(truth.pos_W - wp, axis=1)))
        assert closest <= WAYPOINT_RADIUS_M + ESTIMATE_SLACK_M, f"waypoint {wp}: closest {closest:.3f} m"
    final = truth.pos_W[-1]
    assert np.linalg.norm(final[:2] - WAYPOINTS_W[-1, :2]) <= WAYPOINT_RADIUS_M + ESTIMATE_SLACK_M, final
    assert abs(final[2]) < 0.05 and np.allclose(truth.vel_W[-1], 0.0, atol=0.05), (final, truth.vel_W[-1])
    # stopped: a first-order spin-down (tau 0.03 s) decays toward 0 without ever reaching it exactly
    assert np.all(np.abs(truth.actuators[-1, :3]) < 1e-3), f"rotors still turning: {truth.actuators[-1]}"


# --- a parameter edit that changes the flight ----------------------------------------------------
# The noise floor is measured by a repeat flight (with the setpoint-gated lockstep and commands
# deferred to planned times, the repeat is now bit-identical: scatter 0).

#: The gain edited and its value: the default (INDI) lateral law's damping (NI_LAT_INDI_D,
#: default 4.2 1/s with NI_LAT_INDI_P 9: damping 0.7) cut to 1.0 (damping 0.17), which leaves the
#: sidestep under-damped: it rings in y (in-process, y RMSE 0.0073 -> 0.079 m). (NI_LAT_Y_D, Table
#: 2's, is the paper NDI law's: it does not act under the default law.)
EDITED_GAIN = ("NI_LAT_INDI_D", 1.0)
#: How much the edit must move the y RMSE, in multiples of the run-to-run scatter of two flights
#: with the same seed and parameters, and at least (relative).
BEYOND_SCATTER = 10.0
MIN_RELATIVE_CHANGE = 0.5


def test_a_gain_set_over_mavlink_changes_the_flight_beyond_run_to_run_scatter(start_pair,
                                                                              user_params_untouched):
    name, value = EDITED_GAIN
    base = fly_case_scored(start_pair("base"), "sidestep", SHORT_PLAN, duration_s=SIDESTEP_S)
    repeat = fly_case_scored(start_pair("repeat"), "sidestep", SHORT_PLAN, duration_s=SIDESTEP_S)
    edited = fly_case_scored(start_pair("edited"), "sidestep", SHORT_PLAN, duration_s=SIDESTEP_S,
                             params={name: value})

    scatter = abs(repeat.rmse["y"] - base.rmse["y"])
    effect = edited.rmse["y"] - base.rmse["y"]
    summary = (f"y RMSE: base {base.rmse['y']:.5f}, repeat {repeat.rmse['y']:.5f}, "
               f"{name}={value:g} {edited.rmse['y']:.5f} m")
    print(summary)
    assert math.isfinite(effect) and effect > BEYOND_SCATTER * scatter, summary
    assert effect > MIN_RELATIVE_CHANGE * base.rmse["y"], summary
