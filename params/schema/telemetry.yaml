# Default telemetry stream rates (vehicle time; design.md §6.2, docs/mavlink.md). A ground station
# changes a rate at run time with MAV_CMD_SET_MESSAGE_INTERVAL (not persisted); these are the
# rates restored by an interval of 0 ("default rate"). 0 Hz = off by default.
group: telemetry
params:
  SR_SYS_STATUS:
    default: 1.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: SYS_STATUS rate.
  SR_ATTITUDE:
    default: 20.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: ATTITUDE rate.
  SR_ATT_QUAT:
    default: 10.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: ATTITUDE_QUATERNION rate.
  SR_LOCAL_POS:
    default: 20.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: LOCAL_POSITION_NED rate.
  SR_GLOBAL_POS:
    default: 10.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: GLOBAL_POSITION_INT rate.
  SR_HOME_POS:
    default: 0.5
    min: 0.0
    max: 100.0
    unit: Hz
    description: HOME_POSITION rate.
  SR_EXT_STATE:
    default: 5.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: EXTENDED_SYS_STATE rate (landed state).
  SR_POS_TARGET:
    default: 10.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: POSITION_TARGET_LOCAL_NED rate.
  SR_ACTUATORS:
    default: 10.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: SERVO_OUTPUT_RAW and ACTUATOR_OUTPUT_STATUS rate.
  SR_EST_STATUS:
    default: 2.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: ESTIMATOR_STATUS rate.
  SR_NAMED_VALUE:
    default: 10.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: NAMED_VALUE_FLOAT rate (controller internals; one message per value per period).
  SR_TRUTH:
    default: 0.0
    min: 0.0
    max: 100.0
    unit: Hz
    description: >-
      HIL_STATE_QUATERNION rate: the plant's ground truth forwarded to ground stations, for
      scoring scripts (never used for control). Off by default, as PX4 SITL's; on request with
      MAV_CMD_SET_MESSAGE_INTERVAL (navig8 fly and the case scripts ask for 100 Hz).
  SR_CURRENT_MODE:
    default: 0.5
    min: 0.0
    max: 100.0
    unit: Hz
    description: CURRENT_MODE rate (also sent on every mode change).
