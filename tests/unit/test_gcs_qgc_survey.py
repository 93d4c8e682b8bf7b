"""A QGroundControl 4.x survey .plan (tests/data/missions/qgc4_survey.plan, written as QGC
writes it): the generated items QGC stores in the survey, DO_JUMP by doJumpId, camera
items, the geofence and the rally points, and what `mission show` says of them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from core.errors import MissionFileError
from core.mission.files import format_mission, read_mission
from core.mission.formats import qgc_plan
from core.mission.model import DO_JUMP, DO_SET_CAM_TRIGG_DIST, NAV_WAYPOINT, Mission, MissionItem
from gcs import cli

SURVEY = Path(__file__).parent.parent / "data" / "missions" / "qgc4_survey.plan"


def test_the_survey_is_the_items_qgc_generated_in_it():
    document = json.loads(SURVEY.read_text())
    survey = document["mission"]["items"][1]
    assert survey["type"] == "ComplexItem" and survey["complexItemType"] == "survey"
    generated = survey["TransectStyleComplexItem"]["Items"]
    mission = read_mission(str(SURVEY))
    assert len(mission.items) == 1 + len(generated) + 2  # take-off, survey, DO_JUMP, RTL
    for k, json_item in enumerate(generated):
        item = mission.items[1 + k]
        assert item.seq == 2 + k and item.command == json_item["command"]
        if item.command == NAV_WAYPOINT:
            assert (item.lat_deg, item.lon_deg) == tuple(json_item["params"][4:6])
    cameras = [i for i in mission.items if i.command == DO_SET_CAM_TRIGG_DIST]
    assert [c.param1 for c in cameras] == [15.0, 0.0]


def test_do_jump_targets_the_doJumpId_as_a_seq_with_its_repeat_count():
    mission = read_mission(str(SURVEY))
    (jump,) = [i for i in mission.items if i.command == DO_JUMP]
    assert (jump.param1, jump.param2) == (2.0, 1.0)  # doJumpId 2 is the survey's first
    again = qgc_plan.parse(format_mission(mission, "plan"), path="again.plan")
    assert again == mission  # fence and rally too


def test_a_jump_to_no_item_is_refused_with_its_line(tmp_path):
    document = json.loads(SURVEY.read_text())
    document["mission"]["items"][2]["params"][0] = 99
    path = tmp_path / "bad.plan"
    path.write_text(json.dumps(document, indent=4))
    with pytest.raises(MissionFileError, match="doJumpId 99") as error:
        read_mission(str(path))
    assert error.value.line is not None
    with pytest.raises(MissionFileError, match="DO_JUMP"):
        Mission(items=(MissionItem(seq=1, frame=2, command=DO_JUMP, param1=1, param2=1),))


def test_the_geofence_and_rally_points_are_read():
    mission = read_mission(str(SURVEY))
    kinds = sorted((z.kind, z.inclusion) for z in mission.fence)
    assert kinds == [("circle", True), ("polygon", False)]
    circle = next(z for z in mission.fence if z.kind == "circle")
    assert circle.radius_m == 200
    assert len(mission.rally) == 1 and mission.rally[0].alt_m == 25


def test_a_structure_scan_is_refused_by_name(tmp_path):
    document = json.loads(SURVEY.read_text())
    document["mission"]["items"][1]["complexItemType"] = "StructureScan"
    path = tmp_path / "scan.plan"
    path.write_text(json.dumps(document))
    with pytest.raises(MissionFileError, match="'StructureScan' is not supported"):
        read_mission(str(path))


def test_mission_show_reports_do_items_fence_and_rally(capsys):
    assert cli.main(["mission", "show", str(SURVEY)]) == 0
    out = capsys.readouterr().out
    assert "DO_JUMP                jump to item 2, 1 times" in out
    assert "trigger the camera every 15 m" in out
    assert "circle inclusion (stay inside)" in out and "polygon exclusion (stay out)" in out
    assert "rally points: 1" in out
    assert cli.main(["mission", "show", str(SURVEY), "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert {n["command"] for n in document["item_notes"]} == {"DO_JUMP", "DO_SET_CAM_TRIGG_DIST"}
    assert len(document["fence"]) == 2 and len(document["rally"]) == 1
