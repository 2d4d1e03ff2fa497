"""FlightRecord: one flown flight as arrays, the input of scoring and plots (design.md §7).

Filled by the in-process loop (:func:`from_inprocess`), by the ground-station scripts from
ground truth (truth CSV of ``python -m sitl --truth-log`` or HIL_STATE_QUATERNION) and by the
tlog / CSV readers of :mod:`gcs_scripts.tools.report`. Paper frames (world W z-up, body B
forward-left-up, design.md §2), SI units; time in seconds on the path clock (0 at the path
start; negative before it).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

__all__ = ["FlightRecord", "from_inprocess", "write_csv", "read_csv", "CSV_GROUPS"]


def _as(name: str, value, shape_tail: tuple[int, ...], n: int | None, dtype=float):
    arr = np.asarray(value, dtype=dtype)
    if (
        arr.ndim != 1 + len(shape_tail)
        or arr.shape[1:] != shape_tail
        or (n is not None and arr.shape[0] != n)
    ):
        want = ("N",) + shape_tail
        raise ValueError(f"FlightRecord.{name}: expected shape {want} with N={n}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class FlightRecord:
    """Time histories of one flight (N samples; optional arrays are None when not recorded).

    Attributes
    ----------
    t_s : (N,) path time [s], increasing.
    pos_W : (N, 3) true position, W [m].
    euler : (N, 3) true ZYX Euler angles (phi, theta, psi), paper convention [rad].
    pos_d_W : (N, 3) desired position, W [m].
    euler_d : (N, 3) desired (phi_d, theta_d, psi_d) [rad]; phi_d is NaN where the lateral
        loop's roll command is not known (it is not commanded from outside).
    vel_W : (N, 3) true velocity, W [m/s].
    actuators : (N, 5) physical actuator state (omega1, omega2, omega3 [rad/s], alpha1, alpha3 [rad]).
    commands : (N, 5) normalised commands (w1, tail, w3, a1, a3) as HIL_ACTUATOR_CONTROLS carries.
    pitch : (N, 3) blade-pitch offsets from the nominal pitch, β − β0 (dbeta1, dbeta2, dbeta3) [rad]
        (design.md §3.8).
    pitch_cmd : (N, 3) normalised blade-pitch commands (b1, b2, b3).
    wind_vel_W : (N, 3) wind velocity at the vehicle, W [m/s].
    wind_force_B : (N, 3) wind force on the body, B [N].
    saturated : (N,) allocation saturation flag per step.
    case : the trajectory case flown ("paper", "hover", ...).
    """

    t_s: np.ndarray
    pos_W: np.ndarray
    euler: np.ndarray
    pos_d_W: np.ndarray
    euler_d: np.ndarray
    vel_W: np.ndarray | None = None
    actuators: np.ndarray | None = None
    commands: np.ndarray | None = None
    wind_vel_W: np.ndarray | None = None
    wind_force_B: np.ndarray | None = None
    saturated: np.ndarray | None = None
    case: str = ""
    pitch: np.ndarray | None = None
    pitch_cmd: np.ndarray | None = None

    def __post_init__(self):
        t = _as("t_s", self.t_s, (), None)
        n = t.shape[0]
        if n and np.any(np.diff(t) <= 0):
            raise ValueError("FlightRecord.t_s must be strictly increasing")
        object.__setattr__(self, "t_s", t)
        tails = {
            "pos_W": (3,),
            "euler": (3,),
            "pos_d_W": (3,),
            "euler_d": (3,),
            "vel_W": (3,),
            "actuators": (5,),
            "commands": (5,),
            "wind_vel_W": (3,),
            "wind_force_B": (3,),
            "pitch": (3,),
            "pitch_cmd": (3,),
        }
        for name, tail in tails.items():
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _as(name, value, tail, n))
        if self.saturated is not None:
            object.__setattr__(self, "saturated", _as("saturated", self.saturated, (), n, dtype=bool))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def duration_s(self) -> float:
        """Time span covered [s]."""
        return float(self.t_s[-1] - self.t_s[0]) if len(self) else 0.0

    def window(self, t_from_s: float | None = None, t_to_s: float | None = None) -> FlightRecord:
        """The samples with t_from_s <= t <= t_to_s (either bound optional)."""
        keep = np.ones(len(self), dtype=bool)
        if t_from_s is not None:
            keep &= self.t_s >= t_from_s
        if t_to_s is not None:
            keep &= self.t_s <= t_to_s
        changes = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                changes[f.name] = value[keep]
        return replace(self, **changes)


def from_inprocess(result) -> FlightRecord:
    """FlightRecord of a :class:`gcs_scripts.flight.inprocess.InProcessResult` (duck-typed attributes)."""
    return FlightRecord(
        t_s=result.t,
        pos_W=result.pos,
        euler=result.euler,
        pos_d_W=result.pos_d,
        euler_d=result.euler_d,
        vel_W=getattr(result, "vel", None),
        actuators=getattr(result, "actuators", None),
        commands=getattr(result, "commands", None),
        wind_vel_W=getattr(result, "wind_vel", None),
        wind_force_B=getattr(result, "wind_force", None),
        saturated=getattr(result, "saturated", None),
        case=getattr(result, "case", ""),
        pitch=getattr(result, "pitch", None),
        pitch_cmd=getattr(result, "pitch_cmd", None),
    )


#: CSV column groups: FlightRecord field -> its columns (optional groups only when recorded).
CSV_GROUPS: dict[str, tuple[str, ...]] = {
    "t_s": ("t_s",),
    "pos_W": ("x", "y", "z"),
    "euler": ("phi", "theta", "psi"),
    "pos_d_W": ("x_d", "y_d", "z_d"),
    "euler_d": ("phi_d", "theta_d", "psi_d"),
    "vel_W": ("vx", "vy", "vz"),
    "actuators": ("omega1", "omega2", "omega3", "alpha1", "alpha3"),
    "commands": ("cmd_w1", "cmd_tail", "cmd_w3", "cmd_a1", "cmd_a3"),
    "wind_vel_W": ("wind_x", "wind_y", "wind_z"),
    "wind_force_B": ("wind_fx", "wind_fy", "wind_fz"),
    "saturated": ("saturated",),
    "pitch": ("dbeta1", "dbeta2", "dbeta3"),
    "pitch_cmd": ("cmd_b1", "cmd_b2", "cmd_b3"),
}


def write_csv(record: FlightRecord, path: str | Path) -> Path:
    """Write a FlightRecord as CSV (header = the columns of the groups recorded; full precision)."""
    cols, blocks = [], []
    for name, group in CSV_GROUPS.items():
        value = getattr(record, name)
        if value is not None:
            cols.extend(group)
            blocks.append(np.asarray(value, dtype=float).reshape(len(record), -1))
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    data = np.hstack(blocks) if blocks else np.zeros((0, 0))
    np.savetxt(p, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    return p


def read_csv(path: str | Path, case: str = "") -> FlightRecord:
    """Read a CSV written by :func:`write_csv` back (header checked group by group)."""
    p = Path(path)
    with open(p) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.zeros((0, len(header)))
    at = {c: i for i, c in enumerate(header)}
    values = {}
    for name, group in CSV_GROUPS.items():
        if all(c in at for c in group):
            block = data[:, [at[c] for c in group]]
            values[name] = block[:, 0] if len(group) == 1 else block
        elif name in ("t_s", "pos_W", "euler", "pos_d_W", "euler_d"):
            raise ValueError(f"{p}: not a flight record CSV (missing {group})")
    if "saturated" in values:
        values["saturated"] = values["saturated"] != 0
    return FlightRecord(case=case, **values)
