"""The whole CascadeController (design.md §4): parameters, steady state, guards, closed loops."""

import math

import numpy as np
import pytest

from autopilot.control.actuator_model import ActuatorModel
from autopilot.control.allocation import trim_actuator_state
from autopilot.control.controller import CascadeController, ControlGains
from autopilot.control.lateral_ndi import LAW_INDI, LAW_NDI
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorState, ImuSample, NavState
from autopilot.model.frames import euler_from_quat, quat_from_rotvec, quat_mul, quat_to_R
from autopilot.navigation.trajectory import make_trajectory
from autopilot.params.store import ParamStore

DT = 0.01
Z3 = np.zeros(3)


@pytest.fixture(scope="module")
def af():
    return Airframe.from_yaml()


def _default_values() -> dict:
    store = ParamStore.load(values_path=None, persist=False)
    return {n: store[n] for n in store.names()}


def _nav(pos=(0.0, 0.0, 2.0), vel=Z3, q=(1.0, 0.0, 0.0, 0.0), omega=Z3, acc=Z3, bg=Z3, ba=Z3, t=0):
    q = np.asarray(q, dtype=float)
    return NavState(t, np.asarray(pos, float), np.asarray(vel, float), q, euler_from_quat(q),
                    np.asarray(omega, float), np.asarray(acc, float), np.asarray(bg, float),
                    np.asarray(ba, float))


def test_defaults_are_paper_table2_in_si_units_but_the_roll_p_and_the_indi_lateral_pair():
    # beyond Table 2 (docs/decisions.md "Lateral stiffness with the EKF"): roll angle P 8 (2.9 in
    # the paper) and the INDI lateral law's own y gains; the paper's NDI law keeps Table 2's y row
    g = ControlGains.defaults()
    # and pitch angle P 6 (2 in the paper; docs/decisions.md "Actuator feedback")
    assert g.attitude.kp == pytest.approx((8.0, 6.0, 4.8)) and g.attitude.kd == pytest.approx((16, 13.3, 16))
    p = g.position
    assert (p.kp_x, p.ki_x, p.kd_x, p.kp_z, p.ki_z, p.kd_z) == pytest.approx((3.1, 0.1, 2.7, 5.3, 1, 2.9))
    assert g.lateral.law == LAW_INDI and (g.lateral.k_p, g.lateral.k_d) == pytest.approx((9.0, 4.2))
    ndi = ControlGains.from_params({**_default_values(), "NI_LAT_LAW": LAW_NDI})
    assert (ndi.lateral.k_p, ndi.lateral.k_d) == pytest.approx((0.9, 1.4))
    assert g.heading_frame
    assert g.lateral.phi_max == pytest.approx(math.radians(45), rel=1e-6)
    n = g.network
    assert (n.gamma, n.e0, n.kappa, n.w_max, n.v_max) == pytest.approx((5, 1e-4, 0.01, 50, 3), rel=1e-6)
    # the network is off by default (params/schema/control.yaml NI_NN_EN: it limit-cycles on
    # aggressive lateral moves and adds nothing under the default INDI lateral law)
    assert not n.enabled and n.bias and not n.normalise


def test_every_control_parameter_is_used_by_from_params():
    store = ParamStore.load(values_path=None, persist=False)
    names = [n for n in store.names() if n.startswith("NI_")]
    used = []

    class Spy(dict):
        def __getitem__(self, k):
            used.append(k)
            return store[k]
    ControlGains.from_params(Spy())
    assert sorted(set(used)) == sorted(names)


def test_parameter_change_reaches_the_gains():
    store = ParamStore.load(values_path=None, persist=False)
    store.set("NI_PHI_MAX", 30.0)
    store.set("NI_NN_EN", 0)
    g = ControlGains.from_params(store)
    assert g.lateral.phi_max == pytest.approx(math.radians(30)) and not g.network.enabled


def test_hover_trim_is_a_fixed_point_of_the_controller(af):
    c = CascadeController(af, ControlGains.defaults(), DT)
    trim = trim_actuator_state(af, np.array([0, 0, 0, 0, af.mass * af.gravity]))
    nav = _nav()
    c.reset(nav, trim)
    f_B = np.array([0.0, 0.0, af.gravity])
    for _ in range(50):
        out = c.update(nav, Z3, f_B, make_trajectory("hover", nav.pos_W).reference(0.0))
    assert not out.saturated and out.valid
    assert out.cmd[0] == pytest.approx(trim.omega1 / af.omega_main_max, rel=1e-9)
    assert np.allclose(out.delta_tau, 0, atol=1e-9) and np.allclose(out.delta_force, 0, atol=1e-7)
    assert out.phi_d == pytest.approx(0, abs=1e-12)
    cmd = out.actuator_command(1234, True)
    assert cmd.time_us == 1234 and cmd.armed and cmd.w1 == out.cmd[0]


