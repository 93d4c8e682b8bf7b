"""Coverage-guided fuzzing (atheris, libFuzzer) of the input paths that
tests/fuzz/test_fuzz_inputs.py fuzzes with hypothesis: the mission file parsers, the
companion's ground-station server and the simulator's HIL input.

Each input picks a target with its first byte. Mission targets read the rest as text
and may raise only MissionFileError. MAVLink targets read the rest either as raw bytes
or as a message (class and field values taken from the input), packed by pymavlink,
sent over loopback UDP and handled by the real server or simulator; nothing may raise,
the server may count no handler error, and a datagram that was rejected may change
neither the mission, the parameters, the mode and arming, nor the motor command.

    python tests/fuzz_atheris.py -runs=20000 -max_len=600 -seed=1
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import struct
import sys

import atheris
import numpy  # imported before the instrumentation: not worth instrumenting
import scipy  # noqa: F401
from pymavlink.dialects.v20 import common as mavlink

with atheris.instrument_imports(include=["gcs", "companion", "sim"]):
    from companion.service import CompanionService, ServiceConfig
    from core.errors import MissionFileError
    from core.mission.files import check_mission, parse_mission
    from sim.link import LinkConfig, SimLink
    from sim.vehicle import Vehicle, VehicleConfig

HANDLED = [
    mavlink.MAVLink_heartbeat_message,
    mavlink.MAVLink_command_long_message,
    mavlink.MAVLink_command_int_message,
    mavlink.MAVLink_set_mode_message,
    mavlink.MAVLink_mission_count_message,
    mavlink.MAVLink_mission_item_int_message,
    mavlink.MAVLink_mission_request_list_message,
    mavlink.MAVLink_mission_request_int_message,
    mavlink.MAVLink_mission_clear_all_message,
    mavlink.MAVLink_mission_set_current_message,
    mavlink.MAVLink_param_request_read_message,
    mavlink.MAVLink_param_set_message,
    mavlink.MAVLink_file_transfer_protocol_message,
    mavlink.MAVLink_timesync_message,
    mavlink.MAVLink_hil_actuator_controls_message,
]
INT_BITS = {"uint8_t": 8, "uint16_t": 16, "uint32_t": 32, "uint64_t": 64}
INT_BITS |= {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}
REJECTIONS = ("malformed", "signing_rejected", "other_system", "other_component",
              "unhandled", "commands_refused", "mission_rejected", "params_rejected",
              "params_unknown")  # fmt: skip


def _value(fdp, kind: str):
    if kind == "char":
        return fdp.ConsumeBytes(fdp.ConsumeIntInRange(0, 16))
    if kind in ("float", "double"):
        value = fdp.ConsumeRegularFloat() if fdp.ConsumeBool() else fdp.ConsumeFloat()
        if kind == "float":
            with numpy.errstate(over="ignore"):  # too large for float32: infinity
                return float(numpy.float32(value))
        return value
    bits = INT_BITS[kind]
    if kind.startswith("u"):
        return fdp.ConsumeIntInRange(0, 2**bits - 1)
    return fdp.ConsumeIntInRange(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)


def _frame(fdp) -> bytes:
    cls = HANDLED[fdp.ConsumeIntInRange(0, len(HANDLED) - 1)]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    values = []
    for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        if name == "target_system" and fdp.ConsumeBool():
            values.append(1)
        elif lengths[name] and kind != "char":
            values.append([_value(fdp, kind) for _ in range(lengths[name])])
        else:
            values.append(_value(fdp, kind))
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    try:
        return cls(*values).pack(mav)
    except (struct.error, OverflowError, ValueError):  # a field pymavlink cannot pack
        return b""


class Targets:
    def __init__(self) -> None:
        self.sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sender.bind(("127.0.0.1", 0))
        config = ServiceConfig(sim_url="udpout:127.0.0.1:9", gcs_urls=["udpin:127.0.0.1:0"])
        self.service = CompanionService(config, log=lambda text: None)
        vehicle = Vehicle(VehicleConfig(seed=0))
        self.sim = SimLink(vehicle, LinkConfig(bind=("127.0.0.1", 0)), log=lambda text: None)
        self.now_s = 0.0

    def deliver(self, data: bytes, to, listener) -> bool:
        if not data:
            return False
        self.sender.sendto(data, to)
        return bool(select.select([listener], [], [], 1.0)[0])

    def state(self) -> tuple:
        ap, store = self.service.autopilot, self.service.params
        params = tuple(store[name] for name in store.names())
        return (tuple(ap.items), params, ap.s.mode, ap.s.armed, ap.home)

    def server(self, data: bytes) -> None:
        gcs = self.service.gcs
        before, counts = self.state(), {name: gcs.stats[name] for name in REJECTIONS}
        handled = gcs.stats["rx_messages"]
        self.now_s += 0.05
        if self.deliver(data, gcs.local_addresses[0], gcs.sockets[0]):
            gcs.poll(self.now_s)
        gcs.tick(self.now_s)
        if gcs.stats["handler_errors"]:
            raise AssertionError(f"handler error: {gcs.last_error}")
        rejected = any(gcs.stats[name] > counts[name] for name in REJECTIONS)
        if rejected and gcs.stats["rx_messages"] - handled <= 1 and self.state() != before:
            raise AssertionError(f"rejected input changed the state: {data!r}")
        store = self.service.params
        for name in store.names():
            spec, value = store.spec(name), store[name]
            if not (math.isfinite(value) and spec.min <= value <= spec.max):
                raise AssertionError(f"parameter {name} = {value} out of bounds")

    def simulator(self, data: bytes) -> None:
        link = self.sim
        before, rejected = (link.pulse_ms, link.answers), sum(link.rejected.values())
        actuators = link.received["HIL_ACTUATOR_CONTROLS"]
        if self.deliver(data, ("127.0.0.1", link.port), link.sock):
            link.poll(0.0)
        if sum(link.rejected.values()) > rejected:
            if link.received["HIL_ACTUATOR_CONTROLS"] - actuators <= 1:
                if (link.pulse_ms, link.answers) != before:
                    raise AssertionError(f"rejected input changed the motor command: {data!r}")


def main() -> None:
    targets = Targets()
    formats = ("wpl", "plan", "csv", None)

    def one_input(data: bytes) -> None:
        fdp = atheris.FuzzedDataProvider(data)
        choice = fdp.ConsumeIntInRange(0, 5)
        if choice < 4:
            text = fdp.ConsumeUnicodeNoSurrogates(2000)
            with contextlib.suppress(MissionFileError):  # the only error allowed
                check_mission(parse_mission(text, fmt=formats[choice]))
            return
        datagram = _frame(fdp) if fdp.ConsumeBool() else fdp.ConsumeBytes(300)
        if choice == 4:
            targets.server(datagram)
        else:
            targets.simulator(datagram)

    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
