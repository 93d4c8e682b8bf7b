"""The ground station's MAVLink side against an in-test vehicle over real UDP on 127.0.0.1."""

from __future__ import annotations

import json
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from gcs_fake_vehicle import FakeVehicle  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkTimeout, VehicleRefused
from core.mission.files import read_mission
from core.mission.model import Home, Mission, MissionItem
from gcs.link import Link, Timing, pymavlink_device
from gcs.mission_transfer import clear_mission, download_mission, upload_mission
from gcs.param_files import read_param_file
from gcs.params import load_params, param_get, param_list, param_set
from gcs.status import collect_status

DATA = Path(__file__).resolve().parents[1] / "data" / "missions"
QUAD_GCS = Path(sys.executable).parent / "quad-gcs"
SITL = DATA / "ardupilot_sitl.waypoints"
FAST = Timing(
    command_timeout_s=0.3, mission_timeout_s=0.3, mission_item_timeout_s=0.2, param_timeout_s=0.3
)
HOME = (47.3977419, 8.5455938, 488.0)


@pytest.fixture
def vehicle_factory():
    started: list[FakeVehicle] = []

    def make(**kwargs) -> FakeVehicle:
        vehicle = FakeVehicle(**kwargs).start()
        started.append(vehicle)
        return vehicle

    yield make
    for vehicle in started:
        vehicle.stop()


@pytest.fixture
def link_factory():
    opened: list[Link] = []

    def make(vehicle: FakeVehicle, **kwargs) -> Link:
        kwargs.setdefault("timeout_s", 3.0)
        kwargs.setdefault("timing", FAST)
        link = Link(url=f"udpout:127.0.0.1:{vehicle.port}", **kwargs)
        opened.append(link)
        link.wait_vehicle()
        return link

    yield make
    for link in opened:
        link.close()


def _float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _as_received(mission: Mission) -> Mission:
    """What survives MAVLink: altitudes and params are float32 on the wire."""
    items = tuple(
        MissionItem(
            seq=i.seq,
            frame=i.frame,
            command=i.command,
            param1=_float32(i.param1),
            param2=_float32(i.param2),
            param3=_float32(i.param3),
            param4=_float32(i.param4),
            lat_deg=i.lat_deg,
            lon_deg=i.lon_deg,
            alt_m=_float32(i.alt_m),
            autocontinue=i.autocontinue,
            current=i.current,
        )
        for i in mission.items
    )
    home = mission.home
    if home is not None:
        home = Home(lat_deg=home.lat_deg, lon_deg=home.lon_deg, alt_m=_float32(home.alt_m))
    return Mission(items=items, home=home)


def _eventually(condition, timeout_s: float = 2.0) -> bool:
    """Poll `condition` (another thread's doing) until true or the timeout."""
    deadline_s = time.monotonic() + timeout_s
    while time.monotonic() < deadline_s:
        if condition():
            return True
        time.sleep(0.01)
    return condition()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _run(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(QUAD_GCS), *args], capture_output=True, text=True, timeout=timeout_s)


# ------------------------------------------------------------------------ connection
@pytest.mark.parametrize(
    ("url", "device"),
    [
        ("udpin:0.0.0.0:14550", "udpin:0.0.0.0:14550"),
        ("udpin://:14540", "udpin:0.0.0.0:14540"),
        ("udp://:14540", "udpin:0.0.0.0:14540"),
        ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14550"),
        ("tcp://127.0.0.1:5760", "tcp:127.0.0.1:5760"),
    ],
)
def test_connection_urls_translate_to_pymavlink_devices(url, device):
    assert pymavlink_device(url)[0] == device


@pytest.mark.parametrize(
    "url", ["14550", "udpin:0.0.0.0", "bogus:1.2.3.4:5", "udpout::14550", "udpin:0.0.0.0:70000"]
)
def test_bad_connection_urls_are_refused(url):
    with pytest.raises(ValueError, match="URL|scheme|port|host"):
        pymavlink_device(url)


def test_no_vehicle_times_out():
    with (
        Link(url=f"udpin:127.0.0.1:{_free_udp_port()}", timeout_s=0.3) as link,
        pytest.raises(LinkTimeout, match="no vehicle heartbeat"),
    ):
        link.wait_vehicle()


