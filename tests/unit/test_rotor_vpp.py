"""Variable-pitch rotor model (design.md §3.8): Table 3 at β0, monotone thrust below stall, reverse
thrust, the torque balance, the pitch servo, and the plant's kernel against the reference."""

import dataclasses
import math

import numpy as np
import pytest

from autopilot.mavlink.actuator_telemetry import decode_telemetry_raw, esc_fields, servo_fields
from autopilot.mavlink.hil_codec import _actuator_fields, decode_actuators_raw
from autopilot.model.airframe import Airframe, ConfigError
from autopilot.model.datatypes import ActuatorCommand, ActuatorSample, ActuatorState
from autopilot.model.rotor import BladeModel, hover_inflow
from autopilot.model.sim_config import load_sim_config
from sitl.actuators import ActuatorParams, actuator_step, command_targets
from sitl.dynamics import N_STATE, Dynamics
from sitl.ground import GroundParams
from sitl.perturb import apply_plant_changes

AF = Airframe.from_yaml()
NO_GROUND = dataclasses.replace(GroundParams.from_section(load_sim_config()["ground"]), enabled=False)
BLADES = (AF.blade_main, AF.blade_tail)


@pytest.mark.parametrize("blade", BLADES, ids=("main", "tail"))
def test_beta0_reproduces_table_3_exactly(blade):
    assert blade.ratios(0.0) == (1.0, 1.0)  # the literal: the paper's blade flies bit for bit
    # and the model itself gives the paper's coefficients at θ0 (helicopter C = paper C / 2)
    assert blade.ct(blade.theta0) == pytest.approx(blade.ct0, rel=1e-12)
    assert blade.cq(blade.theta0) == pytest.approx(blade.cq0, rel=1e-12)
    main = blade is AF.blade_main
    paper_ct, paper_cq = (AF.C_T_main, AF.C_To_main) if main else (AF.C_T_tail, AF.C_To_tail)
    assert 2.0 * blade.ct0 == paper_ct and 2.0 * blade.cq0 == paper_cq


@pytest.mark.parametrize("blade", BLADES, ids=("main", "tail"))
def test_blade_element_and_momentum_agree(blade):
    sa = blade.sigma_a
    for th in np.linspace(-0.3, 0.3, 61):
        lam = hover_inflow(th, sa)
        ct = math.copysign(2 * lam * lam, th)
        assert ct == pytest.approx(sa / 2 * (th / 3 - lam / 2), abs=1e-15)  # blade element
        assert abs(lam) == pytest.approx(math.sqrt(abs(ct) / 2), abs=1e-15)  # momentum


@pytest.mark.parametrize("blade", BLADES, ids=("main", "tail"))
def test_thrust_is_monotone_and_odd_in_pitch_below_stall_and_flat_beyond(blade):
    th = np.linspace(-blade.theta_stall, blade.theta_stall, 401)
    ct = np.array([blade.ct(t) for t in th])
    assert np.all(np.diff(ct) > 0)
    assert np.allclose(ct, -ct[::-1], rtol=1e-12, atol=1e-15)  # reverse thrust at negative pitch
    assert blade.ct(blade.theta_stall + 0.1) == blade.ct(blade.theta_stall)
    # the stall angle: the blade's angle of attack at 3/4 radius is stall_aoa there
    aoa = blade.theta_stall - hover_inflow(blade.theta_stall, blade.sigma_a) / 0.75
    assert aoa == pytest.approx(AF.stall_aoa, abs=1e-9)


@pytest.mark.parametrize("blade", BLADES, ids=("main", "tail"))
def test_torque_has_its_minimum_at_zero_thrust_and_is_induced_plus_profile(blade):
    th = np.linspace(-0.25, 0.25, 101)
    cq = np.array([blade.cq(t) for t in th])
    assert cq.min() == pytest.approx(blade.profile) and abs(th[cq.argmin()]) < 1e-12
    for t in th:
        ct = blade.ct(t)
        assert blade.cq(t) == pytest.approx(ct * math.copysign(math.sqrt(abs(ct) / 2), ct) + blade.profile)


@pytest.mark.parametrize("blade", BLADES, ids=("main", "tail"))
def test_pitch_for_a_thrust_ratio_inverts_the_ratio(blade):
    for g in (-2.0, -0.3, 0.1, 0.5, 1.0, 1.7, 3.0):
        d = blade.dbeta_for_thrust_ratio(g)
        if blade.dbeta_min < d < blade.dbeta_max:
            assert blade.ratios(d)[0] == pytest.approx(g, rel=1e-9)


def wrench(act):
    dyn = Dynamics(AF, NO_GROUND, 1000.0, "reference")
    x = np.zeros(N_STATE)
    x[6] = 1.0
    dx, sf = dyn.derivatives(x, np.asarray(act, float), np.zeros(3))
    return sf * AF.mass, AF.inertia @ dx[10:13]


def test_torque_balance_thrust_and_reaction_torque_follow_the_ratios():
    w = 4500.0
    F0, t0 = wrench([w, 0, 0, 0, 0, 0, 0, 0])
    for db in (-0.1, 0.05, 0.15):
        gt, gq = AF.blade_main.ratios(db)
        F, t = wrench([w, 0, 0, 0, 0, db, 0, 0])
        assert F == pytest.approx(gt * F0, rel=1e-12)
        # the moment: the thrust's lever arm scales with g_T, the reaction torque with g_Q
        arm = np.cross(AF.p1, F0)
        assert t == pytest.approx(gt * arm + gq * (t0 - arm), rel=1e-10, abs=1e-12)
    # the tail reverses by pitch, turning one way; its reaction torque does not change sign
    Fp, tp = wrench([0, 20000, 0, 0, 0, 0, 0.1, 0])
    Fn, tn = wrench([0, 20000, 0, 0, 0, 0, -0.1 - 2 * AF.blade_tail.theta0, 0])
    assert Fp[2] > 0 and Fn[2] == pytest.approx(-Fp[2]) and tn[2] == pytest.approx(tp[2])


