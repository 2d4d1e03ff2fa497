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
vehicle_local_position    50 Hz [*]_, estimate        x, y, z, vx, vy, vz, ax, ay, az (NED), heading
vehicle_attitude          50 Hz [*]_, estimate        q[4] (NED←FRD, w x y z)
vehicle_angular_velocity  50 Hz [*]_, estimate        xyz[3] [rad/s] (FRD)
estimator_status          10 Hz, EKF feedback         gyro_bias[3], accel_bias[3] (FRD), variances[15]
                                                      (pos, vel, att, gyro bias, accel bias), test
                                                      ratios, healthy / diverged / starved flags
trajectory_setpoint       50 Hz [*]_, reference       position[3], velocity[3], acceleration[3]
                                                      (NED), yaw, yawspeed, pitch, pitchspeed
vehicle_attitude_setpoint 50 Hz [*]_, controller      roll_body, pitch_body, yaw_body [rad] (NED)
actuator_outputs          every step                  noutputs (8), output[8] (the normalised
                                                      channels, HIL_ACTUATOR_CONTROLS order: w1,
                                                      tail, w3, a1, a3, b1, b2, b3), armed
navig8_blade_pitch        every actuator sample       dbeta[3]: the measured blade-pitch offsets
                                                      β − β0 [rad] (design.md §3.8)
navig8_control            50 Hz [*]_, controller      v_ad [m/s²], delta_tau[3] [N·m],
                                                      delta_force[2] [N], demand[5], saturated
vehicle_status            on change and 1 Hz          arming_state (1 standby, 2 armed, as PX4),
                                                      custom_mode (PX4 layout), landed_state,
                                                      failsafe, prearm_ok
========================  ==========================  ===============================================

.. [*] In flight, every other step (50 Hz: PX4 logs vehicle_attitude and its setpoint at 20 Hz by
   default, its high-rate profile at the full rate); every step (100 Hz) with ``SDLOG_HIGH_RATE``
   1, on the ground armed and at the disarming step. The steps in flight are queued and packed in
   batches of :data:`BATCH_STEPS` (one struct call per step), which halves their cost.
"""

from __future__ import annotations

import functools
import struct

from autopilot.commander.modes import FlightMode
from autopilot.flightlog.ulog import Topic

__all__ = ["TOPICS", "StepPacker", "ESTIMATOR_PERIOD_US", "STATUS_PERIOD_US", "BATCH_STEPS"]

#: estimator_status period [µs vehicle time] (10 Hz).
ESTIMATOR_PERIOD_US = 100_000
#: vehicle_status period when nothing changes [µs] (1 Hz).
STATUS_PERIOD_US = 1_000_000
#: In-flight steps queued before they are packed together (warm code: about half the cost).
BATCH_STEPS = 50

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
    Topic("actuator_outputs", ((U32, "noutputs", 0), (F, "output", 8), (B, "armed", 0))),
    Topic("navig8_blade_pitch", ((F, "dbeta", 3),)),
    Topic("navig8_control", ((F, "v_ad", 0), (F, "delta_tau", 3), (F, "delta_force", 2), (F, "demand", 5),
                             (B, "saturated", 0))),
    Topic("vehicle_status", ((U8, "arming_state", 0), (U32, "custom_mode", 0), (U8, "landed_state", 0),
                             (B, "failsafe", 0), (B, "prearm_ok", 0))),
)
_ID = {t.name: i for i, t in enumerate(TOPICS)}


def _header(name: str) -> bytes:
    """The 5 constant bytes that open topic ``name``'s data messages: msg_size, 'D', msg_id."""
    _, size = TOPICS[_ID[name]].packer()
    return struct.pack("<HBH", size, ord("D"), _ID[name])


def _body(name: str) -> str:
    """The struct codes of topic ``name``'s timestamp and fields."""
    return TOPICS[_ID[name]].packer()[0].format[4:]  # after "<HBH"


def _p(name: str):
    """Topic ``name``'s data-message packer with the header bound: ``f(timestamp, *values)``."""
    return functools.partial(struct.Struct("<5s" + _body(name)).pack, _header(name))


#: The topics of a step in flight (estimate, reference and controller all present), packed by one
#: struct call: every step with SDLOG_HIGH_RATE, else every other step (50 Hz) ...
FLYING = ("sensor_combined", "vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity",
          "trajectory_setpoint", "actuator_outputs", "vehicle_attitude_setpoint", "navig8_control")
#: ... and the steps between: the IMU sample and the actuator commands (every step, 100 Hz).
LIGHT = ("sensor_combined", "actuator_outputs")


