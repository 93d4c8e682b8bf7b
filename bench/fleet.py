"""How many vehicles this machine flies at once in real time, every mission completing.

For N = 1, 2, 4, 6, 8, 10, 12, ... (``--steps``): N simulators in real time
(``quad-sim --speed 1``), each with its own home 20 m east of the last, N companions
(system ids 1..N, vehicle ids 1..N) and N ``quad-gcs --sysid i fly`` on the same
mission shape offset to each home (take off to 10 m, two 30 m legs, return, land). Every
companion also sends its telemetry to one monitor port, where this script reads each
vehicle's ``time_boot_ms`` (the simulator's sensor clock) against the wall clock:

    lag_s = (wall - wall at first sample) - (time_boot - first time_boot)

A step passes when every mission completes (``fly`` exits 0) and no vehicle's lag ever
exceeds ``--lag-limit`` (default 1 s: a simulator or a companion that cannot keep up
falls behind without bound, one that is briefly starved catches up). Stepping stops at
the first step that fails; ``vehicles_max`` is the last N that passed. The table also
gives the CPU seconds the N simulators and companions used per simulated second (1.0 is
one whole core) and the load average (other work on the machine counts too).

Zenoh telemetry is off (``--no-zenoh``) unless ``--zenoh``: then every simulator and
companion publishes to a recorder (``quad-logs record``) that writes each vehicle to its
own MCAP file, and the row says how many files were written.

``--imu-hz 250,50`` steps through the vehicle counts once per IMU rate (``quad-sim
--imu-hz``; the companion follows the simulator's sensor time stamps): the product's
default is 250 Hz, the report's rate 50 Hz. Each rate has its own ``vehicles_max``.

Each step has a wall-clock budget (``--step-budget``, default 300 s: a step fits in
5 minutes): a step still running then fails ("over the budget") and everything it started
is stopped. SIGTERM, SIGINT (Ctrl-C) and SIGHUP stop the run the same way, every
simulator, companion, ``quad-gcs`` and recorder with it (each runs in its own process
group, which is ended whole), so that ``timeout 600 bench/fleet.py ...`` leaves nothing
running.

    python bench/fleet.py [--steps 1,2,4,6,8,10,12] [--imu-hz 250[,50]] [--estimator ins]
                          [--step-budget 300] [--zenoh] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import socket
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from companion.attitude import DEFAULT_ESTIMATOR  # noqa: E402
from core.geodesy import ned2geodetic  # noqa: E402
from core.mission.files import write_mission  # noqa: E402
from core.mission.model import Home  # noqa: E402
from sitl.missions import HOME_UCC, mission_from_ne  # noqa: E402
from sitl.procs import Child, ChildError, free_port, python_command  # noqa: E402

LEGS_NE_M = ((30.0, 0.0), (30.0, 30.0))
ALT_M = 10.0
SPACING_M = 20.0
ARM_AFTER_S = 12.0  # wall (= simulated) seconds of sensor data before the first arming
ARM_TRIES = 3
READY_TIMEOUT_S = 120.0
FLY_TIMEOUT_S = 400.0
STEP_BUDGET_S = 300.0  # wall seconds a step may take, start-up and shut-down included


class Stopped(Exception):
    """SIGTERM, SIGINT or SIGHUP: the run stops, and everything it started with it."""


STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


def _stop_signal(signum, frame) -> None:
    for other in STOP_SIGNALS:  # a second signal must not cut the clean-up short
        signal.signal(other, signal.SIG_IGN)
    raise Stopped(signal.Signals(signum).name)


CLK_TCK = os.sysconf("SC_CLK_TCK")


@dataclass
class VehicleResult:
    sysid: int
    completed: bool = False
    error: str = ""
    flight_wall_s: float = 0.0
    max_lag_s: float = 0.0
    final_lag_s: float = 0.0
    samples: int = 0


@dataclass
class StepResult:
    vehicles: int
    imu_hz: float = 250.0
    completed: int = 0
    max_lag_s: float = 0.0
    final_lag_s: float = 0.0  # the largest lag at the end of the flights
    cpu_per_sim_s: float = 0.0  # CPU seconds of sims + companions per simulated second
    cpu_by_role: dict[str, float] = field(default_factory=dict)  # per vehicle, cores
    load_avg_1min: float = 0.0
    wall_s: float = 0.0
    logs_written: int | None = None
    passed: bool = False
    reason: str = ""
    per_vehicle: list[VehicleResult] = field(default_factory=list)


class Monitor:
    """A UDP port the companions send telemetry to: each vehicle's clock against ours."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.parsers: dict[tuple, mavlink.MAVLink] = {}
        self.first: dict[int, tuple[float, float]] = {}  # sysid -> (wall, boot s)
        self.max_lag_s: dict[int, float] = {}
        self.lag_s: dict[int, float] = {}
        self.samples: dict[int, int] = {}

    def pump(self, timeout_s: float) -> None:
        """Read what arrives for `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            if not select.select([self.sock], [], [], left)[0]:
                return
            while True:
                try:
                    data, address = self.sock.recvfrom(65535)
                except BlockingIOError:
                    break
                self._datagram(data, address, time.monotonic())

    def _datagram(self, data: bytes, address, wall_s: float) -> None:
        parser = self.parsers.get(address)
        if parser is None:
            parser = self.parsers[address] = mavlink.MAVLink(None)
            parser.robust_parsing = True
        for msg in parser.parse_buffer(data) or []:
            if msg.get_type() != "GLOBAL_POSITION_INT":
                continue
            sysid, boot_s = msg.get_srcSystem(), msg.time_boot_ms / 1000.0
            if boot_s <= 0:
                continue
            first = self.first.setdefault(sysid, (wall_s, boot_s))
            lag_s = (wall_s - first[0]) - (boot_s - first[1])
            self.max_lag_s[sysid] = max(self.max_lag_s.get(sysid, 0.0), lag_s)
            self.lag_s[sysid] = lag_s
            self.samples[sysid] = self.samples.get(sysid, 0) + 1

    def close(self) -> None:
        self.sock.close()


def _cpu_s(child: Child) -> float:
    try:
        fields = Path(f"/proc/{child.pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


def _home(index: int) -> tuple[float, float, float]:
    """Vehicle `index`'s home: SPACING_M east of the last, from the simulator's default."""
    h = HOME_UCC
    lat, lon, alt = ned2geodetic(0.0, SPACING_M * index, 0.0, h.lat_deg, h.lon_deg, h.alt_m)
    return round(float(lat), 7), round(float(lon), 7), float(alt)


def run_step(n: int, *, estimator: str, zenoh: bool, imu_hz: float, out_dir: Path,
             budget_s: float = STEP_BUDGET_S) -> StepResult:  # fmt: skip
    result = StepResult(vehicles=n, imu_hz=imu_hz)
    deadline = time.monotonic() + budget_s

    def ready_s() -> float:
        """How long a start-up wait may take: bounded by the step's budget."""
        left = deadline - time.monotonic()
        if left <= 0:
            raise ChildError(f"over the {budget_s:g} s budget while starting")
        return min(READY_TIMEOUT_S, left)

    out_dir = out_dir / f"imu{imu_hz:g}"
    out_dir.mkdir(parents=True, exist_ok=True)
    monitor = Monitor()
    children: list[Child] = []
    flights: list[_Flight] = []
    started = time.monotonic()
    recorder = None
    try:
        zenoh_args: list[str] = ["--no-zenoh"]
        if zenoh:
            endpoint = f"tcp/127.0.0.1:{free_port()}"
            recorder = Child("recorder", python_command(
                "logs.cli", "record", "--out", str(out_dir / f"logs_{n}"), "--listen", endpoint,
                "--split-after", "3600"), log_path=out_dir / f"recorder_{n}.log")  # fmt: skip
            recorder.wait_for(r"^recording ", ready_s())
            zenoh_args = ["--zenoh-connect", endpoint]
        sims, companions, ports = [], [], []
        for i in range(1, n + 1):
            home = _home(i - 1)
            sim = Child(f"sim{i}", python_command(
                "sim.cli", "--link", "udpin:127.0.0.1:0", "--speed", "1", "--seed", str(i),
                "--imu-hz", f"{imu_hz:g}",
                "--home", ",".join(f"{v:.7f}" for v in home), "--vehicle-id", str(i),
                "--gps-profile", "modern", "--sensor-profile", "modern", *zenoh_args,
            ), log_path=out_dir / f"sim_{n}_{i}.log")  # fmt: skip
            sims.append(sim)
            children.append(sim)
        for i, sim in enumerate(sims, start=1):
            port = sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)", ready_s())[1]
            comp = Child(f"companion{i}", python_command(
                "companion.cli", "--sim", f"udpout:127.0.0.1:{port}",
                "--gcs", "udpin:127.0.0.1:0", "--gcs", f"udpout:127.0.0.1:{monitor.port}",
                "--sysid", str(i), "--vehicle-id", str(i), "--estimator", estimator,
                "--gps-profile", "modern", "--declination", "-2.6", *zenoh_args,
            ), log_path=out_dir / f"companion_{n}_{i}.log")  # fmt: skip
            companions.append(comp)
            children.append(comp)
        for comp in companions:
            ready = comp.wait_for(r"udpin:127\.0\.0\.1:0 \(local 127\.0\.0\.1:(\d+)\)",
                                  ready_s())  # fmt: skip
            ports.append(int(ready[1]))
        missions = []
        for i in range(1, n + 1):
            lat, lon, alt = _home(i - 1)
            home = Home(lat_deg=lat, lon_deg=lon, alt_m=alt)
            path = out_dir / f"mission_{i}.waypoints"
            write_mission(mission_from_ne(LEGS_NE_M, alt_m=ALT_M, radius_m=2.0, home=home), path)
            missions.append(path)
        monitor.pump(ARM_AFTER_S)
        cpu0 = {c.name: _cpu_s(c) for c in children}
        wall0 = time.monotonic()
        fly_s = max(1.0, min(FLY_TIMEOUT_S, deadline - time.monotonic() - 20.0))
        flights += [_Flight(i, ports[i - 1], missions[i - 1], out_dir, n, fly_s)
                    for i in range(1, n + 1)]  # fmt: skip
        gcs_cpu_s = 0.0
        while not all(f.done for f in flights):
            monitor.pump(0.2)
            for flight in flights:
                gcs_cpu_s += flight.poll()
            dead = [c.name for c in children if not c.running()]
            if dead:
                result.reason = f"{', '.join(dead)} exited"
                break
            if time.monotonic() > deadline - 15.0:  # what is left is the shut-down's
                result.reason = f"over the {budget_s:g} s budget"
                break
        flight_s = max(time.monotonic() - wall0, 1e-9)
        used = {c.name: _cpu_s(c) - cpu0[c.name] for c in children}
        result.cpu_per_sim_s = sum(used.values()) / flight_s
        for role in ("sim", "companion"):
            role_s = sum(v for name, v in used.items() if name.startswith(role))
            result.cpu_by_role[role] = role_s / flight_s / n
        result.load_avg_1min = os.getloadavg()[0]
        for flight in flights:
            gcs_cpu_s += flight.close()
            v = flight.result
            v.max_lag_s = monitor.max_lag_s.get(v.sysid, float("nan"))
            v.final_lag_s = monitor.lag_s.get(v.sysid, float("nan"))
            v.samples = monitor.samples.get(v.sysid, 0)
            result.per_vehicle.append(v)
        result.cpu_by_role["gcs"] = gcs_cpu_s / flight_s / n
    except ChildError as error:
        result.reason = f"did not start: {str(error).splitlines()[0]}"
    finally:
        for flight in flights:
            flight.close()
        for child in children:
            child.stop(timeout_s=5.0)
        if recorder is not None:
            recorder.stop(signum=signal.SIGINT, timeout_s=60.0)
            result.logs_written = sum(1 for line in recorder.lines if line.startswith("wrote "))
        monitor.close()
    result.wall_s = time.monotonic() - started
    result.completed = sum(v.completed for v in result.per_vehicle)
    lags = [v.max_lag_s for v in result.per_vehicle]
    result.max_lag_s = max(lags) if lags else float("nan")
    finals = [v.final_lag_s for v in result.per_vehicle]
    result.final_lag_s = max(finals) if finals else float("nan")
    return result


