"""``quad-sitl run``: fly one mission on the stack and tell how it went.

Per vehicle, by default: wait for ``ARM_AFTER_S`` of simulated sensor data, then run
``quad-gcs fly MISSION`` (again, up to ``ARM_TRIES`` times, while the vehicle refuses to
arm because its estimates have not settled). ``fly`` exits 0 when the mission ended with
the vehicle landed and disarmed (it follows the vehicle through a failsafe hold). When it
stops following earlier (a failsafe landed the vehicle, or the link went quiet), a
``LinkKeeper`` takes over the ground-station link and the harness watches, bounded, until
the vehicle is on the ground and disarmed: the mission counts as completed if the vehicle
then reports it complete.

With ``autostart_s`` the companion arms and starts the mission itself at that simulated
time (the timing of fault windows is then the same from run to run); the keeper is the
ground station from the start. A ``companion-kill`` fault kills the companion at its
simulated time, and the run ends a few seconds after the simulator has reported the
silence (holding the last command, in real time). Every run
ends by ``max_sim_s`` of simulated time at the latest.
"""

from __future__ import annotations

import os
import re
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from core.signing import read_key_file
from sitl.keeper import LinkKeeper
from sitl.procs import Child, proc_usage, python_command, usage_between
from sitl.stack import Stack, StackConfig, VehicleProcs

ARM_AFTER_S = 10.0  # simulated seconds of sensor data before the first arming
ARM_TRIES = 3
ARM_RETRY_S = 5.0  # simulated seconds between tries
AUTOSTART_GRACE_S = 60.0  # simulated seconds after autostart_s for the vehicle to arm
SILENCE_WAIT_S = 20.0  # wall seconds for the simulator to report a killed companion
RUN_ON_SIM_S = 2.0  # simulated seconds the simulator runs on after that, for the log to show it
RUN_ON_WAIT_S = 20.0  # wall seconds at most for those (a loaded machine runs behind real time)
KEEPER_GRACE_S = 3.0  # wall seconds for the keeper to hear "complete" after the landing
SIM_SILENCE = "no actuator answer"
SIM_BEHIND = re.compile(r"fell at most ([0-9.]+) s \(wall\) behind")  # sim.link, real time


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    stack: StackConfig
    mission_path: Path
    max_sim_s: float  # the run ends by this simulated time
    autostart_s: float | None = None  # the companion starts the mission itself
    echo: bool = True  # print the ground station's lines

    def __post_init__(self) -> None:
        if not self.max_sim_s > 0:
            raise ValueError(f"max_sim_s must be > 0, got {self.max_sim_s!r}")
        if self.autostart_s is not None and not 0 <= self.autostart_s < self.max_sim_s:
            raise ValueError(f"autostart_s {self.autostart_s!r} must be in [0, max_sim_s)")


@dataclass
class VehicleOutcome:
    vehicle_id: str
    completed: bool = False
    reason: str = ""
    gcs_exit_code: int | None = None
    gcs_error: str = ""
    flight_wall_s: float = 0.0  # from the start of the flight to its end
    flight_sim_s: float = 0.0  # simulated time over the same interval
    companion_killed_at_s: float | None = None
    sim_reported_silence: bool = False
    compass_offset_gauss: tuple[float, float, float] | None = None  # None: not calibrated
    sim_behind_real_time_s: float | None = None  # --speed: the most the simulator fell behind
    mission_path: Path | None = None  # the mission it flew (a fleet's: moved east)
    east_offset_m: float = 0.0  # of its home and mission from the first vehicle's
    seed: int = 0  # its simulator's
    harness: dict = field(default_factory=dict)  # what the relay and the injector counted
    usage: dict = field(default_factory=dict)  # per process over the flight: CPU, switches