def test_imu_biases_from_the_estimate_are_subtracted(af):
    gains = ControlGains.defaults()
    trim = trim_actuator_state(af, np.array([0, 0, 0, 0, af.mass * af.gravity]))
    bg, ba = np.array([0.01, -0.02, 0.005]), np.array([0.05, 0.03, -0.04])
    ref = make_trajectory("hover", (0, 0, 2.0)).reference(0.0)
    outs = []
    for nav, gyro, acc in ((_nav(), Z3, np.array([0, 0, af.gravity])),
                           (_nav(bg=bg, ba=ba), bg, np.array([0, 0, af.gravity]) + ba)):
        c = CascadeController(af, gains, DT)
        c.reset(nav, trim)
        for _ in range(5):
            o = c.update(nav, gyro, acc, ref)
        outs.append(o.cmd)
    assert np.allclose(outs[0], outs[1], atol=1e-12)


def test_non_finite_input_holds_the_last_command(af):
    c = CascadeController(af, ControlGains.defaults(), DT)
    nav = _nav()
    ref = make_trajectory("hover", nav.pos_W).reference(0.0)
    good = c.update(nav, Z3, np.array([0, 0, af.gravity]), ref)
    bad = c.update(nav, np.array([np.nan, 0, 0]), np.array([0, 0, af.gravity]), ref)
    assert not bad.valid and bad.cmd == good.cmd
    # the bad sample left no trace in the filters, integrators or weights: the next step is sound
    again = c.update(nav, Z3, np.array([0, 0, af.gravity]), ref)
    assert again.valid and np.allclose(again.cmd, good.cmd, atol=1e-9)


def test_theta_reference_is_capped(af):
    c = CascadeController(af, ControlGains.defaults(), DT)
    nav = _nav()
    ref = make_trajectory("pitch-hover", nav.pos_W, theta_target_rad=1.55, tilt_margin_rad=0.0)
    out = c.update(nav, Z3, np.array([0, 0, af.gravity]), ref.reference(ref.duration_s))
    assert out.theta_d == pytest.approx(math.radians(83), rel=1e-6)


# --- closed loop on a small rigid-body model of our own (full rotor forces of design.md §3.3) ----------

class _RigidBody:
    """6-DOF body with the actuators of :class:`ActuatorModel`, forces and moments of §3.3
    (side force, reaction torques, c·sinγ terms included), semi-implicit Euler at 500 Hz."""

    def __init__(self, af, pos, act: ActuatorState, n_sub=5):
        self.af, self.n = af, n_sub
        self.act = ActuatorModel(af, DT / n_sub)
        self.act.reset(act)
        self.p, self.v = np.array(pos, float), np.zeros(3)
        self.q, self.w = np.array([1.0, 0, 0, 0]), np.zeros(3)
        self.sf = np.zeros(3)

    def wrench(self):
        af, s = self.af, self.act.state
        n1, n2, n3 = af.rotor_axes(s.alpha1, s.alpha3)
        F1, F3 = af.k_T_main * s.omega1**2 * n1, af.k_T_main * s.omega3**2 * n3
        F2 = af.k_T_tail * s.omega2 * abs(s.omega2) * n2
        tau = (np.cross(af.p1, F1) + np.cross(af.p3, F3) + np.cross(af.p2, F2)
               + af.k_To_main * s.omega1**2 * n1 - af.k_To_main * s.omega3**2 * n3
               + af.k_To_tail * s.omega2**2 * n2)
        return F1 + F2 + F3, tau

    def step(self, cmd):
        """Hold the normalised channels ``cmd`` (w1, tail, w3, a1, a3, nominal pitch) for one control step."""
        h, af = DT / self.n, self.af
        w1, s, w3, a1, a3 = cmd[:5]
        assert tuple(cmd[5:]) == (0.0, 0.0, 0.0)  # mode 0: this body has no blade pitch
        targets = (w1 * af.omega_main_max, s * af.omega_tail_max, w3 * af.omega_main_max,
                   a1 * af.tilt_max, a3 * af.tilt_max)
        for _ in range(self.n):
            self.act.step(*targets)
            F, tau = self.wrench()
            R = quat_to_R(self.q)
            a = R @ F / af.mass - np.array([0, 0, af.gravity])
            wd = af.inertia_inv @ (tau - np.cross(self.w, af.inertia @ self.w))
            self.v += a * h
            self.p += self.v * h
            self.w += wd * h
            self.q = quat_mul(self.q, quat_from_rotvec(self.w * h))
            self.sf = F / af.mass

    def nav(self):
        return _nav(self.p.copy(), self.v.copy(), self.q.copy(), self.w.copy())


