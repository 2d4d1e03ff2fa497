"""What a flight log records, topic by topic (design.md §6.4): the ULog formats and the packing of
one vehicle step into 'D' messages.

Names follow PX4's uORB topics where the meaning is the same (``sensor_combined``,
``vehicle_local_position``, ``vehicle_attitude``, ``trajectory_setpoint``, ...), so PX4 habits and
tools find them; fields are in the MAVLink frames, NED and FRD (converted here by the sign flips of
:mod:`autopilot.model.frames`: (x, y, z)_NED = (x, −y, −z)_W, the same for body vectors,
q_NED←FRD = (w, x, −y, −z) of q_W←B), SI units. The timestamp of a sensor topic is its sample's
measurement time, of every other topic the step's vehicle time [µs].

========================  ==========================  ===============================================
topic                     when                        fields
========================  ==========================  ===============================================
sensor_combined           every step                  gyro_rad[3], accelerometer_m_s2[3] (FRD, raw)
sensor_mag                with a sample               x, y, z [gauss] (FRD)
vehicle_air_data          with a sample               baro_alt_meter, baro_pressure_pa
vehicle_visual_odometry   with a position fix         position[3] (NED, at the measurement time),
                                                      position_variance[3] [m²]
vehicle_gps_position      with a GPS fix              latitude_deg, longitude_deg, altitude_msl_m,
                                                      vel_n/e/d_m_s, eph, epv
vehicle_local_position    every step, estimate        x, y, z, vx, vy, vz, ax, ay, az (NED), heading
vehicle_attitude          every step, estimate        q[4] (NED←FRD, w x y z)
vehicle_angular_velocity  every step, estimate        xyz[3] [rad/s] (FRD)
estimator_status          10 Hz, EKF feedback         gyro_bias[3], accel_bias[3] (FRD), variances[15]
                                                      (pos, vel, att, gyro bias, accel bias), test
                                                      ratios, healthy / diverged / starved flags
trajectory_setpoint       armed with a reference      position[3], velocity[3], acceleration[3]
                                                      (NED), yaw, yawspeed, pitch, pitchspeed
vehicle_attitude_setpoint controller running          roll_body, pitch_body, yaw_body [rad] (NED)
actuator_outputs          every step                  noutputs (5), output[5] (the normalised
                                                      channels, HIL_ACTUATOR_CONTROLS order), armed
navig8_control            controller running          v_ad [m/s²], delta_tau[3] [N·m],
                                                      delta_force[2] [N], demand[5], saturated
vehicle_status            on change and 1 Hz          arming_state (1 standby, 2 armed, as PX4),
                                                      custom_mode (PX4 layout), landed_state,
                                                      failsafe, prearm_ok
========================  ==========================  ===============================================
"""

from __future__ import annotations

from autopilot.flightlog.ulog import Topic

__all__ = ["TOPICS", "StepPacker", "ESTIMATOR_PERIOD_US", "STATUS_PERIOD_US"]

#: estimator_status period [µs vehicle time] (10 Hz).
ESTIMATOR_PERIOD_US = 100_000
#: vehicle_status period when nothing changes [µs] (1 Hz).
STATUS_PERIOD_US = 1_000_000

F, D, B, U8, U32 = "float", "double", "bool", "uint8_t", "uint32_t"

TOPICS: tuple[Topic, ...] = (
    Topic("sensor_combined", ((F, "gyro_rad", 3), (F, "accelerometer_m_s2", 3))),
    Topic("sensor_mag", ((F, "x", 0), (F, "y", 0), (F, "z", 0))),
    Topic("vehicle_air_data", ((F, "baro_alt_meter", 0), (F, "baro_pressure_pa", 0))),
    Topic("vehicle_visual_odometry", ((F, "position", 3), (F, "position_variance", 3))),
    Topic("vehicle_gps_position", ((D, "latitude_deg", 0), (D, "longitude_deg", 0), (D, "altitude_msl_m", 0),
                                   (F, "vel_n_m_s", 0), (F, "vel_e_m_s", 0), (F, "vel_d_m_s", 0),
                                   (F, "eph", 0), (F, "epv", 0))),
    Topic("vehicle_local_position", tuple((F, n, 0) for n in ("x", "y", "z", "vx", "vy", "vz", "ax", "ay",
                                                              "az", "heading"))),
    Topic("vehicle_attitude", ((F, "q", 4),)),
    Topic("vehicle_angular_velocity", ((F, "xyz", 3),)),
    Topic("estimator_status", ((F, "gyro_bias", 3), (F, "accel_bias", 3), (F, "variances", 15),
                               (F, "pos_test_ratio", 0), (F, "mag_test_ratio", 0), (B, "healthy", 0),
                               (B, "diverged", 0), (B, "starved_imu", 0), (B, "starved_fix", 0))),
    Topic("trajectory_setpoint", ((F, "position", 3), (F, "velocity", 3), (F, "acceleration", 3),
                                  (F, "yaw", 0), (F, "yawspeed", 0), (F, "pitch", 0), (F, "pitchspeed", 0))),
    Topic("vehicle_attitude_setpoint", ((F, "roll_body", 0), (F, "pitch_body", 0), (F, "yaw_body", 0))),
    Topic("actuator_outputs", ((U32, "noutputs", 0), (F, "output", 5), (B, "armed", 0))),
    Topic("navig8_control", ((F, "v_ad", 0), (F, "delta_tau", 3), (F, "delta_force", 2), (F, "demand", 5),
                             (B, "saturated", 0))),
    Topic("vehicle_status", ((U8, "arming_state", 0), (U32, "custom_mode", 0), (U8, "landed_state", 0),
                             (B, "failsafe", 0), (B, "prearm_ok", 0))),
)
_ID = {t.name: i for i, t in enumerate(TOPICS)}