def test_gcs_listening_with_udpin_finds_a_vehicle_that_sends_first(vehicle_factory):
    with Link(url="udpin:127.0.0.1:0", timeout_s=3.0) as link:
        vehicle = vehicle_factory(device=f"udpout:127.0.0.1:{link.local_port}")
        found = link.wait_vehicle()
        assert (found.sysid, found.compid, found.autopilot) == (1, 1, 3)
        assert vehicle.log.counts == {}


def test_sysid_picks_the_vehicle(vehicle_factory):
    vehicle = vehicle_factory(sysid=7)
    with (
        Link(url=f"udpout:127.0.0.1:{vehicle.port}", sysid=8, timeout_s=0.5) as link,
        pytest.raises(LinkTimeout, match="vehicle 8"),
    ):
        link.wait_vehicle()
    with Link(url=f"udpout:127.0.0.1:{vehicle.port}", sysid=7, timeout_s=3.0) as link:
        assert link.wait_vehicle().sysid == 7


# ------------------------------------------------------------------- mission protocol
def test_upload_sends_home_as_seq0_to_ardupilot_and_download_gives_it_back(
    vehicle_factory, link_factory
):
    vehicle = vehicle_factory()
    link = link_factory(vehicle)
    mission = read_mission(SITL)
    assert upload_mission(link, mission) == len(mission.items) + 1
    assert [item.seq for item in vehicle.mission] == list(range(7))
    assert (vehicle.mission[0].x, vehicle.mission[0].y) == (-353632610, 1491652300)
    assert vehicle.mission[1].command == 22 and vehicle.mission[1].frame == 3
    assert download_mission(link) == _as_received(mission)
    assert _eventually(lambda: vehicle.log.counts.get("MISSION_ACK") == 1)  # our closing ACK


def test_upload_to_a_non_ardupilot_vehicle_sends_no_home(vehicle_factory, link_factory):
    vehicle = vehicle_factory(autopilot=mavlink2.MAV_AUTOPILOT_PX4)
    link = link_factory(vehicle)
    mission = read_mission(SITL)
    assert upload_mission(link, mission) == len(mission.items)
    assert vehicle.mission[0].command == 22 and vehicle.mission[0].seq == 0
    downloaded = download_mission(link)
    assert downloaded.home is None
    assert downloaded.items == _as_received(mission).items


@pytest.mark.parametrize("dropped", ["MISSION_COUNT", "MISSION_ITEM_INT"])
def test_upload_survives_a_lost_message(vehicle_factory, link_factory, dropped):
    vehicle = vehicle_factory(drop_first=(dropped,))
    link = link_factory(vehicle)
    mission = read_mission(SITL)
    upload_mission(link, mission)
    assert vehicle.log.counts[dropped] >= 2
    assert len(vehicle.mission) == 7
    assert vehicle.log.item_seqs == list(range(7))  # every item arrived once, in order


def test_upload_answers_plain_mission_request_with_mission_item_int(vehicle_factory, link_factory):
    vehicle = vehicle_factory(plain_requests=True)
    link = link_factory(vehicle)
    upload_mission(link, read_mission(SITL))
    assert vehicle.log.item_seqs == list(range(7))


def test_upload_refused_by_the_vehicle_names_the_result(vehicle_factory, link_factory):
    vehicle = vehicle_factory(mission_ack=mavlink2.MAV_MISSION_NO_SPACE)
    link = link_factory(vehicle)
    with pytest.raises(VehicleRefused, match="MAV_MISSION_NO_SPACE"):
        upload_mission(link, read_mission(SITL))


def test_upload_to_a_vehicle_that_never_answers_gives_up_after_the_retries(
    vehicle_factory, link_factory
):
    vehicle = vehicle_factory(ignore=("MISSION_COUNT",))
    link = link_factory(vehicle)
    with pytest.raises(LinkTimeout, match="5 retries"):
        upload_mission(link, read_mission(SITL))
    assert vehicle.log.counts["MISSION_COUNT"] == 1 + FAST.mission_retries