class _Flight:
    """``quad-gcs --sysid i fly``, tried again while the vehicle refuses to arm."""

    def __init__(self, sysid: int, port: int, mission: Path, out_dir: Path, n: int,
                 fly_s: float = FLY_TIMEOUT_S) -> None:  # fmt: skip
        self.sysid, self.port, self.mission, self.out_dir, self.n = sysid, port, mission, out_dir, n
        self.fly_s = fly_s
        self.result = VehicleResult(sysid=sysid)
        self.tries = 0
        self.done = False
        self.child: Child | None = None
        self.retry_at = 0.0
        self.started = time.monotonic()
        self._cpu_s = 0.0
        self._start()

    def _start(self) -> None:
        self.tries += 1
        args = python_command(
            "gcs.cli", "--connect", f"udpout:127.0.0.1:{self.port}", "--sysid", str(self.sysid),
            "--timeout", "30", "fly", str(self.mission), "--max-time", f"{self.fly_s:.0f}",
        )  # fmt: skip
        name = f"gcs_{self.n}_{self.sysid}_{self.tries}"
        self.child = Child(name, args, log_path=self.out_dir / f"{name}.log")

    def poll(self) -> float:
        """Advance; the CPU seconds of a quad-gcs process that just ended (else 0)."""
        if self.done:
            return 0.0
        if self.child is None:
            if time.monotonic() >= self.retry_at:
                self._start()
            return 0.0
        code = self.child.returncode
        if code is None:
            self._cpu_s = _cpu_s(self.child) or self._cpu_s
            if time.monotonic() - self.started > self.fly_s + 60:
                self._end(False, "quad-gcs fly did not end")
            return 0.0
        used, self._cpu_s = self._cpu_s, 0.0  # the last reading before it exited
        self.child.stop()
        errors = [line for line in self.child.lines if line.startswith("quad-gcs:")]
        error = errors[-1] if errors else f"quad-gcs exited with {code}"
        if code == 0:
            self._end(True, "")
        elif "arming refused" in error and self.tries < ARM_TRIES:
            self.child = None
            self.retry_at = time.monotonic() + 5.0
        else:
            self._end(False, error)
        return used

    def _end(self, completed: bool, error: str) -> None:
        self.done = True
        self.result.completed = completed
        self.result.error = error
        self.result.flight_wall_s = time.monotonic() - self.started

    def close(self) -> float:
        """Stop quad-gcs if it still runs (safe to call again); the CPU seconds it used."""
        if self.child is None or self.child.returncode is not None:
            return 0.0
        used = _cpu_s(self.child)
        self.child.stop(timeout_s=5.0)
        return used


