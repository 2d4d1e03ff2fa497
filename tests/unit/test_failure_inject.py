"""MAV_CMD_INJECT_FAILURE (autopilot.mavlink.failure_inject, sitl.link; design.md §3.9): denied
unless SYS_FAILURE_EN = 1, hostile fields denied, a valid one relayed to the plant and started there."""

import math

import pytest

from autopilot.mavlink.failure_inject import FailureInjection, check_inject
from autopilot.mavlink.service import mavlink as M
from autopilot.params.store import ParamStore, load_schema
from sitl.faults import FaultSpec, specs_from_mavlink

MOTOR, SERVO, MAG, STUCK, OFF, GARBAGE = 101, 102, 2, 2, 1, 3


class Req:
    def __init__(self, *p):
        self.params = tuple(p) + (0.0,) * (7 - len(p))


def _svc(enabled=1, relay_ok=True):
    params = ParamStore(load_schema(), None, persist=False)
    params.set("SYS_FAILURE_EN", enabled)
    sent, said = [], []
    svc = FailureInjection(params, lambda u, t, i: sent.append((u, t, i)) or relay_ok, said.append)
    return svc, sent, said


def test_an_inject_is_denied_while_sys_failure_en_is_0_and_nothing_is_relayed():
    svc, sent, said = _svc(enabled=0)
    assert svc.handle(Req(MOTOR, STUCK, 2)) == M.MAV_RESULT_DENIED
    assert sent == [] and said == []


def test_an_enabled_inject_is_relayed_and_said_once():
    svc, sent, said = _svc()
    assert svc.handle(Req(MOTOR, STUCK, 2)) == M.MAV_RESULT_ACCEPTED
    assert sent == [(MOTOR, STUCK, 2)] and said == ["Failure injected: motor 2 stuck"]


@pytest.mark.parametrize("unit, ftype", [(MOTOR, 4), (MOTOR, 5), (MOTOR, 6), (SERVO, 4), (MAG, 4), (MAG, 5),
                                         (6, 6), (0, 4), (1, 5)])
def test_wrong_slow_and_delayed_are_accepted_where_they_mean_something(unit, ftype):
    """FAILURE_TYPE_WRONG (4), SLOW (5), DELAYED (6): the same pairs as --fault (design.md §3.9)."""
    svc, sent, _ = _svc()
    assert check_inject(unit, ftype, 1) is not None
    assert svc.handle(Req(unit, ftype, 1)) == M.MAV_RESULT_ACCEPTED and sent == [(unit, ftype, 1)]


def test_no_plant_yet_is_temporarily_rejected():
    svc, _, _ = _svc(relay_ok=False)
    assert svc.handle(Req(MAG, OFF, 0)) == M.MAV_RESULT_TEMPORARILY_REJECTED


@pytest.mark.parametrize("p", [
    (math.nan, STUCK, 1), (MOTOR, math.inf, 1), (MOTOR, STUCK, -1), (MOTOR, STUCK, 1.5), (MOTOR, STUCK, 4),
    (MOTOR, 0, 1), (MOTOR, 8, 1), (MOTOR, GARBAGE, 1), (SERVO, OFF, 1), (SERVO, STUCK, 2), (7, OFF, 0),
    (100, OFF, 0), (-0.0 - 1, OFF, 0), (1e30, OFF, 0), (0, 6, 0), (1, 6, 0), (SERVO, 7, 1),
    (MOTOR, STUCK, 2**31),
])
def test_hostile_fields_are_denied_and_nothing_is_relayed(p):
    svc, sent, _ = _svc()
    assert check_inject(*p) is None
    assert svc.handle(Req(*p)) == M.MAV_RESULT_DENIED and sent == []


def test_the_plant_reads_the_relayed_command_into_specs_starting_now():
    assert specs_from_mavlink(MOTOR, STUCK, 2, 12.5) == [FaultSpec("motor", 2, "stuck", 12.5)]
    assert [s.instance for s in specs_from_mavlink(SERVO, STUCK, 0, 1.0)] == [1, 3]
    assert specs_from_mavlink(MAG, GARBAGE, 1, 0.0)[0].type == "garbage"


def test_the_plant_injects_a_relayed_command_and_refuses_nonsense():
    from autopilot.mavlink.hil_codec import HilCodec
    from autopilot.model.geo import Home
    from autopilot.model.sim_config import load_sim_config
    from sitl.link import HilServer, LinkConfig
    from sitl.plant import Plant

    plant = Plant.from_config(seed=1)
    lines = []
    cfg = LinkConfig.from_section(load_sim_config()["link"])
    server = HilServer(plant, cfg, HilCodec(Home(47.0, 8.0, 400.0)), ("127.0.0.1", 9),
                       bind=("127.0.0.1", 0), out=lines.append)
    try:
        ok = M.MAVLink_command_long_message(0, 0, M.MAV_CMD_INJECT_FAILURE, 0, MOTOR, STUCK, 2, 0, 0, 0, 0)
        bad = M.MAVLink_command_long_message(0, 0, M.MAV_CMD_INJECT_FAILURE, 0, MOTOR, math.nan, 2,
                                             0, 0, 0, 0)
        server._inject_failure(ok)
        server._inject_failure(bad)
    finally:
        server.close()
    assert plant.faults.specs == [FaultSpec("motor", 2, "stuck", 0.0)]
    assert server.stats.refused_failures == 1
    assert any("failure injected: motor:2=stuck@0" in s for s in lines)
    assert any("failure refused" in s for s in lines)
