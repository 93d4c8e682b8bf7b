"""Recorder throughput: a real Zenoh publisher process into the real `quad-logs record`.

The publisher (`python -m logs.synthetic`) sends one message per topic, RATE rounds per
second for SECONDS, over loopback TCP, with the bus's DROP congestion control (or BLOCK
with --block, which separates the recorder's losses from a starved publisher's); the
recorder writes them (and the Foxglove messages it derives) to an MCAP file. Afterwards
the file is read back and every bus message is matched by key and time_us, so "lost"
counts exactly what did not arrive.

    .venv/bin/python bench/recorder.py [--rate 2000] [--seconds 5] [--hold S] [--json FILE]

``--hold S``: the publisher holds messages up to S s and puts them together, as the
simulator and the companion do (0.02); compare ``publisher_cpu_us_per_msg`` and
``recorder_cpu_us_per_msg`` with and without it at the flight loops' rates (e.g.
``--rate 250 --topics sensors/imu``).
"""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_TOPICS = (
    "sensors/imu,sensors/gps,sensors/sonar,sensors/baro,truth,estimate/attitude,"
    "estimate/position,setpoint,actuators,mode,event,mavlink"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_line(proc: subprocess.Popen, prefix: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith(prefix):
            return line
        if not line and proc.poll() is not None:
            break
    raise RuntimeError(f"no {prefix!r} line from {proc.args} within {timeout_s} s")


def run(
    *, rate_hz: float, seconds: float, topics: str, compression: str, block: bool,
    hold_s: float = 0.0,
) -> dict:  # fmt: skip
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    rounds = int(rate_hz * seconds)
    n_topics = len(topics.split(","))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        recorder = subprocess.Popen(
            [sys.executable, "-m", "logs.cli", "record", "--out", str(out)]
            + ["--listen", endpoint, "--compression", compression],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        publisher = None
        try:
            _wait_line(recorder, "recording ", 20)
            publisher = subprocess.Popen(
                [sys.executable, "-m", "logs.synthetic", "--connect", endpoint]
                + ["--vehicle", "bench", "--topics", topics]
                + ["--rate", str(rate_hz), "--count", str(rounds), "--hold", str(hold_s)]
                + (["--block"] if block else []),
                cwd=ROOT,
                stdout=subprocess.PIPE,
                text=True,
            )
            published = json.loads(_wait_line(publisher, "{", seconds * 4 + 30))
            publisher.wait(timeout=10)
            time.sleep(1.0)  # the recorder drains its queue
            recorder.send_signal(signal.SIGINT)
            _, status, usage = os.wait4(recorder.pid, 0)
            recorder.returncode = os.waitstatus_to_exitcode(status)
        finally:
            for proc in (publisher, recorder):
                if proc is not None and proc.poll() is None:
                    proc.kill()
                    proc.wait()
        if recorder.returncode != 0:
            raise RuntimeError(f"recorder exited with {recorder.returncode}")
        (path,) = out.glob("*.mcap")
        bus_seen: set[tuple[str, int]] = set()
        written = 0
        log_times = []
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages():
                written += 1
                log_times.append(message.log_time)
                if channel.topic.startswith("quad/"):
                    bus_seen.add((channel.topic, json.loads(message.data)["time_us"]))
        size_bytes = path.stat().st_size
    expected = rounds * n_topics
    span_s = (max(log_times) - min(log_times)) / 1e9
    cpu_s = usage.ru_utime + usage.ru_stime
    return {
        "rate_rounds_hz": rate_hz,
        "topics": n_topics,
        "offered_msgs_per_s": rate_hz * n_topics,
        "published": published["published"],
        "publish_elapsed_s": published["elapsed_s"],
        "publish_msgs_per_s": published["published"] / published["elapsed_s"],
        "bus_messages_recorded": len(bus_seen),
        "lost": expected - len(bus_seen),
        "recorded_bus_msgs_per_s": len(bus_seen) / span_s,
        "written_incl_foxglove": written,
        "written_msgs_per_s": written / span_s,
        "recorder_cpu_s": cpu_s,
        "recorder_cpu_us_per_msg": 1e6 * cpu_s / written,
        "publisher_hold_s": hold_s,
        "publisher_cpu_us_per_msg": 1e6 * published["cpu_s"] / max(1, published["published"]),
        "file_bytes": size_bytes,
        "bytes_per_msg": size_bytes / written,
        "compression": compression,
        "publisher_congestion_control": "block" if block else "drop",
        "load_average_1min": os.getloadavg()[0],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=2000.0, help="rounds per second")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--topics", default=DEFAULT_TOPICS)
    parser.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    parser.add_argument(
        "--block",
        action="store_true",
        help="publisher waits instead of dropping when the link is congested",
    )
    parser.add_argument(
        "--hold", type=float, default=0.0, metavar="S",
        help="publisher holds messages up to S s (the flight loops: 0.02)",
    )  # fmt: skip
    parser.add_argument("--json", type=Path, metavar="FILE")
    args = parser.parse_args()
    result = run(
        rate_hz=args.rate,
        seconds=args.seconds,
        topics=args.topics,
        compression=args.compression,
        block=args.block,
        hold_s=args.hold,
    )
    width = max(len(k) for k in result)
    for key, value in result.items():
        shown = f"{value:.3f}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {shown}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
