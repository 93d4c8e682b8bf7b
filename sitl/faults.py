"""``quad-sitl run --fault SPEC``: the faults, parsed into who injects them.

Times are simulated seconds (the simulator's clock), rates and probabilities as written:

| SPEC                    | what                                                 | by        |
|-------------------------|------------------------------------------------------|-----------|
| gps-loss:START:END      | the GPS reports no fix                               | simulator |
| gps-glitch:START:END    | the GPS position jumps 50 m north                    | simulator |
| sensor-freeze:START:END | IMU, magnetometer and barometer repeat their values  | simulator |
| gust:START:END          | an extra 5 m/s east wind                             | simulator |
| hil-drop:START:END      | the simulator-companion link carries nothing         | simulator |
| gcs-loss:START[:END]    | the ground-station link carries nothing (to the end) | relay     |
| gcs-drop:P              | each ground-station datagram lost with probability P | relay     |
| gcs-garbage:RATE        | RATE malformed frames/s into the ground-station port | harness   |
| companion-kill:T        | the companion is killed (SIGKILL) at sim time T      | harness   |

P is a fraction (0.2) or a percentage (20%).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SIM_WINDOWS = {
    "gps-loss": "--gps-loss",
    "gps-glitch": "--gps-glitch",
    "sensor-freeze": "--sensor-freeze",
    "gust": "--gust",
    "hil-drop": "--link-drop",
}
KINDS = (*SIM_WINDOWS, "gcs-loss", "gcs-drop", "gcs-garbage", "companion-kill")


@dataclass(frozen=True, kw_only=True)
class FaultPlan:
    """What each party injects; ``sim_args`` go to quad-sim as they are."""

    sim_args: tuple[str, ...] = ()
    gcs_blackouts_s: tuple[tuple[float, float], ...] = ()
    gcs_drop_probability: float = 0.0
    garbage_rate_hz: float = 0.0
    companion_kill_s: float | None = None
    specs: tuple[str, ...] = ()

    @property
    def needs_relay(self) -> bool:
        return bool(self.gcs_blackouts_s) or self.gcs_drop_probability > 0


def _number(text: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"fault {spec!r}: {text!r} is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"fault {spec!r}: {text!r} must be a finite number >= 0")
    return value


def _window(parts: list[str], spec: str, *, open_end: bool = False) -> tuple[float, float]:
    if len(parts) == 1 and open_end:
        return _number(parts[0], spec), math.inf
    if len(parts) != 2:
        shape = "START[:END]" if open_end else "START:END"
        raise ValueError(f"fault {spec!r}: expected {shape} in simulated seconds")
    start, end = _number(parts[0], spec), _number(parts[1], spec)
    if not end > start:
        raise ValueError(f"fault {spec!r}: END {end:g} must be after START {start:g}")
    return start, end


def _probability(text: str, spec: str) -> float:
    percent = text.endswith("%")
    value = _number(text.rstrip("%"), spec) / (100.0 if percent else 1.0)
    if not 0.0 <= value < 1.0:
        raise ValueError(f"fault {spec!r}: probability {text!r} must be in [0, 1) (or 0-99%)")
    return value


def parse_faults(specs: list[str]) -> FaultPlan:
    """The FaultPlan of ``specs`` (see the module table); ValueError names the bad one."""
    sim_args: list[str] = []
    blackouts: list[tuple[float, float]] = []
    drop = 0.0
    garbage = 0.0
    kill_s: float | None = None
    for spec in specs:
        kind, _, rest = spec.partition(":")
        parts = rest.split(":") if rest else []
        if kind in SIM_WINDOWS:
            start, end = _window(parts, spec)
            sim_args += [SIM_WINDOWS[kind], f"{start:g}:{end:g}"]
        elif kind == "gcs-loss":
            blackouts.append(_window(parts, spec, open_end=True))
        elif kind == "gcs-drop":
            if len(parts) != 1:
                raise ValueError(f"fault {spec!r}: expected gcs-drop:P, e.g. gcs-drop:0.2")
            drop = _probability(parts[0], spec)
        elif kind == "gcs-garbage":
            if len(parts) != 1:
                raise ValueError(f"fault {spec!r}: expected gcs-garbage:RATE frames/s")
            garbage = _number(parts[0], spec)
            if not 0 < garbage <= 100_000:
                raise ValueError(f"fault {spec!r}: rate must be in (0, 100000] frames/s")
        elif kind == "companion-kill":
            if len(parts) != 1:
                raise ValueError(f"fault {spec!r}: expected companion-kill:T (sim s)")
            kill_s = _number(parts[0], spec)
        else:
            raise ValueError(f"unknown fault {spec!r}; known: {', '.join(KINDS)}")
    return FaultPlan(
        sim_args=tuple(sim_args),
        gcs_blackouts_s=tuple(blackouts),
        gcs_drop_probability=drop,
        garbage_rate_hz=garbage,
        companion_kill_s=kill_s,
        specs=tuple(specs),
    )