def _rates(text: str) -> list[float]:
    try:
        rates = [float(r) for r in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a list of rates") from None
    if not rates or not all(r > 0 for r in rates):
        raise argparse.ArgumentTypeError(f"{text!r}: rates must be positive")
    return rates


def step_rate(args: argparse.Namespace, imu_hz: float, out_dir: Path) -> tuple[int, list]:
    """Step through the vehicle counts at one IMU rate: (vehicles_max, rows)."""
    rows: list[StepResult] = []
    vehicles_max = 0
    for n in (int(s) for s in args.steps.split(",")):
        row = run_step(n, estimator=args.estimator, zenoh=args.zenoh, imu_hz=imu_hz,
                       out_dir=out_dir, budget_s=args.step_budget)  # fmt: skip
        if not row.reason:
            failed = [v for v in row.per_vehicle if not v.completed]
            lagging = [v for v in row.per_vehicle if not v.max_lag_s <= args.lag_limit]
            if failed:
                row.reason = f"vehicle {failed[0].sysid}: {failed[0].error}"
            elif lagging:
                row.reason = f"vehicle {lagging[0].sysid} fell {lagging[0].max_lag_s:.2f} s behind"
            elif args.zenoh and row.logs_written != n:
                row.reason = f"{row.logs_written} flight logs for {n} vehicles"
        row.passed = not row.reason
        rows.append(row)
        sim, comp, gcs = (row.cpu_by_role.get(r, 0.0) for r in ("sim", "companion", "gcs"))
        print(f"{imu_hz:>4g} {n:>3} {row.completed:>2}/{n:<2} {row.max_lag_s:>9.2f} "
              f"{row.final_lag_s:>7.2f} {sim:>5.3f} {comp:>5.3f} {gcs:>5.3f} "
              f"{row.load_avg_1min:>5.2f} {row.wall_s:>7.1f}  "
              f"{'ok' if row.passed else row.reason}", flush=True)  # fmt: skip
        if not row.passed:
            break
        vehicles_max = n
    return vehicles_max, rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", default="1,2,4,6,8,10,12,14,16",
                        help="vehicle counts to try, in order (default 1,2,4,...,16)")  # fmt: skip
    parser.add_argument("--imu-hz", type=_rates, default=[250.0], metavar="HZ[,HZ...]",
                        help="IMU rates, each stepped through the counts (default 250, the "
                        "product's; the report's is 50)")  # fmt: skip
    parser.add_argument("--estimator", default=DEFAULT_ESTIMATOR,
                        help=f"the companions' (default {DEFAULT_ESTIMATOR}, theirs)")  # fmt: skip
    parser.add_argument("--lag-limit", type=float, default=1.0, metavar="S")
    parser.add_argument("--step-budget", type=float, default=STEP_BUDGET_S, metavar="S",
                        help="wall seconds a step may take; past it the step fails and "
                        f"everything it started stopped (default {STEP_BUDGET_S:g})")  # fmt: skip
    parser.add_argument("--zenoh", action="store_true", help="telemetry on, and recorded")
    parser.add_argument("--out", type=Path, default=None, help="logs (default a temp dir)")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE")
    args = parser.parse_args(argv)
    for signum in STOP_SIGNALS:
        signal.signal(signum, _stop_signal)  # the finally clauses stop every process
    out_dir = args.out or Path(tempfile.mkdtemp(prefix="fleet_"))
    out_dir.mkdir(parents=True, exist_ok=True)
    print(f"{'IMU':>4} {'N':>3} {'done':>5} {'max lag s':>9} {'end lag':>7} {'sim':>5} "
          f"{'comp':>5} {'gcs':>5} {'load':>5} {'wall s':>7}  result")  # fmt: skip
    by_rate = {}
    for imu_hz in args.imu_hz:
        try:
            vehicles_max, rows = step_rate(args, imu_hz, out_dir)
        except Stopped as stop:
            print(f"bench/fleet.py: stopped by {stop}; every process it started is stopped",
                  file=sys.stderr, flush=True)  # fmt: skip
            return 130
        by_rate[imu_hz] = (vehicles_max, rows)
        print(f"vehicles_max {vehicles_max} at IMU {imu_hz:g} Hz (lag limit {args.lag_limit:g} s, "
              f"estimator {args.estimator}, zenoh {'on' if args.zenoh else 'off'}, "
              f"{os.cpu_count()} CPUs; logs in {out_dir})", flush=True)  # fmt: skip
    if args.json is not None:
        first = args.imu_hz[0]
        document = {
            "vehicles_max": by_rate[first][0],  # at the first rate given (default 250 Hz)
            "imu_hz": first,
            "vehicles_max_by_imu_hz": {f"{hz:g}": vmax for hz, (vmax, _) in by_rate.items()},
            "lag_limit_s": args.lag_limit,
            "estimator": args.estimator,
            "zenoh": args.zenoh,
            "cpus": os.cpu_count(),
            "steps": [asdict(row) for _, rows in by_rate.values() for row in rows],
        }
        args.json.write_text(json.dumps(document, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
