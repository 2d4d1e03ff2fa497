"""Every parameter applies when set, or says that it needs a restart: in its schema entry, its
PARAM metadata and a STATUSTEXT when set (design.md §6.2)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.app import Autopilot
from autopilot.estimation.config import PARAM_NAMES
from autopilot.mavlink.params_service import ParamService
from autopilot.mavlink.service import Outbox
from autopilot.params import docs
from autopilot.params.metadata import parameter_metadata
from autopilot.params.store import ParamStore, load_schema

_gcs = M.MAVLink(None, srcSystem=255, srcComponent=190)
_rx = M.MAVLink(None)


def test_the_parameters_read_only_at_start_are_marked_and_no_other():
    specs = load_schema()
    marked = {n for n, s in specs.items() if s.reboot}
    # the estimator's configuration is built when it initialises (start, plant restart); the
    # offboard queue is sized when the navigator is built
    assert marked == set(PARAM_NAMES.values()) | {"COM_OF_QUEUE_MAX"}
    meta = {e["name"]: e for e in parameter_metadata(specs)["parameters"]}
    assert {n for n, e in meta.items() if e.get("rebootRequired")} == marked
    assert "Applies after a restart." in docs._row(specs["EKF_FIX_GATE"])
    assert "Applies after a restart." not in docs._row(specs["MIS_TAKEOFF_ALT"])


def _set(svc, name: str, value: float) -> list:
    msg = M.MAVLink_param_set_message(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    svc.handle(_rx.decode(bytearray(msg.pack(_gcs))), ("127.0.0.1", 14550), 0)
    return [m for _, m in svc.outbox.drain()]


def test_setting_a_restart_parameter_says_so_and_a_live_one_does_not():
    svc = ParamService(ParamStore.load(values_path=None, persist=False), Outbox(), 1, 1, 10)
    out = _set(svc, "EKF_FIX_GATE", 0.9)
    texts = [m.text for m in out if m.get_type() == "STATUSTEXT"]
    assert texts == ["EKF_FIX_GATE set: applies after a restart"]
    assert [m.param_value for m in out if m.get_type() == "PARAM_VALUE"] == [pytest.approx(0.9)]
    assert not [m for m in _set(svc, "EKF_FIX_GATE", 0.9) if m.get_type() == "STATUSTEXT"]  # unchanged
    assert not [m for m in _set(svc, "MIS_TAKEOFF_ALT", 4.0) if m.get_type() == "STATUSTEXT"]


def test_com_sim_loss_t_applies_when_set():
    """The simulator-link timeout follows COM_SIM_LOSS_T at once (scaled by the speed, floored)."""
    shell = SimpleNamespace(cfg=SimpleNamespace(sim_timeout_s=None, speed_hint=2.0),
                            params={"COM_SIM_LOSS_T": 8.0}, sim=SimpleNamespace(link_timeout_s=1.5))
    shell._sim_loss_wall_s = lambda cfg: Autopilot._sim_loss_wall_s(shell, cfg)
    Autopilot._apply_param(shell, "COM_SIM_LOSS_T", 8.0)
    assert shell.sim.link_timeout_s == 4.0
    shell.cfg.sim_timeout_s = 3.0  # --sim-timeout given: it wins
    shell.params["COM_SIM_LOSS_T"] = 20.0
    Autopilot._apply_param(shell, "COM_SIM_LOSS_T", 20.0)
    assert shell.sim.link_timeout_s == 4.0
