"""The SITL stack as processes: the recorder, then per vehicle a simulator and a companion.

Everything is on loopback, on ports picked free: the recorder listens on Zenoh at
``tcp/127.0.0.1:<free>`` and every simulator and companion connects there (they also
listen on a loopback port of their own, so that they reach each other directly:
``core.bus``); each simulator listens for its companion on ``udpin:127.0.0.1:0`` and
prints the port it got; each companion listens for ground stations on
``udpin:127.0.0.1:0`` and prints it too. A relay (``gcs.relay``) sits in front of the
companion's ground-station port when a fault needs one. ``Stack.stop()`` stops them all
(companions, simulators, then the recorder, which closes its files) and is safe to call
at any point, also half-way through ``start()``.
"""

from __future__ import annotations

import json
import math
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path

from companion.attitude import ESTIMATORS as companion_estimators
from companion.attitude.settings import DEFAULT_ESTIMATOR  # noqa: F401 (quad-sitl's default)
from core.mission.files import read_mission, write_mission
from gcs.relay import RelayConfig, UdpRelay
from sitl.faults import FaultPlan
from sitl.garbage import GarbageInjector
from sitl.missions import HOME_UCC, shift_home, shift_mission
from sitl.procs import Child, ChildError, free_port, python_command
from sitl.watch import BusWatch

PROFILES = ("modern", "real", "seed")  # the simulator's sensor and GPS profiles
# The companion's position filter knows the receivers it is tuned for; the simulator's
# real receiver is a modern one as a real vehicle carries it (docs/SITL.md).
COMPANION_GPS_TUNING = {"modern": "modern", "real": "modern", "seed": "seed"}
ESTIMATORS = tuple(sorted(companion_estimators))  # the names quad-companion takes
FAST_CLOCK_PARAMS = {
    # When the vehicle's clock runs faster than the ground station's (lockstep, --speed
    # above 1), its 10 s idle auto-disarm would fire between quad-gcs fly's "armed" and
    # its "take off".
    "DISARM_DELAY": 0.0,
}
READY_TIMEOUT_S = 60.0  # importing scipy and zenoh on a busy 2-core machine is slow
CORK_DECLINATION_DEG = -2.6  # the simulator's magnetic field at the default home


@dataclass(frozen=True, kw_only=True)
class StackConfig:
    out_dir: Path
    vehicles: int = 1
    estimator: str = DEFAULT_ESTIMATOR
    sensor_profile: str = "modern"
    gps_profile: str = "modern"
    imu_hz: float = 250.0
    speed: float | None = None  # None: lockstep
    seed: int = 0
    wind: str | None = None
    faults: FaultPlan = field(default_factory=FaultPlan)
    extra_gcs_urls: tuple[str, ...] = ()  # more companion endpoints (quad-sitl up --gcs)
    companion_params: tuple[tuple[str, float], ...] = ()  # NAME, value (over FAST_CLOCK_PARAMS)
    mission_path: Path | None = None  # given with autostart_s: the companion loads it
    autostart_s: float | None = None  # the companion arms and starts the mission itself
    declination_deg: float = CORK_DECLINATION_DEG
    key_path: Path | None = None  # MAVLink 2 signing key of the ground-station links
    unsigned_urls: tuple[str, ...] = ()  # with key_path: extra_gcs_urls left unsigned
    mag_calibration: bool = True  # calibrate each compass before its companion starts
    spacing_m: float = 0.0  # vehicle k takes off k x spacing_m east, its mission moved too
    lockstep_per_sample: bool = False  # the companion answers every sample (not batched)
    pin: bool = False  # lockstep: each simulator and its companion share one CPU (placement)
    profile_dir: Path | None = None  # run the recorder, simulators, companions under cProfile
    foxglove_port: int | None = None  # a live Foxglove WebSocket server of vehicle 1 there

    def profile(self, name: str) -> Path | None:
        """Where process `name` writes its cProfile statistics (None: not profiled)."""
        return None if self.profile_dir is None else self.profile_dir / f"{name}.prof"

    def params(self) -> dict[str, float]:
        """The companion parameters the harness sets (the rest keep their defaults)."""
        fast = self.speed is None or self.speed > 1.0
        return {**(FAST_CLOCK_PARAMS if fast else {}), **dict(self.companion_params)}

    def __post_init__(self) -> None:
        if not 1 <= self.vehicles <= 20:
            raise ValueError(f"vehicles must be in 1..20, got {self.vehicles!r}")
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator {self.estimator!r} is not one of {ESTIMATORS}")
        for name in ("sensor_profile", "gps_profile"):
            if getattr(self, name) not in PROFILES:
                raise ValueError(f"{name} {getattr(self, name)!r} is not one of {PROFILES}")
        if not self.imu_hz > 0:
            raise ValueError(f"imu_hz must be > 0, got {self.imu_hz!r}")
        if self.speed is not None and not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed!r}")
        if self.autostart_s is not None and self.mission_path is None:
            raise ValueError("autostart_s needs mission_path")
        if not (math.isfinite(self.spacing_m) and self.spacing_m >= 0):
            raise ValueError(f"spacing_m must be >= 0, got {self.spacing_m!r}")
        if self.unsigned_urls and self.key_path is None:
            raise ValueError("unsigned_urls needs key_path")
        for url in self.unsigned_urls:
            if url not in self.extra_gcs_urls:
                raise ValueError(f"unsigned link {url!r} is not one of {self.extra_gcs_urls}")


