"""IMU plausibility (design.md §5.3): a stuck or garbage gyro / accelerometer is found with
persistence, a healthy noisy one never."""

import numpy as np
import pytest

from autopilot.estimation.imu_check import ImuPlausibility


def _healthy(n, rng, flying=True, chk=None):
    chk = chk or ImuPlausibility()
    for k in range(n):
        g = 0.5 * np.sin(0.01 * k) + rng.normal(0, 0.003, 3)
        a = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.03, 3)
        chk.update(k * 10_000, g, a, flying)
    return chk


def test_a_healthy_noisy_imu_is_never_flagged():
    assert _healthy(20_000, np.random.default_rng(1)).failed == {}


def test_a_constant_sample_on_the_ground_is_not_stuck_but_in_flight_it_is():
    chk = ImuPlausibility(n_stuck=20)
    for k in range(100):
        chk.update(k * 10_000, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), flying=False)
    assert chk.failed == {}
    for k in range(100, 121):
        chk.update(k * 10_000, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), flying=True)
    assert chk.failed == {"gyro": ("stuck", 1_190_000), "accel": ("stuck", 1_190_000)}


@pytest.mark.parametrize("part, half", [("gyro", 10.0), ("accel", 50.0)])
def test_garbage_is_found_within_a_few_samples_and_stays_failed(part, half):
    rng = np.random.default_rng(2)
    chk = _healthy(500, rng)
    for k in range(500, 520):
        g = rng.uniform(-half, half, 3) if part == "gyro" else rng.normal(0, 0.003, 3)
        a = (rng.uniform(-half, half, 3) if part == "accel"
             else np.array([0, 0, 9.81]) + rng.normal(0, 0.03, 3))
        chk.update(k * 10_000, g, a, True)
    assert list(chk.failed) == [part] and chk.failed[part][0] == "garbage"
    assert chk.failed[part][1] <= 510 * 10_000


def test_one_wild_sample_is_no_failure_and_bad_settings_are_refused():
    chk = _healthy(100, np.random.default_rng(3))
    chk.update(1_000_000, (8.0, 0.0, 0.0), (0.0, 0.0, 9.81), True)
    chk.update(1_010_000, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), True)
    _healthy(200, np.random.default_rng(4), chk=chk)
    assert chk.failed == {}
    with pytest.raises(ValueError):
        ImuPlausibility(n_stuck=1)


def test_the_same_frame_fed_again_is_ignored():
    chk = ImuPlausibility(n_stuck=3)
    for _ in range(10):
        chk.update(1_000, (0.1, 0.0, 0.0), (0.0, 0.0, 9.81), True)
    assert chk.failed == {}


def test_an_aiding_sensor_repeating_its_sample_bit_for_bit_is_failed_as_stuck():
    from autopilot.estimation.isolation import SensorConsistency
    iso = SensorConsistency(3, n_stuck=5)
    rng = np.random.default_rng(5)
    for k in range(200):
        iso.observe_value(tuple(rng.normal(0, 0.003, 3).tolist()), k)
    assert not iso.failed
    for k in range(200, 206):
        iso.observe_value((0.2, 0.0, -0.4), k)
    assert iso.failed and iso.cause == "stuck" and iso.failed_us == 205


#: A touchdown as the autopilot's IMU saw it (UDP, `navig8 fly paper --wind paper --fault
#: servo:3=stuck@100`, the actuator failsafe's landing: sensor_combined of its ULog, FRD, 100 Hz,
#: 111.05-111.20 s): the stiff contact's shock (-42, then -60 m/s² on a bounce) and the tip.
TOUCHDOWN_ACCEL = [(0.02, -0.03, -0.51), (0.04, -0.01, -0.33), (0.01, 0.02, -0.12), (6.24, 1.63, -41.97),
                   (0.28, 0.35, -3.95), (-0.63, 0.22, -4.08), (-0.85, 0.1, -5.48), (-0.75, 0.14, -60.41),
                   (0.01, 0.04, -0.45), (-0.03, 0.04, -7.64), (0.02, 0.03, -13.09), (-0.0, 0.01, -9.49),
                   (-0.05, 0.05, -9.77), (-0.02, 0.04, -9.79), (0.05, 0.06, -9.88), (-0.08, 0.04, -9.83)]
