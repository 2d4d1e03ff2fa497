"""Figures of a flight log (a .ulg written by the autopilot, design.md §6.4), read with pyulog.

``write_all(path, out_dir)`` writes ``<stem>_position.png`` (estimated NED position against the
setpoint), ``<stem>_attitude.png`` (roll, pitch, yaw from the estimated quaternion against the
attitude setpoint) and ``<stem>_actuators.png`` (the five normalised channels), time in seconds
from the start of the log. A topic the log lacks leaves its figure out.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pyulog import ULog  # noqa: E402

__all__ = ["write_all", "euler_from_q"]

_DPI = 110
_EST = {"color": "tab:blue", "lw": 1.2, "label": "estimate"}
_SP = {"color": "tab:red", "lw": 1.0, "ls": "--", "label": "setpoint"}
_CHANNELS = ("rotor 1", "tail", "rotor 3", "tilt 1", "tilt 3", "pitch 1", "pitch 2", "pitch 3")


def euler_from_q(w, x, y, z):
    """ZYX roll, pitch, yaw [rad] of the unit quaternions (w, x, y, z) (arrays)."""
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def _topic(log: ULog, name: str):
    for d in log.data_list:
        if d.name == name and len(d.data["timestamp"]):
            return d.data
    return None


def _t(log: ULog, d) -> np.ndarray:
    return (d["timestamp"].astype(float) - float(log.start_timestamp)) * 1e-6


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def _three_panels(t_est, est, t_sp, sp, ylabels, title: str, path: Path) -> Path:
    """Three stacked axes, each an estimate beside its setpoint (``sp`` None: no setpoints)."""
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for i, (ax, label) in enumerate(zip(axes, ylabels)):
        ax.plot(t_est, est[i], **_EST)
        if sp is not None:
            ax.plot(t_sp, sp[i], **_SP)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    return _save(fig, path)


def plot_position(log: ULog, path: Path) -> Path | None:
    est, sp = _topic(log, "vehicle_local_position"), _topic(log, "trajectory_setpoint")
    if est is None:
        return None
    axes = ("x", "y", "z")
    sp_series = None if sp is None else [sp[f"position[{i}]"] for i in range(3)]
    return _three_panels(_t(log, est), [est[f] for f in axes], None if sp is None else _t(log, sp), sp_series,
                         [f"{f} NED [m]" for f in axes], "Position", path)


def plot_attitude(log: ULog, path: Path) -> Path | None:
    att, sp = _topic(log, "vehicle_attitude"), _topic(log, "vehicle_attitude_setpoint")
    if att is None:
        return None
    angles = euler_from_q(*(att[f"q[{i}]"] for i in range(4)))
    names = (("roll", "roll_body"), ("pitch", "pitch_body"), ("yaw", "yaw_body"))
    sp_series = None if sp is None else [np.degrees(sp[f]) for _, f in names]
    return _three_panels(_t(log, att), [np.degrees(a) for a in angles], None if sp is None else _t(log, sp),
                         sp_series, [f"{name} [deg]" for name, _ in names], "Attitude (NED, FRD)", path)


def plot_actuators(log: ULog, path: Path) -> Path | None:
    act = _topic(log, "actuator_outputs")
    if act is None:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate(_CHANNELS):
        if f"output[{i}]" in act:  # a log from before blade pitch has the first five only
            ax.plot(_t(log, act), act[f"output[{i}]"], lw=1.0, label=name)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("normalised command")
    ax.set_title("Actuator commands")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", ncol=4, fontsize="small")
    return _save(fig, path)


def write_all(ulg: Path, out_dir: Path | None = None) -> list[Path]:
    """Every figure the log has data for, into ``out_dir`` (default: beside the file)."""
    ulg = Path(ulg)
    log = ULog(str(ulg))
    out_dir = ulg.parent if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    made = []
    for name, fn in (("position", plot_position), ("attitude", plot_attitude), ("actuators", plot_actuators)):
        p = fn(log, out_dir / f"{ulg.stem}_{name}.png")
        if p is not None:
            made.append(p)
    return made
