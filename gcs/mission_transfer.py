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
"""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from core.errors import LinkTimeout, VehicleRefused
from core.mavlink import (
    WireItem,
    home_from_wire,
    home_to_wire,
    item_from_wire,
    item_to_wire,
    wire_from_message,
)
from core.mission.model import Mission
from gcs.link import Link, enum_text

MISSION_TYPE = mavlink2.MAV_MISSION_TYPE_MISSION


def sends_home_item(link: Link) -> bool:
    """Whether wire seq 0 is home for this vehicle (ArduPilot's convention)."""
    return link.wait_vehicle().is_ardupilot


def wire_items(mission: Mission, *, home_item: bool) -> list[WireItem]:
    if home_item:
        return [home_to_wire(mission.home)] + [
            item_to_wire(item, seq=item.seq) for item in mission.items
        ]
    return [item_to_wire(item, seq=item.seq - 1) for item in mission.items]


def mission_from_wire(items: list[WireItem], *, home_item: bool) -> Mission:
    home = None
    if home_item and items:
        home = home_from_wire(items[0])
        items = items[1:]
    flown = tuple(item_from_wire(wire, seq=k + 1) for k, wire in enumerate(items))
    return Mission(items=flown, home=home)


def _send_item(link: Link, wire: WireItem) -> None:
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
        MISSION_TYPE,
    )


def _mission_message_for_us(link: Link, msg) -> bool:
    return link.is_for_us(msg) and getattr(msg, "mission_type", MISSION_TYPE) == MISSION_TYPE


def upload_mission(link: Link, mission: Mission, *, progress=None) -> int:
    """Upload `mission`; returns the number of wire items sent. `progress(sent, total)`."""
    sysid, compid = link.target
    items = wire_items(mission, home_item=sends_home_item(link))
    count = len(items)
    timing = link.timing
    link.mav.mission_count_send(sysid, compid, count, MISSION_TYPE)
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
                    f"mission upload: no answer to {stage} after {timing.mission_retries} "
                    f"retries of {timing.mission_timeout_s:g} s"
                )
            if last_sent is None:
                link.mav.mission_count_send(sysid, compid, count, MISSION_TYPE)
            else:
                _send_item(link, last_sent)
            deadline_s = time.monotonic() + timing.mission_timeout_s
            continue
        kind = msg.get_type()
        if kind not in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"):
            continue
        if not _mission_message_for_us(link, msg):
            continue
        if kind == "MISSION_ACK":
            if msg.type != mavlink2.MAV_MISSION_ACCEPTED:
                raise VehicleRefused(
                    f"mission upload: {enum_text('MAV_MISSION_RESULT', msg.type)}"
                    + _refused_item(mission, last_sent, home_item=sends_home_item(link))
                    + (f"; the vehicle said: {'; '.join(said)}" if said else "")
                )
            if highest_sent == count - 1:
                return count
            raise VehicleRefused(
                f"mission upload: the vehicle accepted after {highest_sent + 1} of {count} items"
            )
        if not 0 <= msg.seq < count:
            raise VehicleRefused(f"mission upload: the vehicle asked for item {msg.seq} of {count}")
        last_sent = items[msg.seq]
        _send_item(link, last_sent)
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


def _request_with_retries(link: Link, send, accept, *, timeout_s: float, what: str):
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
                and _mission_message_for_us(link, msg)
                and msg.type != mavlink2.MAV_MISSION_ACCEPTED
            ):
                raise VehicleRefused(f"{what}: {enum_text('MAV_MISSION_RESULT', msg.type)}")
            if accept(msg):
                return msg
    raise LinkTimeout(f"{what}: no answer after {retries} retries of {timeout_s:g} s")


def download_mission(link: Link, *, progress=None) -> Mission:
    """Download the vehicle's mission (home from seq 0 on an ArduPilot vehicle).
    `progress(received, total)` after each item."""
    sysid, compid = link.target
    timing = link.timing
    count_msg = _request_with_retries(
        link,
        lambda: link.mav.mission_request_list_send(sysid, compid, MISSION_TYPE),
        lambda m: m.get_type() == "MISSION_COUNT" and _mission_message_for_us(link, m),
        timeout_s=timing.mission_timeout_s,
        what="mission download (MISSION_REQUEST_LIST)",
    )
    items: list[WireItem] = []
    for seq in range(count_msg.count):
        msg = _request_with_retries(
            link,
            lambda seq=seq: link.mav.mission_request_int_send(sysid, compid, seq, MISSION_TYPE),
            lambda m, seq=seq: (
                m.get_type() in ("MISSION_ITEM_INT", "MISSION_ITEM")
                and _mission_message_for_us(link, m)
                and m.seq == seq
            ),
            timeout_s=timing.mission_item_timeout_s,
            what=f"mission download (item {seq})",
        )
        items.append(wire_from_message(msg))
        if progress is not None:
            progress(len(items), count_msg.count)
    link.mav.mission_ack_send(sysid, compid, mavlink2.MAV_MISSION_ACCEPTED, MISSION_TYPE)
    return mission_from_wire(items, home_item=sends_home_item(link))


def clear_mission(link: Link) -> None:
    sysid, compid = link.target
    _request_with_retries(
        link,
        lambda: link.mav.mission_clear_all_send(sysid, compid, MISSION_TYPE),
        lambda m: m.get_type() == "MISSION_ACK" and _mission_message_for_us(link, m),
        timeout_s=link.timing.mission_timeout_s,
        what="mission clear",
    )
