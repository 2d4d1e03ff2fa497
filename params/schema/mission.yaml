group: mission
# Mission executor (autopilot/mission.py) and mission protocol limits (autopilot/mavlink/mission_service.py).
# MIS_TAKEOFF_ALT (the default takeoff altitude) is declared in vehicle.yaml, not here.
params:
  MIS_ACC_RAD:
    default: 0.5
    min: 0.05
    max: 50.0
    unit: m
    description: >-
      Default waypoint acceptance radius, used when a NAV_WAYPOINT's param2 is 0. A waypoint is
      reached when the vehicle is inside the sphere of this radius about it (MAV_CMD_NAV_WAYPOINT).
  MIS_ALT_ACC:
    default: 0.3
    min: 0.05
    max: 10.0
    unit: m
    description: >-
      Altitude acceptance for NAV_TAKEOFF: the takeoff item is reached when the height is within
      this distance of the target altitude.
  MIS_SPEED:
    default: 2.0
    min: 0.1
    max: 20.0
    unit: m/s
    description: >-
      Default horizontal cruise speed between mission waypoints; DO_CHANGE_SPEED with speed -2
      returns to it.
  MIS_SPEED_MAX:
    default: 5.0
    min: 0.1
    max: 20.0
    unit: m/s
    description: >-
      Upper limit on the mission cruise speed; faster DO_CHANGE_SPEED requests (and MIS_SPEED) are
      clamped to it.
  MIS_YAW_MODE:
    default: 0
    min: 0
    max: 1
    type: int
    values:
      0: hold the current heading
      1: face the waypoint being flown to
    unit: ""
    description: >-
      Heading used for mission items whose yaw (param4) is NaN. With 1 the heading follows the
      direction to the target while farther than the acceptance radius, then holds.
  MIS_LAND_ALT:
    default: 0.1
    min: 0.01
    max: 2.0
    unit: m
    description: >-
      Landed detection for NAV_LAND / NAV_RETURN_TO_LAUNCH: height above the landing altitude below
      which (with MIS_LAND_VZ) the landing item counts as reached.
  MIS_LAND_VZ:
    default: 0.2
    min: 0.01
    max: 2.0
    unit: m/s
    description: >-
      Landed detection: vertical speed magnitude below which (with MIS_LAND_ALT) the vehicle counts
      as landed for the mission.
  MIS_RTL_ALT:
    default: 3.0
    min: 0.5
    max: 100.0
    unit: m
    description: >-
      Minimum height above home for the return leg of NAV_RETURN_TO_LAUNCH (the vehicle climbs to it
      first if lower, then flies home at the higher of it and its current height, then lands).
  MIS_MAX_ITEMS:
    default: 500
    min: 1
    max: 65535
    type: int
    unit: ""
    description: >-
      Largest mission (items per mission type) accepted on upload; a larger MISSION_COUNT is answered
      MAV_MISSION_NO_SPACE.