def _p(name: str):
    """(the bound pack function of topic ``name``'s data message, its fixed header values)."""
    s, size = TOPICS[_ID[name]].packer()
    return s.pack, (size, ord("D"), _ID[name])


class StepPacker:
    """Packs one vehicle step into ``buf`` (a bytearray). Plain floats and sign flips only: the
    per-step cost is a few struct packs (bench/logging.py measures it against the loop)."""

    def __init__(self):
        self._next_est_us = 0
        self._next_status_us = 0
        self._last_status = None
        for attr, name in (("imu", "sensor_combined"), ("mag", "sensor_mag"), ("baro", "vehicle_air_data"),
                           ("fix", "vehicle_visual_odometry"), ("gps", "vehicle_gps_position"),
                           ("lpos", "vehicle_local_position"), ("att", "vehicle_attitude"),
                           ("rate", "vehicle_angular_velocity"), ("est", "estimator_status"),
                           ("sp", "trajectory_setpoint"), ("asp", "vehicle_attitude_setpoint"),
                           ("act", "actuator_outputs"), ("ctl", "navig8_control"), ("st", "vehicle_status")):
            fn, head = _p(name)
            setattr(self, f"_{attr}", fn)
            setattr(self, f"_{attr}_h", head)

    def pack(self, buf: bytearray, frame, nav, vout, out, status) -> None:
        """Append this step's messages. ``frame`` SensorFrame, ``nav`` NavState or None, ``vout``
        VehicleOutput, ``out`` CoreOutput, ``status`` the EKF's EkfStatus of the step or None."""
        t = vout.time_us
        imu = frame.imu
        g = imu.gyro_B.tolist()
        a = imu.accel_B.tolist()
        buf += self._imu(*self._imu_h, imu.time_us, g[0], -g[1], -g[2], a[0], -a[1], -a[2])
        m = frame.mag
        if m is not None:
            f = m.field_B.tolist()
            buf += self._mag(*self._mag_h, m.time_us, f[0], -f[1], -f[2])
        b = frame.baro
        if b is not None:
            buf += self._baro(*self._baro_h, b.time_us, b.alt_m, 100.0 * b.pressure_hpa)
        fx = frame.fix
        if fx is not None:
            p = fx.pos_W.tolist()
            buf += self._fix(*self._fix_h, fx.time_us, p[0], -p[1], -p[2], *fx.var_m2.tolist())
        gp = frame.gps
        if gp is not None:
            v = gp.vel_W.tolist()
            buf += self._gps(*self._gps_h, gp.time_us, gp.lat_deg, gp.lon_deg, gp.alt_m, v[0], -v[1], -v[2],
                             gp.eph_m, gp.epv_m)
        if nav is not None:
            p, v, ac = nav.pos_W.tolist(), nav.vel_W.tolist(), nav.accel_W.tolist()
            buf += self._lpos(*self._lpos_h, t, p[0], -p[1], -p[2], v[0], -v[1], -v[2], ac[0], -ac[1], -ac[2],
                              -nav.euler[2])
            q = nav.q_WB.tolist()
            buf += self._att(*self._att_h, t, q[0], q[1], -q[2], -q[3])
            w = nav.omega_B.tolist()
            buf += self._rate(*self._rate_h, t, w[0], -w[1], -w[2])
            if status is not None and t >= self._next_est_us:
                self._next_est_us = t + ESTIMATOR_PERIOD_US
                bg, ba = nav.gyro_bias.tolist(), nav.accel_bias.tolist()
                buf += self._est(*self._est_h, t, bg[0], -bg[1], -bg[2], ba[0], -ba[1], -ba[2],
                                 *status.cov_diag.tolist(), status.fix_ratio, status.mag_ratio,
                                 not (status.diverged or status.starved), status.diverged, status.starved_imu,
                                 status.starved_fix)
        r = vout.ref
        if r is not None:
            p, v, ac = r.pos_W.tolist(), r.vel_W.tolist(), r.acc_W.tolist()
            buf += self._sp(*self._sp_h, t, p[0], -p[1], -p[2], v[0], -v[1], -v[2], ac[0], -ac[1], -ac[2],
                            -r.psi, -r.psi_dot, -r.theta, -r.theta_dot)
        c = out.cmd
        buf += self._act(*self._act_h, t, 5, c.w1, c.tail, c.w3, c.a1, c.a3, c.armed)
        ctl = out.control
        if ctl is not None:
            buf += self._asp(*self._asp_h, t, ctl.phi_d, -ctl.theta_d, -r.psi if r is not None else 0.0)
            dt, df = ctl.delta_tau, ctl.delta_force
            buf += self._ctl(*self._ctl_h, t, ctl.v_ad, dt[0], dt[1], dt[2], df[0], df[1],
                             *ctl.demand.tolist(), ctl.saturated)
        st = (2 if vout.armed else 1, vout.mode.custom_mode, vout.landed_state, vout.failsafe_active,
              vout.prearm_ok)
        if st != self._last_status or t >= self._next_status_us:
            self._last_status = st
            self._next_status_us = t + STATUS_PERIOD_US
            buf += self._st(*self._st_h, t, *st)
