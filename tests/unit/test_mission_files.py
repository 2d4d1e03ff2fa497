"""Mission files: QGroundControl .plan and the YAML format load into MissionItem lists."""

from __future__ import annotations

import json
import math

import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.navigation.mission import validate_item
from gcs_scripts.client.mission_files import MissionFileError, load_mission, load_plan, load_yaml, save_yaml

PLAN_TEXT = """\
{
    "fileType": "Plan",
    "groundStation": "QGroundControl",
    "version": 1,
    "geoFence": {
        "circles": [
            {
                "circle": {
                    "center": [
                        47.3977,
                        8.5456
                    ],
                    "radius": 60.0
                },
                "inclusion": true,
                "version": 1
            }
        ],
        "polygons": [
            {
                "inclusion": false,
                "polygon": [
                    [
                        47.398,
                        8.545
                    ],
                    [
                        47.3981,
                        8.5452
                    ],
                    [
                        47.3979,
                        8.5453
                    ]
                ],
                "version": 1
            }
        ],
        "version": 2
    },
    "rallyPoints": {
        "points": [
            [
                47.3976,
                8.5458,
                15.0
            ]
        ],
        "version": 2
    },
    "mission": {
        "cruiseSpeed": 15,
        "firmwareType": 12,
        "hoverSpeed": 5,
        "vehicleType": 2,
        "version": 2,
        "plannedHomePosition": [
            47.397742,
            8.545594,
            488.0
        ],
        "items": [
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 3,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 22,
                "doJumpId": 1,
                "frame": 3,
                "params": [
                    0,
                    0,
                    0,
                    null,
                    47.397742,
                    8.545594,
                    3
                ],
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 5,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 16,
                "doJumpId": 2,
                "frame": 3,
                "params": [
                    2,
                    0.5,
                    0,
                    90,
                    47.3978,
                    8.5457,
                    5
                ],
                "type": "SimpleItem"
            },
            {
                "autoContinue": true,
                "command": 178,
                "doJumpId": 3,
                "frame": 2,
                "params": [
                    1,
                    3,
                    -1,
                    0,
                    0,
                    0,
                    0
                ],
                "type": "SimpleItem"
            },
            {
                "AMSLAltAboveTerrain": null,
                "Altitude": 5,
                "AltitudeMode": 1,
                "autoContinue": true,
                "command": 16,
                "doJumpId": 4,
                "frame": 3,
                "params": [
                    0,
                    0,
                    0,
                    null,
                    47.3979,
                    8.5459,
                    5
                ],
                "type": "SimpleItem"
            },
            {
                "autoContinue": true,
                "command": 21,
                "doJumpId": 5,
                "frame": 3,
                "params": [
                    0,
                    0,
                    0,
                    null,
                    47.3979,
                    8.5459,
                    0
                ],
                "type": "SimpleItem"
            }
        ]
    }
}
"""  # as QGroundControl writes it (indent 4)
PLAN = json.loads(PLAN_TEXT)

YAML_TEXT = """
home: {lat: 47.397742, lon: 8.545594, alt: 488.0}
frame: relative
items:
  - {cmd: takeoff, alt: 3}
  - {cmd: waypoint, lat: 47.3978, lon: 8.5457, alt: 5, hold: 2, radius: 0.5, yaw: 90}
  - {cmd: waypoint, frame: local, north: 10, east: 5, alt: 3}
  - {cmd: waypoint, frame: amsl, lat: 47.3979, lon: 8.5459, alt: 493}
  - {cmd: speed, speed: 3}
  - {cmd: land}
  - {cmd: rtl}
  - {command: 16, frame: 6, params: [0, 0, 0, null, 47.39, 8.54, 5], autocontinue: false}
"""


@pytest.fixture
def plan_file(tmp_path):
    p = tmp_path / "mission.plan"
    p.write_text(PLAN_TEXT)
    return p


@pytest.fixture
def yaml_file(tmp_path):
    p = tmp_path / "mission.yaml"
    p.write_text(YAML_TEXT)
    return p


