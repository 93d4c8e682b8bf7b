"""A synthetic telemetry source: valid messages for every topic, published at a rate.

For tests, benchmarks and trying the tools without a simulator:
``python -m logs.synthetic --connect tcp/127.0.0.1:7447 --vehicle demo --rate 500 --duration 10``.
Message ``i`` of a topic has ``time_us = i * period``, so a reader can tell exactly which
messages are missing. The values are smooth functions of time, not a physical flight.
"""

import argparse
import json
import math
import sys
import time
from typing import Any

from core import bus, schemas

SENSOR_TOPICS = ("sensors/imu", "sensors/gps", "sensors/sonar", "sensors/baro")
# A MAVLink 2 HEARTBEAT from system 1, component 1 (quad-rotor, ArduPilot, standby), as
# pymavlink packs heartbeat_encode(2, 3, 1, 0, 3) with sequence 0.
_HEARTBEAT_FRAME = bytes.fromhex("fd090000000101000000000000000203010303f447")


def synthetic_payload(topic: str, t_s: float) -> dict[str, Any]:
    """A valid payload of ``topic`` at time ``t_s``: a slow circle at 10 m altitude."""
    yaw = 0.1 * t_s
    north, east, down = 5 * math.cos(yaw), 5 * math.sin(yaw), -10.0
    vel = [-0.5 * math.sin(yaw), 0.5 * math.cos(yaw), 0.0]
    half = yaw / 2
    quat = [math.cos(half), 0.0, 0.0, math.sin(half)]
    lat, lon, alt = 47.397742 + north / 111_200, 8.545594 + east / 75_300, 488.0 - down
    euler = [0.0, 0.0, math.degrees(yaw) % 360 - 180]
    if topic == "sensors/imu":
        return {"gyro_rad_s": [0.0, 0.0, 0.1], "accel_mps2": [0.0, 0.05, -9.81]}
    if topic == "sensors/gps":
        return {
            "fix_type": 3,
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_msl_m": alt,
            "vel_ned_mps": vel,
            "eph_m": 1.5,
            "epv_m": 3.0,
            "satellites_visible": 10,
        }
    if topic == "sensors/sonar":
        return {"distance_m": None}
    if topic == "sensors/baro":
        return {"pressure_hpa": 955.0, "pressure_alt_m": alt, "temperature_degc": 15.0}
    if topic == "truth":
        return {
            "pos_ned_m": [north, east, down],
            "vel_ned_mps": vel,
            "quat_wxyz": quat,
            "rates_rad_s": [0.0, 0.0, 0.1],
            "euler_deg": euler,
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_msl_m": alt,
        }
    if topic == "estimate/attitude":
        return {
            "estimator": "synthetic",
            "quat_wxyz": quat,
            "euler_deg": euler,
            "rates_rad_s": [0.0, 0.0, 0.1],
            "gyro_bias_rad_s": [0.001, -0.002, 0.0],
            "covariance_diag": [1e-4, 1e-4, 1e-3],
        }
    if topic == "estimate/position":
        return {
            "pos_ned_m": [north, east, down],
            "vel_ned_mps": vel,
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_msl_m": alt,
            "covariance_diag": [0.5, 0.6, 1.2, 0.01, 0.01, 0.02],
            "position_valid": True,
            "innovation": [0.1, -0.2, 0.05, 0.0, 0.01, 0.0],
        }
    if topic == "reference/attitude":
        return {"kind": "autopilot estimate", "source": "synthetic", "quat_wxyz": quat,
                "euler_deg": euler}  # fmt: skip
    if topic == "reference/position":
        return {"kind": "ground truth", "source": "synthetic", "pos_ned_m": [north, east, down],
                "vel_ned_mps": vel, "lat_deg": lat, "lon_deg": lon, "alt_msl_m": alt}  # fmt: skip
    if topic == "setpoint":
        return {
            "pos_ned_m": [north, east, down],
            "vel_ned_mps": vel,
            "euler_deg": None,
            "thrust_n": 22.2,
        }
    if topic == "actuators":
        return {"pulse_ms": [1.70, 1.71, 1.70, 1.69]}
    if topic == "mode":
        return {"mode": "AUTO", "armed": True, "landed": False}
    if topic == "event":
        return {
            "severity": "info",
            "text": f"synthetic event at {t_s:.1f} s",
            "source": "synthetic",
        }
    if topic == "mavlink":
        return bus.mavlink_frame_payload(
            frame=_HEARTBEAT_FRAME,
            direction="tx",
            link="udp:127.0.0.1:14550",
            msg_name="HEARTBEAT",
        )
    if topic == "meta":
        return {
            "source": "synthetic",
            "software_version": "0",
            "estimator": "synthetic",
            "seed": 1,
            "parameters": {"mass_kg": 2.26, "arm_m": 0.338},
        }
    raise ValueError(f"no synthetic payload for topic {topic!r}")