class VehicleFlight:
    """One vehicle's run, advanced by ``poll()`` until ``done``.

    States: waiting (for the first or next ``fly``), flying (``fly`` runs), watching (the
    keeper holds the link until the vehicle is down), killed (waiting for the simulator to
    report the silence), done.
    """

    def __init__(
        self,
        *,
        stack: Stack,
        procs: VehicleProcs,
        config: RunConfig,
        out: Callable[[str], None] | None,
    ) -> None:
        self.stack = stack
        self.procs = procs
        self.config = config
        self.out = out
        self.prefix = "gcs" if stack.config.vehicles == 1 else f"gcs[{procs.vehicle_id}]"
        self.outcome = VehicleOutcome(
            vehicle_id=procs.vehicle_id,
            mission_path=procs.mission_path or config.mission_path,
            east_offset_m=procs.east_offset_m,
            seed=procs.seed,
        )
        if compass := stack.compass_params.get(procs.vehicle_id):
            self.outcome.compass_offset_gauss = tuple(
                compass[f"COMPASS_OFS_{a}"] / 1000.0
                for a in "XYZ"  # mGauss (ArduCopter's)
            )
        self.done = False
        self._sim_lines_seen = 0
        self.tries = 0
        self.next_try_sim_s = ARM_AFTER_S
        self.fly: Child | None = None
        self.keeper: LinkKeeper | None = None
        self._flight_start: tuple[float, float] | None = None  # (wall, sim)
        self._state_since_wall = time.monotonic()
        self._state_since_sim_s = self.sim_time_s
        self._landed_seen_wall: float | None = None
        self.state = "waiting"
        self._usage0: dict[str, dict | None] = {}
        self._fly_usage: dict | None = None  # the last reading of the running quad-gcs
        if config.autostart_s is not None:
            self._begin_flight()
            self._start_keeper("harness: the companion starts the mission itself at "
                               f"t={config.autostart_s:g} s; watching")  # fmt: skip

    @property
    def sim_time_s(self) -> float:
        return self.procs.watch.sim_time_s if self.procs.watch is not None else 0.0

    def _processes(self) -> dict[str, int]:
        """The processes whose use the summary gives: role -> pid."""
        procs, stack = self.procs, self.stack
        pids = {"sim": procs.sim.pid, "harness": os.getpid()}
        if procs.companion is not None:
            pids["companion"] = procs.companion.pid
        if stack.recorder is not None:
            pids["recorder"] = stack.recorder.pid
        return pids

    def _begin_flight(self) -> None:
        self._flight_start = (time.monotonic(), self.sim_time_s)
        self._usage0 = {role: proc_usage(pid) for role, pid in self._processes().items()}

    def _end_usage(self) -> None:
        """CPU seconds and context switches of each process over the flight."""
        for role, pid in self._processes().items():
            used = usage_between(self._usage0.get(role), proc_usage(pid))
            if used is not None:
                self.outcome.usage[role] = used
        if self._fly_usage is not None:
            self.outcome.usage["gcs"] = self._fly_usage

    def _enter(self, state: str) -> None:
        self.state = state
        self._state_since_wall = time.monotonic()
        self._state_since_sim_s = self.sim_time_s

    def _finish(self, *, completed: bool, reason: str) -> None:
        self.outcome.completed = completed
        self.outcome.reason = reason
        if self._flight_start is not None:
            wall0, sim0 = self._flight_start
            self.outcome.flight_wall_s = time.monotonic() - wall0
            self.outcome.flight_sim_s = self.sim_time_s - sim0
            self._end_usage()
        self.done = True
        self.state = "done"

    def _echo(self, line: str) -> None:
        if self.out is not None:
            self.out(f"{self.prefix}: {line}")

    def _start_fly(self) -> None:
        self.tries += 1
        suffix = "" if self.stack.config.vehicles == 1 else f"_{self.procs.vehicle_id}"
        name = f"gcs{suffix}" + ("" if self.tries == 1 else f"_try{self.tries}")
        key_path = self.stack.config.key_path
        args = python_command(
            "gcs.cli",
            "--connect", f"udpout:127.0.0.1:{self.procs.gcs_port}",
            "--sysid", str(self.procs.sysid),
            *(["--key", str(key_path)] if key_path is not None else []),
            "fly", str(self.outcome.mission_path),
        )  # fmt: skip
        if self._flight_start is None:
            self._begin_flight()
        self._fly_usage = None
        self.fly = Child(
            name, args, log_path=self.stack.config.out_dir / f"{name}.log", echo=self._echo
        )
        self._enter("flying")

    def _start_keeper(self, note: str) -> None:
        key_path = self.stack.config.key_path
        self.keeper = LinkKeeper(
            url=f"udpout:127.0.0.1:{self.procs.gcs_port}",
            sysid=self.procs.sysid,
            key=read_key_file(key_path) if key_path is not None else None,
        ).start()
        self._echo(note)
        self._enter("watching")

    def poll(self) -> None:
        if self.done:
            return
        procs = self.procs
        new_lines = procs.sim.lines[self._sim_lines_seen :]
        self._sim_lines_seen += len(new_lines)
        for line in new_lines:
            if "behind real time" in line:  # --speed X the machine does not hold
                self._echo(line)
        kill_s = self.stack.config.faults.companion_kill_s
        if kill_s is not None and self.outcome.companion_killed_at_s is None:
            if self.sim_time_s >= kill_s:
                self.stack.kill_companion(procs)
                self.outcome.companion_killed_at_s = self.sim_time_s
                self._echo(f"harness: companion killed at t={self.sim_time_s:.2f} s (fault)")
                if self.fly is not None:
                    self.fly.stop()
                self._enter("killed")
        if self.state == "killed":
            if not self.outcome.sim_reported_silence:
                silence = any(SIM_SILENCE in line for line in procs.sim.lines)
                if silence:
                    self.outcome.sim_reported_silence = True
                    self._enter("killed")  # restart the clock: now let it run on
                    return
                if time.monotonic() - self._state_since_wall <= SILENCE_WAIT_S:
                    return
            elif (
                self.sim_time_s - self._state_since_sim_s < RUN_ON_SIM_S
                and time.monotonic() - self._state_since_wall <= RUN_ON_WAIT_S
            ):
                return
            self._finish(
                completed=False,
                reason=f"companion killed at t={self.outcome.companion_killed_at_s:.2f} s",
            )
            return
        if not procs.sim.running():
            self._finish(completed=False, reason=f"the simulator exited ({procs.sim.returncode})")
            return
        if procs.companion is None or not procs.companion.running():
            code = None if procs.companion is None else procs.companion.returncode
            self._finish(completed=False, reason=f"the companion exited ({code})")
            return
        if self.sim_time_s > self.config.max_sim_s:
            what = f"; {self.outcome.gcs_error}" if self.outcome.gcs_error else ""
            self._finish(
                completed=False,
                reason=f"no end of the flight within {self.config.max_sim_s:g} s of simulated "
                f"time{what}",
            )
            return
        if self.state == "waiting":
            if self.sim_time_s >= self.next_try_sim_s:
                self._start_fly()
        elif self.state == "flying":
            self._poll_flying()
        elif self.state == "watching":
            self._poll_watching()

    def _poll_flying(self) -> None:
        code = self.fly.returncode
        if code is None:
            self._fly_usage = proc_usage(self.fly.pid) or self._fly_usage
            return
        self.fly.stop()  # reap the output thread
        self.outcome.gcs_exit_code = code
        if code == 0:
            self._finish(completed=True, reason="")
            return
        errors = [line for line in self.fly.lines if line.startswith("quad-gcs:")]
        self.outcome.gcs_error = errors[-1] if errors else f"quad-gcs exited with {code}"
        armed = any(line == "armed" for line in self.fly.lines)
        if not armed and "arming refused" in self.outcome.gcs_error and self.tries < ARM_TRIES:
            self.next_try_sim_s = self.sim_time_s + ARM_RETRY_S
            self._enter("waiting")
            return
        self._start_keeper("harness: fly stopped following; keeping the link, watching")

    def _poll_watching(self) -> None:
        watch = self.procs.watch
        if self.keeper.finished():
            self._finish(completed=True, reason="")
            return
        autostart = self.config.autostart_s
        if autostart is not None and not watch.ever_armed:
            if self.sim_time_s > autostart + AUTOSTART_GRACE_S:
                self._finish(completed=False, reason="the companion did not arm at autostart")
            return
        down = watch.on_ground_after_flight() or (
            not watch.ever_armed and self.outcome.gcs_error != ""
        )
        if not down:
            self._landed_seen_wall = None
            return
        if self._landed_seen_wall is None:
            self._landed_seen_wall = time.monotonic()
        if time.monotonic() - self._landed_seen_wall > KEEPER_GRACE_S:
            reason = self.outcome.gcs_error or "the vehicle did not report the mission complete"
            self._finish(completed=False, reason=reason)

    def interrupt(self, reason: str) -> None:
        if not self.done:
            self._finish(completed=False, reason=reason)

    def close(self) -> None:
        if self.fly is not None:
            self.fly.stop()
        if self.keeper is not None:
            self.keeper.close()
        procs = self.procs
        if procs.relay is not None:
            self.outcome.harness["relay"] = dict(procs.relay.stats)
        if procs.garbage is not None:
            self.outcome.harness["garbage_sent"] = procs.garbage.sent
            self.outcome.harness["garbage_kinds"] = dict(procs.garbage.stats)


