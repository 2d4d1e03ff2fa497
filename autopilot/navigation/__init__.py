"""The navigator: the reference each mode flies (hold, land, RTL, mission, offboard setpoints, profiles)."""
