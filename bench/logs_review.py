"""The review's speed on a long flight: `quad-logs report` (target: 1 h of flight in 60 s
or less), the reader alone, CSV export and replay.

A demo flight (tests/demo_flight.py) of about DURATION seconds is written through the
recorder's own writer with the simulator's and companion's rates: IMU 250 Hz, truth,
barometer and the companion's four topics 50 Hz, GPS 5 Hz, sonar 10 Hz. Then each step
is timed once (wall clock; the machine may be shared, so CPU time is printed too).

    .venv/bin/python bench/logs_review.py [--duration 3600] [--no-imu] [--replay]
        [--keep DIR] [--json FILE]
"""

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the demo flight is a test fixture

from demo_flight import DemoFlight, write_demo_log  # noqa: E402

from logs.reader import read_log  # noqa: E402
from logs.report import write_report  # noqa: E402
from logs.review import REVIEW_TOPICS  # noqa: E402


def _timed(label: str, rows: list, fn):
    cpu0 = time.process_time()
    wall0 = time.perf_counter()
    result = fn()
    rows.append(
        {"step": label, "wall_s": time.perf_counter() - wall0, "cpu_s": time.process_time() - cpu0}
    )
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--duration", type=float, default=3600.0, metavar="S")
    parser.add_argument("--no-imu", action="store_true", help="leave sensors/imu out")
    parser.add_argument("--replay", action="store_true",
                        help="also time replay of the companion's estimator")  # fmt: skip
    parser.add_argument("--keep", type=Path, metavar="DIR", help="write the files here")
    parser.add_argument("--json", type=Path, metavar="FILE")
    args = parser.parse_args(argv)
    # duration = arm 5 + climb 5 + two legs + descent 5 + tail 3, legs at 5 m/s
    leg_m = max(10.0, (args.duration - 18.0) * 5.0 / 2.0)
    flight = DemoFlight(leg_m=leg_m, include_imu=not args.no_imu, estimator=None)
    work = args.keep or Path(tempfile.mkdtemp(prefix="logs_review_bench_"))
    rows: list[dict] = []
    path = _timed("write demo log (not part of the review)", rows,
                  lambda: write_demo_log(work, flight))  # fmt: skip
    size_mb = path.stat().st_size / 1e6
    log = _timed("read_log, every topic", rows, lambda: read_log(path))
    messages = log.message_count
    counts = {name: len(t) for name, t in log.topics.items()}
    del log
    _timed("read_log, the report's topics", rows, lambda: read_log(path, topics=REVIEW_TOPICS))
    report = _timed("quad-logs report (read, review, 8 figures, HTML)", rows,
                    lambda: write_report(path, work / "report"))  # fmt: skip

    def export():
        from logs.export import export_csv

        topic = read_log(path, topics=["estimate/position"]).topic("estimate/position")
        with open(work / "position.csv", "w", newline="") as out:
            return export_csv(topic, out)

    _timed("export estimate/position to CSV", rows, export)
    if args.replay and not args.no_imu:
        from logs.replay import replay

        full = read_log(path, topics=["sensors/imu", "estimate/attitude", "truth"])
        from companion.attitude import DEFAULT_ESTIMATOR

        _timed(f"replay {DEFAULT_ESTIMATOR} on sensors/imu", rows,
               lambda: replay(full, DEFAULT_ESTIMATOR))  # fmt: skip
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"flight {flight.duration_s:.0f} s, {messages} messages, {size_mb:.1f} MB "
          f"({path}), peak RSS {peak_mb:.0f} MB, load {os.getloadavg()[0]:.1f}")  # fmt: skip
    print(f"{'step':<52}{'wall [s]':>10}{'cpu [s]':>10}")
    for row in rows:
        print(f"{row['step']:<52}{row['wall_s']:>10.2f}{row['cpu_s']:>10.2f}")
    att = report.metrics["attitude_rmse_deg"]
    print(f"report metrics: roll RMSE {att['roll_deg']:.3f} deg, "
          f"kf_h_rmse_m {report.metrics['position_rmse_m']['kf_h_rmse_m']:.3f}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps({
            "flight_s": flight.duration_s, "messages": messages, "file_mb": size_mb,
            "counts": counts, "steps": rows, "peak_rss_mb": peak_mb,
            "load_average": os.getloadavg()[0],
        }, indent=2) + "\n")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
