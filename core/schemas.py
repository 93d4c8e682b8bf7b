"""Telemetry topics and their JSON Schemas, one versioned schema per topic.

Every message on the bus is a JSON object with two common fields, ``schema`` (the id
below, e.g. ``"quad.estimate.attitude/1"``) and ``time_us`` (the publisher's clock, in
microseconds: simulation time for the simulator, the flight stack's clock for the
companion), followed by the topic's own fields. A field's type, unit and meaning are
defined once here; docs/TELEMETRY.md is generated from this table
(``python -m core.schemas``). A change to a topic's fields is a new version.
"""

import json
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

_KINDS = ("number", "integer", "string", "boolean", "array", "object")


@dataclass(frozen=True)
class Field:
    """One field of a telemetry message."""

    name: str
    kind: str  # a JSON type from _KINDS
    unit: str  # "" where the field has none
    description: str
    length: int | None = None  # fixed array length, None for any length
    nullable: bool = False  # null where the value is unknown
    required: bool = True
    enum: tuple[str, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"field {self.name!r}: kind {self.kind!r} is not one of {_KINDS}")
        if self.length is not None and self.kind != "array":
            raise ValueError(f"field {self.name!r}: length {self.length} given for a {self.kind}")

    def json_schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": [self.kind, "null"] if self.nullable else self.kind}
        if self.kind == "array":
            schema["items"] = {"type": "number"}
            if self.length is not None:
                schema["minItems"] = self.length
                schema["maxItems"] = self.length
        if self.enum is not None:
            schema["enum"] = [*self.enum, None] if self.nullable else list(self.enum)
        if self.minimum is not None:
            schema["minimum"] = self.minimum
        if self.maximum is not None:
            schema["maximum"] = self.maximum
        unit = f" [{self.unit}]" if self.unit else ""
        schema["description"] = self.description + unit
        return schema


@dataclass(frozen=True)
class TopicSchema:
    """A topic (the key's last part, ``quad/<vehicle_id>/<topic>``) and its schema."""

    topic: str
    name: str
    version: int
    publisher: str
    description: str
    fields: tuple[Field, ...]

    @property
    def schema_id(self) -> str:
        """The value of every message's ``schema`` field, e.g. ``quad.sensors.imu/1``."""
        return f"{self.name}/{self.version}"

    def json_schema(self) -> dict[str, Any]:
        """A fresh JSON Schema (draft 2020-12) for this topic's messages."""
        properties: dict[str, Any] = {
            "schema": {"const": self.schema_id, "description": "schema id"},
            "time_us": {
                "type": "integer",
                "minimum": 0,
                "description": "publisher's clock [us]",
            },
        }
        required = ["schema", "time_us"]
        for field in self.fields:
            properties[field.name] = field.json_schema()
            if field.required:
                required.append(field.name)
        return {
            "$schema": JSON_SCHEMA_DIALECT,
            "$id": self.schema_id,
            "title": self.schema_id,
            "description": self.description,
            "type": "object",
            "properties": properties,
            "required": required,
        }

    def json_schema_bytes(self) -> bytes:
        """The JSON Schema as compact UTF-8 text, as registered in MCAP files."""
        return json.dumps(self.json_schema(), separators=(",", ":")).encode()


def _vec(name: str, unit: str, description: str, length: int = 3, **kw: Any) -> Field:
    return Field(name, "array", unit, description, length=length, **kw)


def _num(name: str, unit: str, description: str, **kw: Any) -> Field:
    return Field(name, "number", unit, description, **kw)


_LLA = (
    _num("lat_deg", "deg", "geodetic latitude, WGS-84"),
    _num("lon_deg", "deg", "geodetic longitude, WGS-84"),
    _num("alt_msl_m", "m", "altitude above mean sea level"),
)

_MAVLINK_SEVERITIES = (
    "emergency",
    "alert",
    "critical",
    "error",
    "warning",
    "notice",
    "info",
    "debug",
)

REFERENCE_KINDS = ("autopilot estimate", "ground truth")
_REFERENCE_KINDS = REFERENCE_KINDS

