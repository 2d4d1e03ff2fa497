"""ESC_STATUS / ACTUATOR_OUTPUT_STATUS: the plant's actuator telemetry on the simulator link
(design.md §6.1), its boundary checks (§6.3) and the plant's sampling of it (§3.6)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sensor_frames import make_frame
from test_simlink_pinning import STEP_US, pinned_link, poll_step

from autopilot.mavlink import actuator_telemetry as at
from autopilot.mavlink.framing import WireParser, fast_specs, new_parser, pack, payload_fields
from autopilot.mavlink.hil_codec import HilCodec
from autopilot.mavlink.sim_samples import MAX_RPM, esc_ok, servo_ok
from autopilot.model.airframe import ConfigError
from autopilot.model.datatypes import ActuatorSample, ActuatorState
from autopilot.model.geo import Home
from sitl.actuator_sensors import ActuatorSensorParams, ActuatorSensors

HOME = Home(51.0784, -114.1340, 1111.0)
SAMPLE = ActuatorSample(120_000, ActuatorState(4800.0, -2100.5, 4810.25, 0.12, -0.3))
SPECS = fast_specs(at.ESC_STATUS_SPEC_CLASSES)


def test_esc_status_frame_is_the_mavlink_io_definition_byte_for_byte():
    # common.xml ESC_STATUS: id 291, CRC_EXTRA 10, 57-byte payload (time_usec, rpm[4], voltage[4],
    # current[4], index): the generated-class packing and the direct packing agree
    msg = at.telemetry_messages(SAMPLE)[0]
    assert (msg.id, msg.crc_extra, msg.unpacker.size) == (291, 10, 57)
    a, b = new_parser(1, 1), new_parser(1, 1)
    assert at.telemetry_bytes(a, SAMPLE) == pack(b, msg) + pack(b, at.telemetry_messages(SAMPLE)[1])


def test_the_telemetry_round_trips_to_whole_rpm_and_float32_angles():
    data = at.telemetry_bytes(new_parser(1, 1), SAMPLE)
    out, bad = WireParser(new_parser(2, 2), raw_ids=frozenset(SPECS), specs=SPECS).parse(data)
    assert bad == 0 and [m[0] for m in out] == [291, 375]
    esc, servo = out[0][1], out[1][1]
    assert esc_ok(esc) and servo_ok(servo)
    back = at.decode_telemetry_raw(esc, servo)
    assert back.time_us == SAMPLE.time_us
    k = 2.0 * math.pi / 60.0  # one rpm in rad/s
    for name in ("omega1", "omega2", "omega3"):
        assert abs(getattr(back.state, name) - getattr(SAMPLE.state, name)) <= 0.5 * k + 1e-12
    assert back.state.omega2 < 0.0                          # reversed tail: negative rpm
    assert back.state.alpha1 == pytest.approx(0.12, abs=1e-7)
    assert back.state.alpha3 == pytest.approx(-0.3, abs=1e-7)


def test_a_non_finite_speed_reads_zero_rpm_and_huge_ones_saturate():
    s = ActuatorSample(0, ActuatorState(math.nan, 1e30, -1e30, 0.0, 0.0))
    f = at.esc_fields(s)
    assert f[1:4] == (0, 2**31 - 1, -(2**31 - 1))
    assert not esc_ok(f)                                    # and the boundary refuses them


@pytest.mark.parametrize("field, value", [("index", 4), ("rpm1", MAX_RPM + 1), ("rpm0", -MAX_RPM - 1)])
def test_an_implausible_esc_status_is_refused(field, value):
    f = list(at.esc_fields(SAMPLE))
    idx = {"index": 13, "rpm0": 1, "rpm1": 2}[field]
    f[idx] = value
    assert not esc_ok(tuple(f))


@pytest.mark.parametrize("active, a1, a3", [(0b01, 0.1, 0.1), (0b11, math.nan, 0.0), (0b11, 0.0, math.inf),
                                            (0b11, 4.0, 0.0), (0b11, 0.0, -1e30)])
def test_an_implausible_servo_status_is_refused(active, a1, a3):
    f = list(at.servo_fields(SAMPLE))
    f[1], f[2], f[3] = active, a1, a3
    assert not servo_ok(tuple(f))


def test_the_codec_sends_the_telemetry_before_hil_sensor_and_decodes_it_into_the_frame():
    codec = HilCodec(HOME)
    frame = make_frame(t=30_000, with_gps=False)
    frame.actuators = ActuatorSample(30_000, SAMPLE.state)
    msgs = codec.encode_frame(frame)
    names = [m.get_type() for m in msgs]
    assert names[-3:] == ["ESC_STATUS", "ACTUATOR_OUTPUT_STATUS", "HIL_SENSOR"]
    a, b = new_parser(1, 1), new_parser(1, 1)
    assert codec.encode_frame_bytes(a, frame) == b"".join(pack(b, m) for m in msgs)
    back = codec.decode_frame(msgs[-1], msgs[0], None, None, msgs[-3], msgs[-2])
    assert back.actuators.time_us == 30_000
    assert back.actuators.state.alpha3 == pytest.approx(-0.3, abs=1e-7)
    assert codec.decode_frame(msgs[-1]).actuators is None


def _step_with(plant, link, t, esc=None, servo=None):
    frame = make_frame(t=t, with_gps=False)
    frame.actuators = ActuatorSample(t, SAMPLE.state)
    msgs = plant.codec.encode_frame(frame)
    if esc is not None:
        for k, v in esc.items():
            setattr(msgs[-3], k, v)
    if servo is not None:
        for k, v in servo.items():
            setattr(msgs[-2], k, v)
    plant.send(b"".join(pack(plant.mav, m) for m in msgs), link)
    return poll_step(link)


def test_the_simlink_delivers_the_telemetry_with_its_step():
    with pinned_link() as (link, plant, attacker):
        step = _step_with(plant, link, 3 * STEP_US)
        assert step.is_new and step.frame.actuators is not None
        assert step.frame.actuators.state.omega1 == pytest.approx(4800.0, abs=0.06)


def test_refused_telemetry_is_counted_and_the_step_goes_on_without_it():
    with pinned_link() as (link, plant, attacker):
        step = _step_with(plant, link, 3 * STEP_US, servo={"actuator": [math.nan] + [0.0] * 31})
        assert step.is_new and step.frame.actuators is None and link.rejected_messages == 1
        step = _step_with(plant, link, 4 * STEP_US, esc={"index": 8})
        assert step.is_new and step.frame.actuators is None and link.rejected_messages == 2
        # halves of two different samples are not one sample
        step = _step_with(plant, link, 5 * STEP_US, esc={"time_usec": 4 * STEP_US})
        assert step.is_new and step.frame.actuators is None


def test_telemetry_from_a_foreign_sender_is_dropped():
    with pinned_link() as (link, plant, attacker):
        frame = make_frame(t=3 * STEP_US, with_gps=False)
        frame.actuators = ActuatorSample(3 * STEP_US, SAMPLE.state)
        msgs = attacker.codec.encode_frame(frame)[-3:-1]
        attacker.send(b"".join(pack(attacker.mav, m) for m in msgs), link)
        time.sleep(0.02)
        step = _step_with(plant, link, 3 * STEP_US, esc={"rpm": [1, 2, 3, 0]})
        assert link.foreign_packets >= 1
        assert step.frame.actuators.state.omega1 == pytest.approx(1 * 2 * math.pi / 60)


# --- the plant's actuator sensors (sitl/actuator_sensors.py) -----------------------------------------

def test_the_default_plant_telemetry_is_the_true_state():
    s = ActuatorSensors(ActuatorSensorParams(), 1)
    st = ActuatorState(1.0, 2.0, 3.0, 0.1, 0.2)
    assert s.measure(5, st) == ActuatorSample(5, st)
    assert ActuatorSensors(ActuatorSensorParams(enabled=False), 1).measure(5, st) is None


def test_noise_is_seeded_and_quantisation_rounds_the_tilts():
    p = ActuatorSensorParams(esc_noise=30.0, servo_noise=0.01, servo_quant=0.005)
    st = ActuatorState(4000.0, 100.0, 4000.0, 0.1, -0.2)
    a = [ActuatorSensors(p, 3).measure(k, st) for k in range(1)]
    b = [ActuatorSensors(p, 3).measure(k, st) for k in range(1)]
    assert a == b
    w = np.array([ActuatorSensors(p, s).measure(0, st).state.omega1 for s in range(400)])
    assert abs(np.std(w) - 30.0 * 2 * math.pi / 60) < 0.4
    al = ActuatorSensors(p, 4).measure(0, st).state.alpha1
    assert abs(al / 0.005 - round(al / 0.005)) < 1e-9
    assert ActuatorSensors(p, 3, noiseless=True).measure(0, st).state == st


@pytest.mark.parametrize("section", [{"esc_noise": -1.0}, {"servo_quant": math.nan}, {"bogus": 1}])
def test_bad_actuator_sensor_settings_are_refused(section):
    with pytest.raises(ConfigError):
        ActuatorSensorParams.from_section(section)



# --- hostile input (design.md §6.3) --------------------------------------------------------------------
_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=32),
                    st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 3.2, -3.2, 0.0]))
_INTS = st.one_of(st.integers(-2**31, 2**31 - 1), st.sampled_from([0, MAX_RPM, MAX_RPM + 1, -MAX_RPM - 1]))


@settings(max_examples=150, deadline=None)
@given(rpm=st.lists(_INTS, min_size=4, max_size=4), index=st.integers(0, 255),
       active=st.integers(0, 2**32 - 1), angles=st.lists(_FLOATS, min_size=2, max_size=2),
       t_off=st.sampled_from([0, -10_000, 10_000]))
def test_any_telemetry_payload_is_accepted_only_sound_and_never_raises(rpm, index, active, angles, t_off):
    codec = HilCodec(HOME)
    t = 50_000
    esc = (t + t_off, *rpm, *(math.nan,) * 8, index)
    servo = (t, active, *angles, *(0.0,) * 30)
    ok = esc_ok(esc) and servo_ok(servo)
    if ok:
        f = make_frame(t=t, with_gps=False)
        sensor = payload_fields(codec.encode_sensor(f.imu, None, None))
        frame = codec.decode_frame_raw(sensor, None, None, None, esc, servo)
        s = frame.actuators.state
        vals = (s.omega1, s.omega2, s.omega3, s.alpha1, s.alpha3)
        assert all(math.isfinite(v) for v in vals)
        assert max(abs(v) for v in vals[:3]) <= MAX_RPM * 2 * math.pi / 60 + 1e-6
        assert max(abs(v) for v in vals[3:]) <= math.pi


def test_the_esc_status_stream_forwards_the_measured_rotor_speeds():
    from autopilot.mavlink.messages import MessageRegistry
    from autopilot.mavlink.service import Outbox
    from autopilot.mavlink.telemetry import TelemetryService, TelemetrySnapshot
    from autopilot.params.store import ParamStore
    box = Outbox()
    tel = TelemetryService(box, MessageRegistry(box), ParamStore.load(values_path=None, persist=False), HOME)
    assert tel.esc_status() == []
    tel.snap = TelemetrySnapshot(time_us=SAMPLE.time_us, nav=None, vehicle=None, actuator_sample=SAMPLE)
    (m,) = tel.esc_status()
    assert m.get_type() == "ESC_STATUS" and m.rpm[1] == round(-2100.5 * 60 / (2 * math.pi))
