"""A MAVProxy module that makes ``mode NAME`` work for a PX4-identity vehicle, this one included
(docs/mavlink.md "Modes"; docs/ground-stations.md).

MAVProxy 1.8.75's ``mode NAME`` looks the name up in pymavlink's ``px4_map`` and hands the
(base_mode, main_mode, sub_mode) tuple it finds, as one argument, to ``mavfile.set_mode``, which
puts it in DO_SET_MODE's float param1 and raises ("required argument is not a float") before
anything is sent: no PX4 vehicle's mode can be set by name. This module replaces the ``mode``
command with one that unpacks the tuple, so that COMMAND_LONG DO_SET_MODE(base, main, sub) goes
out as pymavlink's ``set_mode_px4`` means it to. For any other autopilot, and for ``mode N``
with a number, it hands over to MAVProxy's own command unchanged.

    mavproxy.py --master=udpin:0.0.0.0:14550 --cmd="module load gcs_scripts.client.mavproxy_modes"

(or ``module load gcs_scripts.client.mavproxy_modes`` at the MAVProxy prompt): loaded after
MAVProxy's own modules, it owns ``mode`` at once. ``--load-module`` loads it before them; it then
takes ``mode`` back at its first idle tick, so a ``mode`` typed (or repeated by ``--cmd``) in the
first moments may still reach MAVProxy's own command. Imported by MAVProxy only: nothing else
in this project imports it, and MAVProxy is not a dependency.
"""

from __future__ import annotations

from MAVProxy.modules.lib import mp_module
from pymavlink import mavutil

__all__ = ["PX4ModeModule", "init"]

PX4 = mavutil.mavlink.MAV_AUTOPILOT_PX4


class PX4ModeModule(mp_module.MPModule):
    """``mode [NAME]`` for PX4 vehicles (module doc)."""

    def __init__(self, mpstate):
        super().__init__(mpstate, "px4mode", "mode NAME for PX4-identity vehicles")
        self.stock_mode = None  # MAVProxy's own "mode" (callback, description), once seen
        self._claim()

    def _claim(self) -> None:
        """Own the ``mode`` command, keeping MAVProxy's for the cases this module does not take."""
        current = self.mpstate.command_map.get("mode")
        if current is not None and current[0] != self.cmd_mode:
            self.stock_mode = current
        self.add_command("mode", self.cmd_mode, "mode change", ["(MODE)"])

    def idle_task(self) -> None:
        # MAVProxy loads its standard modules (its own "mode" among them) after the ones named
        # by --load-module, and a later add_command wins: take "mode" back whenever it is lost.
        current = self.mpstate.command_map.get("mode")
        if current is None or current[0] != self.cmd_mode:
            self._claim()

    def unload(self) -> None:
        """Give ``mode`` back to MAVProxy's own command."""
        super().unload()
        if self.mpstate.command_map.get("mode", (None,))[0] == self.cmd_mode:
            self.remove_command("mode")
            if self.stock_mode is not None:
                self.mpstate.command_map["mode"] = self.stock_mode

    def _stock(self, args) -> None:
        if self.stock_mode is not None:
            self.stock_mode[0](args)
        else:
            print("No mode mapping available")

    def cmd_mode(self, args) -> None:
        master = self.master
        if master is None or master.field("HEARTBEAT", "autopilot", None) != PX4:
            return self._stock(args)
        mapping = master.mode_mapping() or {}
        if len(args) != 1:
            print("Available modes: ", ", ".join(sorted(mapping)))
            return None
        if args[0].isdigit():
            return self._stock(args)
        name = args[0].upper()
        if name not in mapping:
            print(f"Unknown mode {name}: ")
            return None
        base_mode, main_mode, sub_mode = mapping[name]
        master.set_mode(base_mode, main_mode, sub_mode)
        return None


def init(mpstate):
    """MAVProxy's module entry point."""
    return PX4ModeModule(mpstate)
