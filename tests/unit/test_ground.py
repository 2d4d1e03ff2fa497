"""Ground contact: rest, touchdown, takeoff, friction, levelling (design.md §3.4; sitl.ground)."""

import dataclasses

import numpy as np
import pytest

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorCommand, ImuSample
from autopilot.model.frames import euler_from_quat, frd_from_b, quat_from_euler
from autopilot.model.sim_config import load_sim_config
from sitl.actuators import ActuatorState
from sitl.ground import GroundParams, contact_wrench, rest_height
from sitl.plant import Plant, PlantState

AF = Airframe.from_yaml()
CFG = load_sim_config()
G = AF.gravity
DISARMED = ActuatorCommand(time_us=0, w1=0.0, tail=0.0, w3=0.0, a1=0.0, a3=0.0, armed=False)


class NoWind:
    def update(self, t_s, pos_W, vel_W, R_WB):
        return np.zeros(3), np.zeros(3)


class IdealImu:
    def measure(self, time_us, truth, specific_force_B):
        return ImuSample(time_us, truth.omega_B.copy(), specific_force_B.copy()), None, None, None, None


def make_plant():
    return Plant(AF, CFG, NoWind(), IdealImu())


def dropped(plant, height, euler=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)):
    plant.reset(PlantState(np.array([0.0, 0.0, height]), np.array(vel, float), quat_from_euler(*euler),
                           np.zeros(3), ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0)))


def test_ground_section_loads_and_unknown_keys_are_rejected():
    gp = GroundParams.from_section(CFG["ground"])
    assert gp.enabled and gp.feet_B.shape == (4, 3)
    from autopilot.model.airframe import ConfigError
    with pytest.raises(ConfigError):
        GroundParams.from_section({**CFG["ground"], "bogus": 1.0})
    with pytest.raises(ConfigError):
        GroundParams.from_section({**CFG["ground"], "stiffness": -1.0})


def test_resting_vehicle_stays_put_and_the_accelerometer_reads_plus_g_up():
    plant = make_plant()
    z0 = plant.truth.pos_W.copy()
    assert z0[2] == pytest.approx(rest_height(plant.ground, AF.mass * G))
    assert abs(z0[2]) < 1e-3  # rests at z = 0 (within the 0.12 mm static sink)
    for _ in range(200):  # 2 s disarmed
        frame = plant.step(DISARMED)
    assert np.linalg.norm(plant.truth.pos_W - z0) < 1e-9
    assert np.allclose(frame.imu.accel_B, [0.0, 0.0, G], atol=1e-9)
    assert np.allclose(frd_from_b(frame.imu.accel_B), [0.0, 0.0, -G], atol=1e-9)
    assert np.allclose(frame.truth.accel_W, 0.0, atol=1e-9)


def test_touchdown_from_half_a_metre_neither_bounces_nor_sinks():
    plant = make_plant()
    dropped(plant, 0.5)
    zs, sfz = [], []
    for _ in range(150):
        f = plant.step(DISARMED)
        zs.append(f.truth.pos_W[2])
        sfz.append(f.imu.accel_B[2])
    zs = np.array(zs)
    first = int(np.argmax(zs < 0.0))
    assert first > 0
    assert zs.min() > -0.006  # at most a few mm of penetration
    assert zs[first:].max() < 0.01  # no bounce above a centimetre
    assert zs[-1] == pytest.approx(rest_height(plant.ground, AF.mass * G), abs=1e-6)
    assert sfz[-1] == pytest.approx(G, abs=1e-6)
    assert np.all(np.isfinite(zs))


def test_tilted_touchdown_settles_level_on_the_feet_without_blowing_up():
    plant = make_plant()
    dropped(plant, 0.3, euler=(0.15, -0.1, 0.7), vel=(0.5, -0.3, 0.0))
    for _ in range(300):
        f = plant.step(DISARMED)
    phi, theta, psi = euler_from_quat(f.truth.q_WB)
    assert abs(phi) < 1e-3 and abs(theta) < 1e-3
    assert np.linalg.norm(f.truth.omega_B) < 1e-3 and np.linalg.norm(f.truth.vel_W) < 1e-3
    assert abs(f.truth.pos_W[2]) < 0.005


def test_sliding_vehicle_stops_after_about_v_squared_over_2_mu_g():
    plant = make_plant()
    v0 = 1.0
    rest = rest_height(plant.ground, AF.mass * G)
    dropped(plant, rest, vel=(v0, 0.0, 0.0))
    for _ in range(50):
        plant.step(DISARMED)
    x = plant.truth.pos_W[0]
    assert abs(plant.truth.vel_W[0]) < 0.02
    assert x == pytest.approx(v0**2 / (2 * plant.ground.friction * G), rel=0.15)


def test_takeoff_when_thrust_exceeds_weight():
    plant = make_plant()
    trim = plant.hover_trim()
    k = 1.1  # every force and moment scales with omega^2: the moments stay balanced
    cmd = dataclasses.replace(trim.command, w1=k * trim.command.w1, tail=k * trim.command.tail,
                              w3=k * trim.command.w3)
    cmd = dataclasses.replace(cmd, a1=trim.command.a1, a3=trim.command.a3)
    plant.reset(PlantState(plant.resting_state().pos_W, np.zeros(3), trim.q_WB, np.zeros(3),
                           ActuatorState(0.0, 0.0, 0.0, trim.actuators.alpha1, trim.actuators.alpha3)))
    for _ in range(300):  # 3 s: spin up, lift off, climb
        f = plant.step(cmd)
    assert f.truth.pos_W[2] > 1.0
    phi, theta, _ = euler_from_quat(f.truth.q_WB)
    assert abs(theta) < 0.05 and abs(phi - trim.phi) < 0.05


def test_underpowered_vehicle_stays_on_the_ground():
    plant = make_plant()
    trim = plant.hover_trim()
    k = 0.9
    cmd = dataclasses.replace(trim.command, w1=k * trim.command.w1, tail=k * trim.command.tail,
                              w3=k * trim.command.w3)
    z0 = plant.truth.pos_W[2]
    for _ in range(200):
        f = plant.step(cmd)
    assert abs(f.truth.pos_W[2] - z0) < 1e-3
    assert f.imu.accel_B[2] == pytest.approx(G, abs=0.05)


def test_reference_contact_is_zero_above_ground_and_pushes_up_below():
    gp = GroundParams.from_section(CFG["ground"])
    f, t = contact_wrench(np.array([0, 0, 0.1]), np.zeros(3), np.eye(3), np.zeros(3), gp)
    assert not f.any() and not t.any()
    f, t = contact_wrench(np.array([0, 0, -0.001]), np.zeros(3), np.eye(3), np.zeros(3), gp)
    assert f[2] == pytest.approx(gp.stiffness * 0.001) and np.allclose(t, 0.0, atol=1e-12)
    f, _ = contact_wrench(np.array([0, 0, -0.001]), np.array([0, 0, 10.0]), np.eye(3), np.zeros(3), gp)
    assert f[2] == 0.0  # one-sided: never pulls down