def _fly_own(af, case, T, **traj):
    tr = make_trajectory(case, (0.0, 0.0, 3.0), **traj)
    trim = trim_actuator_state(af, np.array([0, 0, 0, 0, af.mass * af.gravity]))
    body = _RigidBody(af, tr.reference(0).pos_W, trim)
    c = CascadeController(af, ControlGains.defaults(), DT)
    c.reset(body.nav(), trim)
    body.sf = np.array([0, 0, af.gravity])
    errs = []
    for k in range(int(T / DT)):
        ref = tr.reference(k * DT)
        nav = body.nav()
        out = c.update(nav, nav.omega_B, body.sf, ref)
        body.step(out.cmd)
        errs.append(np.concatenate([ref.pos_W - nav.pos_W, [ref.theta - nav.euler[1]]]))
    return np.array(errs)


def test_closed_loop_hover_on_a_rigid_body_holds_position(af):
    errs = _fly_own(af, "hover", 20.0)
    # the model trim is not the full-plant trim (side force, reaction torque): a small transient
    assert np.max(np.abs(errs[-500:, :3])) < 0.01
    assert np.sqrt(np.mean(errs[:, :3] ** 2)) < 0.01


def test_closed_loop_sidestep_on_a_rigid_body_arrives(af):
    errs = _fly_own(af, "sidestep", 17.0, distance_m=2.0)
    assert np.max(np.abs(errs[-200:, 1])) < 0.02
    assert np.max(np.abs(errs[:, [0, 2]])) < 0.01


# --- closed loop on the real plant (sitl.plant.Plant), truth feedback, no wind ------------------------

class _TruthImu:
    """Noiseless IMU (truth rates and specific force); no other sensors: truth-state feedback."""

    def measure(self, time_us, truth, specific_force_B):
        return ImuSample(time_us, truth.omega_B.copy(), specific_force_B.copy()), None, None, None, None


def _fly_plant(af, case, T):
    from autopilot.model.sim_config import load_sim_config
    from sitl.plant import Plant
    from sitl.wind import NoWind

    plant = Plant(af, load_sim_config(), NoWind(), _TruthImu())
    tr = make_trajectory(case, (0.0, 0.0, 5.0), tilt_max_rad=af.tilt_max)
    r0 = tr.reference(0.0)
    start = plant.hover_trim_state(r0.pos_W, r0.theta, r0.psi)  # the full-plant trim
    plant.reset(start)
    c = CascadeController(af, ControlGains.defaults(), plant.dt_s)
    fr = plant.frame()
    c.reset(_truth_nav(fr.truth), start.actuators)
    errs, sat = [], 0
    for k in range(int(round(T / plant.dt_s))):
        ref = tr.reference(k * plant.dt_s)
        nav = _truth_nav(fr.truth)
        out = c.update(nav, fr.imu.gyro_B, fr.imu.accel_B, ref)
        sat += out.saturated
        errs.append([*(ref.pos_W - nav.pos_W), ref.theta - nav.euler[1],
                     math.remainder(ref.psi - nav.euler[2], 2 * math.pi)])
        fr = plant.step(out.actuator_command(fr.time_us, True))
    return np.array(errs), sat


def _truth_nav(tr):
    return NavState(tr.time_us, tr.pos_W, tr.vel_W, tr.q_WB, euler_from_quat(tr.q_WB), tr.omega_B, tr.accel_W,
                    Z3, Z3)


def test_plant_hover_20s_with_truth_feedback_holds_within_a_centimetre(af):
    errs, sat = _fly_plant(af, "hover", 20.0)
    assert sat == 0
    assert np.max(np.abs(errs[:, :3])) < 0.01
    assert np.max(np.abs(errs[:, 3:])) < 0.002


def test_plant_paper_path_first_30s_with_truth_feedback_beats_table4(af):
    errs, sat = _fly_plant(af, "paper", 30.0)
    rmse = np.sqrt(np.mean(errs**2, axis=0))
    table4 = np.array([0.0281, 0.1913, 0.0062, 0.0082, 0.0082])
    # x starts with a 1 m/s velocity error (the vehicle is at rest, ẋ_d(0) = 1 m/s): allow it
    assert rmse[0] < 0.05
    assert np.all(rmse[1:] < table4[1:]), rmse
    assert sat == 0