@dataclass
class VehicleProcs:
    """One vehicle's processes and the harness's handles on it."""

    vehicle_id: str
    sysid: int
    sim: Child
    seed: int = 0  # its simulator's (the config's + its index)
    east_offset_m: float = 0.0  # of its home and mission, from the first vehicle's
    mission_path: Path | None = None  # its own mission (the config's, moved east)
    companion: Child | None = None
    companion_gcs_port: int = 0
    relay: UdpRelay | None = None
    garbage: GarbageInjector | None = None
    watch: BusWatch | None = None

    @property
    def gcs_port(self) -> int:
        """Where a ground station of the harness sends: the relay if any, else the companion."""
        return self.relay.port if self.relay is not None else self.companion_gcs_port


def placement(vehicles: int, cpus: list[int]) -> tuple[list[int], set[int]]:
    """Lockstep placement: the CPU of each vehicle's simulator and companion, and the CPUs
    left for the recorder (every CPU when none is left over).

    In lockstep the two never run at once (each waits for the other), so one CPU serves
    both, and a hand-off wakes a process on the CPU that is already awake instead of one
    on the other core (about 50 us each on this machine; docs/SITL.md "Speed"). Vehicle
    k's pair goes on the last CPU but k; the rest is the recorder's and the ground
    station's."""
    pairs = [cpus[(len(cpus) - 1 - k) % len(cpus)] for k in range(vehicles)]
    return pairs, (set(cpus) - set(pairs)) or set(cpus)


