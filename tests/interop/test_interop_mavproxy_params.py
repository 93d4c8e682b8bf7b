"""MAVProxy reads the vehicle's parameters (ArduCopter's names and units, issue 19), and
parameter files go round between MAVProxy and quad-gcs through the vehicle.

The companion has two ground-station links: MAVProxy's console on one, `quad-gcs` (one-shot
commands) on the other. MAVProxy receives every parameter; `param set` out of range is
refused with the range and units; MAVProxy's `param save` file and quad-gcs's QGC `.params`
file hold the same values; `quad-gcs param load` of the `.params` file undoes a change
made from MAVProxy, and MAVProxy sees the restored value.
"""

from __future__ import annotations

import subprocess

from interop_vehicle import BIN, Console, free_udp_port, start_vehicle  # noqa: E402
from test_interop_mavproxy import show_until

from companion.autopilot import PARAMS
from gcs.param_files import read_param_file


def quad_gcs(port: int, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / "quad-gcs"), "--connect", f"udpin:127.0.0.1:{port}", *args],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_mavproxy_reads_the_parameters_and_files_go_round_with_quad_gcs(spawn, tmp_path):
    mp_port, gcs_port = free_udp_port(), free_udp_port()
    start_vehicle(spawn, f"udpout:127.0.0.1:{mp_port}", f"udpout:127.0.0.1:{gcs_port}")
    mp = Console(
        [str(BIN / "mavproxy.py"), f"--master=udpin:127.0.0.1:{mp_port}", "--no-state"],
        cwd=tmp_path,
    )
    try:
        mp.wait_for(r"Detected vehicle 1:1", 30.0)
        count = int(mp.wait_for(r"Received (\d+) parameters", 30.0).group(1))
        assert count == len(PARAMS)
        show_until(mp, "WPNAV_SPEED", "500.0")  # cm/s, as ArduCopter's
        show_until(mp, "RTL_ALT", "1500.0")  # cm
        mp.send("param set LAND_SPEED 5000")
        mp.wait_for(r"Param not set: LAND_SPEED: 5000 cm/s is outside", 10.0)

        mp.send("param set RTL_ALT 2500")
        show_until(mp, "RTL_ALT", "2500.0")
        mp.send("param save mavproxy.parm")
        mp.wait_for(r"Saved (\d+) parameters to mavproxy.parm", 10.0)
        from_mavproxy = read_param_file(tmp_path / "mavproxy.parm")
        assert set(from_mavproxy) == set(PARAMS) and from_mavproxy["RTL_ALT"] == 2500.0

        saved = quad_gcs(gcs_port, "param", "save", str(tmp_path / "vehicle.params"))
        assert saved.returncode == 0, saved.stderr
        assert f"saved {len(PARAMS)} parameters" in saved.stdout and "(qgc)" in saved.stdout
        assert read_param_file(tmp_path / "vehicle.params") == from_mavproxy

        mp.send("param set WPNAV_SPEED 800")
        show_until(mp, "WPNAV_SPEED", "800.0")
        loaded = quad_gcs(gcs_port, "param", "load", str(tmp_path / "vehicle.params"))
        assert loaded.returncode == 0, loaded.stderr
        assert f"set 1 of {len(PARAMS)} parameters" in loaded.stdout
        show_until(mp, "WPNAV_SPEED", "500.0")  # MAVProxy hears the restored value
        shown = quad_gcs(gcs_port, "param", "show", "rtl_alt")
        assert shown.stdout.splitlines()[0] == "RTL_ALT 2500 cm", shown
        mp.send("exit")
    finally:
        mp.stop()