_TOPICS = (
    TopicSchema(
        topic="sensors/imu",
        name="quad.sensors.imu",
        version=1,
        publisher="sim",
        description="Inertial measurement unit sample",
        fields=(
            _vec("gyro_rad_s", "rad/s", "angular rate, body FRD"),
            _vec("accel_mps2", "m/s^2", "specific force, body FRD; about (0, 0, -9.81) at rest"),
            _vec("mag_gauss", "gauss", "magnetic field, body FRD", required=False, nullable=True),
            _num("temperature_degc", "degC", "sensor temperature", required=False, nullable=True),
        ),
    ),
    TopicSchema(
        topic="sensors/gps",
        name="quad.sensors.gps",
        version=1,
        publisher="sim",
        description="GPS receiver fix",
        fields=(
            Field(
                "fix_type",
                "integer",
                "",
                "MAVLink GPS_FIX_TYPE: 0 no GPS, 1 no fix, 2 2D, 3 3D",
                minimum=0,
                maximum=8,
            ),
            *_LLA,
            _vec("vel_ned_mps", "m/s", "velocity, NED"),
            _num("eph_m", "m", "horizontal position accuracy, 1 sigma", minimum=0),
            _num("epv_m", "m", "vertical position accuracy, 1 sigma", minimum=0),
            Field("satellites_visible", "integer", "", "satellites used", minimum=0),
            # added without a new version: optional, so every older message stays valid
            _num(
                "speed_acc_mps",
                "m/s",
                "speed accuracy, 1 sigma (imported logs)",
                required=False,
                nullable=True,
            ),  # fmt: skip
        ),
    ),
    TopicSchema(
        topic="sensors/sonar",
        name="quad.sensors.sonar",
        version=1,
        publisher="sim",
        description="Downward range finder",
        fields=(_num("distance_m", "m", "range along body +z; null out of range", nullable=True),),
    ),
    TopicSchema(
        topic="sensors/baro",
        name="quad.sensors.baro",
        version=1,
        publisher="sim",
        description="Barometer",
        fields=(
            _num("pressure_hpa", "hPa", "static pressure", minimum=0),
            _num("pressure_alt_m", "m", "pressure altitude, standard atmosphere"),
            _num("temperature_degc", "degC", "air temperature", nullable=True, required=False),
        ),
    ),
    TopicSchema(
        topic="truth",
        name="quad.truth",
        version=1,
        publisher="sim",
        description="The simulator's true vehicle state",
        fields=(
            _vec("pos_ned_m", "m", "position, NED from the home point"),
            _vec("vel_ned_mps", "m/s", "velocity, NED"),
            _vec("quat_wxyz", "", "attitude quaternion, rotates body FRD into NED", length=4),
            _vec("rates_rad_s", "rad/s", "body angular rates p, q, r (FRD)"),
            _vec("euler_deg", "deg", "roll, pitch, yaw (report 3.12)"),
            *_LLA,
        ),
    ),
    TopicSchema(
        topic="estimate/attitude",
        name="quad.estimate.attitude",
        version=1,
        publisher="companion",
        description="Attitude estimate",
        fields=(
            Field("estimator", "string", "", "estimator name", required=False, nullable=True),
            _vec("quat_wxyz", "", "attitude quaternion, rotates body FRD into NED", length=4),
            _vec("euler_deg", "deg", "roll, pitch, yaw (report 3.12)"),
            _vec("rates_rad_s", "rad/s", "body angular rates, bias removed"),
            _vec("gyro_bias_rad_s", "rad/s", "gyro bias; null if not estimated", nullable=True),
            _vec(
                "covariance_diag",
                "",
                "diagonal of the state covariance, in the estimator's state order",
                length=None,
                nullable=True,
            ),
        ),
    ),
    TopicSchema(
        topic="estimate/position",
        name="quad.estimate.position",
        version=1,
        publisher="companion",
        description="Position and velocity estimate (GPS/INS filter)",
        fields=(
            _vec("pos_ned_m", "m", "position, NED from the home point"),
            _vec("vel_ned_mps", "m/s", "velocity, NED"),
            *_LLA,
            _vec(
                "covariance_diag",
                "m^2, (m/s)^2",
                "diagonal of the state covariance: position N, E, D first, then velocity N, E, D",
                length=None,
                nullable=True,
            ),
            Field("position_valid", "boolean", "", "the estimate may be used for control"),
            _vec(
                "innovation",
                "m, m/s",
                "last measurement innovation, in the filter's measurement order",
                length=None,
                nullable=True,
            ),
        ),
    ),
    TopicSchema(
        topic="reference/attitude",
        name="quad.reference.attitude",
        version=1,
        publisher="quad-logs convert",
        description="An imported log's reference attitude: the autopilot's own estimate or "
        "a ground truth, as ``kind`` says",
        fields=(
            Field("kind", "string", "", "what the reference is", enum=_REFERENCE_KINDS),
            Field("source", "string", "", "where it comes from, e.g. PX4 vehicle_attitude"),
            _vec("quat_wxyz", "", "attitude quaternion, rotates body FRD into NED", length=4),
            _vec("euler_deg", "deg", "roll, pitch, yaw (report 3.12)"),
        ),
    ),
    TopicSchema(
        topic="reference/position",
        name="quad.reference.position",
        version=1,
        publisher="quad-logs convert",
        description="An imported log's reference position: the autopilot's own estimate or "
        "a ground truth, as ``kind`` says",
        fields=(
            Field("kind", "string", "", "what the reference is", enum=_REFERENCE_KINDS),
            Field("source", "string", "", "where it comes from, e.g. RTK receiver"),
            _vec("pos_ned_m", "m", "position, NED about the reference's own origin"),
            _vec("vel_ned_mps", "m/s", "velocity, NED", nullable=True),
            _num(
                "lat_deg", "deg", "geodetic latitude, WGS-84; null if not known", nullable=True
            ),  # fmt: skip
            _num(
                "lon_deg", "deg", "geodetic longitude, WGS-84; null if not known", nullable=True
            ),  # fmt: skip
            _num(
                "alt_msl_m", "m", "altitude above mean sea level; null if not known", nullable=True
            ),  # fmt: skip
        ),
    ),
    TopicSchema(
        topic="setpoint",
        name="quad.setpoint",
        version=1,
        publisher="companion",
        description="Controller set points; null where the active mode sets none",
        fields=(
            _vec("pos_ned_m", "m", "position set point, NED", nullable=True),
            _vec("vel_ned_mps", "m/s", "velocity set point, NED", nullable=True),
            _vec("euler_deg", "deg", "attitude set point roll, pitch, yaw", nullable=True),
            _num("thrust_n", "N", "collective thrust set point", nullable=True),
        ),
    ),
    TopicSchema(
        topic="actuators",
        name="quad.actuators",
        version=1,
        publisher="companion",
        description="Motor commands",
        fields=(
            _vec("pulse_ms", "ms", "ESC pulse widths, motors 1 to 4 (front, left, back, right)", 4),
        ),
    ),
    TopicSchema(
        topic="mode",
        name="quad.mode",
        version=1,
        publisher="companion",
        description="Flight mode and arming state",
        fields=(
            Field("mode", "string", "", "flight mode name, e.g. GUIDED, AUTO, LAND"),
            Field("armed", "boolean", "", "motors armed"),
            Field("landed", "boolean", "", "on the ground"),
        ),
    ),
    TopicSchema(
        topic="event",
        name="quad.event",
        version=1,
        publisher="any",
        description="Something a person should read (a STATUSTEXT-like line)",
        fields=(
            Field("severity", "string", "", "MAVLink severity name", enum=_MAVLINK_SEVERITIES),
            Field("text", "string", "", "the message"),
            Field("source", "string", "", "publishing process", required=False, nullable=True),
        ),
    ),
    TopicSchema(
        topic="mavlink",
        name="quad.mavlink",
        version=1,
        publisher="companion",
        description="One raw MAVLink frame on a GCS link, as sent or received",
        fields=(
            Field(
                "direction",
                "string",
                "",
                "rx: received by the publisher, tx: sent",
                enum=("rx", "tx"),
            ),
            Field("link", "string", "", "link name, e.g. udp:127.0.0.1:14550"),
            Field("data_b64", "string", "", "the frame's bytes, base64"),
            Field("msg_name", "string", "", "message name, e.g. HEARTBEAT; BAD_DATA if undecoded"),
            # added without a new version: optional, so every older message stays valid
            Field(
                "fields",
                "object",
                "",
                "the message's fields decoded, pymavlink's names and units (strings as text, "
                "arrays as lists), readable in Foxglove's Raw Messages panel",
                required=False,
            ),
        ),
    ),
    TopicSchema(
        topic="meta",
        name="quad.meta",
        version=1,
        publisher="any",
        description="Who publishes, with what settings (once at start); becomes MCAP metadata",
        fields=(
            Field("source", "string", "", "publishing process, e.g. sim, companion"),
            Field("software_version", "string", "", "package version"),
            Field("estimator", "string", "", "attitude estimator", required=False, nullable=True),
            Field("seed", "integer", "", "random seed", required=False, nullable=True),
            Field("parameters", "object", "", "parameter name to value", required=False),
        ),
    ),
)

