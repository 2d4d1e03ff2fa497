"""Plant: link stepping, time stamps, determinism, hover at trim, wind, read-outs (sitl.plant)."""

import dataclasses

import numpy as np
import pytest

from autopilot.model.airframe import Airframe, ConfigError
from autopilot.model.datatypes import ActuatorCommand, ImuSample
from autopilot.model.sim_config import load_sim_config
from sitl.plant import Plant

AF = Airframe.from_yaml()
CFG = load_sim_config()


class NoWind:
    def update(self, t_s, pos_W, vel_W, R_WB):
        return np.zeros(3), np.zeros(3)


class ConstantWind:
    def __init__(self, force_B):
        self.force_B = np.asarray(force_B, float)

    def update(self, t_s, pos_W, vel_W, R_WB):
        return self.force_B, np.array([1.0, 2.0, 0.0])


class SeededGusts:
    """A seeded random body force, to test that the same seed gives the same flight."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def update(self, t_s, pos_W, vel_W, R_WB):
        return self.rng.normal(scale=0.5, size=3), np.zeros(3)


class IdealImu:
    def __init__(self):
        self.calls = 0

    def measure(self, time_us, truth, specific_force_B):
        self.calls += 1
        return ImuSample(time_us, truth.omega_B.copy(), specific_force_B.copy()), None, None, None, None


def make_plant(wind=None, backend="numba"):
    return Plant(AF, CFG, wind or NoWind(), IdealImu(), backend=backend)


def test_time_advances_by_exactly_one_link_step_per_step():
    plant = make_plant()
    assert plant.step_us == 10_000 and plant.n_substeps == 10 and plant.frame().time_us == 0
    cmd = ActuatorCommand(0, 0.3, 0.0, 0.3, 0.0, 0.0, True)
    for k in range(1, 51):
        f = plant.step(cmd)
        assert f.time_us == plant.time_us == k * 10_000 == f.imu.time_us == f.truth.time_us


def test_frame_is_measured_once_per_time_stamp():
    plant = make_plant()
    assert plant.frame() is plant.frame()
    assert plant.sensors.calls == 1


def test_plant_at_the_full_plant_trim_hovers_in_place():
    plant = make_plant()
    trim = plant.hover_trim(theta=0.3, psi=0.4)
    plant.reset(plant.hover_trim_state([1.0, -2.0, 3.0], theta=0.3, psi=0.4))
    for _ in range(100):  # 1 s
        f = plant.step(trim.command)
    assert np.linalg.norm(f.truth.pos_W - [1.0, -2.0, 3.0]) < 1e-8
    assert np.linalg.norm(f.truth.omega_B) < 1e-8 and np.linalg.norm(f.truth.accel_W) < 1e-8


def test_same_seed_and_commands_give_bit_identical_truth():
    runs = []
    for _ in range(2):
        plant = make_plant(SeededGusts(123))
        trim = plant.hover_trim()
        plant.reset(plant.hover_trim_state([0.0, 0.0, 2.0]))
        out = []
        for k in range(100):
            c = dataclasses.replace(trim.command, w1=trim.command.w1 + 0.01 * np.sin(k / 3))
            t = plant.step(c).truth
            out.append(np.concatenate([t.pos_W, t.vel_W, t.q_WB, t.omega_B, t.accel_W]))
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


def test_numba_plant_matches_the_numpy_reference_plant():
    outs = []
    for backend in ("numba", "reference"):
        plant = make_plant(SeededGusts(5), backend=backend)
        trim = plant.hover_trim()
        plant.reset(plant.hover_trim_state([0.0, 0.0, 0.05]))
        for k in range(30):  # includes a touchdown: the hover point is 5 cm up with less thrust
            plant.step(dataclasses.replace(trim.command, w1=0.6, w3=0.6, a1=0.1 * np.sin(k)))
        outs.append((plant.truth, plant.actuator_state))
    (ta, aa), (tb, ab) = outs
    for name in ("pos_W", "vel_W", "q_WB", "omega_B", "accel_W"):
        assert np.allclose(getattr(ta, name), getattr(tb, name), rtol=1e-10, atol=1e-10), name
    assert np.allclose(dataclasses.astuple(aa), dataclasses.astuple(ab), rtol=1e-12)


def test_wind_force_is_held_over_the_step_and_reported():
    plant = make_plant(ConstantWind([1.0, 0.0, 0.0]))
    trim = plant.hover_trim()
    plant.reset(plant.hover_trim_state([0.0, 0.0, 5.0]))
    f = plant.step(trim.command)
    assert np.allclose(plant.wind_force_B, [1.0, 0.0, 0.0]) and np.allclose(plant.wind_velocity_W, [1, 2, 0])
    assert f.truth.accel_W[0] == pytest.approx(1.0 / AF.mass, rel=1e-6)
    assert f.imu.accel_B[0] == pytest.approx(1.0 / AF.mass, rel=1e-6)


def test_disarmed_plant_spins_down():
    plant = make_plant()
    trim = plant.hover_trim()
    plant.reset(plant.hover_trim_state([0.0, 0.0, 5.0]))
    w0 = plant.actuator_state.omega1
    plant.step(dataclasses.replace(trim.command, armed=False))
    assert plant.actuator_state.omega1 == pytest.approx(w0 * np.exp(-0.01 / AF.motor_tau), rel=1e-12)
    assert plant.actuator_state.omega2 == pytest.approx(trim.actuators.omega2 * np.exp(-0.01 / AF.motor_tau))


def test_state_round_trips_through_reset():
    plant = make_plant()
    plant.reset(plant.hover_trim_state([0.0, 0.0, 1.0]))
    s = plant.state
    plant.reset(s, time_us=70_000)
    assert plant.time_us == 70_000 and np.array_equal(plant.state.pos_W, s.pos_W)


def test_physics_rate_must_be_a_multiple_of_the_link_rate():
    bad = {**CFG, "link": {**CFG["link"], "imu_rate_hz": 300}}
    with pytest.raises(ConfigError):
        Plant(AF, bad, NoWind(), IdealImu())
    with pytest.raises(ConfigError):
        Plant(AF, {**CFG, "physics": {**CFG["physics"], "integrator": "euler"}}, NoWind(), IdealImu())


def test_physics_rate_below_1khz_is_refused():
    for hz in (500, 999):
        with pytest.raises(ConfigError, match="at least 1000"):
            Plant(AF, {**CFG, "physics": {**CFG["physics"], "rate_hz": hz}}, NoWind(), IdealImu())
    Plant(AF, {**CFG, "physics": {**CFG["physics"], "rate_hz": 2000}}, NoWind(), IdealImu())  # finer: fine


def test_the_1khz_physics_does_not_depend_on_the_link_rate():
    # design.md §3.4: the physics rate is independent of the sensor and control rates. The same 1 kHz
    # RK4 substeps under a 50, 100 or 200 Hz link (20, 10 or 5 substeps per link step), with the
    # same command held over the same 20 ms intervals, give the same truth bit for bit at the
    # common times (a touchdown from 0.3 m included: the contact runs inside the substeps too).
    runs = {}
    for imu_hz in (50, 100, 200):
        cfg = {**CFG, "link": {**CFG["link"], "imu_rate_hz": imu_hz, "truth_rate_hz": imu_hz}}
        plant = Plant(AF, cfg, NoWind(), IdealImu())
        assert plant.dynamics.h == 1e-3 and plant.n_substeps == 1000 // imu_hz
        trim = plant.hover_trim()
        plant.reset(plant.hover_trim_state([0.0, 0.0, 0.3]))
        per_20ms = imu_hz // 50
        out = []
        for k in range(100):     # 2 s: a tilt manoeuvre, then less thrust and a touchdown
            w = trim.command.w1 if k < 50 else 0.8 * trim.command.w1
            cmd = dataclasses.replace(trim.command, w1=w, w3=w, a1=0.2 * np.sin(k / 5),
                                      a3=-0.1 * np.cos(k / 7))
            for _ in range(per_20ms):
                f = plant.step(cmd)
            out.append(np.concatenate([[f.time_us], f.truth.pos_W, f.truth.vel_W, f.truth.q_WB,
                                       f.truth.omega_B, f.truth.accel_W]))
        runs[imu_hz] = np.array(out)
    assert runs[100][-1, 3] < 0.01                               # it did come down to the ground
    assert np.array_equal(runs[50], runs[100]) and np.array_equal(runs[100], runs[200])


@pytest.mark.parametrize("wind", ["none", "dryden"])
def test_from_config_same_seed_gives_the_same_flight_bit_for_bit(wind):
    def fly(seed):
        plant = Plant.from_config(wind_name=wind, seed=seed)
        trim = plant.hover_trim()
        plant.reset(plant.hover_trim_state([0.0, 0.0, 2.0]))
        out = []
        for _ in range(50):
            f = plant.step(trim.command)
            out.append(np.concatenate([f.truth.pos_W, f.truth.q_WB, f.imu.gyro_B, f.imu.accel_B]))
        return np.array(out)

    a, b, c = fly(11), fly(11), fly(12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("wind", ["dryden", "paper"])
def test_asking_the_wind_early_changes_nothing_bit_for_bit(wind):
    """Plant.prepare (the link calls it while it waits for the autopilot): same flight, same wind
    read-outs, the last step's wind reported until the next step; asking twice asks once."""
    def fly(early: bool):
        plant = Plant.from_config(wind_name=wind, seed=5)
        trim = plant.hover_trim()
        plant.reset(plant.hover_trim_state([0.0, 0.0, 3.0]))
        out = []
        for k in range(120):
            if early:
                before = plant.wind_velocity_W
                plant.prepare()
                plant.prepare()
                assert np.array_equal(plant.wind_velocity_W, before)
            f = plant.step(dataclasses.replace(trim.command, a1=0.1 * np.sin(k / 9)))
            out.append(np.concatenate([f.truth.pos_W, f.truth.vel_W, f.truth.q_WB, f.imu.accel_B,
                                       plant.wind_velocity_W, plant.wind_force_B]))
        return np.array(out)

    assert fly(True).tobytes() == fly(False).tobytes()


def test_reset_drops_the_wind_asked_for_early():
    plant = make_plant(ConstantWind([1.0, 0.0, 0.0]))
    trim = plant.hover_trim()
    plant.reset(plant.hover_trim_state([0.0, 0.0, 5.0]))
    plant.prepare()
    plant.wind = ConstantWind([0.0, 2.0, 0.0])
    plant.reset(plant.hover_trim_state([0.0, 0.0, 5.0]))
    plant.step(trim.command)
    assert np.allclose(plant.wind_force_B, [0.0, 2.0, 0.0])
