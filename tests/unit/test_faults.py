"""Injected failures in the plant (sitl.faults, design.md §3.9): specs, errors, what each does."""

import math

import numpy as np
import pytest

from autopilot.model.airframe import ConfigError
from autopilot.model.datatypes import ActuatorCommand
from gcs_scripts import navig8
from sitl import __main__ as sitl_main
from sitl.faults import SUPPORTED, FaultSet, FaultSpec, parse_fault, parse_faults
from sitl.plant import Plant


def test_a_spec_names_unit_instance_type_and_time():
    assert parse_fault("motor:2=stuck@60") == [FaultSpec("motor", 2, "stuck", 60.0)]
    assert parse_fault(" MAG=Garbage@12.5 ") == [FaultSpec("mag", 1, "garbage", 12.5)]
    assert [s.instance for s in parse_fault("motor=off@1")] == [1, 2, 3]        # no instance: all
    assert [s.instance for s in parse_fault("servo:0=stuck@0")] == [1, 3]       # 0 is MAVLink's all
    assert str(parse_fault("vio=off@45.5")[0]) == "vio:1=off@45.5"


@pytest.mark.parametrize("text, words", [
    ("wing:1=off@3", "unknown unit"),
    ("motor:4=off@3", "out of range"),
    ("servo:2=stuck@3", "out of range"),
    ("motor:x=off@3", "not an integer"),
    ("motor:1=melted@3", "unknown type"),
    ("gyro=delayed@3", "no meaning"),
    ("servo:1=off@3", "no meaning"),
    ("motor:1=stuck@-1", "not negative"),
    ("motor:1=stuck@nan", "finite"),
    ("motor:1=stuck@inf", "finite"),
    ("motor:1=stuck@soon", "not a number"),
    ("motor:1=stuck", "expected UNIT"),
])
def test_a_spec_that_means_nothing_is_one_line_error(text, words):
    with pytest.raises(ConfigError) as e:
        parse_fault(text)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_blades_need_an_airframe_with_variable_pitch():
    with pytest.raises(ConfigError) as e:
        parse_fault("blade:1=stuck@3", blades=False)
    assert "variable-pitch" in str(e.value)
    assert parse_fault("blade:3=stuck@3") == [FaultSpec("blade", 3, "stuck", 3.0)]


def test_every_supported_pair_parses():
    for unit, types in SUPPORTED.items():
        for t in types:
            assert parse_fault(f"{unit}={t}@1", blades=True)[0].type == t


@pytest.mark.parametrize("argv", [
    ["fly", "paper", "--in-process", "--no-plots", "--fault", "motor:9=off@1"],
    ["fly", "paper", "--no-plots", "--fault", "accel=delayed@1"],
    ["sim", "--fault", "gyro=off@-2"],
])
def test_navig8_refuses_a_bad_fault_with_exit_2_and_one_line(argv, capsys):
    assert navig8.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "fault" in err and len(err.splitlines()) == 1


def test_python_m_sitl_refuses_a_bad_fault_with_exit_2(capsys):
    assert sitl_main.main(["--fault", "baro=off@x"]) == 2
    err = capsys.readouterr().err.strip()
    assert "fault" in err and len(err.splitlines()) == 1


def _hover_plant(faults=(), seed=1):
    plant = Plant.from_config(seed=seed)
    plant.reset(plant.hover_trim_state([0.0, 0.0, 5.0]))
    if faults:
        plant.faults = FaultSet(parse_faults(faults), seed)
    return plant, plant.hover_trim().command


def _fly(plant, cmd_of, n):
    frames = []
    for k in range(n):
        frames.append(plant.step(cmd_of(k)))
    return frames


def test_a_stuck_motor_keeps_its_speed_whatever_is_commanded():
    plant, trim = _hover_plant(["motor:1=stuck@0.5"])
    hi = ActuatorCommand(0, 0.9, trim.tail, trim.w3, trim.a1, trim.a3, True)
    _fly(plant, lambda k: trim, 50)
    w_at = plant.actuator_state.omega1
    _fly(plant, lambda k: hi, 30)
    assert plant.actuator_state.omega1 == pytest.approx(w_at, rel=1e-12)
    assert plant.frame().actuators.state.omega1 == pytest.approx(w_at, rel=1e-12)  # the ESC tells


