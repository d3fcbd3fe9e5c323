"""Render one frame of the live view from a flight's MCAP: the picture in docs/live-view.md.

It reads the Foxglove channels a flight log carries (the same messages the live view sends),
decodes them with the protobuf schemas stored in the file, and draws what Foxglove's 3D panel
shows from above: the potential grid, the occupied cells, the tracks with their 2-sigma
ellipses, the remembered virtual obstacles, the path, the goals and the vehicle. Run:
``python docs/view_frame.py sim-out/forest.mcap docs/live-view.png [--at SECONDS]``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from matplotlib.patches import Ellipse, Rectangle
from mcap.reader import make_reader

TOPICS = ("/companion/occupancy", "/companion/potential", "/companion/scene")


def decoder(schema: Any) -> Any:
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def latest(path: Path, at_s: float | None) -> dict[str, Any]:
    """The last message of each topic at ``at_s`` into the flight (default: mid-flight)."""
    with path.open("rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        start, end = stats.message_start_time, stats.message_end_time
        cut = start + int((at_s * 1e9) if at_s is not None else (end - start) / 2)
        found: dict[str, Any] = {}
        classes: dict[int, Any] = {}
        for schema, channel, message in reader.iter_messages(topics=list(TOPICS), ending_at=cut):
            kind = classes.setdefault(schema.id, decoder(schema))
            found[channel.topic] = kind.FromString(message.data)
    return found


def grid_array(grid: Any, dtype: Any) -> np.ndarray:
    rows = len(grid.data) // grid.row_stride
    return np.frombuffer(grid.data, dtype=dtype).reshape(rows, grid.column_count)


def extent(grid: Any) -> tuple[float, float, float, float]:
    x0, y0 = grid.pose.position.x, grid.pose.position.y
    rows = len(grid.data) // grid.row_stride
    return (x0, x0 + grid.column_count * grid.cell_size.x, y0, y0 + rows * grid.cell_size.y)


def yaw_of(q: Any) -> float:
    return 2 * math.atan2(q.z, q.w)


def draw(found: dict[str, Any], out: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 8))
    potential = found["/companion/potential"]
    field = grid_array(potential, np.float32)
    shown = np.log1p(field - field.min())
    ax.imshow(shown, origin="lower", extent=extent(potential), cmap="viridis", alpha=0.9)
    occupancy = found["/companion/occupancy"]
    occupied = np.ma.masked_equal(grid_array(occupancy, np.uint8), 0)
    ax.imshow(occupied, origin="lower", extent=extent(occupancy), cmap="gray_r", vmin=0, vmax=100)
    for entity in found["/companion/scene"].entities:
        for cube in entity.cubes:  # virtual obstacles
            p, s = cube.pose.position, cube.size
            ax.add_patch(
                Rectangle((p.x - s.x / 2, p.y - s.y / 2), s.x, s.y, color="#9933e6", alpha=0.8)
            )
        for sphere in entity.spheres:  # a track's 2-sigma ellipse
            p, s = sphere.pose.position, sphere.size
            angle = math.degrees(yaw_of(sphere.pose.orientation))
            ax.add_patch(Ellipse((p.x, p.y), s.x, s.y, angle=angle, color="red", alpha=0.3))
        for disc in entity.cylinders:
            p, c = disc.pose.position, disc.color
            ax.add_patch(
                plt.Circle((p.x, p.y), disc.size.x / 2, color=(c.r, c.g, c.b), alpha=c.a, lw=0)
            )
        for line in entity.lines:
            ax.plot([q.x for q in line.points], [q.y for q in line.points], color="orange", lw=2)
    x0, x1, y0, y1 = extent(potential)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("east [m] (ENU x)")
    ax.set_ylabel("north [m] (ENU y)")
    ax.set_title(
        "live view, rendered from the flight's MCAP: potential (colour, log scale), occupied "
        "cells (black),\ntracks and their 2-sigma ellipses (red), virtual obstacles (purple), "
        "path (orange), vehicle (blue), goals",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--at", type=float, help="seconds into the log (default: halfway)")
    args = parser.parse_args()
    found = latest(args.log, args.at)
    missing = set(TOPICS) - set(found)
    if missing:
        raise SystemExit(f"{args.log}: no {', '.join(sorted(missing))} by then")
    draw(found, args.out)
    print(args.out)


if __name__ == "__main__":
    main()
