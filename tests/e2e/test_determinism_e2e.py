"""Determinism of the two-process flight: the same flight at any simulation speed (design.md §6.1, §6.2).

The ground-station script (:func:`gcs_scripts.flight.cases.run_case`) flies the paper path twice over
UDP in lockstep, EKF in the loop, paper wind, the same seed: once at ``--speed max`` and once
paced at a few times real time. Simulation time comes only from the plant's step counter and
the script's setpoints carry the ``time_boot_ms`` at which they apply, scheduled ahead of the
vehicle clock, so nothing the wall clock decides (machine load, pacing, when a datagram
arrives) may reach the flight: the plant's ground-truth logs must be bit-identical, row by
row (the CSV holds every float64 by ``repr``), over every step both runs simulated.

Why 20 s of path and not 150 s: a wall-clock dependency shows at the step where it acts and
the flight never re-converges to the bit, so a divergence appears within the first steps of
the phase that has it. 20 s of path keeps every phase of the flight in the comparison (on the
ground, arming, takeoff, OFFBOARD entry, the transfer to the path start, the settle, the path
with its yaw and pitch motion, the landing and the auto-disarm: about 65 s of vehicle time,
6 500 steps), while the pair of flights stays around a minute of wall time (the paced one is
the slow one); the full 150 s path is flown by tests/e2e/test_flights_e2e.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs_scripts.flight.cases import run_case
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.plan import FlightPlan
from sitl.truthlog import COLUMNS

pytestmark = pytest.mark.e2e

#: Path time flown [s] (see the module docstring).
PATH_S = 20.0
#: The paced run's real-time factor: below what this 2-core machine reaches with the pair at a
#: load average of 5 (about 6x, bench/loop.py), so the pacing normally sleeps.
PACED_SPEED = "3"
SEED = 1
WIND = "paper"
#: Vehicle seconds any single wait of the flight card may take.
WAIT_TIMEOUT_S = 60.0
_OMEGA1 = COLUMNS.index("omega1")


def _fly(tmp_path: Path, speed: str):
    """The paper path at ``speed``; (the script's result, the truth log's rows, process tails)."""
    truth = tmp_path / f"truth-speed-{speed}.csv"
    pair = SitlPair(wind=WIND, seed=SEED, speed=speed, feedback="ekf", params_values={}, truth_log=truth)
    try:
        with pair:
            result = run_case("paper", connect_str=pair.api_connect, timeout_s=WAIT_TIMEOUT_S,
                              plan=FlightPlan(), truth_csv=str(truth), duration_s=PATH_S, progress=None)
    finally:
        tails = "\n".join(f"--- {p.name} (speed {speed}):\n" + "\n".join(p.lines[-8:]) for p in pair.procs)
        print(tails)
    rows = truth.read_text().splitlines()
    assert rows[0] == ",".join(COLUMNS)
    return result, rows[1:]


def _first_spin_s(rows: list[str]) -> float | None:
    """Simulation time of the first step with the main rotor turning (the arming) [s]."""
    for row in rows:
        f = row.split(",")
        if float(f[_OMEGA1]) != 0.0:
            return float(f[0])
    return None


def _phase(t_s: float, result) -> str:
    t = result.times
    if t_s * 1000.0 < t.offboard_ms:
        return "before OFFBOARD (on the ground, arming, takeoff)"
    if t_s * 1000.0 < t.path_start_ms:
        return "OFFBOARD, transfer to the path start and settle"
    if t_s * 1000.0 <= t.path_end_ms:
        return "the path"
    return "after the path (landing)"


def test_the_paper_flight_is_bit_identical_at_max_speed_and_paced(tmp_path):
    fast, fast_rows = _fly(tmp_path, "max")
    paced, paced_rows = _fly(tmp_path, PACED_SPEED)
    # the two runs' wall timing differs whatever the load (when the machine cannot reach the
    # paced factor, the pacing only re-bases); printed, not asserted
    print(f"max: {fast.sim_time_s:.2f} s simulated in {fast.wall_time_s:.1f} s wall; "
          f"paced {PACED_SPEED}x: {paced.sim_time_s:.2f} s in {paced.wall_time_s:.1f} s")

    common = min(len(fast_rows), len(paced_rows))
    path_end_row = int(max(fast.times.path_end_ms, paced.times.path_end_ms) // 10)
    assert common > path_end_row, "a truth log stops before the end of the path"
    first_diff = next((k for k in range(common) if fast_rows[k] != paced_rows[k]), None)
    if first_diff is not None:
        a, b = fast_rows[first_diff].split(","), paced_rows[first_diff].split(",")
        t_s = float(a[0])
        cols = [c for c, x, y in zip(COLUMNS, a, b) if x != y]
        pytest.fail(
            f"ground truth differs from step {first_diff} (t = {t_s:.3f} s, during {_phase(t_s, fast)}) "
            f"of {common} common steps; columns {cols[:8]}; rotors first turn at t = "
            f"{_first_spin_s(fast_rows)} s at max speed and {_first_spin_s(paced_rows)} s paced; "
            f"phase times (vehicle ms) max {fast.times}, paced {paced.times}"
        )
    assert fast.times == paced.times
    assert fast.score.rmse == paced.score.rmse