class Stack:
    def __init__(self, config: StackConfig) -> None:
        self.config = config
        self.zenoh_endpoint = ""
        self.recorder: Child | None = None  # the one recording now
        self.recorders: list[Child] = []  # every one started, a restarted one after a death
        self.recorder_gaps: list[dict] = []  # sim time without a recorder, see keep_recorder
        self.log_parts: dict[str, list[Path]] = {}  # vehicle id -> every file, in order
        self._dead_files: dict[str, list[Path]] = {}  # a recorder that died -> its files
        self._claimed_logs: set[Path] = set()
        self.live: Child | None = None  # quad-logs live (foxglove_port)
        self.vehicles: list[VehicleProcs] = []
        self.log_paths: dict[str, Path] = {}
        self.compass_params: dict[str, dict[str, float]] = {}  # vehicle id -> COMPASS_OFS_*
        self._stopped = False
        self.pinned: dict[str, set[int]] = {}  # process name -> the CPUs it was given
        self.pin_note = ""  # why the processes were not pinned, if they could have been
        self._pair_cpus: list[int] = []
        self._rest_cpus: set[int] = set()
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
        # Asked for (--pin) and where the machine allows it (two CPUs or more). Off by
        # default: with the batched lockstep the simulator steps while the companion
        # parses, which one CPU forbids (measured on 2 cores: 10.2x pinned against 11.2x
        # not on a quiet machine, 2.5x against 4.1x at load 11, 7.7x against 6.7x only at
        # load 2-9; docs/SITL.md "Speed").
        if config.pin and config.speed is None:
            if len(cpus) >= 2:
                self._pair_cpus, self._rest_cpus = placement(config.vehicles, cpus)
            else:
                self.pin_note = f"{len(cpus)} CPU: processes not pinned"

    def _pin(self, child: Child, cpus: set[int]) -> None:
        """Keep `child` on `cpus` (nothing where the machine does not allow it)."""
        try:
            os.sched_setaffinity(child.pid, cpus)
        except OSError:
            return  # gone already, or not permitted here: it runs where the OS puts it
        self.pinned[child.name] = cpus

    # -- start -------------------------------------------------------------------------
    def start(self) -> Stack:
        try:
            self._start()
        except BaseException:
            self.stop()
            raise
        return self

    def _start(self) -> None:
        cfg = self.config
        cfg.out_dir.mkdir(parents=True, exist_ok=True)
        if cfg.profile_dir is not None:
            cfg.profile_dir.mkdir(parents=True, exist_ok=True)
        self.zenoh_endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.recorder = self._new_recorder()
        # The simulators start meanwhile: their Zenoh sessions retry the recorder's
        # endpoint until it listens, and they publish nothing before their companion talks.
        for index in range(cfg.vehicles):
            self._launch_sim(index)
        if cfg.mag_calibration and not any(n.startswith("COMPASS_OFS") for n in cfg.params()):
            self._calibrate_compasses()
        if cfg.foxglove_port is not None:
            self.live = Child(
                "live",
                python_command("logs.cli", "live", "--port", str(cfg.foxglove_port),
                               "--vehicle", "1", "--connect", self.zenoh_endpoint),
                log_path=cfg.out_dir / "live.log",
            )  # fmt: skip
        self.recorder.wait_for(r"^recording ", READY_TIMEOUT_S)
        if self.live is not None:
            self.live.wait_for(r"^live ", READY_TIMEOUT_S)
        for procs in self.vehicles:
            self._launch_companion(procs)
        for procs in self.vehicles:
            self._connect(procs)

    def _new_recorder(self) -> Child:
        cfg = self.config
        name = "recorder" if not self.recorders else f"recorder_{len(self.recorders) + 1}"
        child = Child(
            name,
            python_command(
                "logs.cli", "record", "--out", str(cfg.out_dir), "--listen", self.zenoh_endpoint,
                "--split-after", "3600",
                "--meta", f"seed={cfg.seed}", "--meta", f"estimator={cfg.estimator}",
                "--meta", f"sensor_profile={cfg.sensor_profile}",
                "--meta", f"gps_profile={cfg.gps_profile}",
                "--meta", f"faults={' '.join(cfg.faults.specs) or 'none'}",
                profile=cfg.profile("recorder"),
            ),
            log_path=cfg.out_dir / f"{name}.log",
        )  # fmt: skip
        if self._rest_cpus:
            self._pin(child, self._rest_cpus)
        self.recorders.append(child)
        return child

    def keep_recorder(self, sim_time_s: float) -> str | None:
        """A recorder that died is restarted into a new file, on the same endpoint (the
        Zenoh sessions of the simulators and companions reconnect by themselves); the
        flight goes on. Returns what to say, or None. The gaps are in `recorder_gaps`."""
        if self._stopped or self.recorder is None:
            return None
        gap = self.recorder_gaps[-1] if self.recorder_gaps else None
        if gap is not None and gap["to_sim_s"] is None:
            if any(line.startswith("recording ") for line in self.recorder.lines):
                gap["to_sim_s"] = round(sim_time_s, 3)
                return f"harness: {self.recorder.name} recording again at t={sim_time_s:.2f} s"
        if self.recorder.running():
            return None
        dead = self.recorder
        # Killed, it says nothing of its files: they are those that appeared in its time.
        files = set(self.config.out_dir.glob("*.mcap")) - self._claimed_logs
        self._claimed_logs |= files
        self._dead_files[dead.name] = sorted(files)
        self.recorder = self._new_recorder()
        self.recorder_gaps.append({"recorder": dead.name, "exit_code": dead.returncode,
                                   "from_sim_s": round(sim_time_s, 3), "to_sim_s": None,
                                   "restarted_as": self.recorder.name})  # fmt: skip
        return (f"harness: the {dead.name} exited ({dead.returncode}) at t={sim_time_s:.2f} s; "
                f"the flight goes on, {self.recorder.name} records into a new file")  # fmt: skip

    def _sim_args(self, vehicle_id: str, seed: int, east_offset_m: float = 0.0) -> list[str]:
        cfg = self.config
        args = [
            "--link", "udpin:127.0.0.1:0",
            "--sensor-profile", cfg.sensor_profile, "--gps-profile", cfg.gps_profile,
            "--imu-hz", f"{cfg.imu_hz:g}", "--seed", str(seed),
            "--vehicle-id", vehicle_id, "--zenoh-connect", self.zenoh_endpoint,
        ]  # fmt: skip
        if east_offset_m:
            home = shift_home(HOME_UCC, east_m=east_offset_m)
            args += ["--home", f"{home.lat_deg:.7f},{home.lon_deg:.7f},{home.alt_m:g}"]
        if cfg.speed is not None:
            args += ["--speed", f"{cfg.speed:g}"]
        if cfg.wind:
            args += ["--wind", cfg.wind]
        return args + list(cfg.faults.sim_args)

    def _suffix(self, procs: VehicleProcs) -> str:
        return "" if self.config.vehicles == 1 else f"_{procs.vehicle_id}"

    def _launch_sim(self, index: int) -> None:
        cfg = self.config
        vehicle_id, sysid = str(index + 1), index + 1
        suffix = "" if cfg.vehicles == 1 else f"_{vehicle_id}"
        east_m = index * cfg.spacing_m
        mission_path = cfg.mission_path
        if mission_path is not None and cfg.vehicles > 1:
            mission_path = cfg.out_dir / f"mission{suffix}.waypoints"
            write_mission(shift_mission(read_mission(cfg.mission_path), east_m=east_m),
                          mission_path)  # fmt: skip
        sim = Child(
            f"sim{suffix}",
            python_command(
                "sim.cli",
                *self._sim_args(vehicle_id, cfg.seed + index, east_m),
                profile=cfg.profile(f"sim{suffix}"),
            ),
            log_path=cfg.out_dir / f"sim{suffix}.log",
        )
        if self._pair_cpus:
            self._pin(sim, {self._pair_cpus[index]})
        procs = VehicleProcs(vehicle_id=vehicle_id, sysid=sysid, sim=sim, seed=cfg.seed + index,
                             east_offset_m=east_m, mission_path=mission_path)  # fmt: skip
        self.vehicles.append(procs)

    def _calibrate_compasses(self) -> None:
        """As on a real vehicle, before flight: each simulator writes its compass readings
        turned by hand (``quad-sim --mag-calibration``), the companion's fit of them
        (``quad-companion --calibrate-mag``) becomes that vehicle's COMPASS_OFS_X/Y/Z."""
        cfg = self.config
        out = cfg.out_dir
        children: list[Child] = []

        def run_all(step: str, commands: list[list[str]]) -> None:
            started = []
            for procs, args in zip(self.vehicles, commands, strict=True):
                name = f"compass{self._suffix(procs)}_{step}"
                started.append(Child(name, args, log_path=out / f"{name}.log"))
            children.extend(started)
            for child in started:
                if child.wait(READY_TIMEOUT_S) != 0:
                    raise ChildError(
                        f"{child.name}: the compass calibration failed ({child.returncode}); "
                        f"last output:\n{child.tail()}"
                    )

        files = [(out / f"compass{self._suffix(p)}.csv", out / f"compass{self._suffix(p)}.json")
                 for p in self.vehicles]  # fmt: skip
        try:
            run_all("readings", [
                python_command("sim.cli", "--mag-calibration", str(csv_path),
                               "--sensor-profile", cfg.sensor_profile, "--seed", str(cfg.seed + i))
                for i, (csv_path, _) in enumerate(files)
            ])  # fmt: skip
            run_all("fit", [
                python_command("companion.cli", "--calibrate-mag", str(csv_path),
                               "--params", str(params_path))
                for csv_path, params_path in files
            ])  # fmt: skip
        finally:
            for child in children:
                child.stop()
        for procs, (_, params_path) in zip(self.vehicles, files, strict=True):
            self.compass_params[procs.vehicle_id] = json.loads(params_path.read_text())["params"]

    def _launch_companion(self, procs: VehicleProcs) -> None:
        cfg = self.config
        vehicle_id, sysid, suffix = procs.vehicle_id, procs.sysid, self._suffix(procs)
        ready = procs.sim.wait_for(r"listening on udpin:127\.0\.0\.1:(\d+)", READY_TIMEOUT_S)
        sim_port = int(ready[1])
        gcs_urls = ["udpin:127.0.0.1:0", *cfg.extra_gcs_urls]
        companion_args = [
            "--sim", f"udpout:127.0.0.1:{sim_port}",
            "--estimator", cfg.estimator,
            "--gps-profile", COMPANION_GPS_TUNING[cfg.gps_profile],
            "--declination", f"{cfg.declination_deg:g}",
            "--sysid", str(sysid), "--vehicle-id", vehicle_id,
            "--zenoh-connect", self.zenoh_endpoint,
        ]  # fmt: skip
        for url in gcs_urls:
            companion_args += ["--gcs", url]
        if cfg.key_path is not None:
            companion_args += ["--key", str(cfg.key_path)]
            for url in cfg.unsigned_urls:
                companion_args += ["--unsigned-link", url]
        if cfg.lockstep_per_sample:
            companion_args.append("--lockstep-per-sample")
        if cfg.autostart_s is not None:
            companion_args += ["--mission", str(procs.mission_path),
                               "--autostart", f"{cfg.autostart_s:g}"]  # fmt: skip
        params = {**self.compass_params.get(vehicle_id, {}), **cfg.params()}
        if params:
            params_path = cfg.out_dir / f"companion{suffix}_params.json"
            params_path.write_text(json.dumps({"version": 2, "params": params}, indent=1) + "\n")
            companion_args += ["--params", str(params_path)]
        procs.companion = Child(
            f"companion{suffix}",
            python_command(
                "companion.cli", *companion_args, profile=cfg.profile(f"companion{suffix}")
            ),
            log_path=cfg.out_dir / f"companion{suffix}.log",
        )
        if self._pair_cpus:
            self._pin(procs.companion, {self._pair_cpus[procs.sysid - 1]})

    def _connect(self, procs: VehicleProcs) -> None:
        """Wait for the companion's ground-station port; the harness's own helpers."""
        cfg = self.config
        index = procs.sysid - 1
        ready = procs.companion.wait_for(
            r"ground station udpin:127\.0\.0\.1:0 \(local 127\.0\.0\.1:(\d+)\)", READY_TIMEOUT_S
        )
        procs.companion_gcs_port = int(ready[1])
        procs.watch = BusWatch(connect=[self.zenoh_endpoint], vehicle_id=procs.vehicle_id)
        faults = cfg.faults
        if faults.needs_relay:
            relay_config = RelayConfig(
                drop_probability=faults.gcs_drop_probability,
                blackouts_s=faults.gcs_blackouts_s,
                seed=cfg.seed + index,
            )
            watch = procs.watch
            procs.relay = UdpRelay(
                vehicle_port=procs.companion_gcs_port,
                config=relay_config,
                clock=lambda: watch.sim_time_s,
            ).start()
        if faults.garbage_rate_hz > 0:
            procs.garbage = GarbageInjector(
                port=procs.companion_gcs_port, rate_hz=faults.garbage_rate_hz, seed=cfg.seed
            ).start()

    def processes(self) -> str:
        """'recorder PID, sim PID, companion PID, ...': what the stack runs now."""
        children = [self.recorder, self.live]
        children += [c for p in self.vehicles for c in (p.sim, p.companion)]
        listed = ", ".join(
            f"{c.name} {c.pid}"
            + (f" (CPU {_cpus(self.pinned[c.name])})" if c.name in self.pinned else "")
            for c in children
            if c is not None
        )
        return f"{listed}; {self.pin_note}" if self.pin_note else listed

    # -- stop --------------------------------------------------------------------------
    def kill_companion(self, procs: VehicleProcs) -> None:
        """The companion dies at once (SIGKILL): no goodbye, no closing of anything."""
        if procs.companion is not None:
            procs.companion.send_signal(signal.SIGKILL)
            procs.companion.wait(5.0)

    def stop(self) -> dict[str, Path]:
        """Stop everything (idempotent); the flight log of each vehicle id."""
        if self._stopped:
            return self.log_paths
        self._stopped = True
        for procs in self.vehicles:
            for helper in (procs.garbage, procs.relay):
                if helper is not None:
                    helper.close()
        for procs in self.vehicles:
            if procs.companion is not None:
                procs.companion.stop()
        for procs in self.vehicles:
            procs.sim.stop()
        for procs in self.vehicles:
            if procs.watch is not None:
                procs.watch.close()
        if self.live is not None:
            self.live.stop(signum=signal.SIGINT)
        for recorder in self.recorders:
            recorder.stop(signum=signal.SIGINT, timeout_s=30.0)
            wrote = [Path(line[len("wrote ") :].rsplit(" (", 1)[0])
                     for line in recorder.lines if line.startswith("wrote ")]  # fmt: skip
            if recorder.name in self._dead_files:
                wrote = self._dead_files[recorder.name]
            for path in wrote:
                vehicle_id = path.name.split("_", 1)[0]
                self.log_paths.setdefault(vehicle_id, path)
                self.log_parts.setdefault(vehicle_id, []).append(path)
        return self.log_paths

    def __enter__(self) -> Stack:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _cpus(cpus: set[int]) -> str:
    return ",".join(str(c) for c in sorted(cpus))


__all__ = ["ChildError", "Stack", "StackConfig", "VehicleProcs"]
