group: mission
# Mission executor (autopilot/navigation/mission.py) and mission protocol limits (autopilot/mavlink/mission_service.py).
# The executor also reads the vehicle's PX4-named parameters (params/schema/vehicle.yaml), so each
# quantity has one definition: MIS_TAKEOFF_ALT (takeoff altitude when an item gives 0), NAV_ACC_RAD
# (default waypoint acceptance radius, and the takeoff altitude acceptance), MPC_XY_CRUISE (the
# cruise speed until a DO_CHANGE_SPEED), RTL_RETURN_ALT (NAV_RETURN_TO_LAUNCH height) and
# LNDMC_ALT_GND / LNDMC_Z_VEL_MAX (when a landing item counts as reached).
params:
  MIS_SPEED_MAX:
    default: 5.0
    min: 0.1
    max: 20.0
    unit: m/s
    description: >-
      Upper limit on the horizontal cruise speed a mission's DO_CHANGE_SPEED can ask for; faster
      requests are clamped to it.
  MIS_YAW_MODE:
    default: 0
    min: 0
    max: 1
    type: int
    values:
      0: hold the current heading
      1: face the waypoint being flown to
    unit: enum
    description: >-
      Heading used for mission items whose yaw (param4) is NaN. With 1 the heading follows the
      direction to the target while farther than the acceptance radius, then holds.
  MIS_MAX_ITEMS:
    default: 500
    min: 1
    max: 65535
    type: int
    unit: items
    description: >-
      Largest plan (items per mission type) accepted on upload; a larger MISSION_COUNT is answered
      MAV_MISSION_NO_SPACE. Applies to the next upload as soon as it is set; a plan already on
      board stays.
