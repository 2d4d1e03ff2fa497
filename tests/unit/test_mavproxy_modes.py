"""The project's MAVProxy module (gcs_scripts.client.mavproxy_modes): ``mode NAME`` for a PX4
vehicle sends DO_SET_MODE with px4_map's three numbers; everything else goes to MAVProxy's own
command; the module keeps ``mode`` whichever is loaded first, and gives it back on unload.
MAVProxy's side is stood in for by its own MPModule base class on a minimal state."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

pytest.importorskip("MAVProxy", reason="MAVProxy not installed (pip install --no-deps MAVProxy)")

from pymavlink import mavutil  # noqa: E402

from gcs_scripts.client import mavproxy_modes  # noqa: E402

PX4 = mavutil.mavlink.MAV_AUTOPILOT_PX4


class FakeMaster:
    """The three things the module asks of MAVProxy's mavfile."""

    def __init__(self, autopilot=PX4):
        self.autopilot, self.sent = autopilot, []

    def field(self, msg, name, default):
        assert (msg, name) == ("HEARTBEAT", "autopilot")
        return self.autopilot

    def mode_mapping(self):
        return mavutil.px4_map if self.autopilot == PX4 else {"STABILIZE": 0}

    def set_mode(self, *args):
        self.sent.append(args)


def _state(master, stock_first: bool):
    stock_calls = []
    mp = SimpleNamespace(command_map={}, completions={}, master=lambda: master)
    stock = (lambda args: stock_calls.append(list(args)), "mode change")
    if stock_first:
        mp.command_map["mode"] = stock
    module = mavproxy_modes.init(mp)
    if not stock_first:  # MAVProxy loads its standard modules after --load-module ones
        mp.command_map["mode"] = stock
        module.idle_task()
    return mp, module, stock_calls


def _run(mp, *args):
    mp.command_map["mode"][0](list(args))


@pytest.mark.parametrize("stock_first", [True, False])
def test_mode_name_sends_px4_maps_three_numbers_whichever_module_loads_first(stock_first):
    master = FakeMaster()
    mp, module, stock_calls = _state(master, stock_first)
    assert mp.command_map["mode"][0] == module.cmd_mode
    _run(mp, "posctl")
    _run(mp, "RTL")
    assert master.sent == [mavutil.px4_map["POSCTL"], mavutil.px4_map["RTL"]] == [(81, 3, 0), (29, 4, 5)]
    assert stock_calls == []


def test_other_autopilots_numbers_and_unknown_names_are_not_sent_as_px4_modes(capsys):
    master = FakeMaster()
    mp, _module, stock_calls = _state(master, True)
    _run(mp, "3")
    _run(mp, "NOSUCHMODE")
    _run(mp)
    assert master.sent == [] and stock_calls == [["3"]]
    out = capsys.readouterr().out
    assert "Unknown mode NOSUCHMODE" in out and "Available modes:" in out and "POSCTL" in out
    ardupilot = FakeMaster(autopilot=mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    mp, _module, stock_calls = _state(ardupilot, True)
    _run(mp, "STABILIZE")
    assert ardupilot.sent == [] and stock_calls == [["STABILIZE"]]


def test_unload_gives_mode_back_to_mavproxys_own_command():
    mp, module, stock_calls = _state(FakeMaster(), True)
    module.unload()
    _run(mp, "POSCTL")
    assert stock_calls == [["POSCTL"]]