def test_kernel_matches_the_reference_with_random_pitches():
    rng = np.random.default_rng(5)
    dyns = {b: Dynamics(AF, NO_GROUND, 1000.0, b) for b in ("numba", "python", "reference")}
    for _ in range(20):
        x = np.r_[rng.normal(size=6), rng.normal(size=4), rng.normal(size=3)]
        x[6:10] /= np.linalg.norm(x[6:10])
        act = np.r_[rng.uniform(0, 7000), rng.uniform(-3e4, 3e4), rng.uniform(0, 7000), rng.uniform(-1, 1, 2),
                    rng.uniform(-0.25, 0.25, 3)]
        ref = dyns["reference"].derivatives(x, act, np.zeros(3))[0]
        for b in ("numba", "python"):
            assert np.allclose(dyns[b].derivatives(x, act, np.zeros(3))[0], ref, rtol=1e-12, atol=1e-12)


def test_pitch_servo_lag_rate_limit_and_range():
    P = ActuatorParams.from_airframe(AF)
    h = 1e-3
    a = np.zeros(8)
    tgt = np.zeros(8)
    tgt[5] = 0.5 * P.pitch_rate_max * P.pitch_tau  # below the rate limit: first order
    for _ in range(round(P.pitch_tau / h)):
        a = actuator_step(a, tgt, P, h)
    assert a[5] == pytest.approx(tgt[5] * (1 - math.exp(-1)), rel=1e-12)
    a, tgt = np.zeros(8), np.zeros(8)
    tgt[6] = 10.0  # far beyond the range: slews at the rate limit, stops at the range's end
    prev = 0.0
    for _ in range(200):
        a = actuator_step(a, tgt, P, h)
        assert a[6] - prev <= P.pitch_rate_max * h * (1 + 1e-12)
        prev = a[6]
    assert a[6] == P.dbeta_hi[1] == AF.pitch_max_tail - AF.blade_tail.theta0


def test_pitch_channels_map_to_offsets_and_non_finite_holds():
    P = ActuatorParams.from_airframe(AF)
    now = np.array([0, 0, 0, 0, 0, 0.01, 0.02, 0.03])
    c = ActuatorCommand(0, 0.5, 0.0, 0.5, 0.0, 0.0, True, b1=0.5, b2=-2.0, b3=math.nan)
    t = command_targets(c, P, now)
    assert t[5] == pytest.approx(0.5 * AF.blade_main.dbeta_scale)
    assert t[6] == P.dbeta_lo[1] and t[7] == 0.03
    nominal = command_targets(ActuatorCommand(0, 0.5, 0.0, 0.5, 0.0, 0.0, True), P, now)
    assert nominal[5:].tolist() == [0, 0, 0]


def test_sim_link_carries_eight_commands_and_eight_measured_states():
    c = ActuatorCommand(7, 0.6, -0.3, 0.55, 0.1, -0.2, True, b1=0.25, b2=-0.5, b3=0.125)
    back = decode_actuators_raw(_actuator_fields(c))
    assert back.as_array().tolist() == c.as_array().tolist() and back.armed
    s = ActuatorSample(9, ActuatorState(4000.0, -9000.0, 4100.0, 0.1, -0.2, 0.03, -0.04, 0.05))
    got = decode_telemetry_raw(esc_fields(s), servo_fields(s)).state
    assert (got.dbeta1, got.dbeta2, got.dbeta3) == (0.03, -0.04, 0.05)
    old = servo_fields(s)
    old = (old[0], 0b11, *old[2:4], 0.0, 0.0, 0.0, *old[7:])  # a plant without pitch servos
    assert decode_telemetry_raw(esc_fields(s), old).state.dbeta1 == 0.0


def test_a_pitch_range_without_hover_trim_is_refused_and_changes_nothing():
    before = dataclasses.asdict(AF)
    with pytest.raises(ValueError, match="no hover trim"):
        apply_plant_changes(AF, ["pitch_max_main=1.0"])
    with pytest.raises(ValueError, match="reversible tail"):
        apply_plant_changes(AF, ["pitch_min_tail=0.5"])
    assert dataclasses.asdict(AF) == before
    out = apply_plant_changes(AF, ["pitch_tau=x2", "pitch_rate_max=4", "pitch_max_main=15"])
    assert out.pitch_tau == 2 * AF.pitch_tau and out.pitch_rate_max == 4.0
    assert out.pitch_max_main == pytest.approx(math.radians(15))


def test_an_airframe_file_whose_pitch_range_leaves_no_trim_is_a_config_error(tmp_path):
    from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH
    text = DEFAULT_AIRFRAME_PATH.read_text().replace("pitch_max_main:  {value: 20.0",
                                                     "pitch_max_main:  {value: 2.0")
    p = tmp_path / "af.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match="no hover trim"):
        Airframe.from_yaml(p)


def test_calibration_refuses_a_torque_below_the_induced_torque():
    with pytest.raises(ValueError, match="profile drag"):
        BladeModel.calibrate(0.002, 1e-6, 2, 0.025, 0.23, 5.7, 0.2, -0.2, 0.3)
