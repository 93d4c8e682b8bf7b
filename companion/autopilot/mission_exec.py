"""Mission execution: the mission installed (checked, atomically), started, and flown
item by item along the plan of `core.mission.plan`.

DO_JUMP (177) as ArduPilot's: param1 the item to go on from, param2 how many times to
jump (-1 for ever), so the items between are flown param2 + 1 times; each jump says
so and makes the target the current item (MISSION_CURRENT); once its jumps are done
the DO_JUMP is passed. The counts start again when the mission is (re)started from its
beginning or replaced. Camera items are said (STATUSTEXT, and so the log's events) and
passed. When the last item is done the vehicle says "mission complete" and what it does
next: holds at the last waypoint, or returns, or lands."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from companion.autopilot.state import (
    ACCEPTED,
    DENIED,
    LANDED_ON_GROUND,
    WARNING,
    NavState,
    Target,
    _Leg,
)
from companion.interfaces import CommandResult, Event
from core.mission.plan import MissionItem, MissionLimits, PlanStep, build_plan, check_items

JUMP_PASSES_MAX = 10_000  # items passed in one control step before a jump loop is stopped


class MissionExecution:
    """The mission half of `FlightAutopilot` (a mixin: it uses the autopilot's state)."""

    def _set_current(self, seq: int) -> None:
        if seq != self.mission_seq:
            self.mission_seq = seq
            self._emit(Event(kind="current", seq=seq))

    def mission_items(self) -> list[MissionItem]:
        return list(self.items)

    def limits(self) -> MissionLimits:
        return MissionLimits(max_items=int(self.p["Q_MIS_MAX_ITEMS"]),
                             ceiling_m=self.p["FENCE_ALT_MAX"],
                             fence_radius_m=self.p["FENCE_RADIUS"])  # fmt: skip

    def replace_mission(self, items: list[MissionItem]) -> tuple[int, str]:
        result, reason = check_items(items, self.limits(), self.home)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.say(f"mission refused: {reason}", WARNING)
            return result, reason
        if self.s.mode == "mission" and self.s.armed:
            self.say("mission replaced in flight: holding", WARNING)
            self._set_mode("hold", "mission replaced")
        self.items = list(items)
        self.s.jumps_done = {}
        self.s.mission_started = self.s.mission_complete = False
        self.s.plan, self.s.leg = [], None
        self._set_current(0)
        self.say(f"mission of {len(items)} items accepted")
        return mavlink.MAV_MISSION_ACCEPTED, ""

    def clear_mission(self) -> tuple[int, str]:
        return self.replace_mission([])

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < max(1, len(self.items)):
            return False
        self._set_current(seq)
        if self.s.mode == "mission" and self.nav is not None:
            self._start_plan_at(seq)
        return True

    def _cmd_auto(self) -> CommandResult:
        if not self.items:
            return CommandResult(DENIED, "AUTO refused: no mission")
        if not self.s.armed:
            self._set_mode("mission", "starts when armed")
            return CommandResult(ACCEPTED)
        return self._cmd_mission_start(None)

    def _cmd_mission_start(self, first: int | None) -> CommandResult:
        if not self.items:
            return CommandResult(DENIED, "mission start refused: no mission")
        if not self.s.armed:
            return CommandResult(DENIED, "mission start refused: not armed")
        if self.home is None:
            return CommandResult(DENIED, "mission start refused: home not set")
        self._begin_mission(first)
        return CommandResult(ACCEPTED)

    def _begin_mission(self, first: int | None) -> None:
        self._set_mode("mission")
        start = first if first is not None else (self.mission_seq if not self.s.mission_complete
                                                 else 0)  # fmt: skip
        if first is not None or self.s.mission_complete or start == 0:
            self.s.jumps_done = {}  # started again from the beginning: jumps counted anew
        self.s.mission_complete = False
        self.s.mission_started = True
        self._start_plan_at(start)

    # -- mission ---------------------------------------------------------------------
    def _start_plan_at(self, seq: int) -> None:
        here = self.nav.pos_ned_m if self.nav else (0.0, 0.0, 0.0)
        self.s.plan = build_plan(self.items, self.home, here,
                                 default_radius_m=self.si.wp_radius_m)  # fmt: skip
        idx = next((i for i, st in enumerate(self.s.plan) if st.seq >= seq), len(self.s.plan))
        self.s.plan_index = idx
        self.s.leg = None
        if self.s.landed_state == LANDED_ON_GROUND and not (
            idx < len(self.s.plan) and self.s.plan[idx].kind == "takeoff"
        ):
            # A mission without a take-off item (MAVSDK sends none): climb first.
            first_alt = next((-st.target_ned_m[2] for st in self.s.plan[idx:]
                              if st.target_ned_m is not None), self.p["Q_TKOFF_ALT"])  # fmt: skip
            self.s.takeoff_alt_m = max(2.0, first_alt)
            self.s.rtl_phase = "mission-takeoff"
        else:
            self.s.rtl_phase = ""

    def _mission_target(self, nav: NavState) -> Target:
        s = self.s
        if s.rtl_phase == "mission-takeoff":
            if -nav.pos_ned_m[2] >= s.takeoff_alt_m - 0.5:
                s.rtl_phase = ""
            else:
                return self._takeoff_target(nav, s.takeoff_alt_m)
        passes = 0
        while s.plan_index < len(s.plan):
            passes += 1
            if passes > JUMP_PASSES_MAX:
                self.say("mission: jumps go round without a NAV item: holding", WARNING)
                s.plan_index = len(s.plan)
                break
            step = s.plan[s.plan_index]
            self._set_current(step.seq)
            if step.kind == "jump":
                if not self._jump(step):
                    self._reached(step)
                continue
            if step.kind == "camera":
                self.say(f"item {step.seq} {step.note} (logged: no camera on board)")
                self._reached(step)
                continue
            if step.kind == "speed":
                if step.speed_mps is not None:
                    s.speed_mps = step.speed_mps
                self._reached(step)
                continue
            if step.kind == "rtl":
                self._reached(step)
                self._start_return("mission item")
                return self._return_target(nav)
            if step.kind == "land":
                if step.target_ned_m is not None and s.leg is None:
                    s.leg = _Leg(step, nav.pos_ned_m)
                if step.target_ned_m is not None:
                    t = step.target_ned_m
                    if math.hypot(t[0] - nav.pos_ned_m[0], t[1] - nav.pos_ned_m[1]) > 1.0:
                        return self._fly_target(s.leg.start_ned_m, (t[0], t[1], nav.pos_ned_m[2]))
                self._reached(step)
                self._set_mode("land", "mission item")
                s.hold_point = nav.pos_ned_m
                return self._land_target(nav)
            if step.kind == "takeoff":
                if (
                    s.landed_state == LANDED_ON_GROUND
                    or -nav.pos_ned_m[2] < -step.target_ned_m[2] - 0.5
                ):
                    return self._takeoff_target(nav, -step.target_ned_m[2])
                self._reached(step)
                continue
            # waypoint / loiter
            if s.leg is None or s.leg.step is not step:
                s.leg = _Leg(step, nav.pos_ned_m)
            t = step.target_ned_m
            dist = math.dist(t, nav.pos_ned_m)
            if s.leg.arrived_s is None and dist <= step.radius_m:
                s.leg.arrived_s = nav.time_s
            if s.leg.arrived_s is not None and nav.time_s - s.leg.arrived_s >= step.hold_s:
                self._reached(step)
                if s.plan_index >= len(s.plan):
                    break
                continue
            return self._fly_target(s.leg.start_ned_m, t, yaw_deg=step.yaw_deg)
        if not s.mission_complete:
            self._mission_done(None)
        return self._fly_target(None, s.hold_point)

    def _jump(self, step: PlanStep) -> bool:
        """Jump if the DO_JUMP has jumps left (True), else False: pass it."""
        s = self.s
        done = s.jumps_done.get(step.seq, 0)
        if step.repeat != -1 and done >= step.repeat:
            return False
        target = next((i for i, st in enumerate(s.plan) if st.seq == step.jump_seq), None)
        if target is None:  # refused at upload (check_items); kept safe here
            return False
        s.jumps_done[step.seq] = done + 1
        times = "for ever" if step.repeat == -1 else f"{done + 1} of {step.repeat}"
        self.say(f"item {step.seq}: jump to item {step.jump_seq} ({times})")
        s.plan_index, s.leg = target, None
        self._set_current(step.jump_seq)
        return True

    def _reached(self, step: PlanStep) -> None:
        self._emit(Event(kind="reached", seq=step.seq))
        if step.kind in ("waypoint", "loiter", "takeoff"):
            self.say(f"reached item {step.seq}")
        self.s.plan_index += 1
        self.s.leg = None
        if self.s.plan_index >= len(self.s.plan):
            self._mission_done(step)
        else:
            self._set_current(self.s.plan[self.s.plan_index].seq)

    def _mission_done(self, last: PlanStep | None) -> None:
        """The last item is done: say so, once, and what comes next. Called from
        `_reached` (the flag used to be set there with nothing said, issue 19)."""
        s = self.s
        if s.mission_complete:
            return
        s.mission_complete = True
        kind = last.kind if last is not None else ""
        if kind in ("rtl", "land"):  # the caller returns or lands next
            self.say(f"mission complete: {'returning' if kind == 'rtl' else 'landing'}")
            return
        self.say("mission complete: holding at the last item")
        if kind in ("waypoint", "loiter"):
            s.hold_point = last.target_ned_m
        elif self.nav is not None:
            s.hold_point = self.nav.pos_ned_m
