"""`quad-companion`: the flight stack as a MAVLink autopilot process."""

from __future__ import annotations

import argparse
import signal
import sys
from collections import Counter
from pathlib import Path

from companion.attitude import DEFAULT_ESTIMATOR, ESTIMATORS
from companion.gps_kf import RECEIVERS
from core.bus import add_zenoh_arguments
from core.version import add_version_option


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="quad-companion",
        description="The companion flight stack: attitude estimator, GPS Kalman filter, "
        "waypoint and attitude controllers, and a MAVLink autopilot (system 1, component 1, "
        "ArduCopter-style identity and mode numbers) for ground stations such as quad-gcs, "
        "MAVProxy and MAVSDK. Its clock is the simulator's sensor time stamps.",
    )
    add_version_option(p)
    p.add_argument(
        "--sim",
        default="udpout:127.0.0.1:4560",
        metavar="udpout:HOST:PORT",
        help="the simulator's HIL link (default udpout:127.0.0.1:4560)",
    )
    p.add_argument(
        "--gcs",
        action="append",
        default=None,
        metavar="URL",
        help="ground-station endpoint, repeatable: udpin:HOST:PORT listens and "
        "answers whoever talks, udpout:HOST:PORT sends to a listening ground "
        "station (default udpout:127.0.0.1:14550 and udpout:127.0.0.1:14540, as PX4)",
    )
    p.add_argument(
        "--estimator",
        choices=sorted(ESTIMATORS),
        default=DEFAULT_ESTIMATOR,
        help=f"attitude estimator (default {DEFAULT_ESTIMATOR})",
    )
    p.add_argument(
        "--gps-profile",
        choices=sorted(RECEIVERS),
        default="seed",
        help="the GPS receiver the position filter is tuned for (default seed)",
    )
    p.add_argument(
        "--declination",
        type=float,
        default=0.0,
        metavar="DEG",
        help="magnetic declination at home, degrees east (Cork: -2.6)",
    )
    p.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="FILE",
        help="parameter file: loaded at start, saved on every change (JSON)",
    )
    p.add_argument(
        "--key",
        type=Path,
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing key (32 bytes, quad-gcs key new FILE): sign every "
        "ground-station link and accept only commands, missions and parameters signed "
        "with it (docs/SIGNING.md)",
    )
    p.add_argument(
        "--unsigned-link",
        action="append",
        default=[],
        metavar="URL",
        help="with --key: leave this --gcs endpoint unsigned, e.g. a loopback MAVSDK link "
        "(MAVSDK cannot sign); repeatable, each must be one of the --gcs URLs",
    )
    p.add_argument("--sysid", type=int, default=1, help="MAVLink system id (default 1)")
    p.add_argument(
        "--lockstep-per-sample",
        action="store_true",
        help="answer the simulator at every sensor sample (it then waits at every step); "
        "by default only the control steps are answered, the control period announced to "
        "the simulator, which streams the samples between (the same flight, fewer round trips)",
    )
    p.add_argument(
        "--param-encoding",
        choices=("cast", "bytewise"),
        default="cast",
        help="how integer parameters travel, declared in AUTOPILOT_VERSION: cast (ArduPilot's, "
        "the integer's float; default) or bytewise (PX4's, the integer's bytes)",
    )
    add_zenoh_arguments(p, publishes="internal telemetry")
    p.add_argument(
        "--mission",
        type=Path,
        default=None,
        metavar="FILE",
        help="a mission file (QGC WPL, .plan or CSV) to load at start",
    )
    p.add_argument(
        "--autostart",
        type=float,
        default=None,
        metavar="T",
        help="arm and fly the loaded mission at sensor time T s (repeatable runs)",
    )
    p.add_argument(
        "--calibrate-mag",
        type=Path,
        default=None,
        metavar="CSV",
        help="fit the compass hard-iron offset to readings taken while the vehicle was turned "
        "through many attitudes (quad-sim --mag-calibration writes them), store it in "
        "--params FILE as COMPASS_OFS_X/Y/Z (mGauss, as ArduCopter's), and exit",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds of sensor time",
    )
    return p  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not 1 <= args.sysid <= 255:
        print(f"quad-companion: error: --sysid {args.sysid} not in 1..255", file=sys.stderr)
        return 2
    if args.autostart is not None and args.mission is None:
        print("quad-companion: error: --autostart needs --mission", file=sys.stderr)
        return 2
    if args.calibrate_mag is not None:
        return _calibrate_mag(args.calibrate_mag, args.params)
    from zenoh import ZError

    from companion.service import CompanionService, ServiceConfig
    from companion.telemetry import make_telemetry

    signing_key = None
    if args.key is not None:
        from core.signing import read_key_file

        try:
            signing_key = read_key_file(args.key)
        except ValueError as exc:
            print(f"quad-companion: error: {exc}", file=sys.stderr)
            return 2
    config = ServiceConfig(
        sim_url=args.sim,
        gcs_urls=args.gcs or ["udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540"],
        estimator=args.estimator,
        gps_profile=args.gps_profile,
        params_file=args.params,
        vehicle_id=args.vehicle_id,
        system_id=args.sysid,
        declination_deg=args.declination,
        mission_file=args.mission,
        autostart_s=args.autostart,
        signing_key=signing_key,
        unsigned_urls=tuple(args.unsigned_link),
        lockstep_per_sample=args.lockstep_per_sample,
        param_encoding=args.param_encoding,
    )
    try:
        if not args.no_zenoh:
            config.telemetry = make_telemetry(args.vehicle_id, connect=args.zenoh_connect,
                                              listen=args.zenoh_listen,
                                              mode=args.zenoh_mode)  # fmt: skip
        service = CompanionService(config, log=lambda t: print(t, file=sys.stderr, flush=True))
    except (ValueError, OSError, ZError) as exc:  # ZError: say, a client with no router up
        print(f"quad-companion: error: {exc}", file=sys.stderr)
        return 2

    def _stop(signum, frame):
        service.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    endpoints = ", ".join(
        f"{url} (local {host}:{port})"
        for url, (host, port) in zip(config.gcs_urls, service.gcs.local_addresses, strict=True)
    )
    print(f"quad-companion: vehicle link {args.sim}; ground station {endpoints}; "
          f"estimator {args.estimator}", flush=True)  # fmt: skip
    if signing_key is not None:
        signed = [u for u, s in zip(config.gcs_urls, service.signing, strict=True) if s]
        print(f"quad-companion: signing with key {signing_key.fingerprint} on "
              f"{', '.join(signed) or 'no link'}; unsigned: "
              f"{', '.join(config.unsigned_urls) or 'none'}", flush=True)  # fmt: skip
    try:
        service.run(args.duration)
    finally:
        service.close()
        if config.telemetry is not None:
            config.telemetry.close()
        pl = service.pipeline
        print(f"quad-companion: stopped at t={pl.time_s:.2f}s after {service.samples} samples; "
              f"rejected {dict(pl.rejected) or 'none'}", flush=True)  # fmt: skip
        if signing_key is not None:
            counts = sum((s.rejected for s in service.signing if s), Counter())
            print(f"quad-companion: signing rejected {sum(counts.values())} frames "
                  f"({', '.join(f'{r} {n}' for r, n in counts.items() if n) or 'none'})",
                  flush=True)  # fmt: skip
    return 0


def _calibrate_mag(csv_path: Path, params_path: Path | None) -> int:
    import numpy as np

    from companion.attitude.calibration import mag_hard_iron
    from companion.autopilot import PARAMS
    from companion.autopilot.param_upgrade import upgrade_v1
    from companion.params import ParamStore

    try:
        mag = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
        fit = mag_hard_iron(mag)
    except (OSError, ValueError) as exc:
        print(f"quad-companion: error: {csv_path}: {exc}", file=sys.stderr)
        return 2
    x, y, z = fit.offset
    print(f"quad-companion: hard-iron offset {x:.4f}, {y:.4f}, {z:.4f} gauss; field "
          f"{fit.field_strength:.4f} gauss, fit residual {fit.rms_residual:.4f} gauss")  # fmt: skip
    if params_path is not None:
        store = ParamStore(path=params_path, upgrade=upgrade_v1)
        for axis, gauss in zip("XYZ", fit.offset, strict=True):
            name = f"COMPASS_OFS_{axis}"  # ArduCopter's, in mGauss
            store.add(PARAMS[name])
            store.set(name, gauss * 1000.0)
        print(f"quad-companion: saved to {params_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