def test_an_off_motor_spins_down_and_a_stuck_servo_holds():
    plant, trim = _hover_plant(["motor:2=off@0", "servo:3=stuck@0"])
    a3, w2 = plant.actuator_state.alpha3, plant.actuator_state.omega2
    tilt = ActuatorCommand(0, trim.w1, trim.tail, trim.w3, trim.a1, 0.5, True)
    _fly(plant, lambda k: tilt, 30)
    s = plant.actuator_state
    assert abs(s.omega2) < abs(w2) * math.exp(-0.3 / plant.airframe.motor_tau) * 1.01 and w2 != 0.0
    assert s.alpha3 == pytest.approx(a3, abs=1e-12)


def test_sensor_failures_off_stuck_garbage_intermittent():
    plant, trim = _hover_plant(["mag=off@0.1", "vio=stuck@0.1", "baro=garbage@0.1", "gyro=intermittent@0.1"])
    frames = _fly(plant, lambda k: trim, 60)
    before, after = frames[:9], frames[10:]
    assert any(f.mag is not None for f in before) and all(f.mag is None for f in after)
    fixes = [f.fix.pos_W for f in after if f.fix is not None]
    assert fixes and all(np.array_equal(p, fixes[0]) for p in fixes)
    baro = [abs(f.baro.alt_m - f.truth.pos_W[2]) for f in after if f.baro is not None]
    assert max(baro) > 5.0
    lost = sum(not np.isfinite(f.imu.gyro_B).all() for f in after)
    assert 0.2 * len(after) < lost < 0.8 * len(after)


def test_a_stuck_blade_keeps_its_pitch_whatever_is_commanded():
    plant, trim = _hover_plant(["blade:2=stuck@0"])
    b = plant.actuator_state.dbeta2
    cmd = ActuatorCommand(0, trim.w1, trim.tail, trim.w3, trim.a1, trim.a3, True, 0.0, 0.8, 0.0)
    _fly(plant, lambda k: cmd, 30)
    assert plant.actuator_state.dbeta2 == pytest.approx(b, abs=1e-12)


def test_an_imu_that_is_off_reads_nan():
    plant, trim = _hover_plant(["accel=off@0"])
    f = plant.step(trim)
    assert np.isnan(f.imu.accel_B).all() and np.isfinite(f.imu.gyro_B).all()


def test_a_fault_draws_nothing_until_it_starts_and_other_streams_are_unchanged():
    a, trim = _hover_plant()
    b, _ = _hover_plant(["mag=garbage@0.3", "motor:3=stuck@0.3"])
    fa, fb = _fly(a, lambda k: trim, 29), _fly(b, lambda k: trim, 29)
    for x, y in zip(fa, fb, strict=True):
        assert np.array_equal(x.truth.pos_W, y.truth.pos_W) and np.array_equal(x.imu.gyro_B, y.imu.gyro_B)
        assert (x.mag is None) == (y.mag is None)
        if x.mag is not None:
            assert np.array_equal(x.mag.field_B, y.mag.field_B)
    fa, fb = _fly(a, lambda k: trim, 20), _fly(b, lambda k: trim, 20)
    assert all(np.array_equal(x.imu.gyro_B, y.imu.gyro_B) for x, y in zip(fa[:1], fb[:1], strict=True))
    assert any(not np.array_equal(x.mag.field_B, y.mag.field_B) for x, y in zip(fa, fb, strict=True)
               if x.mag is not None)


def test_the_same_seed_gives_the_same_failure():
    runs = []
    for _ in range(2):
        p, trim = _hover_plant(["mag=garbage@0", "vio=intermittent@0"], seed=4)
        runs.append([(None if f.mag is None else f.mag.field_B.tolist(), f.fix is None)
                     for f in (p.step(trim) for _ in range(40))])
    assert runs[0] == runs[1]


def test_started_lists_the_failures_in_the_order_they_began():
    fs = FaultSet(parse_faults(["mag=off@0.2", "vio=off@0.1"]), 0, t0_us=1_000_000)
    fs._active(1_050_000)
    assert fs.started == []
    fs._active(1_150_000)
    fs._active(1_250_000)
    assert [s.unit for s in fs.started] == ["vio", "mag"]


def test_a_slow_motor_responds_with_ten_times_its_time_constant():
    from sitl.faults import SLOW_FACTOR

    plant, trim = _hover_plant(["motor:1=slow@0", "motor:3=slow@0"])
    ref, _ = _hover_plant()
    hi = ActuatorCommand(0, 0.9, trim.tail, trim.w3, trim.a1, trim.a3, True)
    w0, c = plant.actuator_state.omega1, 0.9 * plant.airframe.omega_main_max
    tau = plant.airframe.motor_tau
    _fly(plant, lambda k: hi, 30)
    want = c + (w0 - c) * math.exp(-30 * plant.dt_s / (SLOW_FACTOR * tau))
    assert plant.actuator_state.omega1 == pytest.approx(want, rel=1e-9)
    assert plant.actuator_state.omega3 == pytest.approx(ref.actuator_state.omega3, rel=1e-9)  # held at trim
    assert plant.frame().actuators.state.omega1 == pytest.approx(plant.actuator_state.omega1, abs=0.2)


