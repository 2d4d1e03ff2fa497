# Flight logs (design.md §6.4): one ULog file per armed flight in the autopilot's --log-dir
# (default logs/ beside the parameter values file), served by the MAVLink log protocol.
# Read when a log opens (at arming).
group: logging
params:
  SDLOG_MODE:
    default: 0
    min: -1
    max: 0
    unit: "-"
    type: int
    values: {-1: disabled, 0: from arming to disarming}
    description: >-
      When to log (PX4's parameter, its first two values): 0 logs each armed flight from arming
      to disarming as one ULog file; -1 logs nothing.
  SDLOG_FILES_MAX:
    default: 30
    min: 1
    max: 10000
    unit: "-"
    type: int
    description: >-
      Most logs kept in the log directory: when a flight is armed, the oldest logs are deleted
      until, with the new one, at most this many remain.
  SDLOG_DIR_MB:
    default: 500.0
    min: 1.0
    max: 100000.0
    unit: MiB
    description: >-
      Size budget of the log directory: when a flight is armed, the oldest logs are deleted until
      the rest total at most half of this, and the flight's log stops at the other half (a logged
      string and a STATUSTEXT say so), so the logs never total more than this.
  SDLOG_HIGH_RATE:
    default: 0
    min: 0
    max: 1
    unit: bool
    type: int
    description: >-
      1 logs the estimate, the setpoints and the controller output at every step (100 Hz) in flight;
      0 logs them every other step (50 Hz), halving the logger's cost. The IMU sample and the
      actuator commands are logged at every step either way.
