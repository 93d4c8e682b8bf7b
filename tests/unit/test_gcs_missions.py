"""Mission files: parsing, writing, round trips, refusals, and `quad-gcs mission show`."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pymap3d
import pyproj
import pytest
from geographiclib.geodesic import Geodesic
from hypothesis import given, settings
from hypothesis import strategies as st

from core.mission.files import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Home,
    Mission,
    MissionFileError,
    MissionItem,
    MissionLimits,
    check_mission,
    detect_format,
    format_mission,
    parse_mission,
    read_mission,
    write_mission,
)
from core.mission.summary import summarize

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
QUAD_GCS = Path(sys.executable).parent / "quad-gcs"
ALL_FILES = sorted(DATA.iterdir())
WPL_HEADER = "QGC WPL 110\n"
WPL_HOME = "0\t1\t0\t16\t0\t0\t0\t0\t47.3977419\t8.5455938\t488\t1\n"


def _wpl_line(seq, lat="47.3980", lon="8.5460", alt="20", command="16", frame="3", p1="0"):
    return f"{seq}\t0\t{frame}\t{command}\t{p1}\t0\t0\t0\t{lat}\t{lon}\t{alt}\t1\n"


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- parsing
def test_mavlink_io_example_seq0_is_home_and_items_start_at_seq1():
    mission = read_mission(DATA / "mavlink_io_example.waypoints")
    assert mission.home == Home(lat_deg=8.548, lon_deg=47.376, alt_m=550.0)
    assert [item.seq for item in mission.items] == [1, 2]
    first = mission.items[0]
    assert first.frame == FRAME_GLOBAL and first.command == NAV_WAYPOINT
    assert first.param1 == pytest.approx(0.15)
    assert (first.lat_deg, first.lon_deg, first.alt_m) == (8.548, 47.376, 550.0)
    assert mission.line_of(0) == 2 and mission.line_of(1) == 3


def test_ardupilot_file_with_crlf_reads_every_command():
    mission = read_mission(DATA / "ardupilot_sitl.waypoints")
    assert mission.home == Home(lat_deg=-35.363261, lon_deg=149.16523, alt_m=584.09)
    commands = [item.command for item in mission.items]
    assert commands == [NAV_TAKEOFF, 16, DO_CHANGE_SPEED, 16, NAV_LOITER_TIME, 20]
    takeoff = mission.items[0]
    assert takeoff.at_current_position and takeoff.alt_m == 20.0
    assert mission.items[1].param1 == 2.0 and mission.items[1].param2 == 1.5
    assert mission.items[2].param2 == 8.0


def test_plan_reads_home_simple_items_and_null_as_nan():
    mission = read_mission(DATA / "qgc_docs_example.plan")
    assert mission.home == Home(lat_deg=47.632939716176864, lon_deg=-122.08905141, alt_m=40.0)
    assert len(mission.items) == 5
    takeoff = mission.items[0]
    assert takeoff.command == NAV_TAKEOFF and takeoff.frame == FRAME_GLOBAL_RELATIVE_ALT
    assert math.isnan(takeoff.param4)
    assert takeoff.lat_deg == 47.633127690000002 and takeoff.alt_m == 50.0
    assert mission.items[2].command == DO_CHANGE_SPEED and mission.items[2].frame == FRAME_MISSION
    assert mission.items[4].command == NAV_RETURN_TO_LAUNCH
    assert all(item.autocontinue and not item.current for item in mission.items)


def test_csv_with_header_without_header_and_reordered_give_the_same_waypoints():
    with_header = read_mission(DATA / "with_header.csv")
    no_header = read_mission(DATA / "no_header.csv")
    reordered = read_mission(DATA / "reordered_header.csv")
    assert with_header.home is None
    assert [(i.lat_deg, i.lon_deg, i.alt_m) for i in with_header.items] == [
        (i.lat_deg, i.lon_deg, i.alt_m) for i in no_header.items
    ]
    assert reordered.items == no_header.items[:2]
    second = with_header.items[1]
    assert (second.param1, second.param2) == (3.0, 2.0)
    assert second.command == NAV_WAYPOINT and second.frame == FRAME_GLOBAL_RELATIVE_ALT
    assert with_header.line_of(3) == 6  # after a comment and a blank line


def test_format_is_detected_from_content_before_extension(tmp_path):
    plan_text = (DATA / "qgc_docs_example.plan").read_text()
    disguised = _write(tmp_path, "mission.txt", plan_text)
    assert detect_format(plan_text, disguised) == "plan"
    assert read_mission(disguised) == read_mission(DATA / "qgc_docs_example.plan")
    wpl_text = (DATA / "ardupilot_sitl.waypoints").read_text()
    assert detect_format(wpl_text, "x.csv") == "wpl"
    assert detect_format("47,8,10\n", "x.unknown") == "csv"


def test_forced_format_overrides_detection(tmp_path):
    path = _write(tmp_path, "m.waypoints", "47.3977,8.5456,10\n")
    with pytest.raises(MissionFileError) as refused:
        read_mission(path)
    assert refused.value.field == "header"
    assert len(read_mission(path, fmt="csv").items) == 1


# ------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("source", ALL_FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("fmt", ["wpl", "plan", "csv"])
def test_round_trip_is_exact_and_our_writer_is_byte_stable(source, fmt):
    mission = read_mission(source)
    try:
        text = format_mission(mission, fmt)
    except MissionFileError as refused:
        assert fmt == "csv" and refused.field in ("command", "frame")
        return
    again = parse_mission(text, fmt=fmt)
    expected_home = None if fmt == "csv" else mission.home
    plan = fmt == "plan"  # only a .plan carries the geofence and the rally points
    assert again == Mission(items=mission.items, home=expected_home,
                            fence=mission.fence if plan else (),
                            rally=mission.rally if plan else ())  # fmt: skip
    assert format_mission(again, fmt) == text


def test_written_plan_has_what_mavsdk_importer_requires(tmp_path):
    mission = read_mission(DATA / "ardupilot_sitl.waypoints")
    out = tmp_path / "out.plan"
    write_mission(mission, out)
    document = json.loads(out.read_text())
    assert document["fileType"] == "Plan" and document["version"] == 1
    assert document["mission"]["version"] == 2
    assert document["geoFence"]["version"] == 2 and document["rallyPoints"]["version"] == 2
    assert document["mission"]["plannedHomePosition"] == [-35.363261, 149.16523, 584.09]
    assert all(item["type"] == "SimpleItem" for item in document["mission"]["items"])


def test_mission_without_home_writes_zero_home_line_and_reads_back_none():
    mission = read_mission(DATA / "no_header.csv")
    text = format_mission(mission, "wpl")
    assert text.splitlines()[1] == "0\t1\t0\t16\t0\t0\t0\t0\t0\t0\t0\t1"
    assert parse_mission(text).home is None


_coordinate = st.floats(min_value=-89.0, max_value=89.0, allow_nan=False)
_param = st.floats(min_value=0.0, max_value=1e4, allow_nan=False, width=32)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(
    points=st.lists(
        st.tuples(_coordinate, _coordinate, st.floats(0, 120), _param, _param),
        min_size=1,
        max_size=6,
    ),
    yaw_nan=st.booleans(),
)
def test_round_trip_holds_for_generated_missions(points, yaw_nan):
    items = tuple(
        MissionItem(
            seq=k + 1,
            frame=FRAME_GLOBAL_RELATIVE_ALT,
            command=NAV_WAYPOINT,
            param1=hold,
            param2=radius,
            param4=math.nan if yaw_nan else 0.0,
            lat_deg=lat,
            lon_deg=lon * 2,
            alt_m=alt,
        )
        for k, (lat, lon, alt, hold, radius) in enumerate(points)
    )
    mission = Mission(items=items, home=Home(lat_deg=1.5, lon_deg=-2.25, alt_m=12.0))
    for fmt in ("wpl", "plan"):
        text = format_mission(mission, fmt)
        assert parse_mission(text, fmt=fmt) == mission
        assert format_mission(parse_mission(text, fmt=fmt), fmt) == text


# ---------------------------------------------------------------------------- refusals
def _refusal(path: Path, **kwargs) -> MissionFileError:
    with pytest.raises(MissionFileError) as refused:
        read_mission(path, **kwargs)
    error = refused.value
    assert error.path == str(path)
    assert str(path) in str(error) and f":{error.line}:" in str(error)
    assert f"field {error.field}" in str(error)
    return error


@pytest.mark.parametrize(
    ("line", "field"),
    [
        (_wpl_line(2, lat="north"), "lat_deg"),
        (_wpl_line(2, command="sixteen"), "command"),
        ("2\t0\t3\t16\t0\t0\t0\n", "columns"),
        (_wpl_line(3), "seq"),
    ],
    ids=["bad-number", "bad-integer", "columns", "seq-order"],
)
def test_wpl_syntax_errors_name_file_line_and_field(tmp_path, line, field):
    path = _write(tmp_path, "bad.waypoints", WPL_HEADER + WPL_HOME + _wpl_line(1) + line)
    error = _refusal(path)
    assert (error.line, error.field) == (4, field)


def test_wpl_without_header_is_refused_at_line_1(tmp_path):
    path = _write(tmp_path, "bad.waypoints", "QGC WPL 120\n" + WPL_HOME)
    error = _refusal(path)
    assert (error.line, error.field) == (1, "header")


def test_plan_json_syntax_error_names_its_line(tmp_path):
    text = (DATA / "qgc_docs_example.plan").read_text().replace('"command": 16,', '"command" 16,')
    error = _refusal(_write(tmp_path, "bad.plan", text))
    assert (error.line, error.field) == (39, "json")


def test_plan_complex_item_of_no_known_kind_is_refused_with_its_line(tmp_path):
    text = (DATA / "qgc_docs_example.plan").read_text()
    text = text.replace(
        '"type": "SimpleItem"\n            },\n            {\n                "autoC',
        '"type": "ComplexItem"\n            },\n            {\n                "autoC',
        1,
    )
    error = _refusal(_write(tmp_path, "bad.plan", text))
    assert (error.line, error.field) == (34, "mission.items[1].complexItemType")


def test_csv_syntax_error_names_line_and_column(tmp_path):
    path = _write(tmp_path, "bad.csv", "lat,lon,alt\n47.39,8.54,10\n47.40,east,10\n")
    error = _refusal(path)
    assert (error.line, error.field) == (3, "lon_deg")


@pytest.mark.parametrize(
    ("line", "field", "words"),
    [
        (_wpl_line(2, command="31000"), "command", "unknown"),
        (_wpl_line(2, frame="1"), "frame", "unsupported frame"),
        (_wpl_line(2, lat="90.5"), "lat_deg", "beyond"),
        (_wpl_line(2, lat="-91"), "lat_deg", "beyond"),
        (_wpl_line(2, lon="180.25"), "lon_deg", "beyond"),
        (_wpl_line(2, lat="nan"), "lat_deg", "NaN"),
        (_wpl_line(2, alt="nan"), "alt_m", "NaN"),
        (_wpl_line(2, p1="nan"), "param1", "NaN"),
        (_wpl_line(2, alt="inf"), "alt_m", "finite"),
        (_wpl_line(2, alt="-0.5"), "alt_m", "outside"),
        (_wpl_line(2, alt="120.5"), "alt_m", "outside"),
        (_wpl_line(2, lat="47.45"), "lat_deg,lon_deg", "leg"),
    ],
    ids=[
        "command",
        "frame",
        "lat-high",
        "lat-low",
        "lon",
        "nan-lat",
        "nan-alt",
        "nan-param",
        "inf",
        "below-0",
        "above-ceiling",
        "leg",
    ],
)
def test_wpl_refusals_name_file_line_and_field(tmp_path, line, field, words):
    text = WPL_HEADER + WPL_HOME + _wpl_line(1) + line + _wpl_line(3)
    error = _refusal(_write(tmp_path, "bad.waypoints", text))
    assert (error.line, error.field) == (4, field)
    assert words in error.reason


def test_plan_refusal_names_the_item_line_and_params_field(tmp_path):
    text = (DATA / "qgc_docs_example.plan").read_text().replace("47.6338463", "97.6338463")
    error = _refusal(_write(tmp_path, "bad.plan", text))
    assert (error.line, error.field) == (34, "mission.items[1].lat_deg")


def test_plan_altitude_above_ceiling_names_item_line(tmp_path):
    text = (DATA / "qgc_docs_example.plan").read_text()
    text = text.replace(
        "-122.0866221,\n                    40", "-122.0866221,\n                    140"
    )
    error = _refusal(_write(tmp_path, "bad.plan", text))
    assert (error.line, error.field) == (69, "alt_m")


def test_absolute_altitude_is_measured_from_home(tmp_path):
    good = _wpl_line(1, frame="0", alt="600")  # 112 m above a home at 488 m
    bad = _wpl_line(1, frame="0", alt="610")  # 122 m above home
    read_mission(_write(tmp_path, "good.waypoints", WPL_HEADER + WPL_HOME + good))
    error = _refusal(_write(tmp_path, "bad.waypoints", WPL_HEADER + WPL_HOME + bad))
    assert (error.line, error.field) == (3, "alt_m")


def test_limits_are_options(tmp_path):
    text = WPL_HEADER + WPL_HOME + _wpl_line(1, alt="150") + _wpl_line(2, lat="47.45")
    path = _write(tmp_path, "m.waypoints", text)
    _refusal(path)
    read_mission(path, limits=MissionLimits(ceiling_m=200.0, max_leg_m=10_000.0))
    with pytest.raises(ValueError, match="ceiling_m"):
        MissionLimits(ceiling_m=-1.0)


def test_too_many_items_is_refused_at_the_first_item_over_the_limit(tmp_path):
    rows = "".join(f"47.3977,8.5456,{10 + k % 5}\n" for k in range(501))
    path = _write(tmp_path, "many.csv", "lat,lon,alt\n" + rows)
    error = _refusal(path)
    assert (error.line, error.field) == (502, "items")
    assert len(read_mission(path, limits=MissionLimits(max_items=501)).items) == 501


def test_check_mission_refuses_a_built_mission_without_file():
    item = MissionItem(seq=1, frame=3, command=16, lat_deg=47.0, lon_deg=8.0, alt_m=130.0)
    with pytest.raises(MissionFileError) as refused:
        check_mission(Mission(items=(item,)))
    assert refused.value.path is None and refused.value.field == "alt_m"


# -------------------------------------------------------------------- summary and show
def test_summary_offsets_and_legs_agree_with_pymap3d_and_geographiclib():
    mission = read_mission(DATA / "qgc_docs_example.plan")
    summary = summarize(mission, speed_m_s=5.0)
    home = mission.home
    waypoint = summary.waypoints[1]
    expected = pymap3d.geodetic2ned(
        waypoint.lat_deg,
        waypoint.lon_deg,
        home.alt_m + 50.0,
        home.lat_deg,
        home.lon_deg,
        home.alt_m,
    )
    assert (waypoint.north_m, waypoint.east_m, waypoint.down_m) == pytest.approx(expected, abs=1e-3)
    leg = summary.legs[1]
    first = summary.waypoints[0]
    inverse = Geodesic.WGS84.Inverse(
        first.lat_deg, first.lon_deg, waypoint.lat_deg, waypoint.lon_deg
    )
    assert leg.distance_m == pytest.approx(inverse["s12"], abs=1e-3)
    assert leg.bearing_deg == pytest.approx(inverse["azi1"] % 360.0, abs=1e-6)
    # DO_CHANGE_SPEED 7.5 m/s applies to the legs after it; RTL returns home.
    assert [leg.speed_m_s for leg in summary.legs] == [5.0, 5.0, 7.5, 7.5]
    assert summary.legs[-1].to_seq == 5 and summary.waypoints[-1].north_m == pytest.approx(0.0)
    assert summary.total_distance_m == pytest.approx(sum(leg.distance_m for leg in summary.legs))


def test_summary_time_includes_climb_and_hold():
    mission = read_mission(DATA / "with_header.csv")
    summary = summarize(mission, speed_m_s=2.0)
    leg = summary.legs[0]
    # horizontal and vertical limits act apart: the longer of the two, then the hold
    assert leg.duration_s == pytest.approx(max(leg.distance_m / 2.0, 5.0 / 2.0) + 3.0)
    slow_climb = summarize(mission, speed_m_s=2.0, climb_m_s=0.01).legs[0]
    assert slow_climb.duration_s == pytest.approx(5.0 / 0.01 + 3.0)


def test_a_take_off_is_timed_at_the_climb_rate_not_the_cruise_speed():
    mission = read_mission(DATA.parent / "missions" / "qgc4_survey.plan")
    takeoff = summarize(mission, speed_m_s=5.0).legs[0]
    assert (takeoff.distance_m, takeoff.climb_m) == (pytest.approx(0.0, abs=1e-6), 30.0)
    assert takeoff.duration_s == pytest.approx(30.0 / 2.0)  # not 30 m / 5 m/s
    rtl = summarize(mission, speed_m_s=5.0).legs[-1]
    assert rtl.climb_m == -30.0
    assert rtl.duration_s == pytest.approx(max(rtl.distance_m / 5.0, 30.0 / 1.0))


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(QUAD_GCS), *args], capture_output=True, text=True, timeout=30)


def test_show_prints_json_summary_with_home_option():
    result = _run(
        "mission",
        "show",
        str(DATA / "with_header.csv"),
        "--json",
        "--speed",
        "4",
        "--home",
        "47.3977419,8.5455938,400",
    )
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document["format"] == "csv" and document["reference"]["source"] == "home"
    assert len(document["legs"]) == 3 and document["legs"][0]["climb_m"] == 10.0
    assert document["speed_m_s"] == 4.0


def test_show_prints_a_table_for_a_good_file():
    result = _run("mission", "show", str(DATA / "ardupilot_sitl.waypoints"))
    assert result.returncode == 0, result.stderr
    assert "NAV_LOITER_TIME" in result.stdout and "total 958.9 m" in result.stdout


@pytest.mark.parametrize(
    "text",
    [
        WPL_HEADER + WPL_HOME + _wpl_line(1, lat="91"),
        WPL_HEADER + WPL_HOME + _wpl_line(1, command="999"),
        WPL_HEADER + WPL_HOME + "1\t0\t3\n",
    ],
    ids=["latitude", "command", "syntax"],
)
def test_show_of_a_bad_file_exits_2_with_one_line_and_no_traceback(tmp_path, text):
    path = _write(tmp_path, "bad.waypoints", text)
    result = _run("mission", "show", str(path))
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().count("\n") == 0
    assert f"{path}:3:" in result.stderr


def test_show_of_a_missing_file_and_bad_usage_exit_2(tmp_path):
    missing = _run("mission", "show", str(tmp_path / "nope.plan"))
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    usage = _run("mission", "show", str(DATA / "no_header.csv"), "--speed", "-1")
    assert usage.returncode == 2 and "Traceback" not in usage.stderr


def test_every_level_has_help():
    for args in ([], ["mission"], ["mission", "show"]):
        result = _run(*args, "--help")
        assert result.returncode == 0 and "usage: quad-gcs" in result.stdout


@pytest.mark.parametrize("name", ["ardupilot_sitl.waypoints", "qgc_docs_example.plan"])
def test_summary_gives_each_waypoint_the_utm_position_pyproj_gives(name):
    # pyproj (PROJ's exact transverse Mercator) in the zone our rows name
    summary = summarize(read_mission(DATA / name), speed_m_s=5.0)
    assert summary.waypoints
    for row in summary.waypoints:
        zone = int(row.lon_deg // 6 + 31)  # no Norway/Svalbard exception at these places
        assert (row.utm_zone, row.utm_northern) == (zone, row.lat_deg >= 0)
        proj = pyproj.Proj(proj="utm", zone=zone, south=row.lat_deg < 0, ellps="WGS84")
        easting_m, northing_m = proj(row.lon_deg, row.lat_deg)
        assert row.utm_easting_m == pytest.approx(easting_m, abs=1e-3)
        assert row.utm_northing_m == pytest.approx(northing_m, abs=1e-3)


def test_show_prints_the_utm_zone_easting_and_northing():
    result = _run("mission", "show", str(DATA / "ardupilot_sitl.waypoints"))
    assert result.returncode == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if "NAV_TAKEOFF" in line)
    easting_m, northing_m = pyproj.Proj(proj="utm", zone=55, south=True)(149.16523, -35.363261)
    assert row.split()[-3:] == ["south", f"{easting_m:.1f}", f"{northing_m:.1f}"]
    assert row.split()[-4] == "55"
