"""Mission microservice (mavlink.io mission protocol) on pymavlink messages, no sockets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.mavlink.mission_service import ITEM_TIMEOUT_US, MAX_RETRIES, MissionService
from autopilot.mavlink.service import Outbox
from autopilot.model.geo import Home
from autopilot.navigation.mission import MissionItem, MissionStore

SYSID, COMPID = 1, 1
GCS_SYS, GCS_COMP = 255, 190
GCS = ("127.0.0.1", 14550)
API = ("127.0.0.1", 14540)
HOME = Home(47.397742, 8.545594, 488.0)
_gcs = M.MAVLink(None, srcSystem=GCS_SYS, srcComponent=GCS_COMP)
_rx = M.MAVLink(None)
MT = M.MAV_MISSION_TYPE_MISSION


def wire(msg):
    """Pack as a ground station would, decode as the shell would."""
    return _rx.decode(bytearray(msg.pack(_gcs)))


def five_item_mission() -> list[MissionItem]:
    """Takeoff, three waypoints (global relative, global AMSL, local NED), land."""
    lat, lon = round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7)
    return [
        MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, param4=math.nan, z=3.0),
        MissionItem(1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, param1=1.0, param2=0.4,
                    param4=90.0, x=lat + 900, y=lon, z=3.0),
        MissionItem(2, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, param4=math.nan, x=lat + 900,
                    y=lon + 1300, z=HOME.alt_m + 4.0),
        MissionItem(3, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=0, y=50_000, z=-2.5),
        MissionItem(4, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_LAND, param4=math.nan),
    ]


@pytest.fixture
def svc():
    return MissionService(MissionStore(max_items=20), Outbox(), SYSID, COMPID, HOME)


def out(svc, peer=GCS):
    """Messages for ``peer`` (replies to it and broadcasts), decoded off the wire."""
    return [wire(m) for p, m in svc.outbox.drain() if p in (peer, None)]


def of(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def upload(svc, items, peer=GCS, mission_type=MT, now_us=0):
    """Drive a complete upload the way a GCS does; returns the final MISSION_ACK."""
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, len(items), mission_type)), peer, now_us)
    for _ in range(len(items) + 1):
        msgs = out(svc, peer)
        acks = of(msgs, "MISSION_ACK")
        if acks:
            return acks[-1]
        (req,) = of(msgs, "MISSION_REQUEST_INT")
        assert (req.target_system, req.target_component) == (GCS_SYS, GCS_COMP)
        assert req.mission_type == mission_type
        svc.handle(wire(items[req.seq].to_msg(SYSID, COMPID)), peer, now_us)
    raise AssertionError("upload did not finish")


def download(svc, peer=GCS, mission_type=MT) -> list[MissionItem]:
    svc.handle(wire(M.MAVLink_mission_request_list_message(SYSID, COMPID, mission_type)), peer, 0)
    (count,) = of(out(svc, peer), "MISSION_COUNT")
    assert (count.target_system, count.target_component, count.mission_type) == (GCS_SYS, GCS_COMP,
                                                                                 mission_type)
    items = []
    for seq in range(count.count):
        svc.handle(wire(M.MAVLink_mission_request_int_message(SYSID, COMPID, seq, mission_type)), peer, 0)
        (item,) = of(out(svc, peer), "MISSION_ITEM_INT")
        items.append(MissionItem.from_msg(item))
    ack = M.MAVLink_mission_ack_message(SYSID, COMPID, M.MAV_MISSION_ACCEPTED, mission_type)
    svc.handle(wire(ack), peer, 0)
    return items


def strip_current(items):
    return [MissionItem(**{**it.__dict__, "current": 0}) for it in items]


def test_upload_download_round_trip_of_a_five_item_mission_returns_exactly_what_was_uploaded(svc):
    items = five_item_mission()
    ack = upload(svc, items)
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == MT
    assert (ack.target_system, ack.target_component) == (GCS_SYS, GCS_COMP)
    assert svc.store.items() == tuple(items)
    back = download(svc)
    assert strip_current(back) == items
    assert [it.current for it in back] == [1, 0, 0, 0, 0]  # item 0 is current after upload


def test_legacy_mission_item_and_mission_request_are_served_as_the_int_variants(svc):
    lat, lon = 47.3978, 8.5457
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 1, MT)), GCS, 0)
    out(svc)
    svc.handle(wire(M.MAVLink_mission_item_message(SYSID, COMPID, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                   M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, lat, lon, 5.0,
                                                   MT)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    svc.handle(wire(M.MAVLink_mission_request_message(SYSID, COMPID, 0, MT)), GCS, 0)
    (item,) = of(out(svc), "MISSION_ITEM_INT")
    lat32, lon32 = float(np.float32(lat)), float(np.float32(lon))  # MISSION_ITEM carries float32 degrees
    assert (item.x, item.y, item.z) == (round(lat32 * 1e7), round(lon32 * 1e7), 5.0)


def test_a_legacy_item_with_nan_position_is_here_for_takeoff_and_refused_for_a_waypoint(svc):
    def legacy(seq, cmd, lat):
        return M.MAVLink_mission_item_message(SYSID, COMPID, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, cmd, 0, 1,
                                              0, 0, 0, math.nan, lat, math.nan, 5.0, MT)
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 2, MT)), GCS, 0)
    svc.handle(wire(legacy(0, M.MAV_CMD_NAV_TAKEOFF, math.nan)), GCS, 0)
    assert of(out(svc), "MISSION_REQUEST_INT")[-1].seq == 1
    svc.handle(wire(legacy(1, M.MAV_CMD_NAV_WAYPOINT, 47.4)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_INVALID_PARAM6_Y
    assert svc.store.count() == 0


def test_out_of_sequence_item_is_dropped_and_the_expected_one_re_requested(svc):
    items = five_item_mission()
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 5, MT)), GCS, 0)
    out(svc)
    svc.handle(wire(items[0].to_msg(SYSID, COMPID)), GCS, 0)
    assert of(out(svc), "MISSION_REQUEST_INT")[0].seq == 1
    svc.handle(wire(items[3].to_msg(SYSID, COMPID)), GCS, 0)  # skipped ahead
    msgs = out(svc)
    assert of(msgs, "MISSION_ACK") == [] and [m.seq for m in of(msgs, "MISSION_REQUEST_INT")] == [1]
    svc.handle(wire(items[0].to_msg(SYSID, COMPID)), GCS, 0)  # a retransmission of one we have
    assert out(svc) == []
    for it in items[1:]:
        svc.handle(wire(it.to_msg(SYSID, COMPID)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED
    assert svc.store.items() == tuple(items)


def test_upload_timeout_re_requests_then_cancels_and_the_old_mission_is_kept(svc):
    old = five_item_mission()[:2]
    upload(svc, old)
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 5, MT)), GCS, 0)
    svc.handle(wire(five_item_mission()[0].to_msg(SYSID, COMPID)), GCS, 0)
    out(svc)
    re_requests, t = [], 0
    while t < 10 * ITEM_TIMEOUT_US * MAX_RETRIES:
        t += 10_000
        svc.tick(t)
        msgs = out(svc)
        re_requests += of(msgs, "MISSION_REQUEST_INT")
        if of(msgs, "MISSION_ACK"):
            break
    assert [m.seq for m in re_requests] == [1] * MAX_RETRIES
    assert of(msgs, "MISSION_ACK")[0].type == M.MAV_MISSION_OPERATION_CANCELLED
    assert of(msgs, "STATUSTEXT")
    assert t == pytest.approx((MAX_RETRIES + 1) * ITEM_TIMEOUT_US, abs=10_000)
    assert svc.store.items() == tuple(old)
    svc.handle(wire(five_item_mission()[1].to_msg(SYSID, COMPID)), GCS, t)  # too late: no transfer
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_ERROR
    assert svc.store.items() == tuple(old)


def test_an_invalid_item_ends_the_upload_with_its_result_and_the_old_mission_is_kept(svc):
    old = five_item_mission()
    upload(svc, old)
    cases = [
        (MissionItem(0, 6, M.MAV_CMD_NAV_LOITER_UNLIM), M.MAV_MISSION_UNSUPPORTED),
        (MissionItem(0, M.MAV_FRAME_BODY_FRD, M.MAV_CMD_NAV_WAYPOINT), M.MAV_MISSION_UNSUPPORTED_FRAME),
        (MissionItem(0, M.MAV_FRAME_MISSION, M.MAV_CMD_NAV_WAYPOINT), M.MAV_MISSION_UNSUPPORTED_FRAME),
        (MissionItem(0, 6, 16, param1=-1.0), M.MAV_MISSION_INVALID_PARAM1),
        (MissionItem(0, 6, 16, param2=-0.5), M.MAV_MISSION_INVALID_PARAM2),
        (MissionItem(0, 6, 16, x=91 * 10**7), M.MAV_MISSION_INVALID_PARAM5_X),
        (MissionItem(0, 6, 16, y=-181 * 10**7), M.MAV_MISSION_INVALID_PARAM6_Y),
        (MissionItem(0, 6, 16, z=math.nan), M.MAV_MISSION_INVALID_PARAM7),
        (MissionItem(0, 2, M.MAV_CMD_DO_CHANGE_SPEED, param1=2, param2=1), M.MAV_MISSION_INVALID_PARAM1),
        (MissionItem(0, 2, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=0), M.MAV_MISSION_INVALID_PARAM2),
    ]
    for bad, result in cases:
        ack = upload(svc, [bad, old[1]])
        assert ack.type == result, bad
        assert svc.store.items() == tuple(old)


def test_a_count_beyond_the_store_gets_no_space_and_other_types_unsupported(svc):
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 21, MT)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_NO_SPACE
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 2, 77)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_UNSUPPORTED
    svc.handle(wire(M.MAVLink_mission_request_list_message(SYSID, COMPID, 77)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_UNSUPPORTED


def test_fence_and_rally_plans_are_stored_apart_and_returned(svc):
    mission = five_item_mission()
    upload(svc, mission)
    vertex = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    fence = [MissionItem(i, M.MAV_FRAME_GLOBAL_INT, vertex, param1=3, x=473977000 + i, y=85455000,
                         mission_type=M.MAV_MISSION_TYPE_FENCE) for i in range(3)]
    assert upload(svc, fence, mission_type=M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    assert download(svc, mission_type=M.MAV_MISSION_TYPE_FENCE) == fence
    assert strip_current(download(svc)) == mission
    wrong = [MissionItem(0, 6, 16, mission_type=M.MAV_MISSION_TYPE_FENCE)]
    assert upload(svc, wrong, mission_type=M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_UNSUPPORTED
    assert download(svc, mission_type=M.MAV_MISSION_TYPE_RALLY) == []


_LAT, _LON = 473977000, 85455000
_FT, _RT = M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY
_GI = M.MAV_FRAME_GLOBAL_INT
_VERTEX, _CIRCLE = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION


@pytest.mark.parametrize("mtype, item, result", [
    (_FT, MissionItem(0, _GI, _VERTEX, param1=3, x=91 * 10**7, y=_LON, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM5_X),
    (_FT, MissionItem(0, _GI, _VERTEX, param1=3, x=_LAT, y=-181 * 10**7, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM6_Y),
    (_FT, MissionItem(0, _GI, _VERTEX, param1=3, x=_LAT, y=_LON, z=math.inf, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM7),
    (_FT, MissionItem(0, _GI, _VERTEX, param1=math.nan, x=_LAT, y=_LON, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM1),
    (_FT, MissionItem(0, _GI, _VERTEX, param1=3, param2=math.inf, x=_LAT, y=_LON, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM2),
    (_FT, MissionItem(0, _GI, _CIRCLE, param1=math.inf, x=_LAT, y=_LON, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM1),
    (_FT, MissionItem(0, _GI, _CIRCLE, param1=-5.0, x=_LAT, y=_LON, mission_type=_FT),
     M.MAV_MISSION_INVALID_PARAM1),
    (_FT, MissionItem(0, M.MAV_FRAME_BODY_FRD, _CIRCLE, param1=50.0, x=_LAT, y=_LON, mission_type=_FT),
     M.MAV_MISSION_UNSUPPORTED_FRAME),
    (_RT, MissionItem(0, _GI, M.MAV_CMD_NAV_RALLY_POINT, x=2**31 - 1, y=_LON, z=10.0, mission_type=_RT),
     M.MAV_MISSION_INVALID_PARAM5_X),
    (_RT, MissionItem(0, _GI, M.MAV_CMD_NAV_RALLY_POINT, x=_LAT, y=_LON, z=-math.inf, mission_type=_RT),
     M.MAV_MISSION_INVALID_PARAM7),
    (_RT, MissionItem(0, _GI, M.MAV_CMD_NAV_RALLY_POINT, param3=math.inf, x=_LAT, y=_LON, mission_type=_RT),
     M.MAV_MISSION_INVALID_PARAM3),
    (MT, MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, param1=math.inf, z=3.0),
     M.MAV_MISSION_INVALID_PARAM1),
    (MT, MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, param2=-math.inf, z=3.0),
     M.MAV_MISSION_INVALID_PARAM2),
    (MT, MissionItem(0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_TAKEOFF, param3=math.inf, z=3.0),
     M.MAV_MISSION_INVALID_PARAM3),
])
def test_hostile_fence_rally_and_takeoff_items_are_refused_with_a_mission_ack_error(svc, mtype, item, result):
    """Every mission type's items are checked as waypoints are (design.md §6.3): frame, command,
    finite, on the Earth; the refusal is the upload's MISSION_ACK and no plan changes."""
    good = [MissionItem(i, _GI, _VERTEX, param1=3, x=_LAT + i, y=_LON, mission_type=_FT) for i in range(3)]
    assert upload(svc, good, mission_type=_FT).type == M.MAV_MISSION_ACCEPTED
    before = {t: svc.store.items(t) for t in (MT, _FT, _RT)}
    assert upload(svc, [item], mission_type=mtype).type == result
    assert {t: svc.store.items(t) for t in (MT, _FT, _RT)} == before
    assert download(svc, mission_type=mtype) == list(before[mtype])  # nothing hostile echoed


