"""The scene in Foxglove's well-known schemas: a live view on a loopback WebSocket, and the same
channels into an MCAP log.

Channels (frame ``map``, ENU as REP-103 and Foxglove's 3D panel want: x east, y north, z up;
our NED is converted here and nowhere else):

- ``/companion/occupancy``, ``/companion/potential``: ``foxglove.Grid`` of the rolling window
  (occupied 0/100; the potential field the descent went down), each every ``grid_period_s``,
  taking turns;
- ``/companion/scene``: ``foxglove.SceneUpdate``, every ``scene_period_s``: the vehicle's disc,
  its goal, local goal and carrot, the planned path, the tracks (footprint, and the 2-sigma
  ellipse of their position), the remembered virtual obstacles;
- ``/companion/pose`` and ``/companion/setpoint``: ``foxglove.PoseInFrame``;
- ``/companion/log``: ``foxglove.Log``: the mission state and the tick's reason codes when they
  change.

Nothing is built for a channel no sink listens to, so a view nobody watches costs one call.
"""

from __future__ import annotations

import math

import foxglove
import numpy as np
import numpy.typing as npt
from foxglove.channels import GridChannel, LogChannel, PoseInFrameChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    Duration,
    Grid,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector2,
    Vector3,
)

from companion.core.scene import Scene, Window
from companion.core.types import Tracks

FRAME = "map"
TOPICS = (
    "/companion/occupancy",
    "/companion/potential",
    "/companion/scene",
    "/companion/pose",
    "/companion/setpoint",
    "/companion/log",
)

VEHICLE = Color(r=0.1, g=0.4, b=1.0, a=0.9)
GOAL = Color(r=0.1, g=0.8, b=0.2, a=0.9)
LOCAL_GOAL = Color(r=1.0, g=0.8, b=0.0, a=0.9)
PATH = Color(r=1.0, g=0.5, b=0.0, a=1.0)
TRACK = Color(r=0.9, g=0.1, b=0.1, a=0.8)
TENTATIVE = Color(r=0.9, g=0.6, b=0.6, a=0.5)
UNCERTAINTY = Color(r=0.9, g=0.1, b=0.1, a=0.25)
VIRTUAL = Color(r=0.6, g=0.2, b=0.9, a=0.6)


def stamp(t: float) -> Timestamp:
    sec = math.floor(t)
    return Timestamp(sec=max(sec, 0), nsec=min(int((t - sec) * 1e9), 999_999_999))


def enu(north: float, east: float, down: float = 0.0) -> Vector3:
    return Vector3(x=east, y=north, z=-down)


def heading(yaw_ned: float) -> Quaternion:
    """A NED yaw (from north, clockwise) as an ENU rotation about z (from east, anticlockwise)."""
    a = math.pi / 2 - yaw_ned
    return Quaternion(x=0.0, y=0.0, z=math.sin(a / 2), w=math.cos(a / 2))


IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
LIFETIME = Duration(sec=1, nsec=0)
"""A track not shown again within it (gone from the tracker) leaves the view."""


def grid_message(
    t: float, window: Window, values: npt.NDArray[np.generic], kind: PackedElementFieldNumericType
) -> Grid:
    """``values[y, x]`` as a Grid whose rows run north and columns east, from the window's
    south-west corner."""
    north, east = window.corner_m()
    data = np.ascontiguousarray(values)
    columns = data.shape[1]
    return Grid(
        timestamp=stamp(t),
        frame_id=FRAME,
        pose=Pose(position=enu(north, east), orientation=IDENTITY),
        column_count=columns,
        cell_size=Vector2(x=window.resolution_m, y=window.resolution_m),
        row_stride=data.strides[0],
        cell_stride=data.itemsize,
        fields=[PackedElementField(name="value", offset=0, type=kind)],
        data=data.tobytes(),
    )


def _disc(
    north: float,
    east: float,
    diameter: float,
    height: float,
    color: Color,
    down: float = 0.0,
    yaw: float | None = None,
) -> CylinderPrimitive:
    """A disc standing on ``down`` (NED), turned to ``yaw`` if given."""
    return CylinderPrimitive(
        pose=Pose(
            position=enu(north, east, down - height / 2),
            orientation=IDENTITY if yaw is None else heading(yaw),
        ),
        size=Vector3(x=diameter, y=diameter, z=height),
        color=color,
    )


