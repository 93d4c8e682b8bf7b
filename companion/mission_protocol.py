"""The vehicle side of the MAVLink mission protocol (https://mavlink.io/en/services/mission.html).

Upload: MISSION_COUNT -> MISSION_REQUEST_INT seq 0..n-1 (to the client's system and
component) -> MISSION_ITEM_INT, or the legacy MISSION_ITEM with float degrees (then the
following requests are plain MISSION_REQUEST, the style the client used) -> after the
last item the whole mission goes to `autopilot.replace_mission`, which validates and
installs it atomically -> MISSION_ACK with its result. Each item is built with
`core.mission.plan.make_item`; a bad item ends the upload at once with the
MAV_MISSION_* code naming the field and a STATUSTEXT with the reason, and the old
mission stays. A request not answered within `timeout_s` is sent again, `retries` times,
then the upload is cancelled (MISSION_ACK OPERATION_CANCELLED). An item with a later seq
than expected is answered by asking again for the expected one, and counts as a retry:
past `retries` of them the upload ends with MISSION_ACK INVALID_SEQUENCE; an earlier seq
(a duplicate crossing our request) is ignored. MISSION_COUNT 0 clears the mission.

Download: MISSION_REQUEST_LIST -> MISSION_COUNT; each MISSION_REQUEST_INT / MISSION_REQUEST
is answered with MISSION_ITEM_INT / MISSION_ITEM from a snapshot taken at the
REQUEST_LIST (so an upload meanwhile cannot mix two missions); the client's MISSION_ACK
ends it. Items go back exactly as they were uploaded.

Geofence and rally points (mission types FENCE and RALLY) go the same way, each item
built with `core.mission.fence.make_geo_item`; the whole list goes to
`autopilot.replace_geo(mission_type, items)` (which checks the polygons and installs it,
or refuses it and keeps the old one) and comes back from `autopilot.geo_items(type)` on
a download. Count 0 or MISSION_CLEAR_ALL of that type clears it; MISSION_CLEAR_ALL of
type ALL clears the mission, the fence and the rally points.

One upload at a time: MISSION_COUNT from another peer during an upload is answered
DENIED; a new MISSION_COUNT from the same peer restarts its upload. A peer is its address
and MAVLink ids (`Client.key`), so ground stations sharing ids are kept apart. Since every
request and every wrong item counts towards `retries`, an upload that makes no progress
ends within `timeout_s * (retries + 1)`: no peer blocks another for longer.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from companion import mav_messages
from companion.interfaces import Autopilot
from core import mavlink as mav_wire
from core.mission.fence import make_geo_item
from core.mission.plan import (
    MissionItem,
    make_item,
)

MISSION = mavlink.MAV_MISSION_TYPE_MISSION  # the mission_type of an answer by default
GEO_TYPES = frozenset({mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY})
TYPES = GEO_TYPES | {MISSION}
TYPE_NAMES = {MISSION: "mission", mavlink.MAV_MISSION_TYPE_FENCE: "fence",
              mavlink.MAV_MISSION_TYPE_RALLY: "rally"}  # fmt: skip

DOWNLOAD_IDLE_S = 5.0  # a download snapshot is dropped after this long without requests
REACK_S = 3.0  # how long a finished upload's ACK is repeated for a repeated last item


@dataclass(frozen=True, kw_only=True)
class Client:
    """Who sent a message and how to answer: the link, its address, its MAVLink ids."""

    link: object  # companion.mav_links.UdpLink
    address: tuple[str, int]
    system: int
    component: int

    @property
    def key(self) -> tuple:
        """One peer: its address on its link and its MAVLink ids. Two ground stations
        that share the usual ids (255/190) are still two peers (issue 17)."""
        return (id(self.link), self.address, self.system, self.component)


@dataclass(kw_only=True)
class _Upload:
    client: Client
    count: int
    mission_type: int = MISSION
    items: list = field(default_factory=list)
    legacy: bool = False
    deadline_s: float = 0.0
    tries: int = 0

    @property
    def expected(self) -> int:
        return len(self.items)


@dataclass(kw_only=True)
class _Finished:
    key: tuple
    last_seq: int
    result: int
    until_s: float
    mission_type: int = MISSION


@dataclass(kw_only=True)
class _Download:
    items: list[MissionItem]
    idle_until_s: float


Send = Callable[[Client, mavlink.MAVLink_message], None]
Say = Callable[[str, int], None]


class MissionProtocol:
    """Mission upload, download, clear and set-current for one vehicle."""

    def __init__(
        self,
        autopilot: Autopilot,
        *,
        send: Send,
        broadcast: Callable[[mavlink.MAVLink_message], None],
        say: Say,
        stats: Counter,
        timeout_s: float = 0.5,
        retries: int = 5,
        max_items: int | Callable[[], int] = 500,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"mission timeout_s must be > 0, got {timeout_s!r}")
        if retries < 0:
            raise ValueError(f"mission retries must be >= 0, got {retries!r}")
        self.autopilot = autopilot
        self._send = send
        self._broadcast = broadcast
        self._say = say
        self.stats = stats
        self.timeout_s = timeout_s
        self.retries = retries
        self.max_items = max_items
        self.upload: _Upload | None = None
        self._finished: _Finished | None = None
        self._downloads: dict[tuple, _Download] = {}
        self._handlers = {
            mavlink.MAVLINK_MSG_ID_MISSION_COUNT: self._on_count,
            mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT: self._on_item,
            mavlink.MAVLINK_MSG_ID_MISSION_ITEM: self._on_item,
            mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._on_request_list,
            mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT: self._on_request,
            mavlink.MAVLINK_MSG_ID_MISSION_REQUEST: self._on_request,
            mavlink.MAVLINK_MSG_ID_MISSION_ACK: self._on_ack,
            mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._on_clear_all,
            mavlink.MAVLINK_MSG_ID_MISSION_SET_CURRENT: self._on_set_current,
        }

    @property
    def message_ids(self) -> frozenset[int]:
        return frozenset(self._handlers)

    def handle(self, msg: mavlink.MAVLink_message, client: Client, now_s: float) -> None:
        self._handlers[msg.get_msgId()](msg, client, now_s)

    def tick(self, now_s: float) -> None:
        """Re-request on timeout; give up after `retries`; forget idle downloads."""
        up = self.upload
        if up is not None and now_s >= up.deadline_s:
            if up.tries >= self.retries:
                self.upload = None
                self.stats["mission_timeouts"] += 1
                self._ack(up.client, mavlink.MAV_MISSION_OPERATION_CANCELLED)
                self._say(
                    f"Mission upload cancelled: no item {up.expected} of {up.count} after "
                    f"{up.tries + 1} requests",
                    mavlink.MAV_SEVERITY_WARNING,
                )
            else:
                up.tries += 1
                self.stats["mission_rerequests"] += 1
                self._request(up, now_s)
        for key in [k for k, d in self._downloads.items() if now_s > d.idle_until_s]:
            del self._downloads[key]

    # -- upload --------------------------------------------------------------------
    def _on_count(self, msg, client: Client, now_s: float) -> None:
        mission_type = msg.mission_type
        if mission_type not in TYPES:
            self._refuse(
                client,
                mavlink.MAV_MISSION_UNSUPPORTED,
                f"Mission upload of type {mission_type} is not supported",
                mission_type,
            )
            return
        if self.upload is not None and self.upload.client.key != client.key:
            other = self.upload.client
            self._refuse(
                client,
                mavlink.MAV_MISSION_DENIED,
                f"Mission upload refused: one from {other.system}/{other.component} is in progress",
                mission_type,
            )
            return
        self.upload = None
        self._finished = None
        if msg.count == 0:
            result, reason = self._replace(mission_type, [])
            self._finish(client, -1, result, reason, now_s, mission_type)
            return
        max_items = int(self.max_items()) if callable(self.max_items) else self.max_items
        if msg.count > max_items:
            self._refuse(
                client,
                mavlink.MAV_MISSION_NO_SPACE,
                f"Mission refused: {msg.count} items, the limit is {max_items}",
                mission_type,
            )
            return
        self.upload = _Upload(client=client, count=msg.count, mission_type=mission_type)
        self._request(self.upload, now_s)

    def _replace(self, mission_type: int, items: list) -> tuple[int, str]:
        if mission_type == MISSION:
            if not items:
                return self.autopilot.clear_mission()
            return self.autopilot.replace_mission(items)
        return self.autopilot.replace_geo(mission_type, items)

    def _on_item(self, msg, client: Client, now_s: float) -> None:
        up = self.upload
        if up is not None and up.client.key == client.key and msg.mission_type != up.mission_type:
            self.stats["mission_unexpected"] += 1
            return
        if up is None or up.client.key != client.key:
            done = self._finished
            if (
                done
                and done.key == client.key
                and msg.seq == done.last_seq
                and msg.mission_type == done.mission_type
                and now_s <= done.until_s
            ):
                # our ACK was lost: the client sent the last item again
                self._ack(client, done.result, done.mission_type)
            else:
                self.stats["mission_unexpected"] += 1
            return
        up.client = client  # answer where it now talks from
        up.legacy = msg.get_msgId() == mavlink.MAVLINK_MSG_ID_MISSION_ITEM
        if msg.seq < up.expected:
            self.stats["mission_duplicates"] += 1
            return
        if msg.seq > up.expected:
            self.stats["mission_out_of_order"] += 1
            up.tries += 1  # a wrong item counts as a retry: the upload cannot loop forever
            if up.tries > self.retries:
                self.upload = None
                self._refuse(
                    client,
                    mavlink.MAV_MISSION_INVALID_SEQUENCE,
                    f"Mission upload cancelled: item {msg.seq} sent {up.tries} times "
                    f"instead of {up.expected}",
                    up.mission_type,
                )
                return
            self._request(up, now_s)
            return
        fields = mav_wire.item_fields(msg)
        if up.mission_type == MISSION:
            item, result, reason = make_item(**fields)
        else:
            item, result, reason = make_geo_item(up.mission_type, **fields)
        if item is None:
            self.upload = None
            what = "Mission" if up.mission_type == MISSION else TYPE_NAMES[up.mission_type].title()
            self._refuse(client, result, f"{what} item {msg.seq}: {_short(reason)}",
                         up.mission_type)  # fmt: skip
            return
        up.items.append(item)
        up.tries = 0
        if up.expected < up.count:
            self._request(up, now_s)
            return
        self.upload = None
        result, reason = self._replace(up.mission_type, list(up.items))
        self._finish(client, msg.seq, result, reason, now_s, up.mission_type)

    def _finish(
        self,
        client: Client,
        last_seq: int,
        result: int,
        reason: str,
        now_s: float,
        mission_type: int = MISSION,
    ) -> None:
        self._finished = _Finished(key=client.key, last_seq=last_seq, result=result,
                                   until_s=now_s + REACK_S, mission_type=mission_type)  # fmt: skip
        if result == mavlink.MAV_MISSION_ACCEPTED:
            self.stats["missions_accepted"] += 1
            self._ack(client, result, mission_type)
        else:
            what = TYPE_NAMES[mission_type].title()
            self._refuse(client, result, f"{what} refused: {_short(reason) or 'error'}",
                         mission_type)  # fmt: skip

    def _request(self, up: _Upload, now_s: float) -> None:
        cls = (
            mavlink.MAVLink_mission_request_message
            if up.legacy
            else mavlink.MAVLink_mission_request_int_message
        )
        self._send(
            up.client,
            cls(up.client.system, up.client.component, up.expected, up.mission_type),
        )
        up.deadline_s = now_s + self.timeout_s

    # -- download ------------------------------------------------------------------
    def _on_request_list(self, msg, client: Client, now_s: float) -> None:
        mission_type = msg.mission_type
        if mission_type not in TYPES:
            self._refuse(
                client,
                mavlink.MAV_MISSION_UNSUPPORTED,
                f"Mission download of type {mission_type} is not supported",
                mission_type,
            )
            return
        items = self._stored(mission_type)
        self._downloads[(client.key, mission_type)] = _Download(
            items=items, idle_until_s=now_s + DOWNLOAD_IDLE_S
        )
        self._send(
            client,
            mavlink.MAVLink_mission_count_message(
                client.system, client.component, len(items), mission_type
            ),
        )

    def _stored(self, mission_type: int) -> list:
        if mission_type == MISSION:
            return list(self.autopilot.mission_items())
        return list(self.autopilot.geo_items(mission_type))

    def _on_request(self, msg, client: Client, now_s: float) -> None:
        legacy = msg.get_msgId() == mavlink.MAVLINK_MSG_ID_MISSION_REQUEST
        mission_type = msg.mission_type
        if mission_type not in TYPES:
            self.stats["mission_bad_requests"] += 1
            self._ack(client, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        download = self._downloads.get((client.key, mission_type))
        if download is not None:
            download.idle_until_s = now_s + DOWNLOAD_IDLE_S
            items = download.items
        else:
            items = self._stored(mission_type)
        if not 0 <= msg.seq < len(items):
            self.stats["mission_bad_requests"] += 1
            self._ack(client, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        self._send(
            client,
            mav_wire.item_message(items[msg.seq], client.system, client.component, legacy=legacy,
                                  mission_type=mission_type),
        )  # fmt: skip

    def _on_ack(self, msg, client: Client, now_s: float) -> None:
        if self.upload is not None and self.upload.client.key == client.key:
            self.upload = None  # the client gave up or cancelled
            self.stats["mission_cancelled_by_client"] += 1
        self._downloads.pop((client.key, msg.mission_type), None)

    # -- clear and current ---------------------------------------------------------
    def _on_clear_all(self, msg, client: Client, now_s: float) -> None:
        mission_type = msg.mission_type
        if mission_type not in TYPES | {mavlink.MAV_MISSION_TYPE_ALL}:
            self._refuse(
                client,
                mavlink.MAV_MISSION_UNSUPPORTED,
                f"Mission clear of type {mission_type} is not supported",
                mission_type,
            )
            return
        kinds = sorted(TYPES) if mission_type == mavlink.MAV_MISSION_TYPE_ALL else [mission_type]
        for kind in kinds:
            result, reason = self._replace(kind, [])
            if result != mavlink.MAV_MISSION_ACCEPTED:
                self._refuse(client, result, f"Mission clear refused: {reason or 'error'}",
                             mission_type)  # fmt: skip
                return
        self._ack(client, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def _on_set_current(self, msg, client: Client, now_s: float) -> None:
        if not self.autopilot.set_current(msg.seq):
            self.stats["mission_rejected"] += 1
            self._say(
                f"Mission item {msg.seq} cannot be made current", mavlink.MAV_SEVERITY_WARNING
            )
        status = self.autopilot.status()  # the answer is MISSION_CURRENT, as it now is
        self._broadcast(mav_messages.mission_current(status.mission_seq, status))

    # -- answers -------------------------------------------------------------------
    def _ack(self, client: Client, result: int, mission_type: int = MISSION) -> None:
        self._send(
            client,
            mavlink.MAVLink_mission_ack_message(
                client.system, client.component, result, mission_type
            ),
        )

    def _refuse(
        self,
        client: Client,
        result: int,
        text: str,
        mission_type: int = MISSION,
    ) -> None:
        self.stats["mission_rejected"] += 1
        self._ack(client, result, mission_type)
        self._say(text, mavlink.MAV_SEVERITY_WARNING)


def _short(reason: str) -> str:
    return reason.removeprefix("<mission>: ")