def test_mis_max_items_applies_when_set():
    """MIS_MAX_ITEMS bounds the next upload as soon as it is set, no restart (design.md §6.2)."""
    from autopilot.params.store import ParamStore
    params = ParamStore.load(values_path=None, persist=False)
    store = MissionStore.from_params(params)
    svc = MissionService(store, Outbox(), SYSID, COMPID, HOME)
    mission = five_item_mission()
    assert upload(svc, mission).type == M.MAV_MISSION_ACCEPTED
    params.set("MIS_MAX_ITEMS", 4)
    assert upload(svc, mission).type == M.MAV_MISSION_NO_SPACE
    assert strip_current(download(svc)) == mission  # the plan on board is kept
    params.set("MIS_MAX_ITEMS", 5)
    assert upload(svc, mission).type == M.MAV_MISSION_ACCEPTED


def test_clear_removes_the_mission_and_acks(svc):
    upload(svc, five_item_mission())
    svc.handle(wire(M.MAVLink_mission_clear_all_message(SYSID, COMPID, MT)), GCS, 0)
    (ack,) = of(out(svc), "MISSION_ACK")
    assert ack.type == M.MAV_MISSION_ACCEPTED and svc.store.count() == 0
    assert download(svc) == []
    svc.tick(0)
    (cur,) = of(out(svc), "MISSION_CURRENT")
    assert cur.total == 65535 and cur.mission_state == M.MISSION_STATE_NO_MISSION


