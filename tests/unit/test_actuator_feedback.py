"""INDI actuator feedback (design.md §4.2): the NI_ACT_FB switch, the stale fallback, and the
online identification of the actuator time constants (NI_ACT_ID)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.control.actuator_id import ActuatorIdentifier
from autopilot.control.actuator_model import ActuatorModel
from autopilot.control.allocation import trim_actuator_state
from autopilot.control.controller import CascadeController, ControlGains
from autopilot.core import FlightCore
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import (
    ActuatorCommand,
    ActuatorSample,
    ActuatorState,
    ImuSample,
    NavState,
    SensorFrame,
)
from autopilot.navigation.trajectory import make_trajectory
from autopilot.params.store import ParamStore

DT = 0.01
Z3 = np.zeros(3)


@pytest.fixture(scope="module")
def af():
    return Airframe.from_yaml()


def _nav():
    q = np.array([1.0, 0.0, 0.0, 0.0])
    return NavState(0, np.array([0.0, 0.0, 2.0]), Z3, q, (0.0, 0.0, 0.0), Z3, Z3, Z3, Z3)


def _trim(af):
    return trim_actuator_state(af, np.array([0, 0, 0, 0, af.mass * af.gravity]))


def _gains(**kw):
    return dataclasses.replace(ControlGains.defaults(), **kw)


def test_the_default_is_the_papers_modelled_form_with_identification_on():
    g = ControlGains.defaults()
    assert not g.act_feedback and g.act_id and g.act_id_tol == pytest.approx(0.25)


def test_measured_feedback_takes_the_measured_moment_the_model_ignores_it(af):
    trim = _trim(af)
    off = ActuatorState(trim.omega1 + 200.0, trim.omega2, trim.omega3 - 200.0, trim.alpha1, trim.alpha3)
    ref = make_trajectory("hover", (0, 0, 2.0)).reference(0.0)
    f_B = np.array([0.0, 0.0, af.gravity])
    outs = {}
    for fb in (False, True):
        c = CascadeController(af, _gains(act_feedback=fb, act_id=False), DT)
        c.reset(_nav(), trim)
        outs[fb] = c.update(_nav(), Z3, f_B, ref, act_meas=off)
        if fb:  # the model now stands at the measurement: its roll moment is the measured one's
            m = ActuatorModel(af, DT)
            m.reset(off)
            assert np.array_equal(c.actuators.v, m.v)
    assert outs[True].act_measured and not outs[False].act_measured
    # modelled: the measurement changes nothing (the trim is a fixed point of the model)
    c = CascadeController(af, _gains(act_id=False), DT)
    c.reset(_nav(), trim)
    assert c.update(_nav(), Z3, f_B, ref).cmd == outs[False].cmd
    # measured: the filtered τ_0 saw a roll moment the command now answers (Eq. 20)
    assert outs[True].cmd != outs[False].cmd


def test_without_a_measurement_measured_feedback_falls_back_to_the_model(af):
    trim = _trim(af)
    ref = make_trajectory("hover", (0, 0, 2.0)).reference(0.0)
    f_B = np.array([0.0, 0.0, af.gravity])
    a = CascadeController(af, _gains(act_feedback=True), DT)
    b = CascadeController(af, _gains(act_feedback=False), DT)
    for c in (a, b):
        c.reset(_nav(), trim)
    for _ in range(5):
        oa, ob = a.update(_nav(), Z3, f_B, ref, None), b.update(_nav(), Z3, f_B, ref, None)
        assert not oa.act_measured and oa.cmd == ob.cmd


def _core(af, **params):
    store = ParamStore.load(values_path=None, persist=False)
    for k, v in params.items():
        store.set(k, v)
    core = FlightCore(af, store, np.array([0.21, 0.0, -0.43]), DT, feedback="truth")
    trim = _trim(af)
    core.reset(ActuatorCommand(0, 0.5, 0.0, 0.5, 0.0, 0.0, True), trim)
    return core, trim


def _frame(af, t_us, act: ActuatorSample | None):
    from autopilot.model.datatypes import TruthState
    q = np.array([1.0, 0.0, 0.0, 0.0])
    truth = TruthState(t_us, np.array([0.0, 0.0, 2.0]), Z3, q, Z3, Z3)
    return SensorFrame(t_us, ImuSample(t_us, Z3.copy(), np.array([0.0, 0.0, af.gravity])), None, None, None,
                       None, truth, act)


@pytest.mark.parametrize("age_us, expect", [(0, "measured"), (10_000, "fallback"), (None, "fallback")])
def test_the_core_passes_only_a_fresh_measurement_and_counts_the_fallbacks(af, age_us, expect):
    core, trim = _core(af, NI_ACT_FB=1)
    ref = make_trajectory("hover", (0, 0, 2.0)).reference(0.0)
    t = 100_000
    act = None if age_us is None else ActuatorSample(t - age_us, trim)
    out = core.step(_frame(af, t, act), ref, armed=True)
    assert core.act_source == expect and out.control.act_measured == (expect == "measured")
    assert core.act_fallbacks == (0 if expect == "measured" else 1)


def test_an_implausible_measurement_is_not_used(af):
    core, trim = _core(af, NI_ACT_FB=1)
    ref = make_trajectory("hover", (0, 0, 2.0)).reference(0.0)
    bad = ActuatorState(3.0 * af.omega_main_max, trim.omega2, trim.omega3, trim.alpha1, trim.alpha3)
    core.step(_frame(af, 10_000, ActuatorSample(10_000, bad)), ref, armed=True)
    assert core.act_source == "fallback" and core.act_fallbacks == 1


def test_modelled_feedback_reports_no_source_and_no_fallback(af):
    core, trim = _core(af)
    ref = make_trajectory("hover", (0, 0, 2.0)).reference(0.0)
    core.step(_frame(af, 10_000, None), ref, armed=True)
    assert core.act_source is None and core.act_fallbacks == 0


# --- identification ------------------------------------------------------------------------------

def _first_order_run(tau_m, tau_s, n=400, seed=0):
    """Commands and the exact first-order response (no rate limit hit), as the plant steps."""
    rng = np.random.default_rng(seed)
    am, as_ = math.exp(-DT / tau_m), math.exp(-DT / tau_s)
    x = np.array([4000.0, 100.0, 4000.0, 0.0, 0.0])
    ident = ActuatorIdentifier(DT, servo_rate_max=5.0)
    ident.update(None, tuple(x))
    for _ in range(n):
        c = x + np.concatenate([rng.normal(0, 150.0, 3), rng.normal(0, 0.01, 2)])
        x = c + (x - c) * np.array([am, am, am, as_, as_])
        ident.update(tuple(c), tuple(x))
    return ident


@pytest.mark.parametrize("tau_m, tau_s", [(0.03, 0.04), (0.09, 0.12), (0.06, 0.02)])
def test_the_identifier_recovers_first_order_time_constants(tau_m, tau_s):
    ident = _first_order_run(tau_m, tau_s)
    assert ident.motor_tau == pytest.approx(tau_m, rel=1e-9)
    assert ident.servo_tau == pytest.approx(tau_s, rel=1e-9)


def test_the_identifier_says_nothing_before_it_is_excited():
    ident = ActuatorIdentifier(DT, servo_rate_max=5.0)
    assert ident.motor_tau is None and ident.servo_tau is None
    ident.update(None, (1.0, 1.0, 1.0, 0.0, 0.0))
    ident.update((1.0, 1.0, 1.0, 0.0, 0.0), (1.0, 1.0, 1.0, 0.0, 0.0))  # at rest: no information
    assert ident.motor_tau is None and ident.servo_tau is None


def test_rate_limited_servo_steps_are_not_used():
    ident = ActuatorIdentifier(DT, servo_rate_max=5.0)
    ident.update(None, (0.0, 0.0, 0.0, 0.0, 0.0))
    for k in range(200):  # every step moves the servos at the rate limit: no first-order information
        ident.update((0.0, 0.0, 0.0, 1.0, 1.0), (0.0, 0.0, 0.0, 0.05 * (k + 1), 0.05 * (k + 1)))
    assert ident.servo_tau is None


def test_the_model_takes_an_identified_time_constant_beyond_the_tolerance_only(af):
    trim = _trim(af)
    for tau_true, expect in ((af.motor_tau * 1.1, af.motor_tau), (af.motor_tau * 3.0, af.motor_tau * 3.0)):
        c = CascadeController(af, ControlGains.defaults(), DT)
        c.reset(_nav(), trim)
        ident = _first_order_run(tau_true, af.servo_tau)
        ident.break_chain()  # (the run's last sample is not this controller's)
        c.identifier = ident
        c._identify(trim)
        assert c.actuators.motor_tau == pytest.approx(expect, rel=1e-6)
        assert c.actuators.servo_tau == pytest.approx(af.servo_tau, rel=1e-6)


def test_the_adapted_model_steps_with_the_new_time_constant(af):
    m = ActuatorModel(af, DT)
    m.reset(ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0))
    m.set_time_constants(0.09, 0.12)
    m.step(1000.0, 0.0, 1000.0, 0.0, 0.0)
    assert m.state.omega1 == pytest.approx(1000.0 * (1.0 - math.exp(-DT / 0.09)), rel=1e-12)


def test_measurement_noise_does_not_bias_the_identified_time_constants():
    # errors in variables: plain least squares on noisy samples reads the lag faster than it is
    # (0.002 rad of servo noise: 0.017 s for 0.04); the instrument (the sample before) does not
    rng = np.random.default_rng(7)
    tau_m, tau_s = 0.03, 0.04
    am, as_ = math.exp(-DT / tau_m), math.exp(-DT / tau_s)
    x = np.array([4000.0, 100.0, 4000.0, 0.0, 0.0])
    c = x.copy()
    noise = np.array([5.0, 5.0, 5.0, 0.002, 0.002])
    ident = ActuatorIdentifier(DT, servo_rate_max=5.0)
    for k in range(6000):
        ident.update(tuple(c), tuple(x + noise * rng.standard_normal(5)))  # x: reached under c
        if k % 10 == 0:  # a command that moves now and then, as a flight's does
            c = x + np.concatenate([rng.normal(0, 40.0, 3), rng.normal(0, 0.004, 2)])
        x = c + (x - c) * np.array([am, am, am, as_, as_])
    assert ident.motor_tau == pytest.approx(tau_m, rel=0.05)
    assert ident.servo_tau == pytest.approx(tau_s, rel=0.1)