class StepPacker:
    """Packs one vehicle step into ``buf`` (a bytearray). Plain floats and sign flips only: the
    per-step cost is a few struct packs, one for all the topics of a step in flight
    (bench/logging_cost.py measures it against the loop)."""

    def __init__(self, high_rate: bool = False):
        self.high_rate = bool(high_rate)
        self._full_next = True
        self._next_est_us = 0
        self._next_status_us = 0
        self._last_status = None
        for attr, name in (("imu", "sensor_combined"), ("mag", "sensor_mag"), ("baro", "vehicle_air_data"),
                           ("fix", "vehicle_visual_odometry"), ("gps", "vehicle_gps_position"),
                           ("lpos", "vehicle_local_position"), ("att", "vehicle_attitude"),
                           ("rate", "vehicle_angular_velocity"), ("est", "estimator_status"),
                           ("sp", "trajectory_setpoint"), ("asp", "vehicle_attitude_setpoint"),
                           ("act", "actuator_outputs"), ("ctl", "navig8_control"), ("st", "vehicle_status"),
                           ("bp", "navig8_blade_pitch")):
            setattr(self, f"_{attr}", _p(name))
        self._queue: list[tuple] = []
        #: Steps lost to a value no ULog field can hold (a float beyond float32).
        self.unpackable_steps = 0
        self._fly = struct.Struct("<" + "".join("5s" + _body(n) for n in FLYING)).pack
        self._h = tuple(_header(n) for n in FLYING)
        self._light = struct.Struct("<" + "".join("5s" + _body(n) for n in LIGHT)).pack
        self._hl = tuple(_header(n) for n in LIGHT)
        self._custom_mode = {m: m.custom_mode for m in FlightMode}
        self._mode, self._mode_cm = None, 0

    def pack(self, buf: bytearray, frame, nav, vout, out, status) -> None:
        """Append this step's messages. ``frame`` SensorFrame, ``nav`` NavState or None, ``vout``
        VehicleOutput, ``out`` CoreOutput, ``status`` the EKF's EkfStatus of the step or None."""
        t = vout.time_us
        imu = frame.imu
        r = vout.ref
        c = out.cmd
        ctl = out.control
        if nav is not None and r is not None and ctl is not None:  # in flight: queued, packed in batches
            q = self._queue
            if self._full_next:
                q.append((frame, nav, r.pos_W.tolist(), r.vel_W.tolist(), r.acc_W.tolist(), r.psi, r.psi_dot,
                          r.theta, r.theta_dot, c, ctl, t))
                self._full_next = self.high_rate
            else:  # every other step: the IMU and the actuator commands only
                q.append((frame, c, t))
                self._full_next = True
            if len(q) >= BATCH_STEPS:
                self.drain(buf)
        else:
            if self._queue:  # each topic's messages stay in time order
                self.drain(buf)
            self._pack_each(buf, t, imu, nav, r, c, ctl)
            self._pack_sensors(buf, frame)
        if nav is not None and status is not None and t >= self._next_est_us:
            self._next_est_us = t + ESTIMATOR_PERIOD_US
            bg, ba = nav.gyro_bias.tolist(), nav.accel_bias.tolist()
            buf += self._est(t, bg[0], -bg[1], -bg[2], ba[0], -ba[1], -ba[2],
                             *status.cov_diag.tolist(), status.fix_ratio, status.mag_ratio,
                             not (status.diverged or status.starved), status.diverged, status.starved_imu,
                             status.starved_fix)
        mode = vout.mode
        if mode is not self._mode:  # (an Enum hashes in Python: looked up on a change only)
            self._mode, self._mode_cm = mode, self._custom_mode[mode]
        st = (2 if vout.armed else 1, self._mode_cm, vout.landed_state, vout.failsafe_active, vout.prearm_ok)
        if st != self._last_status or t >= self._next_status_us:
            self._last_status = st
            self._next_status_us = t + STATUS_PERIOD_US
            buf += self._st(t, *st)

    def drain(self, buf: bytearray) -> None:
        """Pack the queued in-flight steps (one struct call each) into ``buf``. The queue holds the
        step's own values, never written again (the decoded sample, the estimate's copies, the
        controller output), and the reference's values, copied when queued: a Reference's arrays
        may be held by what produced it (a held setpoint), so the step's values are taken then."""
        q, self._queue = self._queue, []
        fly, h0, h1, h2, h3, h4, h5, h6, h7 = self._fly, *self._h
        light, l0, l1 = self._light, *self._hl
        sensors = self._pack_sensors
        for item in q:
            if len(item) == 3:
                frame, c, t = item
                imu = frame.imu
                g, a = imu.gyro_B.tolist(), imu.accel_B.tolist()
                try:
                    buf += light(l0, imu.time_us, g[0], -g[1], -g[2], a[0], -a[1], -a[2],
                                 l1, t, 8, c.w1, c.tail, c.w3, c.a1, c.a3, c.b1, c.b2, c.b3, c.armed)
                    sensors(buf, frame)
                except (OverflowError, struct.error):
                    self.unpackable_steps += 1
                continue
            frame, nav, rp, rv, ra, psi, psi_dot, theta, theta_dot, c, ctl, t = item
            imu = frame.imu
            g, a = imu.gyro_B.tolist(), imu.accel_B.tolist()
            p, v, ac = nav.pos_W.tolist(), nav.vel_W.tolist(), nav.accel_W.tolist()
            qu, w = nav.q_WB.tolist(), nav.omega_B.tolist()
            dt, df = ctl.delta_tau, ctl.delta_force
            try:
                m = fly(
                    h0, imu.time_us, g[0], -g[1], -g[2], a[0], -a[1], -a[2],
                    h1, t, p[0], -p[1], -p[2], v[0], -v[1], -v[2], ac[0], -ac[1], -ac[2], -nav.euler[2],
                    h2, t, qu[0], qu[1], -qu[2], -qu[3],
                    h3, t, w[0], -w[1], -w[2],
                    h4, t, rp[0], -rp[1], -rp[2], rv[0], -rv[1], -rv[2], ra[0], -ra[1], -ra[2],
                    -psi, -psi_dot, -theta, -theta_dot,
                    h5, t, 8, c.w1, c.tail, c.w3, c.a1, c.a3, c.b1, c.b2, c.b3, c.armed,
                    h6, t, ctl.phi_d, -ctl.theta_d, -psi,
                    h7, t, ctl.v_ad, dt[0], dt[1], dt[2], df[0], df[1], *ctl.demand.tolist(), ctl.saturated)
                buf += m
                sensors(buf, frame)
            except (OverflowError, struct.error):  # a value beyond float32: that step is lost
                self.unpackable_steps += 1

    def _pack_sensors(self, buf: bytearray, frame) -> None:
        """The samples other than the IMU's that ``frame`` carries."""
        m = frame.mag
        if m is not None:
            f = m.field_B.tolist()
            buf += self._mag(m.time_us, f[0], -f[1], -f[2])
        b = frame.baro
        if b is not None:
            buf += self._baro(b.time_us, b.alt_m, 100.0 * b.pressure_hpa)
        fx = frame.fix
        if fx is not None:
            p = fx.pos_W.tolist()
            buf += self._fix(fx.time_us, p[0], -p[1], -p[2], *fx.var_m2.tolist())
        am = frame.actuators
        if am is not None:
            st = am.state
            buf += self._bp(am.time_us, st.dbeta1, st.dbeta2, st.dbeta3)
        gp = frame.gps
        if gp is not None:
            v = gp.vel_W.tolist()
            buf += self._gps(gp.time_us, gp.lat_deg, gp.lon_deg, gp.alt_m, v[0], -v[1], -v[2],
                             gp.eph_m, gp.epv_m)

    def _pack_each(self, buf: bytearray, t: int, imu, nav, r, c, ctl) -> None:
        """The per-step topics one by one (on the ground, the disarming step, no estimate yet)."""
        g, a = imu.gyro_B.tolist(), imu.accel_B.tolist()
        buf += self._imu(imu.time_us, g[0], -g[1], -g[2], a[0], -a[1], -a[2])
        if nav is not None:
            p, v, ac = nav.pos_W.tolist(), nav.vel_W.tolist(), nav.accel_W.tolist()
            buf += self._lpos(t, p[0], -p[1], -p[2], v[0], -v[1], -v[2], ac[0], -ac[1], -ac[2],
                              -nav.euler[2])
            q = nav.q_WB.tolist()
            buf += self._att(t, q[0], q[1], -q[2], -q[3])
            w = nav.omega_B.tolist()
            buf += self._rate(t, w[0], -w[1], -w[2])
        if r is not None:
            p, v, ac = r.pos_W.tolist(), r.vel_W.tolist(), r.acc_W.tolist()
            buf += self._sp(t, p[0], -p[1], -p[2], v[0], -v[1], -v[2], ac[0], -ac[1], -ac[2],
                            -r.psi, -r.psi_dot, -r.theta, -r.theta_dot)
        buf += self._act(t, 8, c.w1, c.tail, c.w3, c.a1, c.a3, c.b1, c.b2, c.b3, c.armed)
        if ctl is not None:
            buf += self._asp(t, ctl.phi_d, -ctl.theta_d, -r.psi if r is not None else 0.0)
            dt, df = ctl.delta_tau, ctl.delta_force
            buf += self._ctl(t, ctl.v_ad, dt[0], dt[1], dt[2], df[0], df[1],
                             *ctl.demand.tolist(), ctl.saturated)
