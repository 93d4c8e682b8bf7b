"""Mission upload, download and clear over a `Link` (mavlink.io, services/mission).

Upload: MISSION_COUNT -> the vehicle asks for each item with MISSION_REQUEST_INT (or the
deprecated MISSION_REQUEST; both are answered with MISSION_ITEM_INT) -> MISSION_ACK.
If the vehicle falls silent for `mission_timeout_s`, the last message is resent (the
count, or the last item), at most `mission_retries` times in a row.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT per item,
re-requested after `mission_item_timeout_s`, out-of-order items dropped -> our
MISSION_ACK. Clear: MISSION_CLEAR_ALL -> MISSION_ACK, resent on timeout.

Item numbering on the wire (see `core.mission.model`): with an ArduPilot vehicle, seq 0
is home and item k is seq k; otherwise item k is seq k - 1 and no home is sent.

Geofence and rally points go the same way with mission types FENCE and RALLY, as the
items of `core.mission.fence` (polygons vertex by vertex, circles, rally points), after
the mission: `upload_mission` sends them when the mission has them, or always when asked
(`fence_and_rally=True`: a QGC .plan, whose empty fence clears the vehicle's, as QGC
does). `download_mission(fence_and_rally=True)` reads them back; a vehicle that answers
MAV_MISSION_UNSUPPORTED for them has none.
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkTimeout, VehicleRefused
from core.mavlink import (
    WireItem,
    home_from_message,
    home_to_wire,
    item_fields,
    item_from_message,
    item_to_wire,
)
from core.mission.fence import (
    GeoItem,
    fence_items,
    rally_from_items,
    rally_items,
    zones_from_items,
)
from core.mission.model import Mission
from gcs.link import Link, enum_text

MISSION_TYPE = mavlink2.MAV_MISSION_TYPE_MISSION
FENCE_TYPE = mavlink2.MAV_MISSION_TYPE_FENCE
RALLY_TYPE = mavlink2.MAV_MISSION_TYPE_RALLY
TYPE_NAMES = {MISSION_TYPE: "mission", FENCE_TYPE: "fence", RALLY_TYPE: "rally"}


def sends_home_item(link: Link) -> bool:
    """Whether wire seq 0 is home for this vehicle (ArduPilot's convention)."""
    return link.wait_vehicle().is_ardupilot


def wire_items(mission: Mission, *, home_item: bool) -> list[WireItem]:
    if home_item:
        return [home_to_wire(mission.home)] + [
            item_to_wire(item, seq=item.seq) for item in mission.items
        ]
    return [item_to_wire(item, seq=item.seq - 1) for item in mission.items]


def mission_from_messages(messages: list, *, home_item: bool) -> Mission:
    """The Mission of downloaded MISSION_ITEM(_INT)s, in wire order."""
    home = None
    if home_item and messages:
        home = home_from_message(messages[0])
        messages = messages[1:]
    flown = tuple(item_from_message(msg, seq=k + 1) for k, msg in enumerate(messages))
    return Mission(items=flown, home=home)


def _send_item(link: Link, wire: WireItem, mission_type: int = MISSION_TYPE) -> None:
    sysid, compid = link.target
    link.mav.mission_item_int_send(
        sysid,
        compid,
        wire.seq,
        wire.frame,
        wire.command,
        wire.current,
        wire.autocontinue,
        wire.param1,
        wire.param2,
        wire.param3,
        wire.param4,
        wire.x,
        wire.y,
        wire.z,
        mission_type,
    )


def _mission_message_for_us(link: Link, msg, mission_type: int = MISSION_TYPE) -> bool:
    return link.is_for_us(msg) and getattr(msg, "mission_type", MISSION_TYPE) == mission_type


def upload_mission(
    link: Link, mission: Mission, *, progress=None, fence_and_rally: bool | None = None
) -> int:
    """Upload `mission`; returns the number of wire items sent. `progress(sent, total)`.
    Then its geofence and rally points: when it has them (`fence_and_rally` None), always
    (True: an empty list clears the vehicle's), or never (False)."""
    items = wire_items(mission, home_item=sends_home_item(link))
    count = _upload(link, items, MISSION_TYPE, progress=progress, mission=mission)
    for mission_type, geo, has in (
        (FENCE_TYPE, fence_items(mission.fence), bool(mission.fence)),
        (RALLY_TYPE, rally_items(mission.rally), bool(mission.rally)),
    ):
        if fence_and_rally or (fence_and_rally is None and has):
            _upload(link, [item_to_wire(g, seq=g.seq) for g in geo], mission_type)
    return count


def _upload(
    link: Link, items: list[WireItem], mission_type: int, *, progress=None, mission=None
) -> int:
    """One list of one mission type: MISSION_COUNT, the items asked for, MISSION_ACK."""
    sysid, compid = link.target
    what = f"{TYPE_NAMES[mission_type]} upload"
    count = len(items)
    timing = link.timing
    link.mav.mission_count_send(sysid, compid, count, mission_type)
    last_sent: WireItem | None = None
    highest_sent = -1
    silent_timeouts = 0
    said: list[str] = []  # the vehicle's STATUSTEXTs during the upload (its reasons)
    deadline_s = time.monotonic() + timing.mission_timeout_s
    while True:
        msg = link.receive(deadline_s)
        if msg is not None and msg.get_type() == "STATUSTEXT":
            said.append(msg.text)
        if msg is None:
            silent_timeouts += 1
            if silent_timeouts > timing.mission_retries:
                stage = "MISSION_COUNT" if last_sent is None else f"item {last_sent.seq}"
                raise LinkTimeout(
                    f"{what}: no answer to {stage} after {timing.mission_retries} "
                    f"retries of {timing.mission_timeout_s:g} s"
                )
            if last_sent is None:
                link.mav.mission_count_send(sysid, compid, count, mission_type)
            else:
                _send_item(link, last_sent, mission_type)
            deadline_s = time.monotonic() + timing.mission_timeout_s
            continue
        kind = msg.get_type()
        if kind not in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"):
            continue
        if not _mission_message_for_us(link, msg, mission_type):
            continue
        if kind == "MISSION_ACK":
            if msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                where = (
                    _refused_item(mission, last_sent, home_item=sends_home_item(link))
                    if mission is not None
                    else (f" at item {last_sent.seq}" if last_sent is not None else "")
                )
                raise VehicleRefused(
                    f"{what}: {enum_text('MAV_MISSION_RESULT', msg.type)}"
                    + where
                    + (f"; the vehicle said: {'; '.join(said)}" if said else "")
                )
            if highest_sent == count - 1:
                return count
            raise VehicleRefused(
                f"{what}: the vehicle accepted after {highest_sent + 1} of {count} items"
            )
        if not 0 <= msg.seq < count:
            raise VehicleRefused(f"{what}: the vehicle asked for item {msg.seq} of {count}")
        last_sent = items[msg.seq]
        _send_item(link, last_sent, mission_type)
        highest_sent = max(highest_sent, msg.seq)
        if progress is not None:
            progress(msg.seq + 1, count)
        silent_timeouts = 0
        deadline_s = time.monotonic() + timing.mission_timeout_s


def _refused_item(mission: Mission, last_sent: WireItem | None, *, home_item: bool) -> str:
    """Which item the vehicle refused: the last it received (it answers each on arrival)."""
    if last_sent is None:
        return " (refused the item count)"
    seq = last_sent.seq if home_item else last_sent.seq + 1
    if not 1 <= seq <= len(mission.items):
        return " (at home, wire item 0)"
    item = mission.items[seq - 1]
    line = mission.line_of(seq)
    where = f", line {line} of {mission.path}" if line else ""
    return f" at item {seq} ({item.command_name} {item.command}{where})"


def _request_with_retries(
    link: Link, send, accept, *, timeout_s: float, what: str, mission_type: int = MISSION_TYPE
):
    """send(); wait for a message accept(msg) is True for; resend on timeout, bounded."""
    retries = link.timing.mission_retries
    for _ in range(retries + 1):
        send()
        deadline_s = time.monotonic() + timeout_s
        while True:
            msg = link.receive(deadline_s)
            if msg is None:
                break
            if (
                msg.get_type() == "MISSION_ACK"
                and _mission_message_for_us(link, msg, mission_type)
                and msg.type != mavlink2.MAV_MISSION_ACCEPTED
            ):
                raise VehicleRefused(f"{what}: {enum_text('MAV_MISSION_RESULT', msg.type)}")
            if accept(msg):
                return msg
    raise LinkTimeout(f"{what}: no answer after {retries} retries of {timeout_s:g} s")


def download_mission(link: Link, *, progress=None, fence_and_rally: bool = False) -> Mission:
    """Download the vehicle's mission (home from seq 0 on an ArduPilot vehicle), and with
    `fence_and_rally` its geofence and rally points. `progress(received, total)` after
    each mission item."""
    items = _download(link, MISSION_TYPE, progress=progress)
    mission = mission_from_messages(items, home_item=sends_home_item(link))
    if not fence_and_rally:
        return mission
    fence, rally = (
        [_geo_item(w, t) for w in _download(link, t, missing_ok=True)]
        for t in (FENCE_TYPE, RALLY_TYPE)
    )
    return Mission(items=mission.items, home=mission.home, fence=zones_from_items(fence),
                   rally=rally_from_items(rally))  # fmt: skip


def _geo_item(msg, mission_type: int) -> GeoItem:
    """A downloaded fence or rally item, decoded as a mission item is (`item_fields`)."""
    fields = item_fields(msg)
    try:
        return GeoItem(seq=fields["seq"], frame=fields["frame"], command=fields["command"],
                       mission_type=mission_type, param1=fields["param1"],
                       param2=fields["param2"], param3=fields["param3"],
                       param4=fields["param4"], lat_deg=fields["lat_deg"],
                       lon_deg=fields["lon_deg"], alt_m=fields["alt_m"])  # fmt: skip
    except ValueError as error:
        raise VehicleRefused(
            f"{TYPE_NAMES[mission_type]} download: vehicle item {msg.seq}: {error}"
        ) from None


def _download(link: Link, mission_type: int, *, progress=None, missing_ok: bool = False) -> list:
    """The MISSION_ITEM(_INT)s of one mission type, in order; [] when `missing_ok` and the
    vehicle has no such type."""
    sysid, compid = link.target
    timing = link.timing
    what = f"{TYPE_NAMES[mission_type]} download"
    try:
        count_msg = _request_with_retries(
            link,
            lambda: link.mav.mission_request_list_send(sysid, compid, mission_type),
            lambda m: (
                m.get_type() == "MISSION_COUNT" and _mission_message_for_us(link, m, mission_type)
            ),
            timeout_s=timing.mission_timeout_s,
            what=f"{what} (MISSION_REQUEST_LIST)",
            mission_type=mission_type,
        )
    except VehicleRefused as refused:
        if missing_ok and "UNSUPPORTED" in str(refused):
            return []
        raise
    items: list = []
    for seq in range(count_msg.count):
        msg = _request_with_retries(
            link,
            lambda seq=seq: link.mav.mission_request_int_send(sysid, compid, seq, mission_type),
            lambda m, seq=seq: (
                m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")
                and _mission_message_for_us(link, m, mission_type)
                and m.seq == seq
            ),
            timeout_s=timing.mission_item_timeout_s,
            what=f"{what} (item {seq})",
            mission_type=mission_type,
        )
        items.append(msg)
        if progress is not None:
            progress(len(items), count_msg.count)
    link.mav.mission_ack_send(sysid, compid, mavlink2.MAV_MISSION_ACCEPTED, mission_type)
    return items


def clear_mission(link: Link, *, fence_and_rally: bool = False) -> None:
    """MISSION_CLEAR_ALL of the mission, and with `fence_and_rally` of the fence and the
    rally points too (one clear per type, which every vehicle answers alike)."""
    sysid, compid = link.target
    kinds = (MISSION_TYPE, FENCE_TYPE, RALLY_TYPE) if fence_and_rally else (MISSION_TYPE,)
    for kind in kinds:
        _request_with_retries(
            link,
            lambda kind=kind: link.mav.mission_clear_all_send(sysid, compid, kind),
            lambda m, kind=kind: (
                m.get_type() == "MISSION_ACK" and _mission_message_for_us(link, m, kind)
            ),
            timeout_s=link.timing.mission_timeout_s,
            what=f"{TYPE_NAMES[kind]} clear",
            mission_type=kind,
        )
