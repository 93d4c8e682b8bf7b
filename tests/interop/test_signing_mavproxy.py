"""MAVProxy, a real signing client, and quad-companion --key made from the same passphrase
(`quad-gcs key new --passphrase`): without the key MAVProxy is told that its frames are
rejected and gets no parameters; after `signing key PASSPHRASE` it reads and sets them.
No simulator: the ground-station side of the companion serves without one."""

from __future__ import annotations

import subprocess

from interop_vehicle import BIN, Console, free_udp_port  # noqa: E402

PASSPHRASE = "correcthorse"  # MAVProxy takes the first word of `signing key ...` only


def test_mavproxy_is_refused_until_it_signs_with_the_passphrase_key(spawn, tmp_path):
    key = tmp_path / "k.bin"
    made = subprocess.run(
        [str(BIN / "quad-gcs"), "key", "new", str(key), "--passphrase"],
        input=PASSPHRASE + "\n",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert made.returncode == 0, made.stderr
    port = free_udp_port()
    no_sim = f"udpout:127.0.0.1:{free_udp_port()}"
    companion = spawn([str(BIN / "quad-companion"), "--sim", no_sim, "--gcs",
                       f"udpout:127.0.0.1:{port}", "--no-zenoh", "--key", str(key)])  # fmt: skip
    companion.wait_for(r"signing with key \w+ on udpout")
    mp = Console(
        [str(BIN / "mavproxy.py"), f"--master=udpin:127.0.0.1:{port}", "--no-state"], cwd=tmp_path
    )
    try:
        mp.wait_for(r"Detected vehicle 1:1", 30.0)
        mp.wait_for(r"AP: Signing rejected \d+ unsigned on udpout", 30.0)
        assert not any("Received" in line and "parameters" in line for line in mp.lines)
        mp.send(f"signing key {PASSPHRASE}")
        mp.wait_for(r"Received (\d+) parameters", 30.0)
        for _ in range(10):  # as a user would: set again if the first did not take
            mp.send("param set WPNAV_SPEED 400")
            mp.send("param show WPNAV_SPEED")
            if mp.wait_for(r"WPNAV_SPEED\s+(-?[\d.]+)", 10.0).group(1) == "400.0":
                break
        else:
            raise AssertionError("WPNAV_SPEED never became 400.0:\n" + "\n".join(mp.lines[-20:]))
        mp.send("exit")
    finally:
        mp.stop()
    companion.stop()
    final = companion.wait_for(r"signing rejected (\d+) frames", timeout_s=20)
    assert int(final.group(1)) >= 1
