"""The companion's ground-station side: a MAVLink 2 vehicle (system 1, component 1).

`GcsServer` owns one or more UDP endpoints (`companion.mav_links`) and is driven by the
caller's single-threaded loop; it never blocks:

    server = GcsServer(autopilot, ["udpin:0.0.0.0:14550"], params=store)
    select(server.sockets, [], [], timeout)
    server.poll(now_wall_s)   # read and handle everything waiting
    server.tick(now_wall_s)   # events, protocol timeouts, parameter stream, telemetry

What it answers (docs/INTEROP.md): HEARTBEAT at 1 Hz with an ArduCopter identity; telemetry
streams with per-message intervals (SET_MESSAGE_INTERVAL 511: -1 disables, 0 restores the
default; GET_MESSAGE_INTERVAL 510); REQUEST_MESSAGE 512 and the legacy
REQUEST_AUTOPILOT_CAPABILITIES 520 and GET_HOME_POSITION 410; a COMMAND_ACK for every
COMMAND_LONG and COMMAND_INT (to the sender's system and component), with a STATUSTEXT
giving the reason of every refusal; flight commands and SET_MODE go to the autopilot;
the mission protocol (`companion.mission_protocol`) and the parameter protocol
(`companion.param_protocol`); TIMESYNC requests; MAVLink FTP refused at once
(`companion.mav_ftp`, so that MAVProxy falls back to the parameter protocol). Autopilot
events become STATUSTEXT ("text"), MISSION_ITEM_REACHED ("reached") and MISSION_CURRENT
("current"); MISSION_CURRENT and HOME_POSITION are also sent whenever they change.

Messages for another system (target_system not 0 and not ours) or another component are
ignored and counted; so is what the server does not handle (for example the legacy
REQUEST_DATA_STREAM, whose rates are per stream group and would override the per-message
intervals). Stream intervals are the vehicle's, shared by all links (as ArduPilot's are).
Nothing raised while handling one message escapes `poll()`: it is counted in
`stats["handler_errors"]` and kept in `last_error`.

Signing (docs/SIGNING.md): `signing` gives each endpoint a `core.signing.LinkSigning`
or None (an unsigned link). A signed link passes on only frames signed with the key and
newer than their stream's last, plus unsigned HEARTBEAT and RADIO_STATUS; an unsigned
heartbeat there does not count as the ground station's for the link-loss failsafe.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from companion import mav_ftp, mav_messages
from companion.interfaces import Autopilot, CommandResult, VehicleStatus, refuse_non_finite
from companion.mav_links import UdpLink, parse_endpoint
from companion.mission_protocol import Client, MissionProtocol
from companion.param_protocol import ParamProtocol
from companion.params import ParamStore
from core import mavlink as mav_wire
from core.mavlink import PARAM_BYTEWISE, PARAM_CAST
from core.signing import LinkSigning, is_signed

# MAV_RESULT
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED
RESULT_NAMES = {
    TEMPORARILY_REJECTED: "temporarily rejected",
    DENIED: "denied",
    UNSUPPORTED: "unsupported",
    FAILED: "failed",
}
# MAV_SEVERITY
WARNING, INFO, DEBUG = (
    mavlink.MAV_SEVERITY_WARNING,
    mavlink.MAV_SEVERITY_INFO,
    mavlink.MAV_SEVERITY_DEBUG,
)
STATUSTEXT_LEN = 50

# The parameters (0-based) the server's own commands read; non-finite ones are refused.
SERVER_USED = {
    mavlink.MAV_CMD_GET_HOME_POSITION: (),
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: (0,),
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: (0, 1),
    mavlink.MAV_CMD_REQUEST_MESSAGE: (0,),
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: (),
}

CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT  # legacy MISSION_ITEM accepted
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)  # no SET_ATTITUDE_TARGET, SET_POSITION_TARGET_*, FENCE, RALLY, FTP, TERRAIN
PARAM_ENCODE_BITS = {
    PARAM_CAST: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,  # ArduPilot
    PARAM_BYTEWISE: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,  # PX4
}

M = mavlink
DEFAULT_RATES_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 5.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 2.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
}
MAX_RATE_HZ = 50.0
QUIET_REPEAT_S = 10.0  # a DEBUG refusal text is not repeated sooner than this
RETRANSMIT_WINDOW_S = 10.0  # a repeated command this soon after the first is a resend
HOME_UNKNOWN = "home position not known yet"
POSITION_TARGETS = frozenset(
    (
        M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT,
    )
)

STAT_NAMES = (
    "rx_datagrams",
    "rx_messages",
    "malformed",
    "unknown_messages",
    "seq_gaps",
    "other_system",
    "other_component",
    "unhandled",
    "handler_errors",
    "commands",
    "commands_refused",
    "commands_retransmitted",
    "tx_messages",
    "tx_errors",
    "tx_dropped",
    "rx_errors",
    "mission_rejected",
    "mission_rerequests",
    "mission_timeouts",
    "params_rejected",
    "position_targets",
    "position_targets_refused",
    "signing_rejected",
)


class GcsServer:
    """MAVLink ground-station endpoints for an `Autopilot` and a `ParamStore`."""

    def __init__(
        self,
        autopilot: Autopilot,
        endpoints: list[str],
        *,
        params: ParamStore,
        system_id: int = 1,
        component_id: int = 1,
        max_mission_items: int | Callable[[], int] = 500,
        mission_timeout_s: float = 0.5,
        mission_retries: int = 5,
        param_rate_hz: float = 400.0,
        peer_timeout_s: float = 10.0,
        rates_hz: dict[int, float] | None = None,
        flight_sw_version: tuple[int, int, int] = (0, 1, 0),
        signing: Sequence[LinkSigning | None] | None = None,
        param_encoding: str = PARAM_CAST,
    ) -> None:
        if not endpoints:
            raise ValueError("at least one ground-station endpoint is needed, got []")
        signing = list(signing) if signing is not None else [None] * len(endpoints)
        if len(signing) != len(endpoints):
            raise ValueError(
                f"signing needs one entry per endpoint ({len(endpoints)}), got {len(signing)}"
            )
        for name, value in (("system_id", system_id), ("component_id", component_id)):
            if not isinstance(value, int) or not 1 <= value <= 255:
                raise ValueError(f"{name} must be 1..255, got {value!r}")
        if not isinstance(params, ParamStore):
            raise ValueError(f"params must be a ParamStore, got {type(params).__name__}")
        self.autopilot = autopilot
        self.system_id = system_id
        self.component_id = component_id
        self.flight_sw_version = flight_sw_version
        self.stats: Counter = Counter({name: 0 for name in STAT_NAMES})
        self.last_error = ""
        parsed = [parse_endpoint(text) for text in endpoints]
        self.links: list[UdpLink] = []
        try:
            for endpoint, link_signing in zip(parsed, signing, strict=True):
                self.links.append(
                    UdpLink(
                        endpoint,
                        system_id=system_id,
                        component_id=component_id,
                        stats=self.stats,
                        peer_timeout_s=peer_timeout_s,
                        signing=link_signing,
                    )
                )
        except BaseException:
            self.close()
            raise
        self._default_intervals_s = _intervals({**DEFAULT_RATES_HZ, **(rates_hz or {})})
        self.intervals_s: dict[int, float | None] = dict(self._default_intervals_s)
        self._next_due_s: dict[int, float] = {}
        self._last_current: tuple[int, int, int] | None = None
        self._last_home: tuple[float, float, float] | None = None
        self._quiet_said: dict[str, float] = {}
        # per sender: (command, params, frame), result, follow-up, wall time
        self._last_command: dict[tuple, tuple] = {}
        self._statustext_id = 0
        self._now_s = 0.0
        self.mission = MissionProtocol(
            autopilot,
            send=self._reply,
            broadcast=self._broadcast,
            say=self.say,
            stats=self.stats,
            timeout_s=mission_timeout_s,
            retries=mission_retries,
            max_items=max_mission_items,
        )
        self.params = ParamProtocol(
            params,
            send=self._reply,
            broadcast=self._broadcast,
            say=self.say,
            stats=self.stats,
            rate_hz=param_rate_hz,
            encoding=param_encoding,
        )
        self._server_commands = {
            mavlink.MAV_CMD_GET_HOME_POSITION: self._cmd_get_home,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_interval,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_capabilities,
        }

    # -- the caller's loop -----------------------------------------------------------
    @property
    def sockets(self) -> list:
        return [link.sock for link in self.links]

    def filenos(self) -> list[int]:
        return [link.fileno() for link in self.links]

    @property
    def local_addresses(self) -> list[tuple[str, int]]:
        return [link.local_address for link in self.links]

    def poll(self, now_wall_s: float) -> int:
        """Read and handle every message waiting on every link; returns how many."""
        self._now_s = now_wall_s
        handled = 0
        for link in self.links:
            for msg, address in link.read(now_wall_s):
                self.stats["rx_messages"] += 1
                handled += 1
                try:
                    self._handle(msg, link, address, now_wall_s)
                except Exception as exc:  # noqa: BLE001 - one bad message must not stop the loop
                    self.stats["handler_errors"] += 1
                    self.last_error = f"{msg.get_type()}: {type(exc).__name__}: {exc}"
        return handled

    def tick(self, now_wall_s: float) -> None:
        """Autopilot events, protocol timeouts, the parameter stream, then telemetry."""
        self._now_s = now_wall_s
        for step in (self._events, self.mission.tick, self.params.tick, self.send_telemetry):
            try:
                step(now_wall_s)
            except Exception as exc:  # noqa: BLE001 - keep serving; counted and kept
                self.stats["handler_errors"] += 1
                self.last_error = f"tick {step.__name__}: {type(exc).__name__}: {exc}"

    def send_telemetry(self, now_wall_s: float) -> None:
        """Every stream whose interval has passed, and MISSION_CURRENT / HOME on change."""
        self._now_s = now_wall_s
        status = self.autopilot.status()
        current = (status.mission_seq, status.mission_total, status.mission_state)
        if current != self._last_current:
            self._send_current(status.mission_seq, status)
        if status.home != self._last_home and status.home is not None:
            self._send_home(status)
        for msg_id, interval in self.intervals_s.items():
            if interval is None:
                continue
            due = self._next_due_s.get(msg_id, now_wall_s)
            if now_wall_s < due:
                continue
            due += interval
            self._next_due_s[msg_id] = due if due > now_wall_s else now_wall_s + interval
            if msg_id == M.MAVLINK_MSG_ID_MISSION_CURRENT:
                self._send_current(status.mission_seq, status)
            elif msg_id == M.MAVLINK_MSG_ID_HOME_POSITION:
                self._send_home(status)
            else:
                msg = mav_messages.TELEMETRY[msg_id](status)
                if msg is not None:
                    self._broadcast(msg)

    def say(self, text: str, severity: int = INFO) -> None:
        """A STATUSTEXT to every ground station (in 50-character chunks if longer)."""
        data = text.encode("ascii", errors="replace")
        if len(data) <= STATUSTEXT_LEN:
            self._broadcast(M.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
        if len(chunks[-1]) == STATUSTEXT_LEN:
            chunks.append(b"")  # the end is a chunk shorter than 50 (the message's rule)
        for seq, chunk in enumerate(chunks):
            self._broadcast(M.MAVLink_statustext_message(severity, chunk, self._statustext_id, seq))

    def close(self) -> None:
        for link in self.links:
            link.close()

    def __enter__(self) -> GcsServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- dispatch --------------------------------------------------------------------
    def _handle(self, msg, link: UdpLink, address, now_s: float) -> None:
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system_id):
            self.stats["other_system"] += 1
            return
        component = getattr(msg, "target_component", 0)
        if component not in (0, self.component_id):
            self.stats["other_component"] += 1
            return
        client = Client(
            link=link, address=address, system=msg.get_srcSystem(), component=msg.get_srcComponent()
        )
        msg_id = msg.get_msgId()
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            if msg.type == mavlink.MAV_TYPE_GCS and (link.signing is None or is_signed(msg)):
                self.autopilot.gcs_heartbeat(now_s)
        elif msg_id in (M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT):
            self._on_command(msg, client)
        elif msg_id in POSITION_TARGETS:  # guided / offboard set-points: no ACK in MAVLink
            self.stats["position_targets"] += 1
            refused = self.autopilot.position_target(mav_wire.position_target(msg))
            if refused:
                self.stats["position_targets_refused"] += 1
                self._say_quietly(refused, WARNING)
        elif msg_id == M.MAVLINK_MSG_ID_SET_MODE:
            result = self.autopilot.set_mode(msg.custom_mode)
            self._ack(client, M.MAVLINK_MSG_ID_SET_MODE, result, "set mode")
        elif msg_id in self.mission.message_ids:
            self.mission.handle(msg, client, now_s)
        elif msg_id in self.params.message_ids:
            self.params.handle(msg, client, now_s)
        elif msg_id == M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
            answer = mav_ftp.reply(msg.payload)  # no files here: refused at once
            if answer is not None:
                self._reply(
                    client,
                    M.MAVLink_file_transfer_protocol_message(
                        0, client.system, client.component, answer
                    ),
                )
        elif msg_id == M.MAVLINK_MSG_ID_TIMESYNC:
            if msg.tc1 == 0:  # a request: answer with our clock in tc1, theirs in ts1
                self._reply(client, M.MAVLink_timesync_message(round(now_s * 1e9), msg.ts1))
        else:
            self.stats["unhandled"] += 1

    # -- commands --------------------------------------------------------------------
    def _on_command(self, msg, client: Client) -> None:
        self.stats["commands"] += 1
        if msg.get_msgId() == M.MAVLINK_MSG_ID_COMMAND_INT:
            params, frame = mav_wire.command_int_params(msg), msg.frame
        else:
            params = (
                msg.param1,
                msg.param2,
                msg.param3,
                msg.param4,
                msg.param5,
                msg.param6,
                msg.param7,
            )
            frame = 0
        # A retransmission (COMMAND_LONG with confirmation > 0, the same command and
        # parameters from the same sender, soon after) means our ACK was lost: answer it
        # again instead of running the command twice. A take-off acted on twice would be
        # refused the second time ("already flying"), and the sender would believe it.
        sender = client.key
        key = (msg.command, tuple(None if v != v else v for v in params), frame)  # NaN == NaN
        last = self._last_command.get(sender)
        confirmation = getattr(msg, "confirmation", 0)
        if (
            confirmation > 0
            and last is not None
            and last[0] == key
            and self._now_s - last[3] <= RETRANSMIT_WINDOW_S
        ):  # fmt: skip
            self.stats["commands_retransmitted"] += 1
            _, result, follow_up, _ = last
            self._reply(client, _ack_message(msg.command, result, client))  # said once already
        else:
            result, follow_up = self._run_command(msg.command, params, frame)
            self._last_command[sender] = (key, result, follow_up, self._now_s)
            self._ack(client, msg.command, result, _command_name(msg.command))
        if result.accepted:
            for answer in follow_up:
                self._reply(client, answer)

    def _run_command(self, command: int, params, frame: int) -> tuple[CommandResult, list]:
        """The result of one command, whatever happens: every command gets one ACK."""
        handler = self._server_commands.get(command)
        try:
            if handler is None:
                return self.autopilot.command(command, params, frame=frame), []
            refused = refuse_non_finite(_command_name(command), params, SERVER_USED[command])
            return (refused, []) if refused is not None else handler(params)
        except Exception as exc:  # noqa: BLE001 - answered FAILED, counted and kept
            self.stats["handler_errors"] += 1
            self.last_error = f"command {command}: {type(exc).__name__}: {exc}"
            return CommandResult(FAILED, f"{_command_name(command)} failed: {exc}"), []

    def _ack(self, client: Client, command: int, result: CommandResult, name: str) -> None:
        self._reply(client, _ack_message(command, result, client))
        if result.accepted:
            return
        self.stats["commands_refused"] += 1
        text = result.reason or f"{name} {RESULT_NAMES.get(result.result, 'refused')}"
        if result.reason == HOME_UNKNOWN:
            self._say_quietly(text)
        else:
            self.say(text, WARNING if result.result != UNSUPPORTED else INFO)

    def _cmd_capabilities(self, params) -> tuple[CommandResult, list]:
        return CommandResult(ACCEPTED), [self._autopilot_version()]

    def _cmd_get_home(self, params) -> tuple[CommandResult, list]:
        home = mav_messages.home_position(self.autopilot.status())
        if home is None:
            return CommandResult(TEMPORARILY_REJECTED, HOME_UNKNOWN), []
        return CommandResult(ACCEPTED), [home]

    def _cmd_request_message(self, params) -> tuple[CommandResult, list]:
        msg_id = _message_id(params[0])
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return CommandResult(ACCEPTED), [self._autopilot_version()]
        if msg_id == M.MAVLINK_MSG_ID_HOME_POSITION:
            return self._cmd_get_home(params)
        if msg_id not in mav_messages.TELEMETRY:
            return CommandResult(UNSUPPORTED, f"message {params[0]:g} cannot be requested"), []
        return CommandResult(ACCEPTED), [mav_messages.TELEMETRY[msg_id](self.autopilot.status())]

    def _cmd_set_interval(self, params) -> tuple[CommandResult, list]:
        msg_id, interval_us = _message_id(params[0]), params[1]
        if msg_id not in self.intervals_s:
            return CommandResult(UNSUPPORTED, f"message {params[0]:g} cannot be streamed"), []
        if msg_id == M.MAVLINK_MSG_ID_HEARTBEAT and interval_us not in (0, 1e6):
            return CommandResult(DENIED, "the heartbeat stays at 1 Hz"), []
        if interval_us == -1:
            self.intervals_s[msg_id] = None
        elif interval_us == 0:
            self.intervals_s[msg_id] = self._default_intervals_s[msg_id]
        elif interval_us > 0 and math.isfinite(interval_us):
            self.intervals_s[msg_id] = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        else:
            return CommandResult(DENIED, f"message interval {interval_us:g} us is not valid"), []
        self._next_due_s.pop(msg_id, None)  # the new rate starts now
        return CommandResult(ACCEPTED), []

    def _cmd_get_interval(self, params) -> tuple[CommandResult, list]:
        msg_id = _message_id(params[0])
        if msg_id not in self.intervals_s:
            interval_us = 0  # "not available"
        elif self.intervals_s[msg_id] is None:
            interval_us = -1  # disabled
        else:
            interval_us = round(self.intervals_s[msg_id] * 1e6)
        return CommandResult(ACCEPTED), [
            M.MAVLink_message_interval_message(max(msg_id, 0), interval_us)
        ]

    def _autopilot_version(self) -> mavlink.MAVLink_message:
        major, minor, patch = self.flight_sw_version
        version = (major << 24) | (minor << 16) | (patch << 8)  # type 0: development
        zeros = [0] * 8
        capabilities = CAPABILITIES | PARAM_ENCODE_BITS[self.params.encoding]
        return M.MAVLink_autopilot_version_message(
            capabilities, version, 0, 0, 0, zeros, zeros, zeros, 0, 0, self.system_id
        )

    # -- events ----------------------------------------------------------------------
    def _events(self, now_s: float) -> None:
        events = self.autopilot.drain_events()
        status: VehicleStatus | None = None
        for event in events:
            if event.kind == "text":
                self.say(event.text, event.severity)
            elif event.kind == "reached":
                self._broadcast(M.MAVLink_mission_item_reached_message(max(event.seq, 0)))
            elif event.kind == "current":
                status = status or self.autopilot.status()
                self._send_current(max(event.seq, 0), status)
            else:
                self.stats["unknown_events"] += 1

    def _send_current(self, seq: int, status: VehicleStatus) -> None:
        self._broadcast(mav_messages.mission_current(seq, status))
        self._last_current = (seq, status.mission_total, status.mission_state)

    def _send_home(self, status: VehicleStatus) -> None:
        msg = mav_messages.home_position(status)
        if msg is not None:
            self._broadcast(msg)
            self._last_home = status.home

    # -- sending ---------------------------------------------------------------------
    def _reply(self, client: Client, msg: mavlink.MAVLink_message) -> None:
        client.link.send(msg, self._now_s, to=client.address)

    def _broadcast(self, msg: mavlink.MAVLink_message) -> None:
        for link in self.links:
            link.send(msg, self._now_s)

    def _say_quietly(self, text: str, severity: int = DEBUG) -> None:
        """A STATUSTEXT (DEBUG unless told), not repeated within QUIET_REPEAT_S (MAVSDK
        asks for home every 2 s until it has it, and streams set-points at 20 Hz: one
        line, not one each time)."""
        said = self._quiet_said.get(text)
        if said is None or self._now_s - said >= QUIET_REPEAT_S:
            self._quiet_said[text] = self._now_s
            self.say(text, severity)


def _message_id(value: float) -> int:
    return int(value) if math.isfinite(value) and value == int(value) else -1


def _intervals(rates_hz: dict[int, float]) -> dict[int, float | None]:
    out: dict[int, float | None] = {}
    for msg_id, rate in rates_hz.items():
        if msg_id not in mav_messages.TELEMETRY:
            raise ValueError(f"no telemetry stream for message id {msg_id!r}")
        if not (isinstance(rate, int | float) and math.isfinite(rate) and rate >= 0):
            raise ValueError(f"stream rate for message {msg_id} must be >= 0 Hz, got {rate!r}")
        out[msg_id] = 1.0 / min(rate, MAX_RATE_HZ) if rate > 0 else None
    return out


def _ack_message(command: int, result: CommandResult, client: Client):
    """The COMMAND_ACK of ``command`` to ``client``."""
    return M.MAVLink_command_ack_message(
        command, result.result, 0, 0, client.system, client.component
    )


def _command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else f"command {command}"
