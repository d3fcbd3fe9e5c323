"""The flight controller's own range sensors as obstacle reports (MAVLink ``common.xml``).

On an onboard link PX4 streams ``DISTANCE_SENSOR`` for each rangefinder it has and
``OBSTACLE_DISTANCE`` (its ``obstacle_distance_fused`` map: a proximity sensor on the flight
controller, such as a LightWare SF45, fused with what companions sent). The vehicle link hands
each message's fields as MAVSDK's ``mavlink_direct`` gives them (JSON, MAVLink's field names);
this module makes them body-frame reports, stamped on arrival (``time_boot_ms`` is the
autopilot's clock, as the telemetry's is).

- ``DISTANCE_SENSOR``: ``current_distance`` [cm] within ``min_distance..max_distance`` is one
  surface point along ``orientation`` (``MAV_SENSOR_ROTATION_NONE`` .. ``YAW_315``: forward,
  then 45 degree steps to the right). A reading outside its limits, or ``signal_quality`` 1
  (invalid), is no return; a sensor facing up or down sees no horizontal obstacle and is ignored.
- ``OBSTACLE_DISTANCE``: each of the 72 sectors holding ``0..max_distance`` [cm] is a point at
  the sector's angle (``angle_offset`` + index x ``increment_f``, or ``increment`` when that is
  0); ``max_distance + 1`` is no obstacle and ``UINT16_MAX`` no sensor there. ``frame``
  ``MAV_FRAME_BODY_FRD`` turns with the vehicle; ``MAV_FRAME_GLOBAL`` and ``MAV_FRAME_LOCAL_NED``
  are north-aligned, as PX4 reads them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from companion.core.wire import ObstacleReport

Message = Literal["DISTANCE_SENSOR", "OBSTACLE_DISTANCE"]
MESSAGES: tuple[Message, ...] = get_args(Message)
KEY_PREFIX = "mavlink/"
"""An arrival's key is ``mavlink/<MESSAGE>``: it came on the autopilot link, not from Zenoh."""
ARRIVAL_NAME = "autopilot"
"""What such an arrival is called; its source is read from the message (:func:`decode`)."""
SOURCE_PREFIX = "autopilot."
"""The flight controller's sources are ``autopilot.<sensor>``; the name is reserved (a Zenoh
report under it is refused), so nothing on the network can pose as one."""
UNKNOWN = 65535
"""``UINT16_MAX``: a sector no sensor covers."""
SECTORS = 72
FRAME_GLOBAL, FRAME_LOCAL_NED, FRAME_BODY_FRD = 0, 1, 12
HORIZONTAL_ORIENTATIONS = range(8)
"""``MAV_SENSOR_ROTATION_NONE`` (forward) to ``MAV_SENSOR_ROTATION_YAW_315``."""
INVALID_SIGNAL = 1
"""``signal_quality`` 1: the sensor says its reading is invalid (0 is unknown)."""
CM = 0.01

UInt16 = Field(ge=0, le=65535)


class _Fields(BaseModel):
    """Strict MAVLink field types; other fields (``message_id``, ``time_usec``...) pass."""

    model_config = ConfigDict(extra="ignore", frozen=True, strict=True, allow_inf_nan=False)


class DistanceSensor(_Fields):
    min_distance: int = UInt16
    max_distance: int = UInt16
    current_distance: int = UInt16
    orientation: int = Field(ge=0, le=255)
    id: int = Field(ge=0, le=255)
    signal_quality: int = Field(0, ge=0, le=100)


class ObstacleDistance(_Fields):
    distances: list[int] = Field(min_length=SECTORS, max_length=SECTORS)
    increment: int = Field(ge=0, le=255)
    increment_f: float = Field(0.0, ge=0.0, le=360.0)
    angle_offset: float = Field(0.0, ge=-360.0, le=360.0)
    min_distance: int = UInt16
    max_distance: int = UInt16
    frame: int = Field(FRAME_GLOBAL, ge=0, le=255)

    @model_validator(mode="after")
    def _wide(self) -> ObstacleDistance:
        if not (self.increment_f or self.increment):
            raise ValueError("increment and increment_f are both 0: the sectors have no width")
        return self

    @property
    def step_deg(self) -> float:
        return self.increment_f or float(self.increment)


