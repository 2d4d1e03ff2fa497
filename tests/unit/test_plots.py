"""Paper-style figures are written, non-empty, and only for data the record has."""

from __future__ import annotations

import numpy as np

from gcs_scripts.analysis import plots
from gcs_scripts.analysis.flight_record import FlightRecord


def _record(with_wind: bool) -> FlightRecord:
    t = np.linspace(0.0, 20.0, 400)
    pos_d = np.column_stack([10 * np.sin(0.1 * t), 2 * np.cos(0.1 * t) + 2, np.sin(0.1 * t) + 5])
    euler_d = np.column_stack([np.full_like(t, np.nan), 0.3 * np.sin(0.1 * t), np.sin(0.05 * t)])
    extra = {}
    if with_wind:
        extra = dict(
            wind_vel_W=np.column_stack([3 * np.cos(t), 3 * np.sin(t), 0 * t]),
            wind_force_B=np.column_stack([0.2 * np.sin(t), 0.1 * t, 0 * t]),
            actuators=np.tile([500.0, 200.0, 500.0, 0.1, 0.1], (t.size, 1)),
            commands=np.tile([0.6, 0.2, 0.6, 0.1, 0.1], (t.size, 1)),
            saturated=t > 19.0,
        )
    return FlightRecord(
        t_s=t,
        pos_W=pos_d + 0.01,
        euler=np.nan_to_num(euler_d) + 0.001,
        pos_d_W=pos_d,
        euler_d=euler_d,
        case="paper",
        **extra,
    )


def test_write_all_writes_every_figure_non_empty(tmp_path):
    paths = plots.write_all(_record(with_wind=True), tmp_path)
    assert len(paths) == 8
    for p in paths:
        assert p.exists() and p.stat().st_size > 5000
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_write_all_skips_figures_without_data(tmp_path):
    names = {p.name for p in plots.write_all(_record(with_wind=False), tmp_path)}
    assert names == {"fig05_position.png", "fig06_attitude.png", "fig07_path3d.png", "fig12_errors.png"}


def test_flight_record_csv_round_trips_exactly(tmp_path):
    from gcs_scripts.analysis.flight_record import read_csv, write_csv

    rec = _record(with_wind=True)
    back = read_csv(write_csv(rec, tmp_path / "f.csv"), case="paper")
    for name in ("t_s", "pos_W", "euler", "pos_d_W", "actuators", "commands", "wind_vel_W", "saturated"):
        assert np.array_equal(getattr(back, name), getattr(rec, name))
    assert np.array_equal(np.isnan(back.euler_d), np.isnan(rec.euler_d))
    assert back.vel_W is None


def test_report_turns_a_record_csv_into_figures(tmp_path):
    from gcs_scripts.analysis.flight_record import write_csv
    from gcs_scripts.tools import report

    path = write_csv(_record(with_wind=False), tmp_path / "f.csv")
    lines = []
    paths = report.run(str(path), out_dir=str(tmp_path / "png"), progress=lines.append)
    assert len(paths) == 4 and all(p.stat().st_size > 0 for p in paths)
    assert "paper Table 4" in lines[0]
