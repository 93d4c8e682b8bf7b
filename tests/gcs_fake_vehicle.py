"""A small MAVLink vehicle for the ground-station tests: a thread on real UDP.

It plays the vehicle's side of the mission, command and parameter protocols with an
ArduCopter-style identity (or another autopilot id), can drop the first message of
chosen types (to prove the ground station retries), and flies missions with simple
kinematics: straight lines at a fixed speed, no physics. It is a protocol partner for
tests, not a simulator (that is `sim/`).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.geodesy import geodetic2ned, ned2geodetic
from gcs.link import open_mavlink2

AUTO, GUIDED, LOITER, RTL, LAND, STABILIZE, BRAKE = 3, 4, 5, 6, 9, 0, 17


@dataclass
class Stored:
    """A stored mission item, as received (positions scaled)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float


@dataclass
class Log:
    counts: dict[str, int] = field(default_factory=dict)
    commands: list[tuple[int, int, tuple]] = field(default_factory=list)  # (cmd, confirmation, p)
    command_ints: list[tuple[int, int, tuple, int, int, float]] = field(default_factory=list)
    item_seqs: list[int] = field(default_factory=list)
    requests_sent: list[int] = field(default_factory=list)
    param_sets: list[tuple[str, float, int]] = field(default_factory=list)