@dataclass(frozen=True)
class Decoded:
    """The readings as a body-frame report; ``no_return`` counts those that saw nothing."""

    source: str
    report: ObstacleReport | None
    """None: nothing the planner can use (a sensor facing up or down)."""
    no_return: int


@dataclass(frozen=True)
class Refused:
    reason: str
    detail: str


def key(message: str) -> str:
    """The key an arrival of ``message`` from the autopilot link carries."""
    return f"{KEY_PREFIX}{message}"


def is_key(key: str) -> bool:
    return key.startswith(KEY_PREFIX)


def is_source(source: str) -> bool:
    return source.startswith(SOURCE_PREFIX)


def decode(
    key: str, payload: bytes, now: float, yaw_at: Callable[[float], float | None]
) -> Decoded | Refused:
    """The message on ``key``, stamped ``now`` (numbered 0: its receiver counts); ``yaw_at``
    gives the vehicle's yaw for a north-aligned map."""
    message = key.removeprefix(KEY_PREFIX)
    if message not in MESSAGES:
        return Refused("schema", f"{message[:40]!r} is not one of {MESSAGES}")
    try:
        data = json.loads(payload)
        if message == "DISTANCE_SENSOR":
            return _ranger(DistanceSensor.model_validate(data), now)
        return _sectors(ObstacleDistance.model_validate(data), now, yaw_at)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        return Refused("schema", f"{message}.{where}: {first['msg']}"[:160])
    except _FrameError as exc:
        return Refused("unknown_frame", str(exc))
    except (ValueError, RecursionError) as exc:  # not JSON
        return Refused("invalid_json", str(exc)[:120])


class _FrameError(ValueError):
    pass


def _report(source: str, now: float, points: list[tuple[float, float]]) -> ObstacleReport:
    return ObstacleReport(source=source, seq=0, stamp_s=now, frame="body", points_m=tuple(points))


def _ranger(m: DistanceSensor, now: float) -> Decoded:
    source = f"{SOURCE_PREFIX}rangefinder{m.id}"
    if m.orientation not in HORIZONTAL_ORIENTATIONS:
        return Decoded(source, None, 0)
    valid = m.min_distance <= m.current_distance <= m.max_distance
    if m.signal_quality == INVALID_SIGNAL or not valid:
        return Decoded(source, _report(source, now, []), 1)
    bearing = math.radians(45.0 * m.orientation)
    d = m.current_distance * CM
    point = (d * math.cos(bearing), d * math.sin(bearing))
    return Decoded(source, _report(source, now, [point]), 0)


def _sectors(m: ObstacleDistance, now: float, yaw_at: Callable[[float], float | None]) -> Decoded:
    if m.frame == FRAME_BODY_FRD:
        turn = 0.0
    elif m.frame in (FRAME_GLOBAL, FRAME_LOCAL_NED):
        yaw = yaw_at(now)
        if yaw is None:
            raise _FrameError("a north-aligned map needs the vehicle's yaw, and there is none yet")
        turn = -yaw
    else:
        raise _FrameError(f"frame {m.frame}: expected 12 (BODY_FRD), 1 (LOCAL_NED) or 0 (GLOBAL)")
    step = m.step_deg
    points, no_return = [], 0
    for i, cm in enumerate(m.distances[: min(SECTORS, math.ceil(360.0 / step))]):
        if cm == UNKNOWN:
            continue
        if cm > m.max_distance or cm < m.min_distance:
            no_return += 1
            continue
        bearing = math.radians(m.angle_offset + i * step) + turn
        points.append((cm * CM * math.cos(bearing), cm * CM * math.sin(bearing)))
    source = f"{SOURCE_PREFIX}obstacle_distance"
    return Decoded(source, _report(source, now, points), no_return)
