"""Wire messages exchanged over Zenoh, as pydantic models shared by senders and the companion.

An obstacle report (JSON, schema ``companion.obstacles/1``) is what a sensor publishes on
``<prefix>/<vehicle>/obstacles/<source>``: discrete objects (position, optional velocity, size,
optional covariance) and surface points, in the local NED frame or in the body frame of the
vehicle at the report's stamp. Horizontal only: ``[north, east]`` in metres (body: ``[forward,
right]``). Numbers must be finite; structure is checked here, plausibility by the receiver.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

OBSTACLE_SCHEMA = "companion.obstacles/1"
DEFAULT_PREFIX = "fleet"


def obstacle_key(prefix: str, vehicle: str, source: str) -> str:
    """Where ``source`` publishes obstacle reports for ``vehicle``."""
    return f"{prefix}/{vehicle}/obstacles/{source}"


Vector2 = tuple[float, float]


class WireModel(BaseModel):
    """Strict: unknown fields, NaN and infinities are refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class DetectedObject(WireModel):
    """One discrete obstacle as the sensor sees it."""

    position_m: Vector2
    """Centre, [north, east] (or [forward, right] in the body frame) [m]."""
    size_m: Vector2 = Field(description="extent along north and east (box) or diameter twice")
    shape: Literal["box", "circle"] = "box"
    velocity_mps: Vector2 | None = None
    covariance_m2: tuple[Vector2, Vector2] | None = None
    """Position covariance, 2 x 2, [m^2]."""
    sensor_id: str | None = Field(None, max_length=64)
    """The sensor's own identifier for the object, if it tracks."""


class ObstacleReport(WireModel):
    """One scan of one source."""

    schema_name: Literal["companion.obstacles/1"] = Field("companion.obstacles/1", alias="schema")
    source: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    seq: int = Field(ge=0)
    """Sequence number, +1 per report: gaps measure loss."""
    stamp_s: float
    """When the scan was taken, on the sender's clock [s]."""
    frame: Literal["local_ned", "body"] = "local_ned"
    objects: tuple[DetectedObject, ...] = ()
    points_m: tuple[Vector2, ...] = ()
    """Surface returns (walls, terrain), not tracked [m]."""

    model_config = ConfigDict(populate_by_name=True)

    def to_json(self) -> bytes:
        return self.model_dump_json(by_alias=True, exclude_none=True).encode()
