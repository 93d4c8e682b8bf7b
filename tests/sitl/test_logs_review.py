"""The flight review (quad-logs report, export, convert, replay, tune) on flights whose
errors are known by construction (tests/demo_flight.py), written through the recorder."""

from __future__ import annotations

import csv
import json
import math
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import REPO, Proc, python_module
from demo_flight import DemoFlight, demo_messages, mission_text, write_demo_log
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from core import bus
from core.errors import TruncatedLogError
from logs import metrics
from logs.cli import main
from logs.flight_file import FlightFile
from logs.flight_log import angle_error_deg, interp_angle_deg, wrap_deg
from logs.plots import PLOTS
from logs.reader import read_log
from logs.tlog import write_tlog

KNOWN = DemoFlight(include_imu=False, failsafe_at_s=40.0)
FIGURES = (
    "trajectory",
    "attitude",
    "attitude_error_xcorr",
    "gps_innovations",
    "tracking",
    "altitude",
    "motors",
    "timeline",
)
# gentle motion (small accelerations) and a noisy accelerometer: the default tau is off
REPLAY = DemoFlight(estimator="cf1", leg_m=20.0, speed_mps=2.0, cross_track_amp_m=0.5,
                    accel_noise_mps2=0.3, tail_s=1.0)  # fmt: skip


@pytest.fixture(scope="module")
def known(tmp_path_factory):
    out = tmp_path_factory.mktemp("known")
    path = write_demo_log(out, KNOWN)
    mission = out / "demo.waypoints"
    mission.write_text(mission_text(KNOWN))
    return path, mission


@pytest.fixture(scope="module")
def report(known, tmp_path_factory):
    path, mission = known
    out = tmp_path_factory.mktemp("report")
    code = main(["report", str(path), "--out", str(out), "--mission", str(mission)])
    assert code == 0
    return out, json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def replay_log(tmp_path_factory):
    return write_demo_log(tmp_path_factory.mktemp("replay"), REPLAY)


def _run(args, capsys) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# ------------------------------------------------------------------------------ report
def test_report_draws_every_figure_as_png_and_embeds_them_in_one_html_page(report):
    out, _ = report
    for name in FIGURES:
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    page = (out / "report.html").read_text()
    # interactive: one Plotly div per figure the demo log has data for (no SYS_STATUS, no IMU
    # samples: no battery, no vibration), plotly.js inline once, nothing fetched elsewhere
    drawn = [name for name, _, _ in PLOTS if name not in ("battery", "vibration")]  # no IMU
    assert all(f'id="plot_{name}"' in page for name in drawn), drawn
    assert page.count("<script type='text/javascript'>") == 1 and "plotly.js v" in page
    rest = page.split("<script type='text/javascript'>", 1)[0] + page.split("</script>", 1)[1]
    assert not re.search(r"<(script|link|img)[^>]*\b(src|href)=", rest)  # nothing fetched
    assert "FAILSAFE gcs" in page and "reached item 2" in page
    assert "Waypoint arrivals" in page and "Parameters" in page and "software version" in page


def test_attitude_rmse_is_that_of_the_known_error_through_the_yaw_wrap(report, known):
    _, m = report
    log = read_log(known[0], topics=["estimate/attitude", "truth"])
    t = log.topic("estimate/attitude").t_s
    t = t[t >= t[0] + 3.0]  # the report's settling time
    roll_error = KNOWN.roll_error_amp_deg * np.sin(2 * np.pi * KNOWN.roll_error_hz * t)
    att = m["attitude_rmse_deg"]
    assert att["roll_deg"] == pytest.approx(np.sqrt(np.mean(roll_error**2)), rel=1e-3)
    assert att["pitch_deg"] == pytest.approx(KNOWN.pitch_error_deg, rel=1e-3)
    # the truth's yaw passes +-180 during the flight: an unwrapped error would be ~358
    yaw = log.topic("truth")["euler_deg"][:, 2]
    assert yaw.max() > 179 and yaw.min() < -179
    assert att["yaw_deg"] == pytest.approx(KNOWN.yaw_error_deg, abs=1e-6)


def test_position_rmse_is_the_known_offset_and_invalid_estimates_are_left_out(report):
    _, m = report
    pos = m["position_rmse_m"]
    dn, de, _ = KNOWN.estimate_offset_ned_m
    assert pos["kf_h_rmse_m"] == pytest.approx(math.hypot(dn, de), rel=1e-6)
    assert pos["gps_h_rmse_m"] == pytest.approx(math.hypot(*KNOWN.gps_offset_ne_m), rel=1e-6)