TOPICS: Mapping[str, TopicSchema] = MappingProxyType({t.topic: t for t in _TOPICS})
SCHEMAS_BY_ID: Mapping[str, TopicSchema] = MappingProxyType({t.schema_id: t for t in _TOPICS})


def schema_for(topic: str) -> TopicSchema:
    """The schema of ``topic`` (e.g. ``"sensors/imu"``); ValueError for an unknown topic."""
    try:
        return TOPICS[topic]
    except KeyError:
        raise ValueError(f"unknown telemetry topic {topic!r}; known: {sorted(TOPICS)}") from None


def telemetry_table() -> str:
    """The Markdown table of docs/TELEMETRY.md, generated from the registry."""
    lines = [
        "| key | schema | fields (units) | publisher |",
        "|---|---|---|---|",
    ]
    for t in _TOPICS:
        parts = []
        for f in t.fields:
            unit = f" [{f.unit}]" if f.unit else ""
            shape = f"[{f.length}]" if f.length else ("[]" if f.kind == "array" else "")
            flags = "" if f.required else ", optional"
            flags += ", nullable" if f.nullable else ""
            parts.append(f"`{f.name}`{shape}{unit}: {f.description}{flags}")
        fields = "<br>".join(parts)
        lines.append(f"| `quad/<id>/{t.topic}` | `{t.schema_id}` | {fields} | {t.publisher} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(telemetry_table(), end="")
