"""ArduCopter's parameter names and units, the metadata the ground station shows, and the
QGC `.params` and MAVProxy parameter files (issue 19).

Before, `WPNAV_SPEED 5` was in m/s (ArduCopter's is cm/s), `GF_RADIUS_M` and `RTL_ALT_M`
were names of our own, a refused `param set` did not show the range, and QGC `.params`
files were refused."""

from __future__ import annotations

import json

import pytest
from gcs_fake_vehicle import FakeVehicle

from companion.autopilot import PARAMS, FlightAutopilot
from companion.autopilot import param_meta as writer
from core.param_meta import lookup, metadata
from gcs import cli
from gcs.commands.common import EXIT_BAD_INPUT, EXIT_OK, EXIT_REFUSED
from gcs.param_files import read_param_file

# ArduCopter's own parameters of the same meaning, with ArduCopter's units (its
# Parameters.cpp and AC_WPNav.cpp @Units, Copter 4.x): the oracle the names are held to.
ARDUCOPTER_UNITS = {
    "FS_GCS_ENABLE": "", "FS_GCS_TIMEOUT": "s", "FENCE_ENABLE": "", "FENCE_RADIUS": "m",
    "FENCE_ALT_MAX": "m", "WPNAV_SPEED": "cm/s", "WPNAV_RADIUS": "cm", "WPNAV_SPEED_UP": "cm/s",
    "WP_YAW_BEHAVIOR": "", "LAND_SPEED": "cm/s", "RTL_ALT": "cm", "DISARM_DELAY": "s",
    "COMPASS_OFS_X": "mGauss", "COMPASS_OFS_Y": "mGauss", "COMPASS_OFS_Z": "mGauss",
    "FENCE_ACTION": "", "FENCE_TYPE": "",
}  # fmt: skip
OURS = "Q_"


def test_every_parameter_is_arducopters_with_its_units_or_carries_our_prefix():
    for name, spec in PARAMS.items():
        if name.startswith(OURS):
            continue
        assert name in ARDUCOPTER_UNITS, f"{name}: not ArduCopter's and without {OURS}"
        assert spec.units == ARDUCOPTER_UNITS[name], name
    assert {"GF_RADIUS_M", "RTL_ALT_M", "WPNAV_YAW_MODE"}.isdisjoint(PARAMS)


def test_the_autopilot_flies_in_si_units_converted_once():
    ap = FlightAutopilot()
    assert ap.p["WPNAV_SPEED"] == 500.0 and ap.si.speed_mps == pytest.approx(5.0)
    assert ap.si.rtl_alt_m == pytest.approx(15.0) and ap.si.wp_radius_m == pytest.approx(1.0)
    ap.set_param("WPNAV_SPEED", 720.0)
    ap.set_param("COMPASS_OFS_Y", -150.0)
    assert ap.s.speed_mps == pytest.approx(7.2)
    assert ap.si.mag_offset_gauss == pytest.approx((0.0, -0.15, 0.0))


def test_the_metadata_file_is_the_companions_table():
    assert writer.main(["--check"]) == 0, "run: python -m companion.autopilot.param_meta"
    assert set(metadata()) == set(PARAMS)
    speed = lookup("wpnav_speed")
    assert (speed.units, speed.min, speed.max, speed.integer) == ("cm/s", 50.0, 1500.0, False)
    assert speed.range_text() == "50 .. 1500 cm/s"


@pytest.fixture
def vehicle():
    fake = FakeVehicle(
        params={"WPNAV_SPEED": (500.0, 9), "FS_GCS_ENABLE": (1.0, 2), "RTL_ALT": (1500.0, 9),
                "LAND_SPEED": (70.0, 9)},
        read_only=("LAND_SPEED",),
    ).start()  # fmt: skip
    yield fake
    fake.stop()


def gcs(vehicle, *argv) -> int:
    return cli.main(["--connect", f"udpout:127.0.0.1:{vehicle.port}", *argv])


@pytest.mark.parametrize("suffix", [".params", ".parm"])
def test_save_then_load_round_trips_the_vehicles_values(vehicle, tmp_path, capsys, suffix):
    path = tmp_path / f"saved{suffix}"
    assert gcs(vehicle, "param", "save", str(path)) == EXIT_OK
    text = path.read_text()
    if suffix == ".params":  # QGC: five tab-separated fields, the type last
        rows = [line.split("\t") for line in text.splitlines() if not line.startswith("#")]
        assert ["1", "1", "FS_GCS_ENABLE", "1", "2"] in rows
        assert ["1", "1", "WPNAV_SPEED", "500.000000000000000000", "9"] in rows
    else:  # MAVProxy: NAME VALUE
        assert "WPNAV_SPEED 500\n" in text and "\t" not in text
    assert read_param_file(path) == {"FS_GCS_ENABLE": 1.0, "LAND_SPEED": 70.0,
                                     "RTL_ALT": 1500.0, "WPNAV_SPEED": 500.0}  # fmt: skip
    vehicle.params["WPNAV_SPEED"] = (900.0, 9)
    vehicle.params["FS_GCS_ENABLE"] = (5.0, 2)
    capsys.readouterr()
    assert gcs(vehicle, "param", "load", str(path)) == EXIT_OK
    assert "set 2 of 4 parameters" in capsys.readouterr().out
    assert vehicle.params["WPNAV_SPEED"][0] == 500.0 and vehicle.params["FS_GCS_ENABLE"][0] == 1.0