def publish(
    publisher: bus.TelemetryPublisher,
    *,
    topics: tuple[str, ...],
    rate_hz: float,
    count: int,
) -> int:
    """Publish ``meta`` once (if among ``topics``), then ``count`` rounds of one message per
    other topic at ``rate_hz`` rounds per second (flat out if 0); returns messages put."""
    period_us = int(1e6 / rate_hz) if rate_hz > 0 else 1000
    sent = 0
    if "meta" in topics:
        publisher.publish("meta", synthetic_payload("meta", 0.0), time_us=0)
        sent += 1
    round_topics = [t for t in topics if t != "meta"]
    start = time.perf_counter()
    for i in range(count):
        time_us = i * period_us
        for topic in round_topics:
            publisher.publish(topic, synthetic_payload(topic, time_us / 1e6), time_us=time_us)
            sent += 1
        if rate_hz > 0:
            delay = start + (i + 1) / rate_hz - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    return sent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m logs.synthetic", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--connect", nargs="*", default=[], metavar="EP")
    parser.add_argument("--listen", nargs="*", default=None, metavar="EP")
    parser.add_argument("--vehicle", default="demo")
    parser.add_argument("--topics", default="all", help="comma-separated topics, or 'all'")
    parser.add_argument("--rate", type=float, default=100.0, help="rounds per second (0: flat out)")
    parser.add_argument("--count", type=int, default=1000, help="rounds (one message per topic)")
    parser.add_argument("--block", action="store_true", help="congestion control BLOCK, not DROP")
    parser.add_argument("--hold", type=float, default=0.0, metavar="S",
                        help="hold messages up to S s and put them together (the flight "
                        "loops hold 0.02)")  # fmt: skip
    parser.add_argument("--wait-subscriber", type=float, default=10.0, metavar="S")
    args = parser.parse_args(argv)
    topics = tuple(schemas.TOPICS) if args.topics == "all" else tuple(args.topics.split(","))
    for topic in topics:
        schemas.schema_for(topic)
    session = bus.open_session(connect=args.connect, listen=args.listen)
    try:
        publisher = bus.TelemetryPublisher(
            session, args.vehicle, block=args.block, hold_s=args.hold
        )
        deadline = time.monotonic() + args.wait_subscriber
        while not all(publisher.has_subscribers(t) for t in topics):
            if time.monotonic() > deadline:
                print(f"no subscriber within {args.wait_subscriber} s", file=sys.stderr)
                return 1
            time.sleep(0.02)
        start = time.perf_counter()
        cpu_start_s = time.process_time()
        sent = publish(publisher, topics=topics, rate_hz=args.rate, count=args.count)
        publisher.flush()
        elapsed_s = time.perf_counter() - start
        cpu_s = time.process_time() - cpu_start_s
        print(json.dumps({"published": sent, "elapsed_s": elapsed_s, "cpu_s": cpu_s}), flush=True)
        time.sleep(1.0)  # closing drops what is still queued for the network
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