def ellipse(a: float, b: float, d: float) -> tuple[float, float, float]:
    """Diameters (major, minor) of the 2-sigma ellipse of the ``[n, e]`` covariance ``[[a, b],
    [b, d]]``, and its major axis as an ENU angle from east (closed form for a symmetric 2 x 2)."""
    mean, spread = (a + d) / 2, math.hypot((a - d) / 2, b)
    major, minor = (4.0 * math.sqrt(max(v, 0.0)) for v in (mean + spread, mean - spread))
    north_from_north = 0.5 * math.atan2(2 * b, a - d)  # the major axis, from north towards east
    return major, minor, math.pi / 2 - north_from_north


def _track_entities(at: Timestamp, tracks: Tracks) -> list[SceneEntity]:
    """Each track's footprint, and the 2-sigma ellipse of its position (~86 %), stamped ``at``:
    read from the table's columns, a list each (27 tracks' rows as named tuples and their
    covariances' entries one at a time were a third of a scene)."""
    cov = tracks.covariance
    entities = []
    for i, (n, e), a, b, d, diameter, confirmed in zip(
        tracks.id.tolist(),
        tracks.position.tolist(),
        cov[:, 0, 0].tolist(),
        cov[:, 0, 1].tolist(),
        cov[:, 1, 1].tolist(),
        tracks.size.max(axis=1).tolist(),
        tracks.confirmed.tolist(),
        strict=True,
    ):
        major, minor, angle = ellipse(a, b, d)
        spread = SpherePrimitive(
            pose=Pose(
                position=enu(n, e),
                orientation=Quaternion(x=0.0, y=0.0, z=math.sin(angle / 2), w=math.cos(angle / 2)),
            ),
            size=Vector3(x=major, y=minor, z=0.05),
            color=UNCERTAINTY,
        )
        footprint = _disc(n, e, diameter, 1.0, TRACK if confirmed else TENTATIVE)
        entities.append(
            SceneEntity(
                timestamp=at,
                frame_id=FRAME,
                id=f"track/{i}",
                lifetime=LIFETIME,
                cylinders=[footprint],
                spheres=[spread],
            )
        )
    return entities


def runs(cells: npt.NDArray[np.bool_]) -> list[tuple[int, int, int]]:
    """Each row's runs of set cells, ``(y, x_start, x_end)`` with the end excluded: one cube a
    run draws what one a cell drew, in a fifth of the primitives (an escape's virtual
    obstacles lie in lines)."""
    lit = np.flatnonzero(cells.any(axis=1))  # only the rows that hold a run: a few
    if not len(lit):
        return []
    edges = np.diff(cells[lit].view(np.int8), axis=1, prepend=0, append=0)
    rows, starts = np.nonzero(edges == 1)
    ends = np.nonzero(edges == -1)[1]
    return list(zip(lit[rows].tolist(), starts.tolist(), ends.tolist(), strict=True))


def scene_update(scene: Scene, t: float) -> SceneUpdate:
    """The scene's entities, stamped ``t`` (UNIX time): one stamp shared by all of them."""
    at = stamp(t)
    entities = _track_entities(at, scene.tracks)
    if scene.position is not None:
        n, e, d = scene.position
        body = _disc(n, e, 2 * scene.radius_m, 0.3, VEHICLE, d, scene.yaw)
        entities.append(SceneEntity(timestamp=at, frame_id=FRAME, id="vehicle", cylinders=[body]))
    marks = []
    if scene.goal is not None:
        marks.append(_disc(*scene.goal, 0.8, 0.1, GOAL))
    if scene.local_goal is not None:
        marks.append(_disc(*scene.local_goal, 0.5, 0.1, LOCAL_GOAL))
    if scene.carrot is not None:
        marks.append(_disc(*scene.carrot, 0.3, 0.15, PATH))
    lines = []
    if len(scene.path) > 1:
        points = [Point3(x=e, y=n, z=0.05) for n, e in scene.path]
        lines.append(
            LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=IDENTITY),
                thickness=0.1,
                points=points,
                color=PATH,
            )
        )
    entities.append(
        SceneEntity(timestamp=at, frame_id=FRAME, id="plan", cylinders=marks, lines=lines)
    )
    cubes = []
    if scene.window is not None:
        w = scene.window
        north0, east0 = w.corner_m()
        r = w.resolution_m
        for y, x0, x1 in runs(w.virtual):
            centre = enu(north0 + (y + 0.5) * r, east0 + (x0 + x1) / 2 * r, -0.25)
            cubes.append(
                CubePrimitive(
                    pose=Pose(position=centre, orientation=IDENTITY),
                    size=Vector3(x=(x1 - x0) * r, y=r, z=0.5),
                    color=VIRTUAL,
                )
            )
    entities.append(SceneEntity(timestamp=at, frame_id=FRAME, id="virtual", cubes=cubes))
    return SceneUpdate(entities=entities)


