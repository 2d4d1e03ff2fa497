# Navig8 vehicle state machine: modes, takeoff/land/RTL references, landed detection, failsafes
# (design.md §6.2; docs/mavlink.md). Names follow PX4 where PX4 has the same concept, so that
# ground stations and MAVSDK find what they look for (MAVSDK reads MIS_TAKEOFF_ALT).
# Failsafe actions share one enum: 0 none (STATUSTEXT warning only), 1 hold (AUTO.LOITER),
# 2 RTL, 3 land, 4 disarm (motors off at once, even in the air).
group: vehicle
params:
  MIS_TAKEOFF_ALT:
    default: 2.5
    min: 0.5
    max: 100.0
    unit: m
    description: Takeoff altitude above the takeoff point when NAV_TAKEOFF gives none (param7 NaN or 0).
  MPC_TKO_SPEED:
    default: 1.0
    min: 0.1
    max: 5.0
    unit: m/s
    description: Takeoff climb speed.
  MPC_LAND_SPEED:
    default: 0.5
    min: 0.1
    max: 3.0
    unit: m/s
    description: Landing descent speed (LAND mode, RTL final, mission land).
  MPC_XY_CRUISE:
    default: 2.0
    min: 0.1
    max: 15.0
    unit: m/s
    description: Horizontal speed of generated references (hold capture, reposition, RTL, mission default).
  MPC_Z_VEL_MAX_UP:
    default: 1.5
    min: 0.1
    max: 8.0
    unit: m/s
    description: Maximum climb speed of generated references (RTL climb, reposition, mission).
  MPC_Z_VEL_MAX_DN:
    default: 1.0
    min: 0.1
    max: 4.0
    unit: m/s
    description: Maximum descent speed of generated references (other than landing).
  MPC_ACC_HOR:
    default: 1.0
    min: 0.1
    max: 10.0
    unit: m/s^2
    description: Horizontal acceleration limit of generated references.
  MPC_ACC_VERT:
    default: 1.0
    min: 0.1
    max: 10.0
    unit: m/s^2
    description: Vertical acceleration limit of generated references.
  MPC_JERK_MAX:
    default: 4.0
    min: 0.5
    max: 100.0
    unit: m/s^3
    description: Jerk limit of generated references (rate of change of the acceleration feed-forward).
  MPC_YAWR_MAX:
    default: 0.8
    min: 0.05
    max: 5.0
    unit: rad/s
    description: Yaw-rate limit of generated heading references.
  MPC_YAWACC_MAX:
    default: 1.5
    min: 0.1
    max: 20.0
    unit: rad/s^2
    description: Yaw-acceleration limit of generated heading references.
  MPC_PITR_MAX:
    default: 0.5
    min: 0.05
    max: 5.0
    unit: rad/s
    description: Rate at which the body-pitch reference returns to level when leaving offboard.
  MPC_PITACC_MAX:
    default: 1.0
    min: 0.05
    max: 20.0
    unit: rad/s^2
    description: Angular-acceleration limit of the body-pitch reference when it returns to level.
  NAV_ACC_RAD:
    default: 0.3
    min: 0.05
    max: 10.0
    unit: m
    description: Acceptance radius for takeoff completion and RTL legs.
  RTL_RETURN_ALT:
    default: 5.0
    min: 0.5
    max: 100.0
    unit: m
    description: RTL climbs to at least this height above home before flying home.
  LNDMC_ALT_GND:
    default: 0.15
    min: 0.01
    max: 2.0
    unit: m
    description: Landed detection - estimated height above the ground plane (home altitude) below which the vehicle may be landed.
  LNDMC_Z_VEL_MAX:
    default: 0.25
    min: 0.01
    max: 2.0
    unit: m/s
    description: Landed detection - maximum vertical speed magnitude while landed.
  LNDMC_TRIG_TIME:
    default: 1.0
    min: 0.0
    max: 10.0
    unit: s
    description: Landed detection - time the landed conditions must hold (vehicle time).
  COM_DISARM_LAND:
    default: 1.0
    min: 0.0
    max: 20.0
    unit: s
    description: Auto-disarm delay after a landing (LAND, RTL, mission land) is detected as complete.
  COM_DISARM_PRFLT:
    default: 10.0
    min: 0.0
    max: 120.0
    unit: s
    description: Auto-disarm when armed on the ground without taking off for this long (0 disables).
  COM_DL_LOSS_T:
    default: 10.0
    min: 1.0
    max: 300.0
    unit: s
    description: Ground-station heartbeat loss timeout (only once a ground station has been seen; vehicle time).
  NAV_DLL_ACT:
    default: 0
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action on ground-station heartbeat loss.
  COM_OF_LOSS_T:
    default: 1.0
    min: 0.1
    max: 60.0
    unit: s
    description: Offboard setpoint-stream loss timeout; also the freshness needed to enter OFFBOARD (vehicle time).
  COM_OBL_ACT:
    default: 1
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action on offboard setpoint-stream loss while in OFFBOARD.
  COM_OF_QUEUE_MAX:
    default: 20000
    min: 1
    max: 200000
    unit: "-"
    reboot_required: true
    type: int
    description: Maximum number of offboard setpoints scheduled ahead (time_boot_ms in the future); more are refused.
  COM_OF_AHEAD_MAX:
    default: 30.0
    min: 0.0
    max: 3600.0
    unit: s
    description: How far ahead of the vehicle clock an offboard setpoint may be stamped. A sender whose first setpoint lies further ahead is taken to use its own clock (MAVSDK stamps with its host's monotonic clock) and its setpoints apply on receipt; a later setpoint of a synchronised sender further ahead is dropped (STATUSTEXT once per sender), so no schedule reaches further. The ground-station scripts schedule at most lead_s + start_grid_s + 1 s ahead (13 s with the defaults).
  COM_SIM_LOSS_T:
    default: 0.5
    min: 0.05
    max: 60.0
    unit: s
    description: Simulator link loss timeout (wall clock scaled by the speed factor; counted by the process shell).
  COM_SIM_LOSS_ACT:
    default: 4
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action on simulator link loss.
  SYS_FAILURE_EN:
    default: 0
    min: 0
    max: 1
    unit: "-"
    type: int
    values: {0: "disabled: MAV_CMD_INJECT_FAILURE is denied", 1: "enabled: relayed to the plant"}
    description: Failure injection (PX4's convention). With 1, MAV_CMD_INJECT_FAILURE from a ground station is relayed to the simulated plant, which fails the unit (design.md §3.9); with 0 it is denied.
  COM_EKF_FAIL_T:
    default: 0.5
    min: 0.0
    max: 30.0
    unit: s
    description: Time the estimator must report failure before the estimator failsafe acts (vehicle time).
  COM_EKF_ACT:
    default: 3
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action on estimator failure (hold, RTL and land fly on the remaining estimate; see COM_EKF_TERM).
  COM_EKF_TERM:
    default: 1
    min: 0
    max: 1
    unit: "-"
    type: int
    values: {0: "always COM_EKF_ACT", 1: "terminate (disarm) when the estimate cannot be flown on"}
    description: On estimator failure, flight termination instead of COM_EKF_ACT when the estimate is unusable (non-finite, attitude covariance beyond EKF_DIV_ATT_SD, a numerical fault in the filter, or the controller failing); also escalates an estimator failsafe already in progress.
  COM_CTL_FAIL_T:
    default: 0.05
    min: 0.0
    max: 10.0
    unit: s
    description: Time the flight core must hold its command (an exception or a non-finite command in the control step) before the controller failsafe acts (vehicle time).
  COM_CTL_ACT:
    default: 4
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action on controller failure (default disarm, flight termination - no mode can be flown without the controller).
  COM_ACT_FAIL_ACT:
    default: 3
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action when the flight core finds a failed actuator the path cannot be flown without - a stuck tilt or a dead rotor (PX4's COM_ACT_FAIL_ACT; default land, the allocation flying around the failure).
  COM_ACT_TERM:
    default: 1
    min: 0
    max: 1
    unit: "-"
    type: int
    values: {0: "always COM_ACT_FAIL_ACT", 1: "terminate (disarm) when a rotor is dead"}
    description: On actuator failure, flight termination instead of COM_ACT_FAIL_ACT when a rotor is dead (beyond the airframe - without a main rotor the landing on what remains tips over, without the tail it drifts far from the path; design.md section 5.4 has the comparison).
  FD_FAIL_R:
    default: 35.0
    min: 0.0
    max: 180.0
    unit: deg
    description: Failure detector bound on the roll error, estimated roll minus the commanded roll phi_d (0 = off; PX4's FD_FAIL_R bounds the roll itself). See FD_FAIL_T.
  FD_FAIL_P:
    default: 35.0
    min: 0.0
    max: 180.0
    unit: deg
    description: Failure detector bound on the pitch error, estimated pitch minus the commanded pitch theta_d after its cap (0 = off). See FD_FAIL_T.
  FD_FAIL_POS:
    default: 2.0
    min: 0.0
    max: 1000.0
    unit: m
    description: Failure detector bound on the position error, estimate minus reference, while it grows faster than this per second (0 = off). An error that is shrinking (a far offboard setpoint being flown to) never counts. See FD_FAIL_T.
  FD_FAIL_T:
    default: 0.15
    min: 0.01
    max: 10.0
    unit: s
    description: The failure detector trips (controller failure, then COM_CTL_FAIL_T and COM_CTL_ACT) when the time spent beyond an FD_FAIL_* bound, less a quarter of the time spent within them (never below 0), reaches this - a growing oscillation trips it, one reference step's transient does not.
  GF_MAX_HOR_DIST:
    default: 100.0
    min: 0.0
    max: 10000.0
    unit: m
    description: Geofence cylinder radius about home (0 disables the horizontal fence).
  GF_MAX_VER_DIST:
    default: 30.0
    min: 0.0
    max: 1000.0
    unit: m
    description: Geofence maximum height above home (0 disables the vertical fence).
  GF_ACTION:
    default: 2
    min: 0
    max: 4
    unit: "-"
    type: int
    values: {0: none, 1: hold, 2: RTL, 3: land, 4: disarm}
    description: Action on a geofence breach.
