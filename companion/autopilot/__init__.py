"""The autopilot: modes, commands, mission execution and failsafes.

A small explicit state machine. Modes (ArduCopter number in the heartbeat):

| mode     | custom | does                                                              |
|----------|--------|-------------------------------------------------------------------|
| standby  | 0      | on the ground; motors stopped (disarmed) or idling (armed)        |
| takeoff  | 4      | climbs straight up to the take-off altitude, then guided hold     |
| guided   | 4      | flies to a go-to point (reposition) and holds there               |
| mission  | 3      | flies the mission items; holds at the last one if it does not land |
| hold     | 5 / 17 | holds the position where hold began                               |
| return   | 6      | climbs to the return altitude, flies home (or to the nearest rally |
|          |        | point), lands                                                     |
| land     | 9      | descends where it is, lands, disarms                              |

Every transition is an event (STATUSTEXT, Zenoh). The autopilot runs at the control
rate on the companion's clock (sensor time stamps); only the ground-station
heartbeat-loss failsafe counts wall time, because the ground station lives in wall time.

Failsafes (parameters, see `PARAMS`): ground-station heartbeat lost for FS_GCS_TIMEOUT s
-> FS_GCS_ENABLE (ArduCopter's values: 0 none, 1 RTL, 5 land, 7 brake = hold, ...), it
stays in that mode when the link comes back; GPS lost -> hold on dead reckoning, resuming
the mission when the fix returns, land when the position is no longer valid; estimator
diverged -> land; geofence (FENCE_RADIUS about home, FENCE_ALT_MAX above home, the
uploaded polygons and circles, as FENCE_TYPE says) -> FENCE_ACTION (`fence.py`); battery
below Q_BATT_LOW_PCT -> return, below Q_BATT_CRIT_PCT -> land. A return goes to the
nearest of home and the rally points.

`self.p` holds the parameters as the wire has them (ArduCopter's units); `self.si` is the
same in SI units (`settings.py`), refreshed by `set_param`.
"""

from __future__ import annotations

from collections import deque

from companion.autopilot.commands import Commands
from companion.autopilot.failsafes import Failsafes
from companion.autopilot.fence import Geofence
from companion.autopilot.guided import Guided
from companion.autopilot.mission_exec import MissionExecution
from companion.autopilot.modes import Modes
from companion.autopilot.settings import Settings
from companion.autopilot.state import (
    ACCEPTED,
    CRITICAL,
    DENIED,
    FAILED,
    FORCE_MAGIC,
    INFO,
    INTEGER_PARAMS,
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    MODE_NUMBER,
    NOTICE,
    PARAMS,
    STATE_ACTIVE,
    STATE_CRITICAL,
    STATE_STANDBY,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    WARNING,
    NavState,
    Target,
    _State,
)
from companion.battery import Battery
from companion.interfaces import Event, VehicleStatus
from core.mission.fence import GeoItem
from core.mission.model import FenceZone
from core.mission.plan import MissionItem

__all__ = [
    "ACCEPTED", "CRITICAL", "DENIED", "FAILED", "FORCE_MAGIC", "INFO", "INTEGER_PARAMS",
    "LANDED_IN_AIR",
    "LANDED_LANDING", "LANDED_ON_GROUND", "LANDED_TAKEOFF", "MODE_NUMBER", "NOTICE", "PARAMS",
    "STATE_ACTIVE", "STATE_CRITICAL", "STATE_STANDBY", "TEMPORARILY_REJECTED", "UNSUPPORTED",
    "WARNING", "FlightAutopilot", "NavState", "Target",
]  # fmt: skip


class FlightAutopilot(Commands, Modes, MissionExecution, Failsafes, Geofence, Guided):
    """Implements `companion.interfaces.Autopilot` over a NavState stream.

    The parts (commands, modes, mission execution, failsafes, guided set-points) are
    mixins over one shared state (`self.s`, `self.p`, `self.nav`, `self.home`); this class
    holds that state, the read-only views the rest of the companion uses, and the event
    queues."""

    def __init__(self, *, params: dict[str, float] | None = None) -> None:
        self.p = {name: spec.default for name, spec in PARAMS.items()}
        self.p.update(params or {})
        self.si = Settings.of(self.p)
        self.s = _State()
        self.items: list[MissionItem] = []
        self.fence_items: list[GeoItem] = []  # as uploaded (mission type FENCE)
        self.fence_zones: tuple[FenceZone, ...] = ()
        self._fence_geometry = None  # the zones in NED about home, built when first needed
        self.rally_items: list[GeoItem] = []  # as uploaded (mission type RALLY)
        self.home: tuple[float, float, float] | None = None
        self.nav: NavState | None = None
        self.battery = Battery()
        self.events: deque[Event] = deque(maxlen=200)  # for the ground station
        self._bus_events: deque[Event] = deque(maxlen=200)  # for Zenoh telemetry
        self.mission_seq = 0
        self.last_gcs_heartbeat_wall_s: float | None = None
        self.status_fn = None  # set by the service: builds VehicleStatus from the pipeline
        self.s.speed_mps = self.si.speed_mps

    def set_param(self, name: str, value: float) -> None:
        """A parameter changed (by the ground station): the new value, in both views."""
        self.p[name] = value
        self.si = Settings.of(self.p)
        if name == "WPNAV_SPEED":
            self.s.speed_mps = self.si.speed_mps  # from the next leg on, as ArduCopter does

    # -- what the rest of the companion reads and sets ----------------------------------
    @property
    def armed(self) -> bool:
        return self.s.armed

    @property
    def mode(self) -> str:
        """The companion's mode: standby, takeoff, mission, hold, return, land, guided."""
        return self.s.mode

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE_*."""
        return self.s.landed_state

    @property
    def failsafes(self) -> tuple[str, ...]:
        """The failsafes that have fired, in order."""
        return tuple(self.s.failsafes)

    @property
    def mission_started(self) -> bool:
        return self.s.mission_started

    @property
    def mission_complete(self) -> bool:
        return self.s.mission_complete

    def set_home(self, lat_deg: float, lon_deg: float, alt_msl_m: float) -> None:
        """Home: the origin of RTL, the geofence and relative altitudes (degrees, m MSL);
        the pipeline sets it from the GPS filter's origin and ground level."""
        self.home = (lat_deg, lon_deg, alt_msl_m)

    # -- events ----------------------------------------------------------------------
    def _emit(self, event: Event) -> None:
        self.events.append(event)
        self._bus_events.append(event)

    def say(self, text: str, severity: int = INFO) -> None:
        self._emit(Event(kind="text", text=text, severity=severity))

    def drain_events(self) -> list[Event]:
        out = list(self.events)
        self.events.clear()
        return out

    def peek_events(self) -> list[Event]:
        """Events since the last call, for telemetry (independent of drain_events)."""
        out = list(self._bus_events)
        self._bus_events.clear()
        return out

    # -- status ------------------------------------------------------------------------
    def status(self) -> VehicleStatus:
        if self.status_fn is None:
            raise RuntimeError("status() before the service set status_fn")
        return self.status_fn()