class FakeVehicle:
    def __init__(
        self,
        *,
        device: str = "udpin:127.0.0.1:0",
        sysid: int = 1,
        autopilot: int = mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
        drop_first: tuple[str, ...] = (),
        ignore: tuple[str, ...] = (),
        plain_requests: bool = False,
        refuse: dict[int, int] | None = None,
        in_progress: tuple[int, ...] = (),
        lose_acks: tuple[int, ...] = (),
        mission_ack: int | None = None,
        params: dict[str, tuple[float, int]] | None = None,
        read_only: tuple[str, ...] = (),
        drop_param_index: int | None = None,
        home: tuple[float, float, float] = (47.3977419, 8.5455938, 488.0),
        speed_m_s: float = 40.0,
        climb_m_s: float = 20.0,
        telemetry_hz: float = 20.0,
        silent: bool = False,
        param_encoding: str = "cast",
    ) -> None:
        self.conn = open_mavlink2(device, baud=115200, source_system=sysid, source_component=1)
        self.autopilot = autopilot
        self.drop_first = set(drop_first)
        self.ignore = set(ignore)
        self.plain_requests = plain_requests
        self.refuse = dict(refuse or {})
        self.in_progress = set(in_progress)
        self.lose_acks = set(lose_acks)  # commands carried out whose COMMAND_ACK is lost
        self.mission_ack = mission_ack
        self.params = dict(
            params or {"WPNAV_SPEED": (500.0, 9), "FS_GCS_ENABLE": (1.0, 2), "RTL_ALT": (1500.0, 6)}
        )
        self.read_only = set(read_only)
        self.drop_param_index = drop_param_index
        self.home = home
        self.speed_m_s = speed_m_s
        self.climb_m_s = climb_m_s
        self.telemetry_dt_s = 1.0 / telemetry_hz
        self.silent = silent
        # declared in AUTOPILOT_VERSION; the stored values are the raw wire floats
        self.param_encoding = param_encoding
        self.log = Log()
        self.mission: list[Stored] = []
        self.armed = False
        self.custom_mode = STABILIZE
        self.north_m = self.east_m = 0.0
        self.up_m = 0.0
        self.velocity_m_s = (0.0, 0.0, 0.0)
        self.target: tuple[float, float, float] | None = None  # guided (north, east, up)
        self.mission_running = False
        self.mission_seq = 0
        self.mission_state = 1  # NO_MISSION
        self.statustexts: list[str] = []
        self._upload: dict | None = None
        self._gcs: tuple[int, int] = (255, 190)
        self._heard_gcs = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="fake-vehicle", daemon=True)

    # --------------------------------------------------------------------- lifecycle
    @property
    def port(self) -> int:
        return self.conn.port.getsockname()[1]

    def start(self) -> FakeVehicle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()

    def __enter__(self) -> FakeVehicle:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -------------------------------------------------------------------------- loop
    def _run(self) -> None:
        next_telemetry_s = time.monotonic()
        next_heartbeat_s = time.monotonic()
        last_step_s = time.monotonic()
        while not self._stop.is_set():
            msg = self.conn.recv_msg()
            if msg is not None:
                self._handle(msg)
                continue
            now_s = time.monotonic()
            if self._upload is not None and now_s > self._upload["deadline_s"]:
                self._request(self._upload["next"])  # the vehicle re-requests on timeout
            if now_s >= next_heartbeat_s and (self._heard_gcs or not self._is_udpin()):
                if not self.silent:
                    self._heartbeat()
                next_heartbeat_s = now_s + 1.0
            if now_s >= next_telemetry_s:
                self._step(now_s - last_step_s)
                last_step_s = now_s
                if self._heard_gcs or not self._is_udpin():
                    self._telemetry()
                next_telemetry_s = now_s + self.telemetry_dt_s
            self.conn.select(0.005)

    def _is_udpin(self) -> bool:
        return getattr(self.conn, "udp_server", False)

    def _dropped(self, kind: str) -> bool:
        self.log.counts[kind] = self.log.counts.get(kind, 0) + 1
        if kind in self.ignore:
            return True
        if kind in self.drop_first:
            self.drop_first.discard(kind)
            return True
        return False

    def _handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        if kind == "HEARTBEAT" and msg.type == mavlink2.MAV_TYPE_GCS:
            self._gcs = (msg.get_srcSystem(), msg.get_srcComponent())
            if not self._heard_gcs:
                self._heard_gcs = True
                if not self.silent:
                    self._heartbeat()
            return
        handler = getattr(self, "_on_" + kind.lower(), None)
        if handler is None:
            return
        if self._dropped(kind):
            return
        handler(msg)

    # ------------------------------------------------------------------ mission side
    def _request(self, seq: int) -> None:
        sysid, compid = self._gcs
        if self.plain_requests:
            self.conn.mav.mission_request_send(sysid, compid, seq, 0)
        else:
            self.conn.mav.mission_request_int_send(sysid, compid, seq, 0)
        self.log.requests_sent.append(seq)
        if self._upload is not None:
            self._upload["deadline_s"] = time.monotonic() + 0.3

    def _on_mission_count(self, msg) -> None:
        sysid, compid = self._gcs
        if msg.mission_type != 0:  # no fence or rally: an empty list is fine, others not
            result = mavlink2.MAV_MISSION_ACCEPTED if msg.count == 0 else 3  # UNSUPPORTED
            self.conn.mav.mission_ack_send(sysid, compid, result, msg.mission_type)
            return
        if self.mission_ack is not None:
            self.conn.mav.mission_ack_send(sysid, compid, self.mission_ack, 0)
            return
        if msg.count == 0:
            self.mission = []
            self.conn.mav.mission_ack_send(sysid, compid, mavlink2.MAV_MISSION_ACCEPTED, 0)
            return
        self._upload = {"count": msg.count, "items": [], "next": 0, "deadline_s": 0.0}
        self._request(0)

    def _on_mission_item_int(self, msg) -> None:
        self.log.item_seqs.append(msg.seq)
        upload = self._upload
        if upload is None:
            return
        if msg.seq != upload["next"]:
            self._request(upload["next"])
            return
        upload["items"].append(
            Stored(
                seq=msg.seq,
                frame=msg.frame,
                command=msg.command,
                current=msg.current,
                autocontinue=msg.autocontinue,
                params=(msg.param1, msg.param2, msg.param3, msg.param4),
                x=msg.x,
                y=msg.y,
                z=msg.z,
            )
        )
        upload["next"] += 1
        if upload["next"] == upload["count"]:
            self.mission = upload["items"]
            self._upload = None
            self.mission_state = 2  # NOT_STARTED
            sysid, compid = self._gcs
            self.conn.mav.mission_ack_send(sysid, compid, mavlink2.MAV_MISSION_ACCEPTED, 0)
        else:
            self._request(upload["next"])

    def _on_mission_request_list(self, msg) -> None:
        sysid, compid = self._gcs
        if msg.mission_type != 0:  # no fence or rally points: an empty list of that type
            self.conn.mav.mission_count_send(sysid, compid, 0, msg.mission_type)
            return
        self.conn.mav.mission_count_send(sysid, compid, len(self.mission), 0)

    def _send_item(self, seq: int) -> None:
        if not 0 <= seq < len(self.mission):
            return
        item = self.mission[seq]
        sysid, compid = self._gcs
        self.conn.mav.mission_item_int_send(
            sysid,
            compid,
            item.seq,
            item.frame,
            item.command,
            item.current,
            item.autocontinue,
            *item.params,
            item.x,
            item.y,
            item.z,
            0,
        )

    def _on_mission_request_int(self, msg) -> None:
        self._send_item(msg.seq)

    def _on_mission_request(self, msg) -> None:
        self._send_item(msg.seq)

    def _on_mission_clear_all(self, msg) -> None:
        sysid, compid = self._gcs
        if msg.mission_type != 0:  # no fence or rally points to clear
            self.conn.mav.mission_ack_send(sysid, compid, 0, msg.mission_type)
            return
        if self.mission_ack is not None:
            self.conn.mav.mission_ack_send(sysid, compid, self.mission_ack, 0)
            return
        self.mission = []
        self.mission_state = 1
        self.conn.mav.mission_ack_send(sysid, compid, mavlink2.MAV_MISSION_ACCEPTED, 0)

    def _on_mission_ack(self, msg) -> None:
        pass  # the ground station's ACK after a download: counted in the log

    # ------------------------------------------------------------------ command side
    def _ack(self, command: int, result: int) -> None:
        sysid, compid = self._gcs
        self.conn.mav.command_ack_send(command, result, 0, 0, sysid, compid)

    def _on_command_long(self, msg) -> None:
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        )
        self.log.commands.append((msg.command, msg.confirmation, params))
        if msg.command in self.refuse:
            self._ack(msg.command, self.refuse[msg.command])
            return
        if msg.command in self.in_progress:
            self._ack(msg.command, mavlink2.MAV_RESULT_IN_PROGRESS)
        result = self._execute(msg.command, params)
        if msg.command not in self.lose_acks:
            self._ack(msg.command, result)
        if msg.command == mavlink2.MAV_CMD_REQUEST_MESSAGE and params[0] == 148:
            bit = (mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                   if self.param_encoding == "bytewise"
                   else mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)  # fmt: skip
            self.conn.mav.autopilot_version_send(bit, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                 0, 0, 0)  # fmt: skip

    def _execute(self, command: int, params: tuple) -> int:
        accepted = mavlink2.MAV_RESULT_ACCEPTED
        if command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            if params[0] == 1:
                self.armed = True
            elif self.up_m > 0.5 and params[1] != 21196:
                return mavlink2.MAV_RESULT_DENIED
            else:
                self.armed = False
            return accepted
        if command == mavlink2.MAV_CMD_DO_SET_MODE:
            self.custom_mode = int(params[1])
            return accepted
        if command == mavlink2.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or self.custom_mode != GUIDED:
                return mavlink2.MAV_RESULT_DENIED
            self.target = (self.north_m, self.east_m, params[6])
            return accepted
        if command == mavlink2.MAV_CMD_MISSION_START:
            if not self.mission or self.custom_mode != AUTO:
                return mavlink2.MAV_RESULT_DENIED
            self.mission_running = True
            self.mission_seq = 1 if self.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA else 0
            self.mission_state = 3
            return accepted
        if command == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.custom_mode = RTL
            return accepted
        if command == mavlink2.MAV_CMD_NAV_LAND:
            self.custom_mode = LAND
            return accepted
        if command in (mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAV_CMD_REQUEST_MESSAGE):
            return accepted
        return mavlink2.MAV_RESULT_UNSUPPORTED

    def _on_command_int(self, msg) -> None:
        self.log.command_ints.append(
            (
                msg.command,
                msg.frame,
                (msg.param1, msg.param2, msg.param3, msg.param4),
                msg.x,
                msg.y,
                msg.z,
            )
        )
        if msg.command in self.refuse:
            self._ack(msg.command, self.refuse[msg.command])
            return
        if msg.command == mavlink2.MAV_CMD_DO_REPOSITION:
            north_m, east_m, _ = geodetic2ned(msg.x / 1e7, msg.y / 1e7, self.home[2], *self.home)
            self.custom_mode = GUIDED
            self.target = (north_m, east_m, msg.z)
            self._ack(msg.command, mavlink2.MAV_RESULT_ACCEPTED)
            return
        self._ack(msg.command, mavlink2.MAV_RESULT_UNSUPPORTED)

    # -------------------------------------------------------------------- param side
    def _param_value(self, name: str) -> None:
        names = sorted(self.params)
        value, param_type = self.params[name]
        self.conn.mav.param_value_send(
            name.encode(), value, param_type, len(names), names.index(name)
        )

    def _on_param_request_list(self, msg) -> None:
        for index, name in enumerate(sorted(self.params)):
            if index == self.drop_param_index:
                self.drop_param_index = None
                continue
            self._param_value(name)

    def _on_param_request_read(self, msg) -> None:
        names = sorted(self.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._param_value(names[msg.param_index])
        elif msg.param_id in self.params:
            self._param_value(msg.param_id)

    def _on_param_set(self, msg) -> None:
        self.log.param_sets.append((msg.param_id, msg.param_value, msg.param_type))
        if msg.param_id not in self.params:
            return
        if msg.param_id not in self.read_only:
            self.params[msg.param_id] = (msg.param_value, self.params[msg.param_id][1])
        self._param_value(msg.param_id)

    # ------------------------------------------------------------------ the "flight"
    def _item_target(self, item: Stored) -> tuple[float, float, float]:
        if item.x == 0 and item.y == 0:
            return self.north_m, self.east_m, item.z
        north_m, east_m, _ = geodetic2ned(item.x / 1e7, item.y / 1e7, self.home[2], *self.home)
        up_m = item.z - self.home[2] if item.frame in (0, 5) else item.z
        return north_m, east_m, up_m

    def _move(self, target: tuple[float, float, float], dt_s: float) -> bool:
        """Step towards target (vertical first when far below); True once there."""
        dn, de, du = target[0] - self.north_m, target[1] - self.east_m, target[2] - self.up_m
        horizontal_m = math.hypot(dn, de)
        step_h = self.speed_m_s * dt_s
        step_v = self.climb_m_s * dt_s
        if horizontal_m <= step_h:
            self.north_m, self.east_m = target[0], target[1]
        else:
            self.north_m += dn / horizontal_m * step_h
            self.east_m += de / horizontal_m * step_h
        self.up_m += max(-step_v, min(step_v, du))
        return (
            math.hypot(target[0] - self.north_m, target[1] - self.east_m) < 0.01
            and abs(target[2] - self.up_m) < 0.01
        )

    def _land_step(self, dt_s: float) -> bool:
        self.up_m = max(0.0, self.up_m - self.climb_m_s * dt_s)
        if self.up_m == 0.0:
            self.armed = False
            return True
        return False

    def _text(self, text: str) -> None:
        self.statustexts.append(text)
        self.conn.mav.statustext_send(mavlink2.MAV_SEVERITY_INFO, text.encode())

    def _reached(self, seq: int) -> None:
        self.conn.mav.mission_item_reached_send(seq)
        self._text(f"Reached command #{seq}")

    def _step(self, dt_s: float) -> None:
        before = (self.north_m, self.east_m, self.up_m)
        self._fly(dt_s)
        if dt_s > 0:
            self.velocity_m_s = tuple(
                (after - start) / dt_s
                for after, start in zip((self.north_m, self.east_m, self.up_m), before, strict=True)
            )

    def _fly(self, dt_s: float) -> None:
        if not self.armed:
            return
        if self.custom_mode == GUIDED and self.target is not None:
            if self._move(self.target, dt_s):
                self.target = None
        elif self.custom_mode == LAND:
            self._land_step(dt_s)
        elif self.custom_mode == RTL:
            if self._move((0.0, 0.0, max(self.up_m, 5.0)), dt_s) or (
                abs(self.north_m) < 0.01 and abs(self.east_m) < 0.01
            ):
                self._land_step(dt_s)
        elif self.custom_mode == AUTO and self.mission_running:
            self._mission_step(dt_s)

    def _mission_step(self, dt_s: float) -> None:
        if self.mission_seq >= len(self.mission):
            return
        item = self.mission[self.mission_seq]
        done = False
        if item.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED:
            done = True
        elif item.command == mavlink2.MAV_CMD_NAV_LAND:
            done = self._land_step(dt_s)
        elif item.command == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self._move((0.0, 0.0, self.up_m), dt_s):
                done = self._land_step(dt_s)
        else:
            done = self._move(self._item_target(item), dt_s)
        if done:
            self._reached(self.mission_seq)
            self.mission_seq += 1
            if self.mission_seq >= len(self.mission):
                self.mission_running = False
                self.mission_state = 5
                self.mission_seq = len(self.mission) - 1
                self._text("Mission complete")

    # --------------------------------------------------------------------- telemetry
    def _heartbeat(self) -> None:
        base_mode = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0)
        self.conn.mav.heartbeat_send(
            mavlink2.MAV_TYPE_QUADROTOR,
            self.autopilot,
            base_mode,
            self.custom_mode,
            4 if self.armed else 3,
        )

    def _telemetry(self) -> None:
        if self.silent:
            return
        mav = self.conn.mav
        lat_deg, lon_deg, alt_m = ned2geodetic(self.north_m, self.east_m, -self.up_m, *self.home)
        boot_ms = int(time.monotonic() * 1000) & 0xFFFFFFFF
        v_north, v_east, v_up = self.velocity_m_s
        mav.global_position_int_send(
            boot_ms,
            round(lat_deg * 1e7),
            round(lon_deg * 1e7),
            round(alt_m * 1000),
            round(self.up_m * 1000),
            round(v_north * 100),
            round(v_east * 100),
            round(-v_up * 100),
            65535,
        )
        mav.local_position_ned_send(boot_ms, self.north_m, self.east_m, -self.up_m, 0, 0, 0)
        landed = 1 if self.up_m < 0.05 else 2
        mav.extended_sys_state_send(0, landed)
        mav.attitude_send(boot_ms, 0.01, -0.02, 1.0, 0, 0, 0)
        mav.vfr_hud_send(0, math.hypot(v_north, v_east), 57, 50, alt_m, v_up)
        mav.gps_raw_int_send(
            0,
            3,
            round(lat_deg * 1e7),
            round(lon_deg * 1e7),
            round(alt_m * 1000),
            120,
            200,
            0,
            0,
            12,
        )
        mav.battery_status_send(0, 0, 0, 2500, [4100, 4100, 4100] + [65535] * 7, 1250, -1, -1, 87)
        total = len(self.mission)
        mav.mission_current_send(self.mission_seq, total, self.mission_state)