TOUCHDOWN_GYRO = [(0.014, -0.018, -0.017), (0.012, -0.018, -0.021), (0.01, -0.022, -0.024),
                  (-0.242, -2.118, -0.031), (0.025, -2.325, -0.015), (0.003, -2.525, -0.011),
                  (-0.01, -2.798, -0.01), (-0.016, 0.15, -0.009), (-0.006, 0.174, -0.011),
                  (-0.008, 0.235, -0.012), (-0.006, -0.04, -0.006), (-0.011, -0.015, -0.009),
                  (-0.004, -0.004, -0.002), (-0.002, -0.003, -0.01), (-0.002, -0.004, -0.012),
                  (-0.006, -0.007, -0.011)]


def _touchdown(chk):
    rng = np.random.default_rng(6)
    _healthy(300, rng, chk=chk)
    for k, (g, a) in enumerate(zip(TOUCHDOWN_GYRO, TOUCHDOWN_ACCEL, strict=True)):
        chk.update((300 + k) * 10_000, np.array(g) + rng.normal(0, 0.003, 3),
                   np.array(a) + rng.normal(0, 0.03, 3), True)
    for k in range(316, 400):  # on the ground
        chk.update(k * 10_000, rng.normal(0, 0.003, 3), np.array([0.0, 0.0, -9.81]) + rng.normal(0, 0.03, 3),
                   False)
    return chk


def test_a_touchdown_shock_is_no_garbage_with_the_default_count_it_was_with_three():
    assert _touchdown(ImuPlausibility()).failed == {}
    assert _touchdown(ImuPlausibility(n_jump=3)).failed == {"accel": ("garbage", 308 * 10_000)}


def test_the_flight_core_takes_the_imu_check_and_the_stuck_tilt_weight_from_the_parameters():
    from autopilot.core import FlightCore
    from autopilot.model.airframe import Airframe
    from autopilot.params.store import ParamStore

    params = ParamStore.load(values_path=None, persist=False)
    core = FlightCore(Airframe.from_yaml(), params, np.array([0.2, 0.0, -0.4]), 0.01)
    chk = core.imu_check
    assert (chk.n_stuck, chk._jump, chk.n_jump) == (20, {"gyro": 3.0, "accel": 30.0}, 6.0)
    assert core.controller.allocator._w_x_tilt == pytest.approx(0.05, rel=1e-6)  # float32, as on the wire
    for name, value in (("EKF_IMU_STK_N", 7), ("EKF_IMU_GJMP", 2.0), ("EKF_IMU_AJMP", 40.0),
                        ("EKF_IMU_JMP_N", 4), ("NI_AL_W_XTILT", 0.5)):
        params.set(name, value)
    core = FlightCore(Airframe.from_yaml(), params, np.array([0.2, 0.0, -0.4]), 0.01)
    chk = core.imu_check
    assert (chk.n_stuck, chk._jump, chk.n_jump) == (7, {"gyro": 2.0, "accel": 40.0}, 4.0)
    assert core.controller.allocator._w_x_tilt == pytest.approx(0.5, rel=1e-6)
    # set in flight: applies at the next step, the test's state (a count under way) kept
    chk._jumps["accel"] = 2.0
    params.set("EKF_IMU_JMP_N", 9)
    core._refresh_gains()
    assert core.imu_check is chk and chk.n_jump == 9.0 and chk._jumps["accel"] == 2.0
    with pytest.raises(ValueError):
        chk.configure(1, 3.0, 30.0, 6.0)
    assert chk.n_stuck == 7   # refused: nothing changed


def test_a_slow_gyro_one_sample_in_five_is_failed_as_slow_one_lost_in_ten_is_not():
    rng = np.random.default_rng(3)
    nan3 = np.full(3, np.nan)
    chk, ok = ImuPlausibility(), ImuPlausibility()
    for k in range(2000):
        g = 0.5 * np.sin(0.01 * k) + rng.normal(0, 0.003, 3)
        a = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.03, 3)
        chk.update(k * 10_000, g if k % 5 == 0 else nan3, a, True)
        ok.update(k * 10_000, g if k % 10 else nan3, a, True)
    assert chk.failed == {"gyro": ("slow", chk.failed["gyro"][1])}
    assert chk.failed["gyro"][1] <= 13 * 10_000         # within 13 samples
    assert ok.failed == {}
    grounded = ImuPlausibility()
    for k in range(100):
        grounded.update(k * 10_000, nan3, (0.0, 0.0, 9.81), False)
    assert grounded.failed == {}
