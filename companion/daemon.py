"""The companion daemon: the imperative shell around the pure stages.

One ``asyncio.TaskGroup`` runs telemetry (MAVSDK into :class:`Telemetry`), the control tick at a
fixed rate (mission step, pipeline tick, setpoint out; every tick timed, overruns counted) and
status publishing; Zenoh samples arrive through the adapter's hand-off (ingest into the tracker,
liveliness, commands). systemd hears READY only once Zenoh and MAVSDK are up, and WATCHDOG from
the control loop, so a stalled loop gets the service restarted. A guard thread replaces the
setpoint by a brake when a tick is late by ``stall_s`` (MAVSDK would re-send the stale one
forever). Losing the autopilot link never ends the process: it waits for it to come back.
"""

from __future__ import annotations

import asyncio
import gc
import json
import logging
import math
import os
import socket
import statistics
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.flight_log import TickRecord, tick_record
from companion.governor import Setpoint
from companion.ingest import Ingest
from companion.mission import OFFBOARD_MODES, Action, Inputs, Mission, Mode, step
from companion.perception import Perception
from companion.pipeline import Tick, VehicleState
from companion.settings import CompanionConfig, build_pipeline
from companion.tracker import Tracker, TrackEstimate
from companion.vehicle_link import LinkError, VehicleLink
from companion.wire import ObstacleReport
from companion.zenoh_link import Keys, ZenohLink

log = logging.getLogger(__name__)

OFFBOARD_WARMUP_S = 1.2
"""Setpoints stream this long before OFFBOARD is requested (PX4 wants a live stream)."""


def notify(message: str) -> None:
    """sd_notify: tell systemd ``message`` if it is listening (``Type=notify``)."""
    address = os.environ.get("NOTIFY_SOCKET")
    if not address:
        return
    if address.startswith("@"):
        address = "\0" + address[1:]
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as s:
        s.sendto(message.encode(), address)


@dataclass
class LoopStats:
    ticks: deque[float] = field(default_factory=lambda: deque(maxlen=2000))
    overruns: int = 0
    stalls: int = 0

    def summary(self) -> dict[str, float]:
        if not self.ticks:
            return {}
        ordered = sorted(self.ticks)
        return {
            "p50_ms": round(statistics.median(ordered), 3),
            "p99_ms": round(ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))], 3),
            "max_ms": round(ordered[-1], 3),
        }


