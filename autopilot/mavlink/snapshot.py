"""The telemetry snapshot of a vehicle step (design.md §6.2): what :class:`~autopilot.mavlink.
telemetry.TelemetryService` streams, built from the flight core's and the vehicle's outputs of
the step, only when a stream is due (:meth:`TelemetryService.update_lazy`).
"""

from __future__ import annotations

from autopilot.mavlink.hil_codec import UNKNOWN_TRUTH
from autopilot.mavlink.telemetry import ControllerSummary, EstimatorSummary, SensorHealth, TelemetrySnapshot
from autopilot.model.datatypes import SensorFrame

__all__ = ["SnapshotBuilder", "estimator_summary", "sensor_health"]

#: The two sensor-health summaries the loop reports (immutable, so built once): every simulated
#: sensor present and healthy, with or without GPS.
_SENSORS_GPS = SensorHealth(gyro=True, accel=True, mag=True, baro=True, vision=True, gps_present=True,
                            gps=True)
_SENSORS_NO_GPS = SensorHealth(gyro=True, accel=True, mag=True, baro=True, vision=True, gps_present=False,
                               gps=False)


class SnapshotBuilder:
    """Builds each step's snapshot from the flight ``core`` and the simulator link ``sim`` (the
    ground truth, decoded on demand)."""

    def __init__(self, core, sim):
        self.core, self.sim = core, sim

    def builder(self, frame: SensorFrame, nav, vout, est_ok: bool, out):
        """A function building this step's TelemetrySnapshot, for TelemetryService.update_lazy: it
        holds this step's values (the estimator status is this step's, cached by the core)."""
        core = self.core
        status = None if core.feedback == "truth" or not core.aligned else core.status()
        sensors = sensor_health(frame, core.fault_log)
        now = frame.time_us
        truth_raw = None if self.sim.decode_truth else self.sim.truth_raw  # decoded on demand

        def build() -> TelemetrySnapshot:
            ctrl = out.control
            csum = None
            if ctrl is not None:
                csum = ControllerSummary(
                    v_ad=float(ctrl.v_ad),
                    increments=tuple(float(v) for v in (*ctrl.delta_tau, *ctrl.delta_force)),
                    saturated=bool(ctrl.saturated),
                    actuators=out.cmd,
                    act_measured=bool(ctrl.act_measured),
                )
            truth = frame.truth
            if truth is UNKNOWN_TRUTH and truth_raw is not None:
                truth = self.sim.truth_from_raw(truth_raw)
            return TelemetrySnapshot(time_us=now, nav=nav, vehicle=vout,
                                     estimator=estimator_summary(est_ok, status), controller=csum,
                                     sensors=sensors, truth=truth, actuator_sample=frame.actuators)

        return build


def estimator_summary(ok: bool, h) -> EstimatorSummary:
    """From the core's status of the step (None: truth feedback or not aligned)."""
    if h is None:
        return EstimatorSummary(ok=ok, attitude_ok=ok, velocity_ok=ok, position_ok=ok)
    d = h.cov_diag.tolist()
    return EstimatorSummary(
        ok=ok,
        attitude_ok=ok,
        velocity_ok=ok,
        position_ok=ok and not h.starved_fix,
        pos_var_m2=(d[0], d[1], d[2]),
        vel_var=(d[3], d[4], d[5]),
        att_var_rad2=(d[6], d[7], d[8]),
        pos_horiz_ratio=float(h.fix_ratio),
        mag_ratio=float(h.mag_ratio),
    )


def sensor_health(frame: SensorFrame, faults=None) -> SensorHealth:
    """Present and healthy sensors; one the flight software has found failed (``faults``, an
    :class:`autopilot.fault_log.FaultLog`, design.md §5.3) is present but not healthy, and so
    are the actuators once a motor, servo or blade pitch is (§5.4)."""
    base = _SENSORS_GPS if frame.gps is not None else _SENSORS_NO_GPS
    if faults is None or not faults.faults:
        return base
    ok = faults.healthy
    return SensorHealth(gyro=ok("gyro"), accel=ok("accel"), mag=ok("mag"), baro=ok("baro"),
                        vision=ok("vio"), gps_present=base.gps_present, gps=base.gps and ok("gps"),
                        actuators=ok("motor") and ok("servo") and ok("blade"))