class SceneChannels:
    """The scene's channels on one Foxglove context: every sink of the context (a WebSocket
    server, an MCAP writer) gets them."""

    def __init__(
        self, context: foxglove.Context, grid_period_s: float = 0.5, scene_period_s: float = 0.1
    ) -> None:
        self.grid_period_s = grid_period_s
        self.scene_period_s = scene_period_s
        self.last_scene = -math.inf
        self.next_grid = 0
        self.offset_s = 0.0
        """Added to a scene's ``t`` to make it UNIX time (lockstep's clock starts at 0)."""
        self.occupancy = GridChannel("/companion/occupancy", context=context)
        self.potential = GridChannel("/companion/potential", context=context)
        self.scene = SceneUpdateChannel("/companion/scene", context=context)
        self.pose = PoseInFrameChannel("/companion/pose", context=context)
        self.setpoint = PoseInFrameChannel("/companion/setpoint", context=context)
        self.log = LogChannel("/companion/log", context=context)
        self.last_grid = -math.inf
        self.said: tuple[str, tuple[str, ...]] = ("", ())

    def show(self, scene: Scene) -> None:
        t = scene.t + self.offset_s
        at = int(t * 1e9)
        when = stamp(t)  # one stamp for the tick's pose, setpoint and log
        w = scene.window
        if w is not None and t - self.last_grid >= self.grid_period_s / 2:
            self.last_grid = t  # the two grids take turns: never both in one tick
            self.next_grid ^= 1
            if self.next_grid and self.occupancy.has_sinks():
                occupied = w.occupancy.astype(np.uint8) * 100
                kind = PackedElementFieldNumericType.Uint8
                self.occupancy.log(grid_message(t, w, occupied, kind), log_time=at)
            if not self.next_grid and w.potential is not None and self.potential.has_sinks():
                field = w.potential.total.astype(np.float32)
                kind = PackedElementFieldNumericType.Float32
                self.potential.log(grid_message(t, w, field, kind), log_time=at)
        if t - self.last_scene >= self.scene_period_s and self.scene.has_sinks():
            self.last_scene = t
            self.scene.log(scene_update(scene, t), log_time=at)
        if scene.position is not None and self.pose.has_sinks():
            n, e, d = scene.position
            pose = Pose(position=enu(n, e, d), orientation=heading(scene.yaw))
            self.pose.log(PoseInFrame(timestamp=when, frame_id=FRAME, pose=pose), log_time=at)
        if scene.setpoint is not None and self.setpoint.has_sinks():
            s = scene.setpoint
            where = Pose(position=enu(*map(float, s.position)), orientation=heading(s.yaw))
            self.setpoint.log(PoseInFrame(timestamp=when, frame_id=FRAME, pose=where), log_time=at)
        said = (scene.state, scene.reasons)
        if said != self.said:
            self.said = said
            text = f"{scene.state}: {', '.join(scene.reasons) or '-'}"
            self.log.log(
                Log(timestamp=when, level=LogLevel.Info, message=text, name="companion"),
                log_time=at,
            )


class LiveView:
    """A Foxglove WebSocket server on loopback showing the scene; ``url`` says where to connect."""

    def __init__(self, port: int, grid_period_s: float = 0.5) -> None:
        self.context = foxglove.Context()
        self.server = foxglove.start_server(
            name="companion", host="127.0.0.1", port=port, context=self.context
        )
        self.channels = SceneChannels(self.context, grid_period_s)

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.server.port}"

    def show(self, scene: Scene) -> None:
        self.channels.show(scene)

    def close(self) -> None:
        self.server.stop()