def test_an_empty_upload_clears_the_mission(svc):
    upload(svc, five_item_mission())
    assert upload(svc, []).type == M.MAV_MISSION_ACCEPTED and svc.store.count() == 0


def test_set_current_by_message_and_by_command_broadcasts_mission_current(svc):
    upload(svc, five_item_mission())
    svc.handle(wire(M.MAVLink_mission_set_current_message(SYSID, COMPID, 3)), GCS, 0)
    (cur,) = of(out(svc, API), "MISSION_CURRENT")  # broadcast: every peer sees it
    assert (cur.seq, cur.total) == (3, 5) and svc.store.current_seq == 3
    svc.handle(wire(M.MAVLink_mission_set_current_message(SYSID, COMPID, 9)), GCS, 0)
    msgs = out(svc)
    assert of(msgs, "MISSION_CURRENT") == [] and of(msgs, "STATUSTEXT") and svc.store.current_seq == 3
    set_current = M.MAV_CMD_DO_SET_MISSION_CURRENT
    cmd = M.MAVLink_command_long_message(SYSID, COMPID, set_current, 0, 1, 0, 0, 0, 0, 0, 0)
    assert svc.handle(wire(cmd), GCS, 0)
    msgs = out(svc)
    assert of(msgs, "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    assert of(msgs, "MISSION_CURRENT")[0].seq == 1
    cmd = M.MAVLink_command_long_message(SYSID, COMPID, set_current, 0, 7, 0, 0, 0, 0, 0, 0)
    svc.handle(wire(cmd), GCS, 0)
    assert of(out(svc), "COMMAND_ACK")[0].result == M.MAV_RESULT_FAILED and svc.store.current_seq == 1
    cmd = M.MAVLink_command_long_message(SYSID, COMPID, set_current, 0, math.nan, 0, 0, 0, 0, 0, 0)
    svc.handle(wire(cmd), GCS, 0)
    assert of(out(svc), "COMMAND_ACK")[0].result == M.MAV_RESULT_FAILED and svc.store.current_seq == 1
    cmd = M.MAVLink_command_long_message(SYSID, COMPID, set_current, 0, -1, 1, 0, 0, 0, 0, 0)  # reset only
    svc.handle(wire(cmd), GCS, 0)
    assert of(out(svc), "COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED and svc.store.current_seq == 1
    other = M.MAVLink_command_long_message(SYSID, COMPID, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    assert not svc.handle(wire(other), GCS, 0)  # other commands are not ours


def test_mission_current_streams_at_1_hz_of_vehicle_time(svc):
    upload(svc, five_item_mission())
    times = []
    for t in range(0, 3_000_001, 10_000):
        svc.tick(t)
        if of(out(svc), "MISSION_CURRENT"):
            times.append(t)
    assert times == [0, 1_000_000, 2_000_000, 3_000_000]


def test_a_started_mission_is_reported_paused_while_out_of_mission_mode(svc):
    upload(svc, five_item_mission())
    svc.store.state = M.MISSION_STATE_ACTIVE
    svc.mission_mode = 2
    svc.send_mission_current(0)
    (cur,) = of(out(svc), "MISSION_CURRENT")
    assert (cur.mission_state, cur.mission_mode) == (M.MISSION_STATE_PAUSED, 2)
    svc.mission_mode = 1
    svc.send_mission_current(0)
    (cur,) = of(out(svc), "MISSION_CURRENT")
    assert (cur.mission_state, cur.mission_mode) == (M.MISSION_STATE_ACTIVE, 1)


def test_item_reached_is_broadcast(svc):
    svc.item_reached(2)
    (m,) = of(out(svc, API), "MISSION_ITEM_REACHED")
    assert m.seq == 2


def test_a_lost_final_ack_is_repeated_when_the_last_item_is_re_sent(svc):
    items = five_item_mission()
    upload(svc, items)
    svc.handle(wire(items[-1].to_msg(SYSID, COMPID)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED


def test_a_second_peer_is_denied_while_a_plan_is_being_uploaded_but_other_plans_proceed(svc):
    a = five_item_mission()
    fence = [MissionItem(0, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, param1=50.0,
                         x=473977000, y=85455000, mission_type=M.MAV_MISSION_TYPE_FENCE)]
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, len(a), MT)), GCS, 0)
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 3, MT)), API, 0)
    assert of(out(svc, API), "MISSION_ACK")[0].type == M.MAV_MISSION_DENIED
    assert upload(svc, fence, peer=API, mission_type=M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    for it in a:
        svc.handle(wire(it.to_msg(SYSID, COMPID)), GCS, 0)
    assert of(out(svc, GCS), "MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED
    assert svc.store.items() == tuple(a) and svc.store.items(M.MAV_MISSION_TYPE_FENCE) == tuple(fence)
    assert upload(svc, a[:2], peer=API).type == M.MAV_MISSION_ACCEPTED  # free again once finished


def test_a_mission_uploaded_over_the_protocol_is_flown_and_reported():
    from autopilot.model.datatypes import NavState
    from autopilot.navigation.mission import MissionExecutor
    from autopilot.params.store import ParamStore

    store = MissionStore()
    svc = MissionService(store, Outbox(), SYSID, COMPID, HOME)
    local = M.MAV_FRAME_LOCAL_NED
    items = [MissionItem(0, local, M.MAV_CMD_NAV_WAYPOINT, x=0, y=0, z=-2.0),
             MissionItem(1, local, M.MAV_CMD_NAV_WAYPOINT, x=20_000, y=0, z=-2.0),
             MissionItem(2, local, M.MAV_CMD_NAV_WAYPOINT, x=20_000, y=20_000, z=-2.0)]
    upload(svc, items)
    ex = MissionExecutor(store, HOME, ParamStore.load(values_path=None, persist=False))
    z3 = np.zeros(3)
    pos = np.array([0.0, 0.0, 0.5])

    def nav(t):
        return NavState(t, pos.copy(), z3, np.array([1.0, 0, 0, 0]), (0.0, 0.0, 0.0), z3, z3, z3, z3)

    ex.start(0, nav(0))
    currents, reached = [], []
    for k in range(1, 2000):
        t = k * 10_000
        step = ex.update(t, nav(t))
        for seq in step.reached:
            svc.item_reached(seq)
        svc.tick(t)
        for m in out(svc):
            if m.get_type() == "MISSION_CURRENT" and (not currents or currents[-1] != m.seq):
                currents.append(m.seq)
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
        if step.action == "done":
            break
        d = step.target_pos_W - pos
        pos += d * min(1.0, 0.02 / max(np.linalg.norm(d), 1e-9))  # 2 m/s
    assert reached == [0, 1, 2] and currents == [0, 1, 2]
    assert store.state == M.MISSION_STATE_COMPLETE


def test_download_out_of_range_request_is_invalid_sequence(svc):
    upload(svc, five_item_mission())
    svc.handle(wire(M.MAVLink_mission_request_int_message(SYSID, COMPID, 5, MT)), GCS, 0)
    assert of(out(svc), "MISSION_ACK")[0].type == M.MAV_MISSION_INVALID_SEQUENCE


def test_download_resends_the_count_if_no_request_follows(svc):
    upload(svc, five_item_mission())
    svc.handle(wire(M.MAVLink_mission_request_list_message(SYSID, COMPID, MT)), GCS, 0)
    out(svc)
    svc.tick(svc.timeout_us)
    assert of(out(svc), "MISSION_COUNT")[0].count == 5


def test_a_gcs_ack_during_its_upload_cancels_it(svc):
    old = five_item_mission()[:1]
    upload(svc, old)
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 5, MT)), GCS, 0)
    cancel = M.MAVLink_mission_ack_message(SYSID, COMPID, M.MAV_MISSION_OPERATION_CANCELLED, MT)
    svc.handle(wire(cancel), GCS, 0)
    out(svc)
    svc.tick(10 * ITEM_TIMEOUT_US)
    assert of(out(svc), "MISSION_REQUEST_INT") == [] and svc.store.items() == tuple(old)


