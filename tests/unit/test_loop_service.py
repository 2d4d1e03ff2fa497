"""The autopilot loop's service order (design.md §6.3): ground stations are read between every
two vehicle steps, whatever the simulation's pace."""

from __future__ import annotations

from types import SimpleNamespace as NS

from autopilot import loop
from autopilot.loop import Lockstep

SIM_FD, GCS_FD = 3, 4


class _EagerPlant:
    """A plant that always has its next sample ready (``--speed max``: it answers as fast as the
    autopilot does), the rest of the last datagram already read (``pending``)."""

    pending = True

    def __init__(self, samples: int = 100):
        self.t_us = 0
        self.left = samples  # then silent, so that a loop that drains it still ends

    def fileno(self):
        return SIM_FD

    def heartbeat(self, wall):
        pass

    def link_lost(self, wall):
        return False

    def poll(self, timeout_s):
        if self.left == 0:
            self.pending = False
            return None
        self.left -= 1
        self.t_us += 10_000
        return NS(is_new=True, frame=NS(time_us=self.t_us), plant_restarted=False)


def _loop(events: list, timeouts: list, monkeypatch, gcs_ready: bool) -> Lockstep:
    lp = Lockstep()
    lp.sim = _EagerPlant()
    lp.links = [NS(fileno=lambda: GCS_FD)]
    lp.wall_services = []
    lp._flush = lambda: None
    lp._await_setpoints = lambda t_us: None
    lp._receive_gcs = lambda: events.append("gcs")
    lp._step = lambda frame, restarted: events.append(("step", frame.time_us))

    def select(rlist, wlist, xlist, timeout):
        timeouts.append(timeout)
        return [fd for fd in rlist if fd == SIM_FD or gcs_ready], [], []

    monkeypatch.setattr(loop, "select", NS(select=select))
    return lp


def test_one_vehicle_step_per_iteration_so_a_ground_station_is_read_between_any_two(monkeypatch):
    # before: the loop drained the simulator link while it had a sample, and an eager plant
    # always has one, so a parameter read waited for up to 460 ms at --speed max (bench/fuzz.py)
    events, timeouts = [], []
    lp = _loop(events, timeouts, monkeypatch, gcs_ready=True)
    for _ in range(3):
        lp.poll_once()
    assert events == ["gcs", ("step", 10_000), "gcs", ("step", 20_000), "gcs", ("step", 30_000)]


def test_a_sample_already_read_never_waits_out_the_select_timeout(monkeypatch):
    # the rest of a datagram is in the link's queue, invisible to select: do not block on it
    events, timeouts = [], []
    lp = _loop(events, timeouts, monkeypatch, gcs_ready=False)
    lp.poll_once(0.02)
    lp.sim.pending = False
    lp.poll_once(0.02)
    assert timeouts == [0.0, 0.02]
    assert events == [("step", 10_000), ("step", 20_000)]