@pytest.mark.parametrize("dropped", ["MISSION_REQUEST_LIST", "MISSION_REQUEST_INT"])
def test_download_re_requests_after_a_lost_message(vehicle_factory, link_factory, dropped):
    vehicle = vehicle_factory()
    link = link_factory(vehicle)
    mission = read_mission(SITL)
    upload_mission(link, mission)
    vehicle.drop_first.add(dropped)
    assert download_mission(link) == _as_received(mission)
    assert vehicle.log.counts[dropped] >= (2 if dropped == "MISSION_REQUEST_LIST" else 8)


def test_clear_empties_the_vehicle_and_a_refusal_is_reported(vehicle_factory, link_factory):
    vehicle = vehicle_factory(drop_first=("MISSION_CLEAR_ALL",))
    link = link_factory(vehicle)
    upload_mission(link, read_mission(SITL))
    clear_mission(link)
    assert vehicle.mission == [] and vehicle.log.counts["MISSION_CLEAR_ALL"] == 2
    vehicle.mission_ack = mavlink2.MAV_MISSION_ERROR
    with pytest.raises(VehicleRefused, match="MAV_MISSION_ERROR"):
        clear_mission(link)


# ------------------------------------------------------------------- command protocol
def test_command_is_resent_with_incremented_confirmation(vehicle_factory, link_factory):
    vehicle = vehicle_factory(drop_first=("COMMAND_LONG",))
    link = link_factory(vehicle)
    link.arm()
    assert vehicle.armed and vehicle.log.counts["COMMAND_LONG"] == 2
    assert vehicle.log.commands == [(400, 1, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))]


def test_command_without_ack_fails_after_five_tries(vehicle_factory, link_factory):
    vehicle = vehicle_factory(ignore=("COMMAND_LONG",))
    link = link_factory(vehicle)
    with pytest.raises(LinkTimeout, match="after 5 tries"):
        link.arm()
    assert vehicle.log.counts["COMMAND_LONG"] == 5


def test_a_command_done_whose_acks_are_all_lost_is_known_done_from_the_heartbeat(
    vehicle_factory, link_factory
):
    # 20 % loss each way under load failed a CI flight: the vehicle armed, five ACKs lost
    vehicle = vehicle_factory(lose_acks=(400, 176))
    link = link_factory(vehicle)
    link.arm()
    arms = [c for c in vehicle.log.commands if c[0] == 400]
    assert vehicle.armed and len(arms) < 5, arms  # done before the tries ran out
    link.set_mode("guided")
    link.disarm()
    assert not vehicle.armed
    with pytest.raises(LinkTimeout, match="after 5 tries"):  # not done: no success
        link_factory(vehicle_factory(ignore=("COMMAND_LONG",))).arm()


def test_denied_command_names_the_result(vehicle_factory, link_factory):
    vehicle = vehicle_factory(refuse={400: mavlink2.MAV_RESULT_DENIED})
    link = link_factory(vehicle)
    with pytest.raises(VehicleRefused, match="MAV_CMD_COMPONENT_ARM_DISARM: MAV_RESULT_DENIED"):
        link.arm()


def test_in_progress_ack_waits_for_the_final_result(vehicle_factory, link_factory):
    vehicle = vehicle_factory(in_progress=(400,))
    link = link_factory(vehicle)
    link.arm()
    assert vehicle.log.counts["COMMAND_LONG"] == 1


def test_commands_carry_the_documented_parameters(vehicle_factory, link_factory):
    vehicle = vehicle_factory()
    link = link_factory(vehicle)
    link.arm()
    # DO_SET_MODE's base mode carries the armed flag of the latest HEARTBEAT.
    assert link.wait_for({"HEARTBEAT"}, 2.0, lambda m: m.base_mode & 128) is not None
    link.takeoff(12.5)
    link.hold()
    link.return_to_launch()
    link.land()
    link.disarm(force=True)
    link.goto(47.3980, 8.5460, 20.0)
    link.set_mode("brake")
    sent = [(command, params) for command, _, params in vehicle.log.commands]
    assert sent[1] == (176, (1.0 + 128.0, 4.0, 0, 0, 0, 0, 0))  # GUIDED, armed flag set
    assert sent[2][0] == 22 and sent[2][1][6] == 12.5
    assert sent[3] == (176, (1.0 + 128.0, 5.0, 0, 0, 0, 0, 0))  # hold = LOITER
    assert [command for command, _ in sent[4:6]] == [20, 21]
    assert sent[6][0] == 400 and sent[6][1][:2] == (0.0, 21196.0)
    assert sent[7][1][1] == 17.0
    command, frame, params, x, y, z = vehicle.log.command_ints[0]
    assert (command, frame, x, y, z) == (192, 6, 473980000, 85460000, 20.0)
    assert params[1] == 1.0  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE


