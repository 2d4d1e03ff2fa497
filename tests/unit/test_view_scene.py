"""The viewer's geometry and its sources (design.md §7.5): what it draws is the model's geometry
and thrust, in the paper's frames, from whichever source; no viewer needed here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.actuator_telemetry import MAVLink_esc_status_message
from autopilot.model import frames
from autopilot.model.airframe import Airframe
from gcs_scripts.client.px4_modes import custom_mode_of
from gcs_scripts.view.feeds import TelemetryFeed, physical_from_commands
from gcs_scripts.view.scene import (
    VehicleGeometry,
    ViewSample,
    channel_group,
    tracking_error_columns,
    tracking_errors,
)

AF = Airframe.from_yaml()


class FakeView:
    def __init__(self):
        self.samples: list[ViewSample] = []
        self.events: list[tuple[float, str]] = []

    def due(self, t_s):
        return True

    def sample(self, s):
        self.samples.append(s)
        return True

    def event(self, t_s, text, level="INFO"):
        self.events.append((t_s, text))


def _rot(q, v):
    return frames.quat_to_R(q) @ np.asarray(v, dtype=float)


@pytest.mark.parametrize("a1,a3", [(0.0, 0.0), (0.4, -0.7), (-1.5, 1.2)])
def test_rotor_frames_turn_the_disc_normal_onto_each_thrust_axis(a1, a3):
    g = VehicleGeometry(AF)
    axes = g.axes(a1, a3)
    qs = g.disc_quaternions(axes)
    for q, n in zip(qs, axes):
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert _rot(q, [0, 0, 1]) == pytest.approx(n, abs=1e-12)
    # the disc outline lies in the plane normal to the axis, at the rotor's radius
    for q, n, r in zip(qs, axes, g.radius_m):
        pts = np.array([_rot(q, p) for p in g.disc_outline(r)])
        assert pts @ n == pytest.approx(np.zeros(len(pts)), abs=1e-12)
        assert np.linalg.norm(pts, axis=1) == pytest.approx(np.full(len(pts), r))


def test_thrust_arrows_point_along_the_rotor_axes_with_k_T_omega_squared():
    g = VehicleGeometry(AF)
    w_hover = math.sqrt(AF.hover_thrust / 2.0 / AF.k_T_main)
    act = {"omega1": w_hover, "omega2": -300.0, "omega3": w_hover, "alpha1": 0.3, "alpha3": -0.2}
    hubs, arrows, axes = g.thrust_arrows(act)
    assert hubs == pytest.approx(np.vstack([AF.p1, AF.p2, AF.p3]))
    assert np.linalg.norm(arrows[0]) == pytest.approx(0.5)  # a main rotor at hover draws 0.5 m
    assert np.linalg.norm(arrows[2]) == pytest.approx(0.5)
    for i in (0, 2):
        assert arrows[i] / np.linalg.norm(arrows[i]) == pytest.approx(axes[i])
    # a reversed tail pushes down its axis: k_T2 w|w| < 0
    assert arrows[1] == pytest.approx(axes[1] * AF.k_T_tail * -300.0 * 300.0 / AF.hover_thrust)
    assert arrows[1][2] < 0


def test_vectorised_columns_equal_the_per_sample_geometry():
    g = VehicleGeometry(AF)
    rng = np.random.default_rng(3)
    n = 7
    w1, w3 = rng.uniform(0, 7000, n), rng.uniform(0, 7000, n)
    w2 = rng.uniform(-3000, 3000, n)
    a1, a3 = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
    arrows, qs = g.thrust_columns(w1, w2, w3, a1, a3)
    for k in range(n):
        _, arr, axes = g.thrust_arrows({"omega1": w1[k], "omega2": w2[k], "omega3": w3[k],
                                        "alpha1": a1[k], "alpha3": a3[k]})
        assert arrows[k] == pytest.approx(arr)
        assert qs[k] == pytest.approx(g.disc_quaternions(axes))


def test_tracking_errors_are_actual_minus_desired_with_angles_wrapped():
    q = frames.quat_from_euler(0.1, 0.2, math.pi - 0.05)
    s = ViewSample(t_s=1.0, pos_W=np.array([1.0, 2.0, 5.0]), q_WB=q, pos_d_W=np.array([0.5, 2.5, 5.0]),
                   euler_d=(0.0, math.nan, -math.pi + 0.05))
    pos_err, att_err = tracking_errors(s)
    assert pos_err == pytest.approx([0.5, -0.5, 0.0])
    assert att_err[0] == pytest.approx(0.1)
    assert math.isnan(att_err[1])                       # unknown desired: not plotted
    assert att_err[2] == pytest.approx(-0.1)            # across ±pi: the short way round
    cols = tracking_error_columns(s.pos_W[None], q[None], s.pos_d_W[None], np.array([s.euler_d]))
    assert cols[0][0] == pytest.approx(pos_err)
    assert cols[1][0][[0, 2]] == pytest.approx(att_err[[0, 2]]) and math.isnan(cols[1][0][1])
    assert tracking_errors(ViewSample(t_s=0.0, pos_W=np.zeros(3), q_WB=q))[0].tolist() != [0, 0, 0]


def test_channels_are_grouped_by_name_without_the_rotor_number():
    assert [channel_group(n) for n in ("omega1", "omega2", "alpha3", "beta1", "beta3", "cmd6")] == [
        "omega", "omega", "alpha", "beta", "beta", "cmd"]


def test_commands_scale_as_the_plant_scales_them():
    p = physical_from_commands([0.5, -0.25, 1.0, 0.5, -1.0, 0.3], AF)
    assert p["omega1"] == pytest.approx(0.5 * AF.omega_main_max)
    assert p["omega2"] == pytest.approx(-0.25 * AF.omega_tail_max)
    assert p["alpha3"] == pytest.approx(-AF.tilt_max)
    assert p["cmd6"] == pytest.approx(0.3)               # a further channel keeps its value


def _mav():
    return mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def test_telemetry_feed_converts_ned_to_the_paper_frames_and_reports_events():
    view = FakeView()
    feed = TelemetryFeed(view, AF)
    m = _mav()
    q_W = frames.quat_from_euler(0.05, -0.1, 0.7)
    q_ned = frames.quat_ned_from_w(q_W)
    armed_pos = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    feed(m.heartbeat_encode(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_PX4,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode_of("LOITER"), 0))
    feed(m.attitude_quaternion_encode(1000, *q_ned, 0, 0, 0))
    feed(m.position_target_local_ned_encode(1000, 1, 0, 3.0, -4.0, -5.0, 0, 0, 0, 0, 0, 0, -0.7, 0))
    esc = MAVLink_esc_status_message(0, 1_000_000, [6000, -1200, 6100, 0], [math.nan] * 4, [math.nan] * 4)
    feed(mavlink.MAVLink(None).decode(bytearray(esc.pack(m))))  # pymavlink's UNKNOWN_291
    feed(m.actuator_output_status_encode(1000, 5, [0.5, 0.1, 0.5, 0.25, -0.5] + [0.0] * 27))
    feed(m.local_position_ned_encode(1010, 3.2, -4.1, -5.05, 0, 0, 0))
    feed(m.heartbeat_encode(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_PX4, armed_pos,
                            custom_mode_of("OFFBOARD"), 0))
    feed(m.statustext_encode(mavlink.MAV_SEVERITY_CRITICAL, b"Failsafe: estimator_failure"))
    s = view.samples[-1]
    assert s.t_s == pytest.approx(1.010)
    assert s.pos_W == pytest.approx([3.2, 4.1, 5.05])           # (x, -y, -z) of NED
    assert s.pos_d_W == pytest.approx([3.0, 4.0, 5.0])
    assert s.q_WB == pytest.approx(q_W, abs=1e-6)
    assert s.euler_d[2] == pytest.approx(0.7)                   # psi = -yaw_NED
    assert s.actuators["omega1"] == pytest.approx(6000 * 2 * math.pi / 60)
    assert s.actuators["omega2"] == pytest.approx(-1200 * 2 * math.pi / 60)  # the ESC, not the command
    assert s.actuators["alpha1"] == pytest.approx(0.25 * AF.tilt_max)
    texts = [t for _, t in view.events]
    assert texts == ["disarmed", "mode LOITER", "armed", "mode OFFBOARD", "Failsafe: estimator_failure"]


def test_telemetry_feed_prefers_the_forwarded_truth_and_ignores_bad_messages():
    from autopilot.model.geo import Home

    view = FakeView()
    feed = TelemetryFeed(view, AF)
    m = _mav()
    home = Home(47.0, 8.0, 400.0)
    feed(m.home_position_encode(int(47.0e7), int(8.0e7), 400000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
    lat, lon, alt = home.to_global(1.0, 2.0, -3.0)
    q_ned = frames.quat_ned_from_w(frames.quat_from_euler(0.0, 0.2, 0.0))
    feed(m.hil_state_quaternion_encode(2_000_000, list(q_ned), 0, 0, 0, int(round(lat * 1e7)),
                                       int(round(lon * 1e7)), int(round(alt * 1000)), 0, 0, 0, 0, 0, 0, 0, 0))
    feed(m.attitude_quaternion_encode(2000, 1, 0, 0, 0, 0, 0, 0))
    feed(m.local_position_ned_encode(2000, 9.0, 9.0, 9.0, 0, 0, 0))  # the estimate: not drawn now
    feed(object())                                                   # never raises
    assert len(view.samples) == 1
    s = view.samples[0]
    assert s.t_s == pytest.approx(2.0)
    assert s.pos_W == pytest.approx([1.0, -2.0, 3.0], abs=0.02)
    assert frames.euler_from_quat(s.q_WB)[1] == pytest.approx(0.2, abs=1e-6)
