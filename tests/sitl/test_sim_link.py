"""The simulator process over real UDP on 127.0.0.1: lockstep, determinism, bad input."""

from __future__ import annotations

import contextlib
import math
import socket
import time

import pytest
from conftest import python_module

from sim.hil_client import HilClient

HOVER = (1.7 - 0.9) / 1.1  # hover pulse as a control fraction


def start_sim(spawn, *args: str, answer_period_us: int | None = None):
    proc = spawn(python_module("sim.cli", "--link", "udpin:127.0.0.1:0", *args))
    port = int(proc.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)").group(1))
    client = HilClient(("127.0.0.1", port), answer_period_us=answer_period_us)
    client.hello()
    return proc, client


def test_lockstep_n_actuator_messages_give_exactly_n_steps(spawn):
    proc, client = start_sim(spawn, "--seed", "1")
    sensors = client.lockstep(500, [HOVER] * 4)
    times = [m.time_usec for m in sensors]
    assert times == [k * 4000 for k in range(500)]  # 250 Hz, no step skipped or repeated
    # the simulator now waits for the answer to step 500 and does not move on
    msgs = client.receive(1.0)
    assert [m.time_usec for m in msgs if m.get_type() == "HIL_SENSOR"] == [500 * 4000]
    assert client.receive(0.1) == []
    client.close()
    proc.stop()
    assert "after 500 steps" in proc.output


def test_batched_lockstep_waits_only_at_the_announced_answer_period(spawn):
    proc, client = start_sim(spawn, "--seed", "1", answer_period_us=20_000)
    sensors = client.lockstep(500, [HOVER] * 4)  # answers steps 0, 5, ..., 495
    assert [m.time_usec for m in sensors] == [k * 4000 for k in range(500)]
    # steps 496..499 were streamed; the simulator now waits at step 500 (495's + 20 ms)
    msgs = client.receive(1.0)
    assert [m.time_usec for m in msgs if m.get_type() == "HIL_SENSOR"] == [500 * 4000]
    assert client.receive(0.1) == []
    client.close()
    proc.stop()
    assert "after 500 steps" in proc.output
    assert "answers every 20 ms of sensor time" in proc.output


def test_batched_lockstep_resumes_after_a_link_drop(spawn):
    # Nothing goes out or comes in from 1 s to 2 s; the first step after is waited for.
    proc, client = start_sim(spawn, "--link-drop", "1:2", answer_period_us=20_000)
    sensors = client.lockstep(500, [HOVER] * 4)
    times = [m.time_usec for m in sensors]
    assert times[:250] == [k * 4000 for k in range(250)]
    assert times[250] == 2_000_000 and times[-1] == 2_000_000 + 249 * 4000
    client.close()
    proc.stop()
    assert "no actuator answer" not in proc.output