class Daemon:
    """All the state of one running companion."""

    def __init__(
        self,
        config: CompanionConfig,
        recorder: Callable[[TickRecord], None] | None = None,
        epoch: float = 0.0,
    ) -> None:
        """``recorder`` gets the flight-log record of every tick, stamped from ``epoch`` (a
        loop time)."""
        self.config = config
        self.recorder = recorder
        self.epoch = epoch
        c = config
        self.keys = Keys(c.vehicle.prefix, c.vehicle.id)
        self.perception = Perception(Ingest(c.ingest), Tracker(c.tracker))
        self.pipeline = build_pipeline(c)
        self.mission = Mission(auto_arm=c.vehicle.auto_arm, altitude_m=c.vehicle.altitude_m)
        self.goal: tuple[float, float] | None = c.mission.goal
        self.commands: deque[str] = deque()
        self.acked: list[dict[str, Any]] = []
        self.counters: Counter[str] = Counter()
        self.stats = LoopStats()
        self.last_data_stamp = -math.inf
        self.last_tick = math.inf
        self.last_setpoint: Setpoint | None = None
        self.last_result: tuple[Tick | None, Setpoint | None, list[TrackEstimate]] = (
            None,
            None,
            [],
        )
        """This tick's pipeline result, the setpoint sent, the tracks it saw: for the log."""
        self.local_goal: tuple[float, float] | None = None
        self.reasons: tuple[str, ...] = ()
        self.goal_reached = False
        self.offboard_since: float | None = None
        self.pending: asyncio.Task[None] | None = None
        self.link: VehicleLink
        self.zenoh: ZenohLink
        self._stop_guard = threading.Event()

    # -- inputs from Zenoh (on the loop) ------------------------------------------------------

    def on_obstacles(self, items: list[tuple[str, bytes, float]]) -> None:
        verdicts = self.perception.take([(Keys.last(k), p) for k, p, _ in items], time.time())
        for v in verdicts:
            if isinstance(v, ObstacleReport):
                self.last_data_stamp = max(self.last_data_stamp, v.stamp_s)

    def on_source(self, key: str, alive: bool) -> None:
        if not alive:
            self.perception.drop_source(Keys.last(key))
            self.counters["sources_dropped"] += 1

    def on_command(self, items: list[tuple[str, bytes, float]]) -> None:
        for key, payload, _ in items:
            name = Keys.last(key)
            ack: dict[str, Any] = {"command": name, "at": time.time()}
            if name == "goal":
                try:
                    body = json.loads(payload)
                    north, east = (float(v) for v in body["position"])
                    if not (math.isfinite(north) and math.isfinite(east)):
                        raise ValueError("not finite")
                except (ValueError, KeyError, TypeError) as exc:
                    ack |= {"accepted": False, "why": f"goal needs position [north, east]: {exc}"}
                    self.counters["commands_rejected"] += 1
                    self.acked.append(ack)
                    continue
                self.goal = (north, east)
                self.goal_reached = False
            elif name not in ("hold", "land", "resume"):
                ack |= {"accepted": False, "why": "unknown command (goal, hold, land, resume)"}
                self.counters["commands_rejected"] += 1
                self.acked.append(ack)
                continue
            self.commands.append(name)
            self.acked.append(ack | {"accepted": True})
        del self.acked[:-10]

    # -- the control tick -----------------------------------------------------------------------

    def _inputs(self, now_wall: float) -> Inputs:
        tel = self.link.telemetry
        data_age = now_wall - self.last_data_stamp
        return Inputs(
            connected=tel.connected,
            healthy=tel.healthy,
            armed=tel.armed,
            in_air=tel.in_air,
            offboard=tel.flight_mode == "OFFBOARD",
            altitude_m=tel.altitude_m,
            goal_set=self.goal is not None,
            goal_reached=self.goal_reached,
            data_lost=data_age > self.config.staleness.hold_after_s,
            command=self.commands.popleft() if self.commands else None,
        )

    def _act(self, actions: list[Action], now: float) -> None:
        for action in actions:
            if action == Action.START_OFFBOARD:
                self.offboard_since = now  # stream first; the request follows the warm-up
                continue
            call = {
                Action.ARM: self.link.arm,
                Action.TAKEOFF: lambda: self.link.takeoff(self.config.vehicle.altitude_m),
                Action.LAND: self.link.land,
                Action.HOLD: self.link.hold,
            }[action]
            self._background(action.value, call)

    def _background(self, name: str, call: Any) -> None:
        async def run() -> None:
            try:
                await call()
                self.counters[f"action_{name}"] += 1
            except LinkError as exc:
                self.counters["action_failed"] += 1
                log.warning("%s failed: %s", name, exc)

        self.pending = asyncio.get_running_loop().create_task(run(), name=name)

    async def tick(self, now: float) -> None:
        self.last_result = (None, None, [])
        wall = time.time()
        self.mission, actions = step(self.mission, self._inputs(wall))
        self._act(actions, now)
        tel = self.link.telemetry
        streaming = self.mission.mode in OFFBOARD_MODES or self.offboard_since is not None
        if not streaming or not np.all(np.isfinite(tel.position)):
            return
        goal = self.goal if self.mission.mode == Mode.NAVIGATING else None
        tracks = self.perception.tracker.estimates(wall)
        result = self.pipeline.tick(
            VehicleState(tel.position, tel.velocity, tel.yaw),
            tracks,
            self.perception.drain_evidence(),
            goal,
            wall - self.last_data_stamp,
            wall,
        )
        self.reasons = result.reasons
        if result.decision is not None:
            self.local_goal = result.decision.local_goal
            self.goal_reached = result.decision.reached
            if result.decision.virtual:
                self.counters["escapes"] += 1
                log.info("escape: %d virtual obstacles", len(result.decision.virtual))
        self.last_result = (result, None, tracks)
        try:
            await self.link.send(result.setpoint)
            self.last_setpoint = result.setpoint
            self.last_result = (result, result.setpoint, tracks)
        except LinkError as exc:
            self.counters["setpoint_failed"] += 1
            log.debug("setpoint: %s", exc)
        if self.offboard_since is not None and now - self.offboard_since >= OFFBOARD_WARMUP_S:
            if tel.flight_mode == "OFFBOARD":
                self.offboard_since = None
            elif self.pending is None or self.pending.done():
                self._background("start_offboard", self.link.start_offboard)

    async def control_loop(self) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.control.rate_hz
        next_tick = loop.time()
        last_ping = -math.inf
        while True:
            began = loop.time()
            self.last_tick = time.monotonic()
            await self.tick(began)
            elapsed = loop.time() - began
            self.stats.ticks.append(elapsed * 1e3)
            if self.recorder is not None:
                self.record(began, elapsed * 1e3)
            if elapsed > period:
                self.stats.overruns += 1
            if began - last_ping >= 1.0:
                notify("WATCHDOG=1")
                last_ping = began
            next_tick += period
            if next_tick < loop.time():  # fell behind: do not burst to catch up
                next_tick = loop.time()
            await asyncio.sleep(next_tick - loop.time())

    def record(self, now: float, tick_ms: float) -> None:
        assert self.recorder is not None
        tel = self.link.telemetry
        result, sent, tracks = self.last_result
        self.recorder(
            tick_record(
                now - self.epoch,
                self.mission.mode.value,
                tel.position,
                tel.velocity,
                sent,
                result,
                self.pipeline.grid,
                tracks,
                tick_ms,
            )
        )

    def stall_guard(self) -> None:
        """On its own thread: a late tick means the stale setpoint is replaced by a brake."""
        stall = self.config.control.stall_s
        while not self._stop_guard.wait(stall / 4):
            late = time.monotonic() - self.last_tick
            sp = self.last_setpoint
            if late <= stall or sp is None or self.mission.mode not in OFFBOARD_MODES:
                continue
            tel = self.link.telemetry
            brake = Setpoint.brake(tel.position, tel.yaw)
            try:
                self.link.send_now(brake)
                self.counters["stall_brakes"] += 1
                self.stats.stalls += 1
                self.last_setpoint = None  # once per stall
            except LinkError:
                pass

    # -- status ---------------------------------------------------------------------------------

    def status(self) -> dict[str, Any]:
        wall = time.time()
        tel = self.link.telemetry
        return {
            "vehicle": self.config.vehicle.id,
            "state": self.mission.mode.value,
            "reason": self.mission.reason,
            "reasons": list(self.reasons),
            "goal": self.goal,
            "local_goal": self.local_goal,
            "position": [round(float(v), 3) for v in tel.position]
            if np.all(np.isfinite(tel.position))
            else None,
            "flight_mode": tel.flight_mode,
            "obstacle_data_age_s": round(wall - self.last_data_stamp, 3)
            if math.isfinite(self.last_data_stamp)
            else None,
            "loop": self.stats.summary()
            | {"overruns": self.stats.overruns, "stalls": self.stats.stalls},
            "counters": dict(self.counters) | {"dropped_samples": self.zenoh.dropped},
            "perception": self.perception.status(wall),
            "commands": self.acked[-5:],
        }

    async def status_loop(self) -> None:
        while True:
            self.zenoh.publish(self.keys.status, json.dumps(self.status()).encode())
            tracks = [
                {
                    "id": t.id,
                    "position_m": t.position_m,
                    "velocity_mps": t.velocity_mps,
                    "size_m": t.size_m,
                    "confirmed": t.confirmed,
                }
                for t in self.perception.tracker.estimates(time.time())
            ]
            self.zenoh.publish(self.keys.tracks, json.dumps(tracks).encode())
            await asyncio.sleep(self.config.control.status_period_s)

    # -- the whole ----------------------------------------------------------------------------

    async def run(self, ready: asyncio.Event | None = None) -> None:
        c = self.config
        self.zenoh = await ZenohLink.open(c.zenoh, self.keys)
        try:
            self.zenoh.subscribe(self.keys.obstacles, self.on_obstacles)
            self.zenoh.watch_liveliness(self.keys.obstacles, self.on_source)
            self.zenoh.subscribe(self.keys.commands, self.on_command)
            self.zenoh.answer(self.keys.status, lambda: json.dumps(self.status()).encode())
            async with VehicleLink(c.mavlink.url) as self.link:
                while not await self.link.wait_for_autopilot(c.mavlink.connect_timeout_s):
                    log.warning("no autopilot on %s yet; still waiting", c.mavlink.url)
                self.zenoh.announce(self.keys.alive)
                # Everything built so far lives as long as the process: keep the collector from
                # rescanning it, which otherwise costs the control tick ~10 ms pauses.
                gc.freeze()
                notify("READY=1")
                if ready is not None:
                    ready.set()
                guard = threading.Thread(target=self.stall_guard, name="stall-guard", daemon=True)
                guard.start()
                try:
                    async with asyncio.TaskGroup() as group:
                        group.create_task(self.link.stream_telemetry(), name="telemetry")
                        group.create_task(self.control_loop(), name="control")
                        group.create_task(self.status_loop(), name="status")
                finally:
                    self._stop_guard.set()
                    guard.join(timeout=1.0)
        finally:
            notify("STOPPING=1")
            await self.zenoh.close()