def test_start_sets_auto_then_mission_start(vehicle_factory, link_factory):
    vehicle = vehicle_factory()
    link = link_factory(vehicle)
    upload_mission(link, read_mission(SITL))
    link.start_mission()
    assert [c for c, _, _ in vehicle.log.commands] == [176, 300]
    assert vehicle.log.commands[0][2][1] == 3.0 and vehicle.mission_running


# ---------------------------------------------------------------- parameter protocol
def test_param_list_re_requests_a_missing_index(vehicle_factory, link_factory):
    vehicle = vehicle_factory(drop_param_index=1)
    link = link_factory(vehicle)
    params = param_list(link)
    assert sorted(params) == ["FS_GCS_ENABLE", "RTL_ALT", "WPNAV_SPEED"]
    assert params["RTL_ALT"].value == 1500.0 and params["RTL_ALT"].text == "1500"
    assert vehicle.log.counts["PARAM_REQUEST_READ"] == 1


def test_param_set_is_confirmed_and_retried(vehicle_factory, link_factory):
    vehicle = vehicle_factory(drop_first=("PARAM_SET",))
    link = link_factory(vehicle)
    assert param_set(link, "WPNAV_SPEED", 750.0).value == 750.0
    assert vehicle.params["WPNAV_SPEED"] == (750.0, 9)
    assert vehicle.log.counts["PARAM_SET"] == 2
    assert param_get(link, "WPNAV_SPEED").value == 750.0


def test_param_refusals(vehicle_factory, link_factory):
    vehicle = vehicle_factory(read_only=("RTL_ALT",))
    link = link_factory(vehicle)
    with pytest.raises(VehicleRefused, match="kept 1500"):
        param_set(link, "RTL_ALT", 2000.0)
    with pytest.raises(VehicleRefused, match="no parameter 'NOPE'"):
        param_get(link, "NOPE")
    with pytest.raises(ValueError, match="integer parameter"):
        param_set(link, "FS_GCS_ENABLE", 1.5)
    with pytest.raises(ValueError, match="16"):
        param_get(link, "A_NAME_LONGER_THAN_16")


def test_param_load_checks_every_name_before_setting(vehicle_factory, link_factory, tmp_path):
    vehicle = vehicle_factory()
    link = link_factory(vehicle)
    path = tmp_path / "p.parm"
    path.write_text("# tuned\nWPNAV_SPEED 600\nRTL_ALT,1500\n")
    assert load_params(link, read_param_file(path)) == 1
    assert vehicle.params["WPNAV_SPEED"][0] == 600.0
    with pytest.raises(VehicleRefused, match="NOPE"):
        load_params(link, {"WPNAV_SPEED": 700.0, "NOPE": 1.0})
    assert vehicle.params["WPNAV_SPEED"][0] == 600.0
    bad = tmp_path / "bad.parm"
    bad.write_text("WPNAV_SPEED fast\n")
    with pytest.raises(ValueError, match="bad.parm:1"):
        read_param_file(bad)


# ------------------------------------------------------------------------ telemetry
def test_status_snapshot_converts_units(vehicle_factory, link_factory):
    vehicle = vehicle_factory(home=HOME)
    link = link_factory(vehicle)
    status = collect_status(link, duration_s=0.3)
    assert status.mode == "STABILIZE" and status.armed is False
    assert status.landed_state == "ON_GROUND"
    assert status.position.lat_deg == pytest.approx(HOME[0], abs=1e-7)
    assert status.position.alt_msl_m == pytest.approx(488.0, abs=1e-3)
    assert status.gps.satellites == 12 and status.gps.eph_m == 1.2
    assert status.battery.voltage_v == pytest.approx(12.3) and status.battery.remaining_pct == 87
    assert status.roll_deg == pytest.approx(0.5729578, abs=1e-5)


