"""Measured actuator feedback over MAVLink (design.md §4.2, §6.1): the plant's ESC and servo
telemetry reaches the INDI loops of the autopilot process, and without it they fall back to
the model and say so."""

from __future__ import annotations

import pytest
import yaml
from test_autopilot_e2e import land_and_disarm, take_off, wait_statustext

from autopilot.model.sim_config import DEFAULT_SIM_PATH
from gcs_scripts.client.vehicle import Vehicle

pytestmark = pytest.mark.e2e


def act_meas(v: Vehicle, timeout_s: float = 5.0) -> float:
    """The next NAMED_VALUE_FLOAT ``act_meas`` (1: INDI on the measured actuators)."""
    m = v.wait_message("NAMED_VALUE_FLOAT", timeout_s=timeout_s,
                       condition=lambda m: m.name.rstrip("\x00") == "act_meas")
    return m.value


def test_a_hover_flies_on_the_measured_actuators(start_pair):
    pair = start_pair(params={"NI_ACT_FB": 1})
    v = pair.connect()
    take_off(v, 2.0)
    v.wait_altitude(1.9, 2.1, hold_s=3.0, timeout_s=20)
    assert act_meas(v) == 1.0
    assert not any("Actuator feedback stale" in t for t in v.statustexts)
    land_and_disarm(v)


def test_without_actuator_telemetry_the_loops_fall_back_to_the_model_and_say_so(start_pair, tmp_path):
    sim = yaml.safe_load(DEFAULT_SIM_PATH.read_text())
    sim["actuator_sensors"]["enabled"]["value"] = False
    path = tmp_path / "sim-no-telemetry.yaml"
    path.write_text(yaml.safe_dump(sim))
    pair = start_pair(params={"NI_ACT_FB": 1}, sitl_args=["--sim", str(path)])
    v = pair.connect()
    take_off(v, 2.0)
    wait_statustext(v, "Actuator feedback stale")
    v.wait_altitude(1.9, 2.1, hold_s=2.0, timeout_s=20)
    assert act_meas(v) == 0.0
    land_and_disarm(v)