def test_a_wrong_actuator_settles_off_its_command():
    from sitl.faults import WRONG_OFFSET, WRONG_SPEED

    plant, trim = _hover_plant(["motor:2=wrong@0", "servo:1=wrong@0", "blade:3=wrong@0"])
    _fly(plant, lambda k: trim, 100)
    ref, _ = _hover_plant()
    _fly(ref, lambda k: trim, 100)
    s, r = plant.actuator_state, ref.actuator_state
    assert s.omega2 == pytest.approx(WRONG_SPEED * trim.tail * plant.airframe.omega_tail_max, rel=1e-6)
    assert s.alpha1 == pytest.approx(r.alpha1 + WRONG_OFFSET["servo"], abs=1e-6)
    assert s.dbeta3 == pytest.approx(r.dbeta3 + WRONG_OFFSET["blade"], abs=1e-6)


def test_a_delayed_actuator_applies_its_command_a_tenth_of_a_second_late():
    plant, trim = _hover_plant(["servo:3=delayed@0"])
    ref, _ = _hover_plant()
    tilt = ActuatorCommand(0, trim.w1, trim.tail, trim.w3, trim.a1, 0.3, True)
    late = [plant.step(tilt).actuators.state.alpha3 for _ in range(40)]
    early = [ref.step(tilt).actuators.state.alpha3 for _ in range(30)]
    assert late[:10] == pytest.approx([late[0]] * 10, abs=1e-12)            # nothing new arrives yet
    assert late[10:] == pytest.approx(early[:30], abs=1e-12)                 # then the same, 10 steps late


def test_sensor_failures_wrong_slow_delayed():
    from sitl.faults import DELAY_S, SLOW_DIVISOR, WRONG_SENSOR

    specs = ["mag=wrong@0.1", "baro=wrong@0.1", "vio=delayed@0.1", "gyro=slow@0.1", "accel=wrong@0.1"]
    plant, trim = _hover_plant(specs)
    ref, _ = _hover_plant()
    frames, refs = _fly(plant, lambda k: trim, 80), _fly(ref, lambda k: trim, 80)
    after = list(zip(frames[10:], refs[10:]))
    for f, r in after:
        if f.mag is not None:
            m, n = f.mag.field_B, r.mag.field_B
            assert np.linalg.norm(m) == pytest.approx(np.linalg.norm(n), rel=1e-12) and m[2] == n[2]
            ang = math.atan2(m[1], m[0]) - math.atan2(n[1], n[0])
            assert ang == pytest.approx(WRONG_SENSOR["mag"], abs=1e-9)
        if f.baro is not None:
            assert f.baro.alt_m - r.baro.alt_m == pytest.approx(WRONG_SENSOR["baro"], abs=1e-9)
        assert np.allclose(f.imu.accel_B - r.imu.accel_B, WRONG_SENSOR["accel"], atol=1e-9)
    # the fix: each sample delivered DELAY_S late with its measurement time and its value
    steps = round(DELAY_S / plant.dt_s)
    got = {f.fix.time_us: (k, f.fix.pos_W) for k, f in enumerate(frames) if f.fix is not None}
    want = {r.fix.time_us: (k, r.fix.pos_W) for k, r in enumerate(refs) if r.fix is not None}
    late = [t for t in got if t >= frames[10].time_us - 20_000]
    assert len(late) > 10
    for t in late:
        assert got[t][0] == want[t][0] + steps and np.array_equal(got[t][1], want[t][1])
    # the gyro: one sample in SLOW_DIVISOR, NaN between (dropped)
    ok = [np.isfinite(f.imu.gyro_B).all() for f in frames[9:]]   # frames[9]: t = 0.1 s
    assert sum(ok) == pytest.approx(len(ok) / SLOW_DIVISOR, abs=1)
    assert all(ok[k] == (k % SLOW_DIVISOR == 0) for k in range(len(ok)))


def test_the_new_types_draw_no_random_numbers():
    fs = FaultSet(parse_faults(["motor:1=slow@1", "mag=wrong@1", "vio=delayed@1", "baro=slow@1"]), 1)
    assert fs._rng is None
