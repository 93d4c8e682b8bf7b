"""Fuzzing the input paths: the companion's ground-station server, the simulator's HIL
input and the mission file parsers take random bytes, random well-formed MAVLink frames
(pymavlink's encoders, random field values) and mutated valid files.

Properties: nothing raises out of them (a parser raises only MissionFileError); nothing
rejected changes state (the mission, the parameters, the mode and arming, the
simulator's motor command); on a signed link nothing unsigned or wrongly signed changes
anything at all. The number of cases is bounded for CI (well under 30 s in all).
"""

from __future__ import annotations

import math
import select
import socket
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mavlink_strategies import datagrams, flipped, frames

from core.errors import MissionFileError
from core.mission.files import check_mission, parse_mission
from core.mission.plan import check_items
from core.signing import KEY_BYTES, SigningKey
from sim.link import LinkConfig, SimLink
from sim.vehicle import Vehicle, VehicleConfig

MISSIONS = Path(__file__).resolve().parents[1] / "data" / "missions"
KEY = SigningKey(bytes(range(KEY_BYTES)))
WRONG_KEY = SigningKey(bytes(KEY_BYTES))
CASES = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,  # the same cases on every run: a CI failure is reproducible
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
REJECTIONS = (
    "malformed",
    "signing_rejected",
    "unknown_messages",
    "other_system",
    "other_component",
    "unhandled",
    "commands_refused",
    "mission_rejected",
    "params_rejected",
    "params_unknown",
)