def test_messages_for_another_system_are_ignored(svc):
    assert not svc.handle(wire(M.MAVLink_mission_count_message(9, COMPID, 2, MT)), GCS, 0)
    assert not svc.handle(wire(M.MAVLink_mission_clear_all_message(SYSID, 50, MT)), GCS, 0)
    assert out(svc) == []


def test_on_change_is_called_after_upload_and_clear():
    seen = []
    svc = MissionService(MissionStore(), Outbox(), SYSID, COMPID, HOME, on_change=seen.append)
    upload(svc, five_item_mission())
    svc.handle(wire(M.MAVLink_mission_clear_all_message(SYSID, COMPID, M.MAV_MISSION_TYPE_ALL)), GCS, 0)
    assert seen == [MT, M.MAV_MISSION_TYPE_ALL]


def test_an_upload_held_open_by_one_peer_locks_another_out_for_a_few_seconds_at_most(svc):
    """A peer that re-sends MISSION_COUNT and never an item (or stalls) holds the plan only
    while it progresses (design.md §6.3): after UPLOAD_STALL_US another peer's upload proceeds
    and the holder is told its upload was cancelled."""
    from autopilot.mavlink.mission_service import UPLOAD_STALL_US
    a = five_item_mission()
    count = wire(M.MAVLink_mission_count_message(SYSID, COMPID, 20, MT))
    t = 0
    svc.handle(count, GCS, t)
    out(svc, GCS)
    while t < UPLOAD_STALL_US - 500_000:       # the holder restarts its upload every 0.5 s
        t += 500_000
        svc.handle(count, GCS, t)
        svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, len(a), MT)), API, t)
        assert of(out(svc, API), "MISSION_ACK")[-1].type == M.MAV_MISSION_DENIED
        out(svc, GCS)
    t += UPLOAD_STALL_US                        # no item came within the stall time
    svc.handle(count, GCS, t - 1)               # a restart by the holder is no progress
    out(svc, GCS)
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, len(a), MT)), API, t)
    sent = [(p, wire(m)) for p, m in svc.outbox.drain()]
    assert [m.type for p, m in sent if p == GCS and m.get_type() == "MISSION_ACK"] == [
        M.MAV_MISSION_OPERATION_CANCELLED]     # the holder is told
    assert [m.seq for p, m in sent if p == API and m.get_type() == "MISSION_REQUEST_INT"] == [0]
    assert upload(svc, a, peer=API, now_us=t).type == M.MAV_MISSION_ACCEPTED
    assert strip_current(download(svc, peer=API)) == a


def test_a_progressing_upload_is_not_taken_over(svc):
    a = five_item_mission()
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, len(a), MT)), GCS, 0)
    for i, it in enumerate(a[:-1]):             # an item every 0.5 s: progress
        svc.handle(wire(it.to_msg(SYSID, COMPID)), GCS, (i + 1) * 500_000)
    svc.handle(wire(M.MAVLink_mission_count_message(SYSID, COMPID, 2, MT)), API, 2_600_000)
    assert of(out(svc, API), "MISSION_ACK")[-1].type == M.MAV_MISSION_DENIED