def test_plan_simple_items_become_mission_item_int_with_int_frames_and_scaled_lat_lon(plan_file):
    plan = load_plan(plan_file)
    assert [it.seq for it in plan.mission] == [0, 1, 2, 3, 4]
    assert [it.command for it in plan.mission] == [22, 16, 178, 16, 21]
    wp = plan.mission[1]
    assert wp.frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert (wp.x, wp.y, wp.z) == (473978000, 85457000, 5.0)
    assert (wp.param1, wp.param2, wp.param4) == (2.0, 0.5, 90.0)
    assert math.isnan(plan.mission[0].param4)  # null -> NaN
    assert plan.mission[2].frame == M.MAV_FRAME_MISSION and plan.mission[2].param2 == 3.0
    for it in plan.mission:
        assert validate_item(it, M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_ACCEPTED


def test_plan_home_fence_and_rally_are_read(plan_file):
    plan = load_plan(plan_file)
    assert (plan.home.lat_deg, plan.home.lon_deg, plan.home.alt_m) == (47.397742, 8.545594, 488.0)
    assert [it.command for it in plan.fence] == [M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION] * 3 + [
        M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION]
    assert [it.seq for it in plan.fence] == [0, 1, 2, 3] and plan.fence[0].param1 == 3.0
    assert plan.fence[3].param1 == 60.0
    (rally,) = plan.rally
    assert rally.command == M.MAV_CMD_NAV_RALLY_POINT and rally.mission_type == M.MAV_MISSION_TYPE_RALLY
    for it in plan.fence:
        assert validate_item(it, M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_ACCEPTED


def test_plan_complex_items_are_refused_with_a_clear_error(tmp_path):
    doc = json.loads(json.dumps(PLAN))
    doc["mission"]["items"].append({"type": "ComplexItem", "complexItemType": "survey"})
    p = tmp_path / "survey.plan"
    p.write_text(json.dumps(doc))
    with pytest.raises(MissionFileError, match="survey"):
        load_plan(p)


def test_yaml_items_load_with_frames_units_and_defaults(yaml_file):
    plan = load_yaml(yaml_file)
    m = plan.mission
    assert [it.command for it in m] == [22, 16, 16, 16, 178, 21, 20, 16]
    assert m[0].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and m[0].z == 3.0 and math.isnan(m[0].param4)
    assert (m[1].x, m[1].y, m[1].param1, m[1].param2, m[1].param4) == (473978000, 85457000, 2.0, 0.5, 90.0)
    assert (m[2].frame, m[2].x, m[2].y, m[2].z) == (M.MAV_FRAME_LOCAL_NED, 100_000, 50_000, -3.0)
    assert m[3].frame == M.MAV_FRAME_GLOBAL_INT and m[3].z == 493.0
    assert (m[4].param1, m[4].param2) == (M.SPEED_TYPE_GROUNDSPEED, 3.0)
    assert m[7].autocontinue == 0 and m[7].x == 473900000
    assert plan.home.alt_m == 488.0
    for it in m:
        assert validate_item(it, M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_ACCEPTED


def test_yaml_save_then_load_gives_the_same_items(yaml_file, plan_file, tmp_path):
    for items in (load_yaml(yaml_file).mission, load_plan(plan_file).mission):
        out = tmp_path / "saved.yaml"
        save_yaml(out, items)
        assert load_yaml(out).mission == items


def test_load_mission_picks_the_loader_by_extension(yaml_file, plan_file, tmp_path):
    assert load_mission(plan_file) == load_plan(plan_file)
    assert load_mission(yaml_file).mission == load_yaml(yaml_file).mission
    with pytest.raises(MissionFileError):
        load_mission(tmp_path / "mission.txt")


@pytest.mark.parametrize("text, match", [
    ("items: [{cmd: hover}]", "cmd"),
    ("items: [{cmd: waypoint, alt: 3}]", "lat and lon"),
    ("items: [{cmd: waypoint, lat: 1, lon: 2, colour: red}]", "unknown keys"),
    ("items: [{command: 16, frame: 6, params: [1, 2]}]", "7 numbers"),
    ("frame: ecef\nitems: []", "frame"),
    ("nothing: here", "items"),
])
def test_bad_yaml_is_refused_with_a_message_saying_where(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(MissionFileError, match=match):
        load_yaml(p)

