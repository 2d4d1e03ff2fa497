"""Ground-truth CSV log of the plant, one row per simulated step (``--truth-log``).

For scoring and plots, independent of the MAVLink wire (full float64 precision: every value
is written with ``repr``, so a run's log is bit-exact and two logs can be compared as text).
Frames and units are the paper's (design.md §2): W z-up, B forward-left-up, SI, rad.

Columns::

    time_s                      simulation time [s]
    x, y, z                     position, W [m]
    vx, vy, vz                  velocity, W [m/s]
    qw, qx, qy, qz              attitude q_WB (scalar first)
    phi, theta, psi             ZYX Euler angles of q_WB [rad]
    p, q, r                     body rates, B [rad/s]
    omega1, omega2, omega3      rotor speeds [rad/s] (omega2 signed: the tail's sign)
    alpha1, alpha3              tilts [rad]
    wind_x, wind_y, wind_z      wind velocity, W [m/s]
    wind_speed, wind_azimuth    horizontal wind speed [m/s] and direction blown toward,
                                from W x toward W y [rad]
    wind_fx, wind_fy, wind_fz   wind force on the body, B [N]
    dbeta1, dbeta2, dbeta3      blade-pitch offsets from the nominal pitch, β − β0 [rad]
                                (design.md §3.8; a log without them reads as nominal pitch)

A plant reset (``--on-reconnect reset``) shows as ``time_s`` going back to 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.model.datatypes import ActuatorState, TruthState
from autopilot.model.frames import euler_from_quat

__all__ = ["COLUMNS", "TruthLog", "TruthTrace", "read_truth_log"]

COLUMNS = (
    "time_s", "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "phi", "theta", "psi",
    "p", "q", "r", "omega1", "omega2", "omega3", "alpha1", "alpha3",
    "wind_x", "wind_y", "wind_z", "wind_speed", "wind_azimuth", "wind_fx", "wind_fy", "wind_fz",
    "dbeta1", "dbeta2", "dbeta3",
)
#: The columns of a log written before blade pitch (read as nominal pitch).
COLUMNS_FIXED_PITCH = COLUMNS[:-3]
US_PER_S = 1_000_000


class TruthLog:
    """CSV writer; use as a context manager or call :meth:`close` (also on signals)."""

    def __init__(self, path) -> None:
        self.path = Path(path)
        self._f = open(self.path, "w", encoding="ascii", newline="\n")
        self._f.write(",".join(COLUMNS) + "\n")
        self.rows = 0

    def write(self, truth: TruthState, act: ActuatorState, wind_W: np.ndarray,
              wind_force_B: np.ndarray) -> None:
        """Append one row (the state at ``truth.time_us``)."""
        q = truth.q_WB.tolist()
        w = wind_W.tolist()
        vals = [truth.time_us / US_PER_S, *truth.pos_W.tolist(), *truth.vel_W.tolist(), *q,
                *euler_from_quat(q), *truth.omega_B.tolist(),
                act.omega1, act.omega2, act.omega3, act.alpha1, act.alpha3,
                *w, math.hypot(w[0], w[1]), math.atan2(w[1], w[0]), *wind_force_B.tolist(),
                act.dbeta1, act.dbeta2, act.dbeta3]
        self._f.write(",".join(map(repr, map(float, vals))) + "\n")
        self.rows += 1

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> TruthLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class TruthTrace:
    """A truth log read back: arrays of N rows (shapes in brackets), units as the columns."""

    time_s: np.ndarray          # (N,)
    pos_W: np.ndarray           # (N, 3)
    vel_W: np.ndarray           # (N, 3)
    q_WB: np.ndarray            # (N, 4)
    euler: np.ndarray           # (N, 3) phi, theta, psi
    omega_B: np.ndarray         # (N, 3)
    actuators: np.ndarray       # (N, 5) omega1, omega2, omega3, alpha1, alpha3
    wind_W: np.ndarray          # (N, 3)
    wind_speed: np.ndarray      # (N,)
    wind_azimuth: np.ndarray    # (N,)
    wind_force_B: np.ndarray    # (N, 3)
    pitch: np.ndarray | None = None  # (N, 3) dbeta1, dbeta2, dbeta3 [rad]

    def __len__(self) -> int:
        return len(self.time_s)


def read_truth_log(path) -> TruthTrace:
    """Read a :class:`TruthLog` CSV back into numpy arrays (header checked)."""
    path = Path(path)
    with open(path, encoding="ascii") as f:
        header = f.readline().strip().split(",")
    if tuple(header) not in (COLUMNS, COLUMNS_FIXED_PITCH):
        raise ValueError(f"{path}: not a truth log (unexpected header)")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.zeros((0, len(header)))
    if len(header) == len(COLUMNS_FIXED_PITCH):
        data = np.hstack([data, np.zeros((data.shape[0], 3))])
    c = {name: i for i, name in enumerate(COLUMNS)}

    def cols(*names: str) -> np.ndarray:
        return data[:, [c[n] for n in names]]

    return TruthTrace(
        time_s=data[:, c["time_s"]], pos_W=cols("x", "y", "z"), vel_W=cols("vx", "vy", "vz"),
        q_WB=cols("qw", "qx", "qy", "qz"), euler=cols("phi", "theta", "psi"), omega_B=cols("p", "q", "r"),
        actuators=cols("omega1", "omega2", "omega3", "alpha1", "alpha3"),
        wind_W=cols("wind_x", "wind_y", "wind_z"), wind_speed=data[:, c["wind_speed"]],
        wind_azimuth=data[:, c["wind_azimuth"]], wind_force_B=cols("wind_fx", "wind_fy", "wind_fz"),
        pitch=cols("dbeta1", "dbeta2", "dbeta3"),
    )
