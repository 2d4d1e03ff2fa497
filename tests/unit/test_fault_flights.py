"""Failures in flight, in process (design.md §3.9, §5.3): detected once, isolated, listed in
``faults``; a sensor noisier than its model is neither a failure nor a failsafe."""

import numpy as np
import pytest

from gcs_scripts.flight.inprocess import fly_in_process


def _fly(duration_s=8.0, **kw):
    return fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=duration_s, **kw)


@pytest.mark.parametrize("kind, within_s", [("garbage", 1.5), ("off", 0.6)])
def test_a_failed_magnetometer_is_isolated_and_the_flight_goes_on(kind, within_s):
    r = _fly(faults=[f"mag={kind}@3"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["instance"], f["type"], f["t_s"]) == ("mag", 1, kind, 3.0)
    assert 3.0 < f["detected_t_s"] <= 3.0 + within_s and f["action"].startswith("isolated")


@pytest.mark.parametrize("unit", ["mag", "baro"])
def test_a_plausibly_wrong_aiding_sensor_is_failed_not_fused_on_at_its_measured_scale(unit):
    """A field rotated 30 degrees or an altitude 5 m high (design.md §3.9) is no noise: its
    measured scale settles far past EKF_SNS_FAIL² (design.md §5.3). With the default at 50 the
    wrong magnetometer was fused on at that weight, pulled the heading, and the fix's
    rejections ended in the estimator failsafe and a fall (150 s paper path, at 94.8 s)."""
    r = _fly(duration_s=12.0, faults=[f"{unit}=wrong@3"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["type"]) == (unit, "wrong") and f["action"].startswith("isolated")
    assert 3.0 < f["detected_t_s"] <= 8.0


def test_ten_times_the_magnetometer_noise_is_no_failure_and_no_failsafe():
    r = _fly(sim_overrides=["sensors.mag_noise=0.03"])
    assert r.outcome == "ok" and r.faults == [] and r.outcome_detail["failsafes"] == []
    assert r.touchdown is None


def test_ten_times_the_magnetometer_noise_does_not_tilt_the_estimate():
    """Held unfused while its noise scale settles (design.md §5.3), the noisy magnetometer leaves
    the pitch tracking within 2x of the nominal flight's (it was 4.1x: fused at up to a hundred
    times its weight while the scale rose from 1, then at a scale 15x too large)."""
    def theta_rms(r):
        return float(np.sqrt(np.mean((r.euler[:, 1] - r.euler_d[:, 1]) ** 2)))

    noisy = _fly(sim_overrides=["sensors.mag_noise=0.03"])
    assert theta_rms(noisy) < 2.0 * theta_rms(_fly())


def test_a_lost_fix_is_detected_and_ends_in_the_estimator_failsafe_and_a_soft_landing():
    r = _fly(faults=["vio=off@3"])
    assert r.outcome == "failsafe:estimator_failure"
    (f,) = r.faults
    assert f["unit"] == "vio" and 3.0 < f["detected_t_s"] < 3.6 and "land" in f["action"]
    td = r.touchdown
    assert td is not None and td["t_s"] > 4.0 and -1.5 < td["vz_mps"] <= 0.0
    assert td["position"][2] <= 0.05


def test_a_jump_of_the_fix_is_re_anchored_and_the_true_path_flown():
    """A fix 1 m off from one sample to the next (design.md §3.9) while the IMU saw no such move is
    a move of the fix's frame (design.md §5.3): learnt as an offset and fused on, reported once;
    the true path is flown (before: the estimate reset onto the moved fix, the path flown 1 m
    off, x 36x nominal)."""
    def x_rms(r):
        return float(np.sqrt(np.mean((r.pos[:, 0] - r.pos_d[:, 0]) ** 2)))

    r = _fly(duration_s=10.0, faults=["vio=wrong@3"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == [] and r.touchdown is None
    (f,) = r.faults
    assert (f["unit"], f["type"], f["t_s"]) == ("vio", "wrong", 3.0)
    assert 3.0 < f["detected_t_s"] < 3.2 and f["action"].startswith("re-anchored")
    assert x_rms(r) < 2.0 * x_rms(_fly(duration_s=10.0))


def test_a_stuck_fix_is_failed_as_stuck_and_the_barometer_is_not_blamed():
    """A fix that repeats its sample (design.md §3.9) is failed as stuck and never reset to; the
    estimator failsafe lands on the barometer's height. Before, the estimate was reset onto the
    stuck fix every 0.6 s and the barometer, compared with it, failed as garbage (a false alarm),
    and the landing touched down at 2.7 m/s."""
    r = _fly(faults=["vio=stuck@3"])
    assert r.outcome == "failsafe:estimator_failure"
    (f,) = r.faults                                   # no false alarm: the fix alone
    assert (f["unit"], f["type"]) == ("vio", "stuck") and 3.0 < f["detected_t_s"] < 3.45   # not TIMEOUT
    td = r.touchdown
    assert td is not None and -1.5 < td["vz_mps"] <= 0.0


def test_a_lost_gyro_terminates_and_the_fall_is_recorded():
    r = _fly(faults=["gyro=off@3"])
    assert r.outcome.startswith("failsafe:") and r.outcome_detail["failsafes"][0]["action"] in ("disarm",
                                                                                               "terminate")
    assert r.faults[0]["unit"] == "gyro" and r.faults[0]["detected_t_s"] < 3.2
    assert r.touchdown is not None and r.touchdown["vz_mps"] < -5.0


def test_a_fault_that_the_flight_never_reaches_is_not_listed():
    assert _fly(duration_s=2.0, faults=["baro=garbage@50"]).faults == []


@pytest.mark.parametrize("motor", [1, 2, 3])
def test_a_stuck_rotor_speed_at_60_s_is_found_within_0_3_s_and_flown_on_its_blade_pitch(motor):
    r = _fly(duration_s=66.0, faults=[f"motor:{motor}=stuck@60"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert f["unit"] == "motor" and f["instance"] == motor and f["type"] == "stuck"
    assert 60.0 < f["detected_t_s"] <= 60.3 and "blade pitch" in f["action"]
    i = r.t > 60.0
    w = r.actuators[i, motor - 1]
    assert w.max() - w.min() < 1.0          # the speed stayed stuck ...
    pitch = r.pitch[:, motor - 1]
    assert np.ptp(pitch[i]) > 1e-4 and np.ptp(pitch[~i]) == 0.0   # ... and its pitch flew it


def test_a_stuck_tilt_at_60_s_is_found_and_landed_softly_by_the_actuator_failsafe():
    """A stuck tilt (design.md §5.4): the tilt held, its rotor's speed still allocated, x through
    the pitch attitude, and the actuator failsafe (COM_ACT_FAIL_ACT, land) takes it down softly."""
    r = _fly(duration_s=66.0, faults=["servo:1=stuck@60"])
    assert r.outcome == "failsafe:actuator_failure"
    assert r.outcome_detail["failsafes"][0]["action"] == "land" and "diverged" not in r.outcome_detail
    (f,) = r.faults
    assert (f["unit"], f["instance"], f["type"]) == ("servo", 1, "stuck") and 60.0 < f["detected_t_s"] <= 60.3
    td = r.touchdown
    assert td is not None and -1.5 < td["vz_mps"] <= 0.0 and td["position"][2] <= 0.05


@pytest.mark.parametrize("unit, kind", [("gyro", "garbage"), ("gyro", "stuck"), ("accel", "garbage"),
                                        ("accel", "stuck")])
def test_a_wrong_imu_is_found_and_never_flown_silently(unit, kind):
    """A stuck or garbage gyro / accelerometer (design.md §5.3): found by the plausibility test
    within 0.3 s, the right unit and cause blamed (no other), and the IMU treated as lost."""
    r = _fly(faults=[f"{unit}={kind}@3"])
    assert r.outcome == "failsafe:controller_failure"
    (f,) = r.faults
    assert (f["unit"], f["type"], f["t_s"]) == (unit, kind, 3.0) and 3.0 < f["detected_t_s"] <= 3.3


@pytest.mark.parametrize("unit, within_s", [("gyro", 1.0), ("accel", 0.7)])
def test_a_wrong_imu_bias_is_named_re_learnt_and_flown_through(unit, within_s):
    """A bias step (design.md §3.9: gyro 0.05 rad/s, accelerometer 0.5 m/s² per axis) is named by
    the bias-step test (design.md §5.3.1), its bias re-learnt, no aiding sensor blamed and no
    failsafe (before it: the fix rejected and reported, the estimator failsafe, a landing 5 and
    12 m from the path)."""
    r = _fly(duration_s=15.0, faults=[f"{unit}=wrong@5"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["type"], f["t_s"]) == (unit, "wrong", 5.0) and "re-learnt" in f["action"]
    assert 5.0 < f["detected_t_s"] <= 5.0 + within_s
    assert r.touchdown is None
    late = np.asarray(r.t) > 10.0               # 5 s after the step: back on the path
    assert np.max(np.abs(np.asarray(r.pos)[late] - np.asarray(r.pos_d)[late])) < 0.1


def test_a_stuck_magnetometer_is_isolated_within_0_3_s_and_the_flight_goes_on():
    r = _fly(faults=["mag=stuck@3"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["type"]) == ("mag", "stuck") and 3.0 < f["detected_t_s"] <= 3.3


def test_the_failsafe_landing_stops_the_rotors_when_the_land_detector_says_landed():
    """In process the actuator failsafe's landing is the commander's (design.md §7.1): AUTO.LAND's
    descent, then rotors off once the land detector (on the estimate) says landed. A stuck tilt
    5 s into the path: it touches down (before: it hovered a centimetre up on the profile's
    approach to z = 0 until it tipped over, no touchdown)."""
    r = _fly(duration_s=12.0, faults=["servo:1=stuck@5"])
    assert r.outcome == "failsafe:actuator_failure"
    td = r.touchdown
    assert td is not None and "landing" not in r.outcome_detail, r.outcome_detail
    assert 12.0 < td["t_s"] < 30.0 and -1.0 < td["vz_mps"] < 0.0


def test_a_dead_main_rotor_is_found_from_its_esc_and_the_flight_terminated():
    """Design §5.4: the rotor stops while commanded (the off test, 5 steps), it is reported and,
    beyond the airframe, the actuator failsafe terminates (COM_ACT_TERM): the fall is recorded."""
    r = _fly(duration_s=6.0, faults=["motor:1=off@3"])
    assert r.outcome == "failsafe:actuator_failure"
    assert r.outcome_detail["failsafes"][0]["action"] == "terminate"
    (f,) = r.faults
    assert (f["unit"], f["instance"], f["type"]) == ("motor", 1, "off") and 3.0 < f["detected_t_s"] <= 3.1
    assert f["action"] == "beyond the airframe: failsafe actuator_failure: terminate"
    td = r.touchdown
    assert td is not None and td["vz_mps"] < -5.0 and 0.0 <= td["tilt_deg"] <= 180.0


def test_a_wrong_rotor_speed_is_found_and_flown_on_its_pitch_with_its_gain_taken_out():
    """Design §5.4: a rotor settling at 0.9 of its command is wrong (its fitted gain), flown on its
    blade pitch, its speed commanded 1/k of the wanted one, so it holds where it is."""
    r = _fly(duration_s=8.0, faults=["motor:1=wrong@3"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["type"]) == ("motor", "wrong") and 3.0 < f["detected_t_s"] <= 3.3
    assert "blade pitch" in f["action"] and "fitted error" in f["action"]
    i = r.t > 4.0
    w = r.actuators[i, 0]
    assert w.max() - w.min() < 5.0           # held (it would fall by 10 % per time constant)


def _rmse(r):
    return np.sqrt(np.mean((np.asarray(r.pos) - np.asarray(r.pos_d)) ** 2, axis=0))


def test_a_slow_tilt_is_found_by_its_response_ratio_and_flown_on_with_its_lag_led_out():
    """Design §5.4: a tilt ten times slower than its model is found from its servo telemetry
    within a second and flown on (no failsafe), commanded k = g / ĝ times as far from where it
    is as the allocation wants it, so it moves as a healthy one: the path within 1.05x of the
    nominal flight on every axis (undetected it flew at up to 1.8x in θ)."""
    nominal = _rmse(_fly(duration_s=10.0))
    r = _fly(duration_s=10.0, faults=["servo:1=slow@3"])
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["instance"], f["type"]) == ("servo", 1, "slow") and 3.0 < f["detected_t_s"] <= 4.0
    assert "lag taken out" in f["action"]
    assert np.all(_rmse(r) <= 1.05 * nominal + 1e-4)


@pytest.mark.parametrize("mode, found", [(0, False), (1, True)])
def test_a_stuck_pitch_is_silent_where_it_is_held_and_flown_on_its_speed_where_it_moves(mode, found):
    """Design §5.4: in NI_ALLOC_MODE 0 the pitches are held at β0, so a pitch stuck there is
    harmless and nothing is reported (no false alarm); in mode 1 the allocation moves it, it is
    found stuck within a second and flown on its rotor speed, the path as in the mode's nominal."""
    nominal = _rmse(_fly(duration_s=10.0, param_overrides={"NI_ALLOC_MODE": mode}))
    r = _fly(duration_s=10.0, faults=["blade:1=stuck@3"], param_overrides={"NI_ALLOC_MODE": mode})
    assert r.outcome == "ok" and r.outcome_detail["failsafes"] == []
    (f,) = r.faults
    assert (f["unit"], f["instance"], f["type"], f["t_s"]) == ("blade", 1, "stuck", 3.0)
    if not found:
        assert f["detected_t_s"] is None and f["action"] == "none"
    else:
        assert 3.0 < f["detected_t_s"] <= 4.0 and "rotor speed" in f["action"]
        i = r.t > 3.0
        assert np.ptp(r.pitch[i, 0]) < 1e-6          # it stayed stuck, and the speed flew it
    assert np.all(_rmse(r) <= 1.05 * nominal + 1e-4)


def test_in_mode_0_a_stuck_pitch_is_found_once_a_stuck_rotor_speed_is_flown_on_it():
    """Design §5.4: the tail's pitch stuck at β0 is silent in NI_ALLOC_MODE 0 until its rotor's
    speed sticks too; flown on its pitch, the pitch's command moves and it is found stuck."""
    r = _fly(duration_s=10.0, faults=["blade:2=stuck@3", "motor:2=stuck@5"])
    assert r.outcome == "ok"
    got = {(f["unit"], f["instance"]): f for f in r.faults}
    assert set(got) == {("blade", 2), ("motor", 2)}
    assert 5.0 < got[("motor", 2)]["detected_t_s"] <= 5.3
    assert 5.0 < got[("blade", 2)]["detected_t_s"] <= 7.0
