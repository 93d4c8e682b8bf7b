"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT as ArduCopter's GUIDED takes them (issue 19).

Before, the companion ignored both messages: MAVSDK's Offboard and other tools' guided
"go to" did nothing. The autopilot is driven by its own commands and control steps
(tests/autopilot_states.py); the set-points go through the real decoder (core.mavlink)."""

from __future__ import annotations

import math

import pytest
from autopilot_states import HOME, flying, nav, ready
from gcs_server_fakes import Clock, FakeAutopilot, GroundStation, make_server
from pymavlink.dialects.v20 import common as mavlink

from core.geodesy import ned2geodetic
from core.mavlink import position_target

M = mavlink
POS_ONLY = 0b0000_1111_1111_1000  # ignore velocity, acceleration, yaw, yaw rate
VEL_ONLY = 0b0000_1111_1100_0111
POS_YAW = 0b0000_1001_1111_1000  # MAVSDK's set_position_ned: yaw, no yaw rate


def local(frame=M.MAV_FRAME_LOCAL_NED, mask=POS_ONLY, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0),
          yaw=0.0, yaw_rate=0.0, accel=(0.0, 0.0, 0.0)):  # fmt: skip
    msg = M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *pos, *vel, *accel, yaw, yaw_rate
    )
    return position_target(_decoded(msg))


def global_int(lat, lon, alt, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask=POS_ONLY):
    msg = M.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, round(lat * 1e7), round(lon * 1e7), alt, 0, 0, 0, 0, 0, 0, 0, 0
    )
    return position_target(_decoded(msg))


def _decoded(msg):
    """Through the wire and back, as the server gets it."""
    mav = M.MAVLink(None)
    return mav.decode(bytearray(msg.pack(mav)))


def step(ap, t_s: float, pos=(0.0, 0.0, -10.0)):
    return ap.step(nav(t_s, down_m=pos[2], landed=False, pos_ned_m=pos), wall_time_s=t_s,
                   yaw_rad=0.0)  # fmt: skip


def test_a_local_position_set_point_in_guided_is_flown():
    ap = flying()
    assert ap.position_target(local(mask=POS_YAW, pos=(20.0, 5.0, -12.0), yaw=math.pi / 2)) == ""
    target = step(ap, 10.1)
    assert target.pos_ned_m == pytest.approx((20.0, 5.0, -12.0))
    assert target.yaw_rad == pytest.approx(math.pi / 2) and ap.s.mode == "guided"


def test_offset_and_body_frames_are_from_where_the_vehicle_is_and_its_heading():
    ap = flying()
    step(ap, 10.1, pos=(3.0, 4.0, -10.0))
    ap.s.yaw_hold_rad = math.pi / 2  # facing east
    assert ap.position_target(local(M.MAV_FRAME_LOCAL_OFFSET_NED, pos=(1.0, 0.0, 0.0))) == ""
    assert ap.s.goto_point == pytest.approx((4.0, 4.0, -10.0))
    assert ap.position_target(local(M.MAV_FRAME_BODY_OFFSET_NED, pos=(2.0, 0.0, -1.0))) == ""
    assert ap.s.goto_point == pytest.approx((3.0, 6.0, -11.0))  # 2 m forward is east


def test_a_global_set_point_lands_on_its_ned_point():
    ap = flying()
    lat, lon, _ = ned2geodetic(30.0, -10.0, 0.0, *HOME)
    assert ap.position_target(global_int(float(lat), float(lon), 15.0)) == ""
    assert ap.s.goto_point == pytest.approx((30.0, -10.0, -15.0), abs=0.01)
    amsl = global_int(float(lat), float(lon), HOME[2] + 8.0, frame=M.MAV_FRAME_GLOBAL_INT)
    assert ap.position_target(amsl) == ""
    assert ap.s.goto_point[2] == pytest.approx(-8.0, abs=0.01)


def test_a_velocity_set_point_flies_at_that_speed_and_stops_after_3_s():
    ap = flying()
    assert ap.position_target(local(mask=VEL_ONLY, vel=(2.0, 0.0, 0.0))) == ""
    target = step(ap, 10.1)
    assert target.speed_mps == pytest.approx(2.0)
    assert target.pos_ned_m[0] > 30.0 and target.pos_ned_m[1] == pytest.approx(0.0)
    carrot = ap.s.goto_point
    assert ap.position_target(local(mask=VEL_ONLY, vel=(2.0, 0.0, 0.0))) == ""  # resent
    assert ap.s.goto_point == carrot  # the same path, not a new one every 50 ms
    step(ap, 13.2, pos=(6.0, 0.0, -10.0))  # 3.1 s without a new one
    assert ap.s.guided_vel_mps is None and ap.s.goto_point == (6.0, 0.0, -10.0)
    assert any("timed out" in e.text for e in ap.drain_events())


@pytest.mark.parametrize(
    ("target", "why"),
    [
        (local(mask=0b0000_1111_1111_1111), "neither position nor velocity"),
        (local(mask=0b0000_1110_0011_1111, accel=(1.0, 0.0, 0.0)), "acceleration"),
        (local(mask=0b0000_0101_1111_1000, yaw_rate=0.5), "yaw rate"),
        (local(frame=M.MAV_FRAME_LOCAL_ENU, pos=(1.0, 1.0, 1.0)), "frame"),
        (global_int(47.4, 8.5, 10.0, frame=M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), "frame"),
        (local(pos=(5000.0, 0.0, -10.0)), "geofence"),
        (local(pos=(math.nan, 0.0, -10.0)), "not finite"),
    ],
)
def test_what_cannot_be_flown_is_refused_with_the_reason(target, why):
    ap = flying()
    before = ap.s.goto_point
    assert why in ap.position_target(target)
    assert ap.s.goto_point == before


def test_set_points_outside_guided_flight_are_refused():
    on_ground = ready()
    assert "not flying" in on_ground.position_target(local(pos=(1.0, 1.0, -5.0)))
    ap = flying()
    assert ap.command(20, ()).accepted  # RTL
    assert "mode return, not GUIDED" in ap.position_target(local(pos=(1.0, 1.0, -5.0)))


def test_a_set_point_is_floored_at_1_m_above_home():
    ap = flying()
    assert ap.position_target(local(pos=(5.0, 5.0, 3.0))) == ""
    assert ap.s.goto_point == (5.0, 5.0, -1.0)


class Refusing(FakeAutopilot):
    def position_target(self, target) -> str:
        super().position_target(target)
        return "guided set-point refused: acceleration set-points not supported"


def test_the_server_passes_set_points_on_and_says_a_refusal_once_not_at_20_hz():
    autopilot = Refusing()
    server = make_server(autopilot)
    gs = GroundStation(server, Clock())
    try:
        for _ in range(20):
            gs.send(M.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0, 1, 2, 3, 0, 0, 0, 1, 0, 0, 0, 0))  # fmt: skip
        gs.expect("STATUSTEXT", lambda m: "acceleration" in m.text)
        gs.pump(0.1)
        assert len(autopilot.called("position_target")) == 20
        assert not [m for m in gs.unread("STATUSTEXT") if "acceleration" in m.text]
        assert server.stats["position_targets_refused"] == 20
    finally:
        gs.close()
        server.close()