def test_legs_take_their_times_from_the_events_and_cross_track_from_the_known_path(report, known):
    _, m = report
    legs = m["legs"]
    assert [leg["seq"] for leg in legs] == [1, 2, 3]
    expected = [KNOWN.takeoff_end_s - KNOWN.arm_s, KNOWN.leg_s, KNOWN.leg_s]
    assert [leg["duration_s"] for leg in legs] == pytest.approx(expected, abs=1e-6)
    # leg 2: north with an east error amp * sin(2 pi s / T), one full period
    truth_t = read_log(known[0], topics=["truth"]).topic("truth").t_s
    s = truth_t[(truth_t >= KNOWN.takeoff_end_s) & (truth_t <= KNOWN.leg2_end_s)]
    s = s - KNOWN.takeoff_end_s
    xt = KNOWN.cross_track_amp_m * np.sin(2 * np.pi * s / KNOWN.leg_s)
    assert legs[1]["cross_track_rmse_m"] == pytest.approx(np.sqrt(np.mean(xt**2)), rel=1e-3)
    assert legs[1]["cross_track_max_m"] == pytest.approx(KNOWN.cross_track_amp_m, rel=1e-3)
    assert legs[2]["cross_track_max_m"] < 0.01  # the straight leg east
    assert legs[1]["waypoint_error_m"] < 0.01
    assert m["mission_time_s"] == pytest.approx(KNOWN.leg3_end_s - KNOWN.arm_s, abs=1e-6)
    assert [f["name"] for f in m["failsafes"]] == ["gcs"]
    wp = {w["seq"]: w["ned_m"] for w in m["waypoints"]}
    assert wp[2] == pytest.approx([KNOWN.leg_m, 0.0, -KNOWN.alt_m], abs=0.01)


def test_report_without_a_mission_still_times_the_legs(known, tmp_path, capsys):
    code, out, _ = _run(["report", known[0], "--out", tmp_path, "--json"], capsys)
    assert code == 0
    m = json.loads(out)
    assert [leg["duration_s"] for leg in m["legs"]] == pytest.approx([5.0, 20.0, 20.0])
    assert m["legs"][1]["cross_track_max_m"] is None and m["waypoints"] == []


# ---------------------------------------------------------------- metrics and reader
def test_cross_track_is_signed_right_of_the_direction_of_travel():
    pos = np.array([[10.0, 1.0], [20.0, -2.0]])
    assert metrics.cross_track_m(pos, (0, 0), (100, 0)).tolist() == [1.0, -2.0]
    assert metrics.cross_track_m(pos[:1], (0, 0), (0, 0)).tolist() == [pytest.approx(10.05, 1e-3)]


def test_angles_interpolate_and_difference_through_the_wrap():
    t_ref = np.array([0.0, 1.0])
    assert interp_angle_deg([0.5], t_ref, [179.0, -179.0])[0] == pytest.approx(180.0)
    assert angle_error_deg([-179.0], [179.0])[0] == pytest.approx(2.0)
    assert wrap_deg([-180.0, 540.0]).tolist() == [180.0, 180.0]


def test_legs_split_on_a_mission_pause_and_an_unreached_last_item():
    spans = metrics.mission_intervals(
        [0, 1, 2, 3, 4, 5, 6], ["standby", "mission", "mission", "hold", "AUTO", "AUTO", "land"]
    )
    assert spans == [(1.0, 3.0), (4.0, 6.0)]
    legs = metrics.legs([1.5, 2.5, 4.5], [1, 2, 3], spans, final_seq=4)
    assert [(g.seq, g.start_s, g.end_s) for g in legs] == [
        (1, 1.0, 1.5), (2, 1.5, 2.5), (None, 2.5, 3.0), (3, 4.0, 4.5), (None, 4.5, 6.0),
    ]  # fmt: skip


