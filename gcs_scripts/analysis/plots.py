"""Paper-style figures of a flight (matplotlib, Agg; paper Figs 5-7 and 9-13).

One function per figure, each ``plot_*(flight, path) -> Path`` writing one PNG from a
:class:`~gcs_scripts.analysis.flight_record.FlightRecord`; :func:`write_all` writes every figure the
record has data for. Paper frames and SI units, as the paper plots them.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gcs_scripts.analysis.flight_record import FlightRecord  # noqa: E402
from gcs_scripts.analysis.scoring import AXES, tracking_errors  # noqa: E402

__all__ = [
    "FlightRecord",
    "plot_position",
    "plot_attitude",
    "plot_path_3d",
    "plot_wind",
    "plot_wind_forces",
    "plot_errors",
    "plot_actuators",
    "plot_commands",
    "write_all",
]

_DPI = 110
_ACTUAL = {"color": "tab:blue", "lw": 1.2, "label": "actual"}
_DESIRED = {"color": "tab:red", "lw": 1.0, "ls": "--", "label": "desired"}


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def _stack(flight: FlightRecord, rows: list[tuple[str, np.ndarray, np.ndarray | None]], title: str):
    fig, axes = plt.subplots(len(rows), 1, figsize=(7.5, 2.1 * len(rows)), sharex=True, squeeze=False)
    for ax, (label, actual, desired) in zip(axes[:, 0], rows):
        ax.plot(flight.t_s, actual, **_ACTUAL)
        if desired is not None and np.any(np.isfinite(desired)):
            ax.plot(flight.t_s, desired, **_DESIRED)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time [s]")
    return fig


def plot_position(flight: FlightRecord, path: Path) -> Path:
    """Paper Fig. 5 style: x, y, z against desired [m]."""
    rows = [(f"{k} [m]", flight.pos_W[:, i], flight.pos_d_W[:, i]) for i, k in enumerate("xyz")]
    return _save(_stack(flight, rows, f"Position response ({flight.case or 'flight'})"), path)


def plot_attitude(flight: FlightRecord, path: Path) -> Path:
    """Paper Fig. 6 style: phi, theta, psi against desired [rad]."""
    names = ("φ [rad]", "θ [rad]", "ψ [rad]")
    rows = [(names[i], flight.euler[:, i], flight.euler_d[:, i]) for i in range(3)]
    return _save(_stack(flight, rows, f"Attitude response ({flight.case or 'flight'})"), path)


def plot_path_3d(flight: FlightRecord, path: Path) -> Path:
    """Paper Fig. 7 style: the 3-D path, actual against desired, W frame [m]."""
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*flight.pos_W.T, **_ACTUAL)
    ax.plot(*flight.pos_d_W.T, **_DESIRED)
    ax.set_xlabel("x (north) [m]")
    ax.set_ylabel("y (west) [m]")
    ax.set_zlabel("z (up) [m]")
    ax.legend(fontsize=8)
    ax.set_title("3-D path")
    return _save(fig, path)


def plot_wind(flight: FlightRecord, path: Path) -> Path:
    """Paper Figs 9-10 style: wind speed [m/s] and azimuth [deg] (direction it blows toward, W)."""
    if flight.wind_vel_W is None:
        raise ValueError("flight has no wind record")
    w = flight.wind_vel_W
    speed = np.linalg.norm(w, axis=1)
    azimuth = np.degrees(np.arctan2(w[:, 1], w[:, 0]))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 4.4), sharex=True)
    a1.plot(flight.t_s, speed, color="tab:green")
    a1.set_ylabel("wind speed [m/s]")
    a1.set_title("Wind at the vehicle")
    a2.plot(flight.t_s, azimuth, color="tab:purple")
    a2.set_ylabel("azimuth [deg]")
    a2.set_xlabel("time [s]")
    for ax in (a1, a2):
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_wind_forces(flight: FlightRecord, path: Path) -> Path:
    """Paper Fig. 11 style: the wind force on the body, B frame [N]."""
    if flight.wind_force_B is None:
        raise ValueError("flight has no wind-force record")
    fig, ax = plt.subplots(figsize=(7.5, 3.2))
    for i, k in enumerate(("F_x", "F_y", "F_z")):
        ax.plot(flight.t_s, flight.wind_force_B[:, i], lw=1.0, label=k)
    ax.set_ylabel("wind force (body) [N]")
    ax.set_xlabel("time [s]")
    ax.set_title("Wind forces")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_errors(flight: FlightRecord, path: Path) -> Path:
    """Paper Figs 12-13 style: tracking errors of x, y, z [m], theta, psi [rad] against time."""
    err = tracking_errors(flight)
    fig, axes = plt.subplots(len(AXES), 1, figsize=(7.5, 9.0), sharex=True)
    for i, (ax, k) in enumerate(zip(axes, AXES)):
        ax.plot(flight.t_s, err[:, i], color="tab:blue", lw=1.0)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"e_{k} [{'m' if i < 3 else 'rad'}]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title("Tracking errors" + (" under wind" if flight.wind_vel_W is not None else ""))
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def plot_actuators(flight: FlightRecord, path: Path) -> Path:
    """Actuator histories: rotor speeds [rad/s], tilts [deg] and, when recorded and not all at the
    nominal pitch, the blade-pitch offsets β − β0 [deg] (design.md §3.8)."""
    if flight.actuators is None:
        raise ValueError("flight has no actuator record")
    a = flight.actuators
    pitch = flight.pitch if flight.pitch is not None and np.any(flight.pitch != 0.0) else None
    if pitch is None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 5.0), sharex=True)
        axes = (a1, a2)
    else:
        fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(7.5, 7.0), sharex=True)
        axes = (a1, a2, a3)
        for i, k in enumerate(("δβ1 (left)", "δβ2 (tail)", "δβ3 (right)")):
            a3.plot(flight.t_s, np.degrees(pitch[:, i]), lw=1.0, label=k)
        a3.set_ylabel("blade pitch β − β0 [deg]")
        a3.legend(fontsize=8)
    for i, k in enumerate(("ω1 (left)", "ω2 (tail)", "ω3 (right)")):
        a1.plot(flight.t_s, a[:, i], lw=1.0, label=k)
    a1.set_ylabel("rotor speed [rad/s]")
    a1.legend(fontsize=8)
    a1.set_title("Actuators")
    a2.plot(flight.t_s, np.degrees(a[:, 3]), lw=1.0, label="α1 (left)")
    a2.plot(flight.t_s, np.degrees(a[:, 4]), lw=1.0, label="α3 (right)")
    a2.set_ylabel("tilt [deg]")
    axes[-1].set_xlabel("time [s]")
    a2.legend(fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def plot_commands(flight: FlightRecord, path: Path) -> Path:
    """Normalised actuator commands (HIL_ACTUATOR_CONTROLS channels), saturation marked."""
    if flight.commands is None:
        raise ValueError("flight has no command record")
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    for i, k in enumerate(("w1", "tail", "w3", "a1", "a3")):
        ax.plot(flight.t_s, flight.commands[:, i], lw=1.0, label=k)
    if flight.saturated is not None and np.any(flight.saturated):
        ax.plot(
            flight.t_s[flight.saturated],
            np.full(int(np.sum(flight.saturated)), 1.05),
            "k|",
            ms=4,
            label="saturated",
        )
    ax.set_ylabel("command [-]")
    ax.set_xlabel("time [s]")
    ax.set_title("Actuator commands")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=3)
    return _save(fig, path)


def write_all(flight: FlightRecord, out_dir: str | Path, t_from_s: float | None = 0.0) -> list[Path]:
    """Write every figure the record has data for into ``out_dir``; return their paths.

    As the paper, the figures show the path (from path time ``t_from_s``, default 0; None
    keeps the approach: take-off, transfer, settle).
    """
    out = Path(out_dir)
    if t_from_s is not None and len(flight) and flight.t_s[-1] > t_from_s:
        flight = flight.window(t_from_s, None)
    figures = [
        ("fig05_position.png", plot_position, True),
        ("fig06_attitude.png", plot_attitude, True),
        ("fig07_path3d.png", plot_path_3d, True),
        ("fig09_wind.png", plot_wind, flight.wind_vel_W is not None),
        ("fig11_wind_forces.png", plot_wind_forces, flight.wind_force_B is not None),
        ("fig12_errors.png", plot_errors, True),
        ("actuators.png", plot_actuators, flight.actuators is not None),
        ("commands.png", plot_commands, flight.commands is not None),
    ]
    return [fn(flight, out / name) for name, fn, have in figures if have and len(flight)]