def _fly_changing_controls(client: HilClient, steps: int, *, every: int) -> None:
    """Answer `steps` sensor steps with controls that change every `every` steps (as the
    companion's do at its control steps), each due sample answered (client's rule)."""
    n = 0
    while n < steps:
        for m in client.receive(keep=True):
            if m.get_type() != "HIL_SENSOR":
                continue
            k = m.time_usec // 4000
            controls = [HOVER + 0.05 * math.sin(0.7 * (k // every) + i) for i in range(4)]
            if client.due(m.time_usec):
                client.actuators(m.time_usec, controls)
            n += 1


def test_batched_and_per_sample_lockstep_fly_the_same_steps(spawn):
    # The same commands, answered at every sample or only every 5th (the 20 ms period at
    # 250 Hz): byte for byte the same sensor stream, so the same flight.
    runs = []
    for period in (None, 20_000):
        proc, client = start_sim(spawn, "--seed", "7", "--gps-profile", "modern",
                                 answer_period_us=period)  # fmt: skip
        client.sensor_bytes = []
        _fly_changing_controls(client, 400, every=5)
        runs.append(client.sensor_bytes)
        client.close()
        proc.stop()
    assert len(runs[0]) >= 400
    assert runs[0][:400] == runs[1][:400]


def test_same_seed_gives_identical_sensor_bytes(spawn):
    runs = []
    for _ in range(2):
        proc, client = start_sim(spawn, "--seed", "42", "--gps-profile", "modern")
        client.lockstep(300, [HOVER + 0.01] * 4, keep=True)
        runs.append(client.sensor_bytes[:300])
        client.close()
        proc.stop()
    assert runs[0] == runs[1]
    proc, client = start_sim(spawn, "--seed", "43", "--gps-profile", "modern")
    client.lockstep(300, [HOVER + 0.01] * 4, keep=True)
    assert client.sensor_bytes[:300] != runs[0]


def test_sim_sends_gps_sonar_and_truth_at_their_rates(spawn):
    proc, client = start_sim(spawn, "--gps-profile", "modern")
    counts: dict[str, int] = {}
    n = 0
    while n < 250:  # one simulated second
        msgs = client.receive()
        for m in msgs:
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
            if m.get_type() == "HIL_SENSOR":
                n += 1
                client.actuators(m.time_usec, [0.0] * 4, armed=False)
            if m.get_type() == "HIL_SENSOR" and n == 1:
                assert m.zacc == pytest.approx(-9.81, abs=1.0)  # at rest, FRD
            if m.get_type() == "DISTANCE_SENSOR":
                assert m.orientation == 25 and abs(m.current_distance - 10) <= 4  # landed
    assert counts["HIL_GPS"] == 10 and counts["DISTANCE_SENSOR"] == 20
    assert counts["HIL_STATE_QUATERNION"] == 50 and counts["HEARTBEAT"] == 1


def test_malformed_and_out_of_range_input_is_counted_and_ignored(spawn):
    proc, client = start_sim(spawn)
    sensors = client.lockstep(10, [HOVER] * 4)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = client.sim_addr
    sock.sendto(b"\xfd\x09garbage-bytes-that-are-not-mavlink" * 3, addr)
    client.actuators(sensors[-1].time_usec + 4000, [float("nan")] * 4)
    client.actuators(sensors[-1].time_usec + 4000, [3.0] * 4)
    client.sock.sendto(client.mav.ping_encode(0, 0, 0, 0).pack(client.mav), addr)
    more = client.lockstep(10, [HOVER] * 4)  # still stepping
    assert more[-1].time_usec > sensors[-1].time_usec
    client.close()
    sock.close()
    assert proc.stop() == 0
    out = proc.output
    assert "actuator value out of range" in out and "unexpected message PING" in out
    assert out.count("ignoring actuator value out of range") == 1  # logged once per kind


def test_silent_flight_stack_makes_the_sim_hold_the_last_command_and_say_so(spawn):
    proc, client = start_sim(spawn)
    client.lockstep(20, [HOVER] * 4)
    proc.wait_for(r"no actuator answer .* holding the last command", timeout_s=10)
    # answering again resumes lockstep
    msgs = client.receive(2.0)
    for m in msgs:
        if m.get_type() == "HIL_SENSOR":
            client.actuators(m.time_usec, [HOVER] * 4)
    proc.wait_for(r"answering again", timeout_s=10)


def test_real_time_clock_runs_at_the_speed_factor(spawn):
    proc, client = start_sim(spawn, "--speed", "2")
    first = last = None
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.0:
        for m in client.receive(0.5):
            if m.get_type() == "HIL_SENSOR":
                first = first or m.time_usec
                last = m.time_usec
    wall = time.monotonic() - t0
    sim_s = (last - first) / 1e6
    assert math.isclose(sim_s / wall, 2.0, rel_tol=0.25)


@pytest.mark.parametrize("answer_period_us", [None, 20_000])
def test_real_time_waits_for_a_late_flight_stack_and_says_it_fell_behind(spawn, answer_period_us):
    # At x4 a flight stack descheduled for 0.5 s of wall time would leave the vehicle
    # 2 s on a stale command; the simulator applies none older than one control period
    # (the announced period, else one 4 ms IMU step), so it sends at most one step more.
    proc, client = start_sim(spawn, "--speed", "4", answer_period_us=answer_period_us)
    control_period_us = answer_period_us or 4_000
    answered_us = None
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:
        for m in client.receive(0.5):
            if m.get_type() == "HIL_SENSOR":
                client.actuators(m.time_usec, [0.0] * 4, armed=False)
                answered_us = m.time_usec
    newest_us = answered_us
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:  # not answering, as when descheduled
        for m in client.receive(0.1):
            if m.get_type() == "HIL_SENSOR":
                newest_us = max(newest_us, m.time_usec)
    assert newest_us - answered_us <= control_period_us + 4_000, (answered_us, newest_us)
    client.actuators(newest_us, [0.0] * 4, armed=False)  # answering again: on it goes
    proc.wait_for(r"s \(wall\) behind real time x4", timeout_s=5)
    later = client.lockstep(50, [0.0] * 4)
    assert later[-1].time_usec > newest_us
    client.close()
    proc.stop()
    assert "flight stack quiet" not in proc.output  # 0.5 s is no silence


@pytest.mark.parametrize(
    "bad",
    [["--home", "91,0,0"], ["--imu-hz", "-3"], ["--wind", "fast"], ["--gps-loss", "5:2"],
     ["--link", "tcp:1.2.3.4:5"], ["--speed", "0"]],
)  # fmt: skip
def test_bad_command_line_values_give_a_one_line_error_and_exit_2(spawn, bad):
    proc = spawn(python_module("sim.cli", *bad))
    assert proc.popen.wait(20) == 2
    time.sleep(0.1)
    lines = [ln for ln in proc.lines if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("quad-sim: error:")


def test_garbage_from_another_address_does_not_steal_the_sensor_stream(spawn):
    proc, client = start_sim(spawn)
    client.lockstep(5, [HOVER] * 4)
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.bind(("127.0.0.1", 0))
    intruder.sendto(b"\x00garbage that is not MAVLink at all" * 4, client.sim_addr)
    time.sleep(0.2)
    more = client.lockstep(5, [HOVER] * 4)  # the flight stack still gets every step
    assert len(more) == 5
    intruder.setblocking(False)
    with contextlib.suppress(BlockingIOError):
        assert intruder.recv(65535) == b"", "the intruder received sensor data"
    intruder.close()


def test_lockstep_hands_every_step_to_telemetry_once_in_order():
    # The step's telemetry is published after its sensors go out (off the lockstep's
    # critical path); no step may be lost or repeated, the last one included.
    import threading

    from sim.link import LinkConfig, SimLink
    from sim.vehicle import Vehicle, VehicleConfig

    published: list[tuple[int, int]] = []
    vehicle = Vehicle(VehicleConfig(seed=3))
    link = SimLink(
        vehicle,
        LinkConfig(bind=("127.0.0.1", 0)),
        on_step=lambda v: published.append((v.step_count, v.last_sample.time_us)),
        log=lambda _text: None,
    )
    runner = threading.Thread(target=link.run, kwargs={"duration_s": 1.0}, daemon=True)
    runner.start()
    client = HilClient(("127.0.0.1", link.port))
    try:
        client.hello()
        client.lockstep(250, [HOVER] * 4)
        runner.join(5.0)
        assert not runner.is_alive()
    finally:
        link.stop()
        client.close()
        link.close()
    assert published == [(k, k * 4000) for k in range(1, 251)]