class Terminated(Exception):
    """SIGTERM arrived: the run stops as after Ctrl-C."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated(f"stopped by {signal.Signals(signum).name}")


@dataclass(frozen=True)
class RunResult:
    outcomes: list[VehicleOutcome]
    log_paths: dict[str, Path]
    total_wall_s: float


def run_mission(config: RunConfig, *, out: Callable[[str], None] = print) -> RunResult:
    """Start the stack, fly, stop everything (also on Ctrl-C, SIGTERM and errors)."""
    started = time.monotonic()
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        previous_term = signal.signal(signal.SIGTERM, _raise_terminated)
        # Ctrl-C is KeyboardInterrupt even when the harness was started with SIGINT
        # ignored (a command run with & by a non-interactive shell, as a CI runner may:
        # the ignore is inherited, and Python then leaves it so); `up` handles it too
        previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    stack = Stack(config.stack)
    flights: list[VehicleFlight] = []
    try:
        stack.start()
        out(f"quad-sitl: processes {stack.processes()}")
        flights = [
            VehicleFlight(stack=stack, procs=procs, config=config, out=out if config.echo else None)
            for procs in stack.vehicles
        ]
        try:
            while not all(flight.done for flight in flights):
                for flight in flights:
                    flight.poll()
                note = stack.keep_recorder(flights[0].sim_time_s)  # a dead one: a new file
                if note is not None:
                    out(note)
                time.sleep(0.05)
        except (KeyboardInterrupt, Terminated) as stop:
            why = "interrupted (Ctrl-C)" if isinstance(stop, KeyboardInterrupt) else f"{stop}"
            for flight in flights:
                flight.interrupt(why)
    finally:
        if main_thread:  # a second Ctrl-C must not cut the clean-up short
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            for flight in flights:
                flight.close()
            log_paths = stack.stop()
            for flight in flights:
                if stack.recorder_gaps:
                    flight.outcome.harness["recorder_gaps"] = stack.recorder_gaps
                    parts = stack.log_parts.get(flight.procs.vehicle_id, [])
                    flight.outcome.harness["log_parts"] = [str(p) for p in parts]
                lines = flight.procs.sim.lines
                behind = [float(m[1]) for line in lines if (m := SIM_BEHIND.search(line))]
                flight.outcome.sim_behind_real_time_s = behind[-1] if behind else None
        finally:
            if main_thread:
                signal.signal(signal.SIGINT, previous_int)
                signal.signal(signal.SIGTERM, previous_term)
    return RunResult(
        outcomes=[flight.outcome for flight in flights],
        log_paths=log_paths,
        total_wall_s=time.monotonic() - started,
    )