# ------------------------------------------------------------------------------ export
def test_export_writes_one_column_per_vector_component_and_empty_cells_for_null(
    known, tmp_path, capsys
):
    out = tmp_path / "setpoint.csv"
    code, _, _ = _run(["export", known[0], "--topic", "setpoint", "--csv", out], capsys)
    assert code == 0
    rows = list(csv.DictReader(out.open()))
    sp = read_log(known[0], topics=["setpoint"]).topic("setpoint")
    assert len(rows) == len(sp)
    assert {"pos_ned_m.n", "pos_ned_m.e", "pos_ned_m.d", "euler_deg.yaw", "thrust_n"} <= set(
        rows[0]
    )
    ground, flying = rows[0], rows[len(rows) // 2]
    assert ground["pos_ned_m.n"] == "" and ground["thrust_n"] == ""  # null on the ground
    i = len(rows) // 2
    assert float(flying["pos_ned_m.d"]) == sp["pos_ned_m"][i, 2] == -KNOWN.alt_m
    assert int(flying["time_us"]) == sp.time_us[i]


# ----------------------------------------------------------------------------- convert
def _tlog_frames() -> tuple[list[tuple[int, bytes]], dict]:
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    t0 = 1_700_000_000_000_000
    lat0, lon0, alt0 = 47.397742, 8.545594, 488.0
    frames = []
    for k in range(50):  # 10 s at 5 Hz
        t = t0 + k * 200_000
        roll = 0.1 * math.sin(0.5 * k)
        north = 2.0 * k  # 10 m/s north
        lat = lat0 + north / 111_194.9
        if k % 5 == 0:
            armed = 128 if k >= 10 else 0
            hb = mavlink.MAVLink_heartbeat_message(2, 3, 1 | armed, 3 if armed else 0, 4, 3)
            frames.append((t, hb.pack(vehicle)))
            gcs_hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
            frames.append((t, gcs_hb.pack(gcs)))
        frames.append((t, mavlink.MAVLink_attitude_message(k * 200, roll, 0.02, -3.0, 0.1, 0, 0)
                       .pack(vehicle)))  # fmt: skip
        frames.append((t, mavlink.MAVLink_global_position_int_message(
            k * 200, round(lat * 1e7), round(lon0 * 1e7), round((alt0 + 10) * 1000), 10_000,
            1000, 0, 0, 0).pack(vehicle)))  # fmt: skip
        frames.append((t, mavlink.MAVLink_gps_raw_int_message(
            t, 3, round(lat * 1e7), round(lon0 * 1e7), round((alt0 + 10) * 1000), 120, 250,
            1000, 0, 11, 0, 1500, 2500).pack(vehicle)))  # fmt: skip
    text = mavlink.MAVLink_statustext_message(6, b"reached item 1")
    frames.append((t0 + 5_000_000, text.pack(vehicle)))
    # the mode changed between two heartbeats (1 Hz): the event says when
    text = mavlink.MAVLink_statustext_message(5, b"mode standby -> mission")
    frames.append((t0 + 1_500_000, text.pack(vehicle)))
    # the ground station uploads home, a take-off and a waypoint 50 m north
    wp_lat = round((lat0 + 50 / 111_194.9) * 1e7)
    items = [(0, 16, round(lat0 * 1e7), round(lon0 * 1e7), alt0),
             (3, 22, 0, 0, 10.0), (3, 16, wp_lat, round(lon0 * 1e7), 10.0)]  # fmt: skip
    frames.append((t0 + 100_000, mavlink.MAVLink_mission_count_message(1, 1, 3, 0).pack(gcs)))
    for seq, (frame, command, x, y, z) in enumerate(items):
        item = mavlink.MAVLink_mission_item_int_message(1, 1, seq, frame, command, 0, 1, 0, 0,
                                                        0, 0, x, y, z, 0)  # fmt: skip
        frames.append((t0 + 110_000 + seq * 10_000, item.pack(gcs)))
    frames.sort(key=lambda f: f[0])
    return frames, {"t0": t0, "home": (lat0, lon0, alt0)}


def test_tlog_converts_to_mcap_that_the_review_reads(tmp_path, capsys):
    frames, facts = _tlog_frames()
    tlog = tmp_path / "flight.tlog"
    write_tlog(tlog, frames[:20])
    with open(tlog, "ab") as f:
        f.write(b"\x00garbage\xfe\x01")  # a damaged record: skipped, the rest still read
    with open(tlog, "ab") as f:
        for time_us, frame in frames[20:]:
            f.write(time_us.to_bytes(8, "big") + frame)
    out = tmp_path / "flight.mcap"
    code, text, _ = _run(["convert", tlog, out], capsys)
    assert code == 0 and "skipped" in text
    log = read_log(out)
    assert log.vehicle_id == "1"
    raw = log.topic("mavlink")
    assert len(raw) == len(frames)
    assert set(raw["direction"][raw["msg_name"] == "HEARTBEAT"]) == {"rx", "tx"}
    att = log.topic("estimate/attitude")
    roll = np.float32(0.1 * math.sin(0.5 * 7))  # ATTITUDE carries float32
    assert att["euler_deg"][7, 0] == pytest.approx(math.degrees(roll), rel=1e-6)
    pos = log.topic("estimate/position")
    # home: the first position less its relative altitude; 10 m/s north, 10 m up
    assert pos["pos_ned_m"][25] == pytest.approx([50.0, 0.0, -10.0], abs=0.01)
    assert pos.time_us[0] == facts["t0"]
    gps = log.topic("sensors/gps")
    assert gps["fix_type"][0] == 3 and gps["eph_m"][0] == pytest.approx(1.5)
    modes = log.topic("mode")
    assert list(modes["mode"]) == ["standby"] * 2 + ["mission"] * 8
    assert list(modes["armed"]) == [False] * 2 + [True] * 8
    code, text, _ = _run(["report", out, "--out", tmp_path / "rep", "--json"], capsys)
    m = json.loads(text)
    assert code == 0 and m["attitude_rmse_deg"] is None  # no truth in a tlog
    assert (tmp_path / "rep" / "trajectory.png").exists()
    assert m["legs"][0]["seq"] == 1 and m["legs"][0]["duration_s"] == pytest.approx(3.5)
    assert m["mission_source"] == "mavlink"
    wp = {w["seq"]: w["ned_m"] for w in m["waypoints"]}
    assert wp[2] == pytest.approx([50.0, 0.0, -10.0], abs=0.05)


# ------------------------------------------------------------------------ replay, tune
def test_replay_reproduces_the_recorded_estimator_and_its_truth_rmse(replay_log, capsys):
    code, out, _ = _run(["replay", replay_log, "--estimator", "cf1", "--json"], capsys)
    assert code == 0
    r = json.loads(out)
    assert r["gyro_bias_rad_s"] == pytest.approx(REPLAY.gyro_bias_rad_s, abs=1e-3)
    rmse = r["rmse_deg"]
    for axis in ("roll_deg", "pitch_deg", "yaw_deg"):
        assert rmse["replayed_vs_recorded"][axis] < 1e-6
        assert rmse["replayed_vs_truth"][axis] == pytest.approx(
            rmse["recorded_vs_truth"][axis], rel=1e-6
        )
    assert rmse["recorded_vs_truth"]["roll_deg"] > 0.05  # a real error to reproduce
    # another tau is another filter: the comparison can tell them apart
    code, out, _ = _run(["replay", replay_log, "--estimator", "cf1", "--param", "tau_s=2",
                         "--json"], capsys)  # fmt: skip
    assert json.loads(out)["rmse_deg"]["replayed_vs_recorded"]["roll_deg"] > 0.01


def test_replay_takes_the_settings_the_log_says_the_estimator_flew_with(tmp_path, capsys):
    # Flown with tau 3 s, not the companion's flight setting (20 s): the meta record says
    # so, and replay reproduces the flight without being told.
    flown = DemoFlight(estimator="cf1", leg_m=10.0, speed_mps=2.0, cross_track_amp_m=0.5,
                       accel_noise_mps2=0.3, tail_s=1.0,
                       estimator_params=(("tau_s", 3.0),))  # fmt: skip
    path = write_demo_log(tmp_path, flown)
    code, out, _ = _run(["replay", path, "--estimator", "cf1", "--json"], capsys)
    assert code == 0
    r = json.loads(out)
    assert (r["params_from"], r["params"]) == ("log", {"tau_s": 3.0})
    for axis in ("roll_deg", "pitch_deg", "yaw_deg"):
        assert r["rmse_deg"]["replayed_vs_recorded"][axis] < 1e-6
    code, out, _ = _run(["replay", path, "--estimator", "cf1"], capsys)
    assert "parameters (log): tau_s=3.0" in out
    # asked for the report's defaults, it runs those and says so
    code, out, _ = _run(["replay", path, "--estimator", "cf1", "--report-defaults", "--json"],
                        capsys)  # fmt: skip
    r = json.loads(out)
    assert r["params_from"] == "report defaults"
    assert r["rmse_deg"]["replayed_vs_recorded"]["roll_deg"] > 0.01


def test_tune_finds_a_tau_that_lowers_the_rmse_of_the_online_filter(replay_log, capsys):
    # from the report's tau (0.468 s), far too short for this noisy accelerometer
    code, out, _ = _run(["tune", replay_log, "--estimator", "cf1", "--report-defaults",
                         "--json"], capsys)  # fmt: skip
    assert code == 0
    t = json.loads(out)
    assert t["default_params"]["tau_s"] == 0.468
    assert t["tuned_params"]["tau_s"] > 1.0
    assert t["tilt_gain_deg"] > 0
    assert t["rmse_tuned_deg"]["roll_deg"] < t["rmse_default_deg"]["roll_deg"]


# --------------------------------------------------------------------------- bad input
def test_bad_files_get_one_line_and_a_nonzero_exit(known, tmp_path, capsys):
    text = tmp_path / "notes.txt"
    text.write_text("not a flight log\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    cut = tmp_path / "cut.mcap"
    data = known[0].read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    no_messages = tmp_path / "nothing.mcap"
    FlightFile(path=no_messages, vehicle_id="x").close()
    cases = [
        (["report", text], 2, "not an MCAP file"),
        (["report", empty], 2, "empty"),
        (["report", cut], 2, "truncated"),
        (["report", no_messages], 2, "no messages"),
        (["export", known[0], "--topic", "sensors/nope"], 2, "no topic 'sensors/nope'"),
        (["replay", known[0], "--estimator", "cf1"], 2, "no topic 'sensors/imu'"),
        (["convert", text, tmp_path / "x.mcap"], 2, "not a log this tool reads"),
        (["report", known[0], "--mission", text], 2, "notes.txt"),
    ]
    for args, expected_code, words in cases:
        code, _, err = _run(args, capsys)
        assert code == expected_code, (args, err)
        assert words in err and len(err.strip().splitlines()) == 1, (args, err)


def test_a_truncated_file_is_reviewed_with_partial(known, tmp_path, capsys):
    data = known[0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    with pytest.raises(TruncatedLogError):
        read_log(cut)
    log = read_log(cut, partial=True)
    assert not log.complete and log.stopped_at and log.has("truth")
    out = tmp_path / "truth.csv"
    code, _, _ = _run(["export", cut, "--topic", "truth", "--partial", "--csv", out], capsys)
    assert code == 0
    assert len(out.read_text().splitlines()) == len(log.topic("truth")) + 1


def test_the_command_line_prints_no_traceback_for_a_file_that_is_not_a_log(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\xff" * 100)
    done = subprocess.run(python_module("logs.cli", "report", str(bad), "--out",
                                        str(tmp_path / "r")), cwd=REPO, capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and "truncated" in done.stderr


# ------------------------------------------------------------ through the real recorder
def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def test_a_flight_recorded_by_the_recorder_process_over_zenoh_reviews_the_same(tmp_path):
    flight = DemoFlight(include_imu=False, leg_m=20.0, tail_s=1.0)
    endpoint = _free_endpoint()
    recorder = Proc(python_module("logs.cli", "record", "--out", str(tmp_path), "--listen",
                                  endpoint))  # fmt: skip
    try:
        recorder.wait_for(r"^recording quad/\*\* -> ")
        session = bus.open_session(connect=[endpoint])
        try:
            pub = bus.TelemetryPublisher(session, "zen")
            deadline = time.monotonic() + 10
            while not pub.has_subscribers("truth"):
                assert time.monotonic() < deadline, "the recorder never subscribed"
                time.sleep(0.05)
            for i, (topic, time_us, payload) in enumerate(demo_messages(flight)):
                pub.publish(topic, payload, time_us=time_us)
                if i % 200 == 199:
                    time.sleep(0.01)  # a real flight's pace, well above what DROP loses
            time.sleep(0.5)
        finally:
            session.close()
        assert recorder.stop(signal.SIGINT) == 0, recorder.output
    finally:
        recorder.stop(signal.SIGKILL)
    (path,) = tmp_path.glob("zen_*.mcap")
    out = tmp_path / "report"
    assert main(["report", str(path), "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["vehicle_id"] == "zen" and m["complete"] is True
    dn, de, _ = flight.estimate_offset_ned_m
    assert m["position_rmse_m"]["kf_h_rmse_m"] == pytest.approx(math.hypot(dn, de), rel=1e-6)
    assert m["attitude_rmse_deg"]["yaw_deg"] == pytest.approx(flight.yaw_error_deg, abs=1e-6)
    assert len(m["legs"]) == 3


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
