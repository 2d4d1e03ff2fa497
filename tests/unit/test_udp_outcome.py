"""A UDP flight's failsafes, faults and touchdown from what the ground station saw
(gcs_scripts.flight.udp_outcome, autopilot.fault_log.fault_from_text; design.md §7.1)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.control.actuator_faults import ACTUATOR_UNITS
from autopilot.fault_log import FaultLog, fault_from_text
from gcs_scripts.flight.udp_outcome import (
    ROTOR_TERMINATE_TEXT,
    TERMINATE_TEXT,
    failsafe_entries,
    touchdown_from_trace,
    udp_faults,
)
from sitl.faults import parse_fault


def every_detection() -> list:
    """Every text the fault log can say: each sensor with each cause, each actuator stuck and off,
    a re-anchored fix."""
    out = []
    for unit in ("mag", "baro", "vio", "gyro", "accel"):
        for cause in ("off", "garbage", "stuck"):
            log = FaultLog()
            out += log.update(5, [], False, unit, cause) if unit in ("gyro", "accel") else (
                log.update(5, [(unit, cause, 5)], False, None) if unit != "vio" or cause == "stuck"
                else log.update(5, [], True, None))
    out += FaultLog().update(5, [], False, None, reanchors=[(5, (1.0, 0.0, 0.0), False)])
    for unit, inst in ACTUATOR_UNITS:
        for kind in ("stuck", "off"):
            out.append(FaultLog().add_actuator(unit, inst, kind, 5))
    return out


@pytest.mark.parametrize("fault", every_detection(), ids=lambda f: f.text)
def test_every_failure_statustext_reads_back_as_the_fault_log_wrote_it(fault):
    assert fault_from_text(fault.text) == (fault.unit, fault.instance, fault.type, fault.action)


@pytest.mark.parametrize("text", ["", "Mag #0 fail", "Foo #0 fail: TIMEOUT!", "Motor 2 failure",
                                  "Failsafe: Actuator failure - land", "Rotor 1 failure: stuck, x"])
def test_other_texts_are_no_failure(text):
    assert fault_from_text(text) is None


def test_failsafes_carry_their_vehicle_time_and_action_and_a_termination_replaces_the_land():
    log = [(1000, "Servo 1 failure: stuck, flying around it"), (1010, "Failsafe: Actuator failure - land"),
           (None, "Failsafe: Estimator failure - land"), (2000, TERMINATE_TEXT), (2500, "Mode Land")]
    assert failsafe_entries(log) == [{"kind": "actuator_failure", "t_s": 1.01, "action": "land"},
                                     {"kind": "estimator_failure", "t_s": None, "action": "terminate"}]


def test_a_dead_rotors_termination_replaces_the_actuator_failsafes_land_and_the_crash_is_cut():
    """design.md §5.4: "rotor lost - terminate" follows the actuator failsafe's own text and is
    its action; what the estimator says after the touchdown (the fall) is not the flight's fault,
    as the in-process flight ends at its touchdown."""
    specs = parse_fault("motor:1=off@45")
    log = [(45050, "Motor 1 failure: no response, terminating"), (45050, "Failsafe: Actuator failure - land"),
           (45060, ROTOR_TERMINATE_TEXT), (46600, "Vision #0 fail: TIMEOUT!"),
           (47900, "Failsafe: Estimator failure - none")]
    fs = failsafe_entries(log)
    assert fs[0] == {"kind": "actuator_failure", "t_s": 45.05, "action": "terminate"}
    got = udp_faults(specs, log, fs, t_end_s=60.0, touchdown_s=46.09)
    assert [(f["unit"], f["type"], f["action"]) for f in got] == [
        ("motor", "off", "beyond the airframe: failsafe actuator_failure: terminate")]
    assert len(udp_faults(specs, log, fs, t_end_s=60.0)) == 2   # without the touchdown: listed


def test_faults_match_injections_by_unit_and_instance_and_keep_false_alarms():
    specs = parse_fault("servo:1=stuck@45") + parse_fault("vio=off@50") + parse_fault("mag=off@200")
    log = [(45100, "Servo 1 failure: stuck, flying around it"), (45110, "Failsafe: Actuator failure - land"),
           (45200, "Servo 1 failure: stuck, flying around it"),   # said twice: counted once
           (46000, "Baro #0 fail: ERR DNST!"), (50490, "Vision #0 fail: TIMEOUT!")]
    fs = failsafe_entries(log)
    got = udp_faults(specs, log, fs, t_end_s=60.0)   # mag=off@200 never started
    assert got == [
        {"unit": "servo", "instance": 1, "type": "stuck", "t_s": 45.0, "detected_t_s": pytest.approx(45.1),
         "action": fault_from_text(log[0][1])[3]},
        {"unit": "vio", "instance": 1, "type": "off", "t_s": 50.0, "detected_t_s": pytest.approx(50.49),
         "action": "failsafe actuator_failure: land"},
        {"unit": "baro", "instance": 1, "type": "garbage", "t_s": None, "detected_t_s": pytest.approx(46.0),
         "action": "isolated: no longer fused"},
    ]
    assert udp_faults(specs, [], [], None)[2]["detected_t_s"] is None  # all started, none found


class Trace:
    def __init__(self, t, z, vz):
        self.time_s = np.asarray(t, dtype=float)
        self.pos_W = np.column_stack([np.ones_like(self.time_s), 2 * np.ones_like(self.time_s), z])
        self.vel_W = np.column_stack([np.zeros_like(self.time_s), np.zeros_like(self.time_s), vz])


def test_the_touchdown_is_the_first_contact_after_the_path_started_with_the_speed_before_it():
    t = np.arange(0.0, 11.0, 0.01)
    z = np.where(t < 1.0, -1e-4, np.where(t < 8.0, 5.0, 5.0 - 2.0 * (t - 8.0)))  # rests, flies, comes down
    vz = np.where(t >= 8.0, -2.0, 0.0)
    td = touchdown_from_trace(Trace(t, z, vz), 0.0, 2.0)
    assert td["t_s"] == pytest.approx(10.5, abs=0.011) and td["vz_mps"] == -2.0
    assert td["position"][:2] == [1.0, 2.0] and td["position"][2] <= 0.0
    assert touchdown_from_trace(Trace(t, z, vz), 0.0, None) == td    # no path: after the first 1 m
    up = t < 10.0
    assert touchdown_from_trace(Trace(t[up], z[up], vz[up]), 0.0, 2.0) is None  # still in the air
    assert touchdown_from_trace(Trace(t[:50], z[:50], vz[:50]), 0.0, None) is None  # never took off


def test_the_udp_touchdown_is_the_lowest_foots_contact_as_in_process():
    """design.md §7.1: the same contact as the in-process landing (failsafe_landing.foot_reach):
    a vehicle rolled 10 degrees touches with its low foot before its centre is down to the gear
    height, and the tilt there is recorded."""
    from gcs_scripts.flight.failsafe_landing import foot_reach

    t = np.arange(0.0, 11.0, 0.01)
    z = np.where(t < 8.0, 5.0, 5.0 - 2.0 * (t - 8.0))
    vz = np.where(t >= 8.0, -2.0, 0.0)
    tr = Trace(t, z, vz)
    phi = np.radians(10.0)
    tr.q_WB = np.tile([np.cos(phi / 2), np.sin(phi / 2), 0.0, 0.0], (len(t), 1))
    td = touchdown_from_trace(tr, 0.1, 2.0, 0.15, 0.15)
    reach = foot_reach(tr.q_WB[0], 0.1, 0.15, 0.15)
    assert reach > 0.1 + 0.02                                   # the low foot reaches further down
    assert td["t_s"] == pytest.approx(8.0 + (5.0 - reach) / 2.0, abs=0.011)
    assert td["tilt_deg"] == pytest.approx(10.0, abs=1e-6)
    level = touchdown_from_trace(Trace(t, z, vz), 0.1, 2.0, 0.15, 0.15)
    assert level["t_s"] > td["t_s"] and level["tilt_deg"] == 0.0