class Sender:
    """A UDP socket on loopback that delivers a datagram before returning."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))

    def deliver(self, data: bytes, to: tuple[str, int], listener: socket.socket) -> bool:
        if not data:
            return False
        self.sock.sendto(data, to)
        return bool(select.select([listener], [], [], 1.0)[0])

    def close(self) -> None:
        self.sock.close()


# -------------------------------------------------------- the companion's server
def _service(signed: bool):
    from companion.service import CompanionService, ServiceConfig

    config = ServiceConfig(
        sim_url="udpout:127.0.0.1:9",  # never answered: only the ground-station side runs
        gcs_urls=["udpin:127.0.0.1:0"],
        signing_key=KEY if signed else None,
    )
    return CompanionService(config, log=lambda text: None)


def _state(service) -> tuple:
    ap = service.autopilot
    params = {name: service.params[name] for name in service.params.names()}
    return (tuple(ap.items), params, ap.s.mode, ap.s.armed, ap.home, ap.mission_seq)


def _check_params_in_bounds(service) -> None:
    store = service.params
    for name in store.names():
        spec, value = store.spec(name), store[name]
        assert math.isfinite(value) and spec.min <= value <= spec.max, (name, value)


@pytest.fixture(scope="module")
def unsigned_service():
    service = _service(signed=False)
    yield service
    service.close()


@pytest.fixture(scope="module")
def signed_service():
    service = _service(signed=True)
    yield service
    service.close()


@pytest.fixture(scope="module")
def sender():
    s = Sender()
    yield s
    s.close()


def _feed(service, sender: Sender, data: bytes, now_s: float) -> None:
    gcs = service.gcs
    if sender.deliver(data, gcs.local_addresses[0], gcs.sockets[0]):
        gcs.poll(now_s)  # raises nothing, or the test fails here
    gcs.tick(now_s)


@CASES
@given(data=datagrams(), start=st.floats(0, 1e6))
def test_ground_station_input_never_raises_and_rejected_input_changes_nothing(
    unsigned_service, sender, data, start
):
    service, stats = unsigned_service, unsigned_service.gcs.stats
    before_state, before = _state(service), {name: stats[name] for name in REJECTIONS}
    handled_before = stats["rx_messages"]
    _feed(service, sender, data, start)
    rejected = any(stats[name] > before[name] for name in REJECTIONS)
    if rejected and stats["rx_messages"] - handled_before <= 1:
        assert _state(service) == before_state
    assert stats["handler_errors"] == 0, service.gcs.last_error
    _check_params_in_bounds(service)
    ap = service.autopilot
    assert check_items(list(ap.items), ap.limits(), ap.home)[0] == 0  # the mission stays valid


@CASES
@given(
    data=st.one_of(datagrams(), datagrams(key=WRONG_KEY), flipped(frames(key=KEY))),
    start=st.floats(0, 1e6),
)
def test_on_a_signed_link_unsigned_or_wrongly_signed_input_changes_nothing(
    signed_service, sender, data, start
):
    service = signed_service
    before = _state(service)
    commands = service.gcs.stats["commands"]
    _feed(service, sender, data, start)
    assert _state(service) == before
    assert service.gcs.stats["commands"] == commands
    assert service.gcs.mission.upload is None
    assert service.gcs.stats["handler_errors"] == 0, service.gcs.last_error


# ------------------------------------------------------------------- the simulator
@pytest.fixture(scope="module")
def sim_link():
    vehicle = Vehicle(VehicleConfig(seed=0))
    link = SimLink(vehicle, LinkConfig(bind=("127.0.0.1", 0)), log=lambda text: None)
    yield link
    link.close()


@CASES
@given(data=datagrams())
def test_simulator_input_never_raises_and_rejected_input_keeps_the_motor_command(
    sim_link, sender, data
):
    link = sim_link
    before = (link.pulse_ms, link.answers)
    rejected_before = sum(link.rejected.values())
    actuators_before = link.received["HIL_ACTUATOR_CONTROLS"]
    if sender.deliver(data, ("127.0.0.1", link.port), link.sock):
        link.poll(0.0)
    if sum(link.rejected.values()) > rejected_before:
        if link.received["HIL_ACTUATOR_CONTROLS"] - actuators_before <= 1:
            assert (link.pulse_ms, link.answers) == before
    if (link.pulse_ms, link.answers) != before:
        assert link.received["HIL_ACTUATOR_CONTROLS"] > actuators_before
    if link.pulse_ms is not None:
        p = link.vehicle.params
        assert all(p.pulse_min_ms <= ms <= p.pulse_max_ms for ms in link.pulse_ms)


# --------------------------------------------------------------- mission parsers
VALID = {path.name: path.read_text(encoding="utf-8") for path in sorted(MISSIONS.iterdir())}
FORMAT_OF = {".waypoints": "wpl", ".plan": "plan", ".csv": "csv"}
WEIRD_NUMBERS = ["nan", "NaN", "inf", "-inf", "1e400", "-0", "0x10", "1_000", "", " ", "9" * 40]


@st.composite
def mutated_text(draw) -> tuple[str, str]:
    name = draw(st.sampled_from(sorted(VALID)))
    text = VALID[name]
    for _ in range(draw(st.integers(1, 5))):
        op = draw(st.sampled_from(["replace", "delete", "insert", "number", "line"]))
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 12)))
        if op == "replace":
            text = text[:i] + draw(st.text(max_size=6)) + text[j:]
        elif op == "delete":
            text = text[:i] + text[j:]
        elif op == "insert":
            text = (
                text[:i]
                + draw(st.sampled_from(["\t", ",", "\n", '"', "{", "]", "\x00"]))
                + text[i:]
            )
        elif op == "number":
            text = text[:i] + draw(st.sampled_from(WEIRD_NUMBERS)) + text[j:]
        else:
            lines = text.splitlines(keepends=True)
            if lines:
                k = draw(st.integers(0, len(lines) - 1))
                lines.insert(draw(st.integers(0, len(lines))), lines.pop(k))
                text = "".join(lines)
    return text, FORMAT_OF[Path(name).suffix]


def _parse_only_mission_file_errors(text: str, fmt: str | None) -> None:
    try:
        mission = parse_mission(text, fmt=fmt)
    except MissionFileError:
        return
    try:
        check_mission(mission)
    except MissionFileError:
        return


@CASES
@given(text=st.text(max_size=400), fmt=st.sampled_from(["wpl", "plan", "csv", None]))
def test_mission_parsers_raise_only_mission_file_errors_on_random_text(text, fmt):
    _parse_only_mission_file_errors(text, fmt)


@CASES
@given(case=mutated_text(), force=st.booleans())
def test_mission_parsers_raise_only_mission_file_errors_on_mutated_files(case, force):
    text, fmt = case
    _parse_only_mission_file_errors(text, fmt if force else None)


@pytest.mark.parametrize("name", sorted(VALID))
def test_the_unmutated_files_parse(name):
    parse_mission(VALID[name], fmt=FORMAT_OF[Path(name).suffix])
