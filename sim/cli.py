"""`quad-sim`: the simulated quad-rotor as a MAVLink HIL process."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from zenoh import ZError

from core.bus import add_zenoh_arguments
from core.version import add_version_option
from sim.environment import WindConfig
from sim.link import LinkConfig, SimLink
from sim.sensors import GPS_PROFILES, IMU_PROFILES
from sim.vehicle import HOME_UCC, Faults, Vehicle, VehicleConfig, Window


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _home(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON,ALT") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and -500 <= alt <= 9000):
        raise argparse.ArgumentTypeError(f"{text!r}: latitude, longitude or altitude out of range")
    return lat, lon, alt


def _udpin(text: str) -> tuple[str, int]:
    scheme, _, rest = text.partition(":")
    host, _, port = rest.rpartition(":")
    if scheme != "udpin" or not host or not port.isdigit() or int(port) > 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: expected udpin:HOST:PORT")
    return host, int(port)


def _wrap(parse):
    def f(text):
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    f.__name__ = parse.__qualname__
    return f


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="quad-sim",
        description="Simulated quad-rotor (6-DOF physics, motors, sensors, GPS, sonar) "
        "speaking MAVLink HIL like a PX4 simulator. It listens on a UDP port; the flight "
        "stack sends to it first, then gets HIL_SENSOR, HIL_GPS, DISTANCE_SENSOR and "
        "HIL_STATE_QUATERNION (truth) and answers with HIL_ACTUATOR_CONTROLS.",
    )
    add_version_option(p)
    p.add_argument(
        "--link",
        type=_udpin,
        default=("127.0.0.1", 4560),
        metavar="udpin:HOST:PORT",
        help="address to listen on (default udpin:127.0.0.1:4560; port 0 picks a free one)",
    )
    p.add_argument(
        "--home",
        type=_home,
        default=HOME_UCC,
        metavar="LAT,LON,ALT",
        help="home on the ground, degrees and metres above sea level "
        "(default University College Cork: 51.8935,-8.4920,20)",
    )
    p.add_argument(
        "--sensor-profile",
        choices=sorted(IMU_PROFILES),
        default="seed",
        help="IMU, magnetometer, barometer and sonar figures (default seed: the report's; "
        "modern: a present-day set; real: modern as a real vehicle has it, fitted to a real "
        "PX4 hover, docs/SITL.md)",
    )
    p.add_argument(
        "--gps-profile",
        choices=sorted(GPS_PROFILES),
        default="seed",
        help="seed: PMB-648-like 1 Hz, about 12 m; modern: 10 Hz, about 1.5 m; real: "
        "modern 100-200 ms late, 0.1 m/s velocity noise, accuracy that changes",
    )
    p.add_argument("--imu-hz", type=_positive, default=250.0, help="HIL_SENSOR rate (default 250)")
    p.add_argument(
        "--physics-hz", type=_positive, default=500.0, help="RK4 rate, at least 400 (default 500)"
    )
    p.add_argument(
        "--truth-hz", type=_positive, default=50.0, help="HIL_STATE_QUATERNION rate (default 50)"
    )
    p.add_argument("--seed", type=int, default=0, help="random seed: same seed, same run")
    p.add_argument("--no-noise", action="store_true", help="ideal sensors")
    clock = p.add_mutually_exclusive_group()
    clock.add_argument(
        "--lockstep",
        action="store_true",
        default=True,
        help="step once per actuator message (default)",
    )
    clock.add_argument(
        "--speed",
        type=_positive,
        default=None,
        metavar="X",
        help="run in real time times X instead of lockstep",
    )
    p.add_argument(
        "--wind",
        type=_wrap(WindConfig.parse),
        default=None,
        metavar="N,E[,D][:SIGMA[:TAU]]",
        help="steady wind m/s with gusts (default none)",
    )
    for name, helptext in [
        ("--gps-loss", "GPS reports no fix"),
        ("--gps-glitch", "GPS position jumps 50 m north"),
        ("--sensor-freeze", "IMU, magnetometer and barometer repeat their last values"),
        ("--link-drop", "nothing is sent or received"),
        ("--gust", "an extra 5 m/s east wind"),
    ]:
        p.add_argument(
            name,
            type=_wrap(Window.parse),
            action="append",
            default=[],
            metavar="START:END",
            help=f"fault window, simulated seconds: {helptext}",
        )
    p.add_argument(
        "--duration", type=_positive, default=None, help="stop after S simulated seconds"
    )
    p.add_argument(
        "--mag-calibration",
        type=Path,
        default=None,
        metavar="FILE",
        help="write compass-calibration data (the vehicle turned by hand through 600 "
        "attitudes) to FILE as CSV and exit",
    )
    add_zenoh_arguments(p, publishes="sensors or truth")
    return p  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    faults = Faults(
        gps_loss=tuple(args.gps_loss),
        gps_glitch=tuple(args.gps_glitch),
        sensor_freeze=tuple(args.sensor_freeze),
        gust=tuple(args.gust),
    )
    try:
        vehicle = Vehicle(
            VehicleConfig(
                seed=args.seed,
                sensor_profile=args.sensor_profile,
                gps_profile=args.gps_profile,
                imu_hz=args.imu_hz,
                physics_hz=args.physics_hz,
                home=args.home,
                wind=args.wind,
                faults=faults,
                noise=not args.no_noise,
            )
        )
        if args.mag_calibration is not None:
            from sim.calibration import turn_by_hand, write_csv

            write_csv(args.mag_calibration, turn_by_hand(vehicle.config))
            print(f"quad-sim: compass calibration data written to {args.mag_calibration}")
            return 0
        link_cfg = LinkConfig(
            bind=args.link,
            lockstep=args.speed is None,
            speed=args.speed or 1.0,
            truth_hz=args.truth_hz,
            link_drop=tuple(args.link_drop),
        )
        telemetry = None
        if not args.no_zenoh:
            from sim.telemetry import SimTelemetry

            telemetry = SimTelemetry(
                args.vehicle_id,
                connect=args.zenoh_connect,
                listen=args.zenoh_listen,
                mode=args.zenoh_mode,
                seed=args.seed,
                truth_every=max(1, round(args.imu_hz / args.truth_hz)),
            )
        link = SimLink(
            vehicle,
            link_cfg,
            on_step=telemetry,
            on_idle=telemetry.flush if telemetry is not None else None,
        )
    except (ValueError, OSError, ZError) as exc:  # ZError: say, a client with no router up
        print(f"quad-sim: error: {exc}", file=sys.stderr)
        return 2

    def _stop(signum, frame):
        link.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    clock = "lockstep" if link_cfg.lockstep else f"real time x{link_cfg.speed:g}"
    print(f"quad-sim: listening on udpin:{args.link[0]}:{link.port} ({clock}, "
          f"IMU {args.imu_hz:g} Hz, seed {args.seed})", flush=True)  # fmt: skip
    try:
        link.run(args.duration)
    finally:
        link.close()
        if telemetry is not None:
            telemetry.close()
        rejected = ", ".join(f"{k}: {v}" for k, v in link.rejected.items()) or "none"
        print(f"quad-sim: stopped at t={vehicle.time_s:.2f}s after {vehicle.step_count} steps; "
              f"hard landings {len(vehicle.hard_landings)}; rejected input: {rejected}",
              flush=True)  # fmt: skip
        n, e, d = vehicle.truth.pos_ned_m
        print(f"quad-sim: final true position NED {n!r} {e!r} {d!r} m", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