# ------------------------------------------------------------------- the command line
def _small_mission(tmp_path: Path) -> Path:
    lat, lon, alt = HOME
    text = (
        "QGC WPL 110\n"
        f"0\t1\t0\t16\t0\t0\t0\t0\t{lat}\t{lon}\t{alt}\t1\n"
        "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1\n"
        "2\t0\t3\t16\t0\t0\t0\t0\t47.3981\t8.5456\t15\t1\n"
        "3\t0\t2\t178\t1\t6\t-1\t0\t0\t0\t0\t1\n"
        "4\t0\t3\t16\t0\t0\t0\t0\t47.3981\t8.5462\t15\t1\n"
        "5\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1\n"
    )
    path = tmp_path / "small.waypoints"
    path.write_text(text)
    return path


def test_cli_fly_flies_to_the_ground_and_exits_0(vehicle_factory, tmp_path):
    vehicle = vehicle_factory(home=HOME, speed_m_s=60.0, climb_m_s=30.0)
    result = _run(
        "--connect",
        f"udpout:127.0.0.1:{vehicle.port}",
        "--timeout",
        "5",
        "fly",
        str(_small_mission(tmp_path)),
    )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "uploaded 5 items (6 on the wire)"
    assert "reached item 5/5 NAV_RETURN_TO_LAUNCH" in lines
    assert "vehicle: Mission complete" in lines
    assert any(re.match(r"item [1-5]/5 NAV_\w+, \d+ m to go, ETA \d+", line) for line in lines)
    reached = [line for line in lines if line.startswith("reached item")]
    assert [line.split()[2] for line in reached] == ["1/5", "2/5", "3/5", "4/5", "5/5"]
    assert lines[-1].startswith("mission complete, landed and disarmed")
    assert not vehicle.armed and vehicle.up_m == 0.0


def test_cli_fly_exits_1_when_the_vehicle_refuses_to_arm(vehicle_factory, tmp_path):
    vehicle = vehicle_factory(home=HOME, refuse={400: mavlink2.MAV_RESULT_TEMPORARILY_REJECTED})
    result = _run(
        "--connect",
        f"udpout:127.0.0.1:{vehicle.port}",
        "--timeout",
        "5",
        "fly",
        str(_small_mission(tmp_path)),
    )
    assert result.returncode == 1
    assert "MAV_RESULT_TEMPORARILY_REJECTED" in result.stderr and "Traceback" not in result.stderr