def test_a_qgc_file_as_qgc_writes_it_loads(vehicle, tmp_path):
    path = tmp_path / "qgc.params"
    path.write_text(
        "# Onboard parameters for Vehicle 1\n#\n# Stack: ArduPilot\n# Vehicle: Multi-Rotor\n"
        "#\n# Vehicle-Id Component-Id Name Value Type\n"
        "1\t1\tRTL_ALT\t2500.000000000000000000\t9\n1\t1\tWPNAV_SPEED\t650.5\t9\n"
    )
    assert read_param_file(path) == {"RTL_ALT": 2500.0, "WPNAV_SPEED": 650.5}
    assert gcs(vehicle, "param", "load", str(path)) == EXIT_OK
    assert vehicle.params["RTL_ALT"][0] == 2500.0 and vehicle.params["WPNAV_SPEED"][0] == 650.5


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("1\t1\tRTL_ALT\t2500\t9\n1\t1\tWPNAV_SPEED\t650\n", "bad.params:2: expected vehicle-id"),
        ("1\t1\tFS_GCS_ENABLE\t1.5\t2\n", "bad.params:1: FS_GCS_ENABLE is an integer"),
        ("1\t1\tRTL_ALT\tfar\t9\n", "bad.params:1: value 'far' is not a number"),
        ("1\t1\tRTL_ALT\t2500\t42\n", "bad.params:1: RTL_ALT: type '42' is not a MAV_PARAM_TYPE"),
        ("# ok\nRTL_ALT 2500\nRTL_ALT 2600\n", "bad.params:3: RTL_ALT is listed twice"),
        ("RTL_ALT 2500 cm\n", "bad.params:1: expected NAME VALUE"),
        ("RTL_ALT inf\n", "bad.params:1: value 'inf' is not finite"),
    ],
)
def test_a_bad_file_is_refused_in_one_line_naming_it_before_anything_is_sent(
    vehicle, tmp_path, capsys, text, why
):
    path = tmp_path / "bad.params"
    path.write_text(text)
    assert gcs(vehicle, "param", "load", str(path)) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert why in err and err.count("\n") == 1, err
    assert not vehicle.log.param_sets


def test_show_and_refusals_carry_range_units_and_meaning(vehicle, capsys):
    assert gcs(vehicle, "param", "show", "wpnav_speed") == EXIT_OK
    out = capsys.readouterr().out.splitlines()
    assert out == [
        "WPNAV_SPEED 500 cm/s",
        "  50 .. 1500 cm/s, real, default 500: horizontal speed between waypoints",
    ]
    assert gcs(vehicle, "param", "get", "Rtl_Alt", "--json") == EXIT_OK
    got = json.loads(capsys.readouterr().out)
    assert (got["name"], got["value"], got["units"], got["max"]) == ("RTL_ALT", 1500.0, "cm", 12000)
    assert gcs(vehicle, "param", "set", "land_speed", "90") == EXIT_REFUSED
    err = capsys.readouterr().err
    assert "LAND_SPEED: asked for 90, the vehicle kept 70 (range 20 .. 200 cm/s)" in err
    assert gcs(vehicle, "param", "set", "FS_GCS_ENABLE", "1.5") == EXIT_BAD_INPUT
    assert "(range 0 .. 7)" in capsys.readouterr().err


def test_a_version_1_parameter_file_is_read_in_todays_names_and_units(tmp_path):
    from companion.autopilot.param_upgrade import upgrade_v1
    from companion.params import ParamStore

    path = tmp_path / "vehicle.json"
    path.write_text(json.dumps({"version": 1, "params": {
        "WPNAV_SPEED": 6.0, "GF_RADIUS_M": 300.0, "COMPASS_OFS_X": 0.12, "FS_GCS_ACTION": 2,
        "RTL_ALT_M": 20.0, "DISARM_DELAY": 5.0}}))  # fmt: skip
    store = ParamStore(path=path, upgrade=upgrade_v1)
    for spec in PARAMS.values():
        store.add(spec)
    assert store["WPNAV_SPEED"] == 600.0 and store["FENCE_RADIUS"] == 300.0
    assert store["COMPASS_OFS_X"] == pytest.approx(120.0) and store["RTL_ALT"] == 2000.0
    assert store["FS_GCS_ENABLE"] == 7 and store["DISARM_DELAY"] == 5  # 2 hold is 7 brake
    assert any("upgraded" in w for w in store.warnings)
    store.set("LAND_SPEED", 80.0)
    saved = json.loads(path.read_text())
    assert saved["version"] == 2 and saved["params"]["WPNAV_SPEED"] == 600.0


def test_an_unknown_name_is_refused_once_the_vehicle_is_seen_answering_others(vehicle, capsys):
    # Before: five silent requests of 1 s each. Now: the first silence, then two requests
    # sent with a read of index 0 that the vehicle answers: refused after those.
    assert gcs(vehicle, "param", "get", "wpnav_sped") == EXIT_REFUSED
    err = capsys.readouterr().err
    assert "no parameter 'WPNAV_SPED': the vehicle answers parameter reads but not this" in err
    assert "(3 requests) (did you mean WPNAV_SPEED or WPNAV_SPEED_UP?)" in err
    assert vehicle.log.counts["PARAM_REQUEST_READ"] == 3 + 2