# --- the actuator model (closed-form discretisation) ---------------------------------------------

def test_servo_closed_form_matches_fine_integration_of_the_rate_limited_lag(af):
    from autopilot.control.actuator_model import servo_step

    tau, r = af.servo_tau, af.servo_rate_max
    for a0, cmd in ((0.0, 1.0), (0.5, 0.45), (-0.2, -1.4), (1.0, 0.99), (0.0, 0.21)):
        a, h = a0, 1e-6
        for _ in range(int(DT / h)):
            a += max(-r, min(r, (cmd - a) / tau)) * h
        assert servo_step(a0, cmd, DT, tau, r) == pytest.approx(a, abs=1e-5)


def test_motor_model_is_the_exact_first_order_step(af):
    m = ActuatorModel(af, DT)
    m.reset(ActuatorState(3000.0, 0.0, 3000.0, 0.0, 0.0))
    m.step(5000.0, 1000.0, 4000.0, 0.0, 0.0)
    d = math.exp(-DT / af.motor_tau)
    s = m.state
    assert s.omega1 == pytest.approx(5000 + (3000 - 5000) * d)
    assert s.omega2 == pytest.approx(1000 * (1 - d)) and s.omega3 == pytest.approx(4000 + (3000 - 4000) * d)
    assert np.allclose(m.v, af.K @ af.U_from_actuators(s.omega1, s.omega2 * abs(s.omega2), s.omega3, 0, 0))


def test_set_gains_in_flight_keeps_the_state_and_changes_the_law(af):
    store = ParamStore.load(values_path=None, persist=False)
    store.set("NI_NN_EN", 1)  # the network's weights are part of the state that must survive
    c = CascadeController(af, ControlGains.from_params(store), DT)
    nav = _nav(pos=(0.0, 0.3, 2.0))
    ref = make_trajectory("hover", (0.0, 0.0, 2.0)).reference(0.0)
    f_B = np.array([0.0, 0.0, af.gravity])
    for _ in range(30):
        c.update(nav, Z3, f_B, ref)
    W, act = c.network.W.copy(), c.actuators.state
    assert np.any(W)
    store.set("NI_PHI_MAX", 10.0)
    store.set("NI_FILT_HZ", 15.0)
    c.set_gains(ControlGains.from_params(store))
    assert np.array_equal(c.network.W, W) and c.actuators.state == act
    assert c.filter.cutoff_hz == 15.0
    out = c.update(_nav(pos=(0.0, 50.0, 2.0)), Z3, f_B, ref)
    assert abs(out.phi_d) == pytest.approx(math.radians(10.0), rel=1e-6)


def test_heading_frame_option_tracks_a_diagonal_step_at_yaw_90_deg(af):
    """At ψ = 90° the paper's decomposition is singular (g = −Z cψ/m = 0; it diverges there);
    the heading-frame inversion (NI_POS_FRAME = 1) flies it."""
    import dataclasses

    from autopilot.model.datatypes import Reference
    from autopilot.model.sim_config import load_sim_config
    from autopilot.navigation.trajectory import min_jerk
    from sitl.plant import Plant
    from sitl.wind import NoWind

    psi = math.pi / 2
    plant = Plant(af, load_sim_config(), NoWind(), _TruthImu())
    o = np.array([0.0, 0.0, 5.0])
    start = plant.hover_trim_state(o, 0.0, psi)
    plant.reset(start)
    gains = dataclasses.replace(ControlGains.defaults(), heading_frame=True)
    c = CascadeController(af, gains, plant.dt_s)
    fr = plant.frame()
    c.reset(_truth_nav(fr.truth), start.actuators)
    errs = []
    for k in range(1200):
        s, sd, sdd = min_jerk(k * plant.dt_s, 1.0, 4.0)
        ref = Reference(o + (s, s, 0.0), np.array((sd, sd, 0.0)), np.array((sdd, sdd, 0.0)), psi=psi)
        nav = _truth_nav(fr.truth)
        out = c.update(nav, fr.imu.gyro_B, fr.imu.accel_B, ref)
        errs.append(ref.pos_W - nav.pos_W)
        fr = plant.step(out.actuator_command(fr.time_us, True))
    errs = np.abs(np.array(errs))
    assert np.max(errs) < 0.1
    assert np.max(errs[-100:]) < 0.01