def _fly_through_mode_changes(vehicle, tmp_path, *modes: int) -> tuple[int, list[str], str]:
    """`quad-gcs fly` while the vehicle, once in its mission, goes through `modes` (the
    next each time fly has said what it saw): exit code, stdout lines, stderr."""
    proc = subprocess.Popen(
        [str(QUAD_GCS), "--connect", f"udpout:127.0.0.1:{vehicle.port}", "--timeout", "5",
         "fly", str(_small_mission(tmp_path))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lines = []
    try:
        pending = list(modes)
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            said = line.startswith(("mission started", "the vehicle left", "the vehicle went"))
            if pending and said:
                vehicle.custom_mode = pending.pop(0)
        stderr = proc.stderr.read()
        return proc.wait(30), lines, stderr
    finally:
        proc.kill()
        proc.wait()


def test_cli_fly_follows_a_failsafe_hold_and_the_resumed_mission_to_the_ground(
    vehicle_factory, tmp_path
):
    from gcs_fake_vehicle import AUTO, LOITER

    vehicle = vehicle_factory(home=HOME, speed_m_s=10.0, climb_m_s=30.0)
    code, lines, stderr = _fly_through_mode_changes(vehicle, tmp_path, LOITER, AUTO)
    assert code == 0, "\n".join(lines) + stderr
    left = lines.index(next(x for x in lines if x.startswith("the vehicle left AUTO for LOITER")))
    resumed = lines.index(next(x for x in lines if x.startswith("mission resumed in AUTO")))
    assert left < resumed
    assert lines[-1].startswith("mission complete, landed and disarmed")


def test_cli_fly_reports_a_failsafe_landing_and_exits_1(vehicle_factory, tmp_path):
    from gcs_fake_vehicle import LAND, LOITER

    vehicle = vehicle_factory(home=HOME, speed_m_s=10.0, climb_m_s=5.0)  # lands in 2-3 s
    code, lines, stderr = _fly_through_mode_changes(vehicle, tmp_path, LOITER, LAND)
    assert code == 1, "\n".join(lines) + stderr
    assert any(x.startswith("the vehicle went from LOITER to LAND") for x in lines), "\n".join(
        lines
    )
    assert "the vehicle landed in LAND and disarmed at item" in stderr, stderr
    assert not vehicle.armed


def test_cli_fly_stops_when_another_station_takes_the_vehicle_to_guided(vehicle_factory, tmp_path):
    from gcs_fake_vehicle import GUIDED

    vehicle = vehicle_factory(home=HOME, speed_m_s=10.0, climb_m_s=30.0)
    code, lines, stderr = _fly_through_mode_changes(vehicle, tmp_path, GUIDED)
    assert code == 1, "\n".join(lines) + stderr
    assert "the vehicle left AUTO for GUIDED at item" in stderr, stderr
    assert vehicle.armed  # fly leaves the vehicle to whoever took it


def test_cli_refuses_bad_missions_before_sending_anything(vehicle_factory, tmp_path):
    vehicle = vehicle_factory(home=HOME)
    bad = tmp_path / "bad.waypoints"
    bad.write_text(
        _small_mission(tmp_path).read_text().replace("47.3981\t8.5456\t15", "47.3981\t8.5456\t150")
    )
    url = f"udpout:127.0.0.1:{vehicle.port}"
    for command in ("upload", "fly"):
        args = ["mission", "upload", str(bad)] if command == "upload" else ["fly", str(bad)]
        result = _run("--connect", url, *args)
        assert result.returncode == 2 and f"{bad}:4: field alt_m" in result.stderr
    no_landing = tmp_path / "no_landing.csv"
    no_landing.write_text("47.3981,8.5456,15\n")
    result = _run("--connect", url, "fly", str(no_landing))
    assert result.returncode == 2 and "NAV_LAND" in result.stderr
    assert "MISSION_COUNT" not in vehicle.log.counts


def test_cli_status_json_mission_round_trip_and_param_save(vehicle_factory, tmp_path):
    vehicle = vehicle_factory(home=HOME)
    url = f"udpout:127.0.0.1:{vehicle.port}"
    status = _run("--connect", url, "status", "--json")
    assert status.returncode == 0, status.stderr
    assert json.loads(status.stdout)["mode"] == "STABILIZE"
    assert _run("--connect", url, "mission", "upload", str(SITL)).returncode == 0
    out = tmp_path / "back.plan"
    assert _run("--connect", url, "mission", "download", str(out)).returncode == 0
    assert read_mission(out) == _as_received(read_mission(SITL))
    saved = tmp_path / "saved.parm"
    assert _run("--connect", url, "param", "save", str(saved)).returncode == 0
    assert saved.read_text() == "FS_GCS_ENABLE 1\nRTL_ALT 1500\nWPNAV_SPEED 500\n"


def test_cli_exit_codes_for_refusal_and_no_vehicle(vehicle_factory):
    vehicle = vehicle_factory(refuse={400: mavlink2.MAV_RESULT_DENIED})
    refused = _run("--connect", f"udpout:127.0.0.1:{vehicle.port}", "arm")
    assert refused.returncode == 1 and "MAV_RESULT_DENIED" in refused.stderr
    nobody = _run("--connect", f"udpin:127.0.0.1:{_free_udp_port()}", "--timeout", "0.5", "status")
    assert nobody.returncode == 3 and "no vehicle heartbeat" in nobody.stderr
    assert "Traceback" not in refused.stderr + nobody.stderr
