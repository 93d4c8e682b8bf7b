"""Cost of the companion's flight pipeline per IMU sample, and its CPU share at 250 Hz.

1. In process: the real simulator and pipeline fly a take-off and a 60 m go-to; every
   `Pipeline.step` is timed (perf_counter): p50, p99, max in microseconds; and by the
   thread's CPU clock (`p99_cpu_us`), which a machine loaded by other work inflates far
   less than the wall clock (a step preempted half-way counts its wait in p99_us only).
2. As processes: `quad-sim --speed 1` and `quad-companion` run for `--seconds` of real
   time; the companion's CPU time (user + system, from /proc) over the wall time is its
   share of one core at 250 Hz.

    python bench/companion.py [--estimator ins] [--seconds 20] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

# bench/ holds scripts named like our packages (sitl.py, companion.py): the
# repository goes first on the path so that the packages are found
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from companion.attitude import DEFAULT_ESTIMATOR  # noqa: E402
from core.geodesy import ned2geodetic  # noqa: E402
from sitl.closed_loop import PipelineFlight, convert  # noqa: E402
from sitl.procs import die_with_parent  # noqa: E402


def in_process(estimator: str) -> dict:
    f = PipelineFlight(profile="seed", estimator=estimator)
    f.heartbeats = True
    f.take_off(10.0)
    lat, lon, _ = ned2geodetic(60.0, 0.0, 0.0, *f.autopilot.home)
    goto = (0, 0, 0, 0, float(lat), float(lon), 10.0)
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    f.autopilot.command(mavlink.MAV_CMD_DO_REPOSITION, goto, frame=frame)
    times, cpu_times = [], []
    pl, veh = f.pipeline, f.vehicle
    for _ in range(250 * 30):
        imu, gps, sonar = convert(veh.last_sample)
        c0, t0 = time.thread_time_ns(), time.perf_counter()
        pulses = pl.step(imu, gps, sonar, wall_time_s=f.wall_s)
        times.append((time.perf_counter() - t0) * 1e6)
        cpu_times.append((time.thread_time_ns() - c0) / 1e3)
        veh.step(pulses)
        f.wall_s += veh.dt_imu_s
    a = np.array(times)
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max()), "mean_us": float(a.mean()), "samples": len(a),
            "p99_cpu_us": float(np.percentile(cpu_times, 99))}  # fmt: skip


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_share(estimator: str, seconds: float) -> float:
    sim = subprocess.Popen([sys.executable, "-m", "sim.cli", "--link", "udpin:127.0.0.1:0",
                            "--speed", "1", "--no-zenoh"], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, cwd=REPO,
                           preexec_fn=die_with_parent())  # fmt: skip
    comp = None
    try:
        port = re.search(r"udpin:127\.0\.0\.1:(\d+)", sim.stdout.readline()).group(1)
        comp = subprocess.Popen([sys.executable, "-m", "companion.cli", "--sim",
                                 f"udpout:127.0.0.1:{port}", "--gcs", "udpin:127.0.0.1:0",
                                 "--no-zenoh", "--estimator", estimator],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                cwd=REPO, preexec_fn=die_with_parent())  # fmt: skip
        time.sleep(3.0)  # start-up (imports) is not the steady state
        c0, w0 = _cpu_s(comp.pid), time.monotonic()
        time.sleep(seconds)
        return (_cpu_s(comp.pid) - c0) / (time.monotonic() - w0)
    finally:
        for p in (comp, sim):
            if p is not None:
                p.terminate()
                p.wait(10)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--estimator",
        default=DEFAULT_ESTIMATOR,
        help=f"attitude estimator (default {DEFAULT_ESTIMATOR}, the companion's)",
    )
    ap.add_argument("--seconds", type=float, default=20.0, help="real-time run for the CPU share")
    ap.add_argument("--repeats", type=int, default=3, help="in-process runs; medians kept")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    runs = [in_process(args.estimator) for _ in range(args.repeats)]
    row = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    row["estimator"] = args.estimator
    row["cpu_share_250hz"] = cpu_share(args.estimator, args.seconds)
    row["load_avg_1min"] = os.getloadavg()[0]
    print(f"{'estimator':>10} {'p50_us':>8} {'p99_us':>8} {'max_us':>8} {'p99_cpu_us':>10} "
          f"{'cpu_share_250hz':>16} {'load':>5}")  # fmt: skip
    print(f"{row['estimator']:>10} {row['p50_us']:8.0f} {row['p99_us']:8.0f} {row['max_us']:8.0f}"
          f" {row['p99_cpu_us']:10.0f} {row['cpu_share_250hz']:16.3f}"
          f" {row['load_avg_1min']:5.2f}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(row, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
