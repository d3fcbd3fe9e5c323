"""The companion daemon: the real-time shell around the core (``companion/core/companion.py``).

It owns the clock, asyncio and the two ports: it gathers what arrives from the network
(obstacle reports, commands, liveliness) and the vehicle (telemetry, action results), steps the
core at the control rate with all of it and ``now``, and carries out what the core returns:
the setpoint, vehicle actions (each a task in the daemon's one ``TaskGroup``, so an unexpected
error ends the daemon instead of vanishing), publications, the flight-log record. Every time it
hands the core comes from one clock (``clock``, wall time by default, the clock the sensors
stamp with). systemd hears READY once both ports are up and WATCHDOG from the control loop; a
guard thread replaces the setpoint by a brake when a tick is late by ``stall_s`` (MAVSDK would
re-send the stale one forever). Losing the autopilot link never ends the process.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import json
import logging
import math
import os
import socket
import statistics
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from companion.core import autopilot_sensors
from companion.core.cadence import Cadence
from companion.core.companion import (
    ActionResult,
    Arrival,
    Companion,
    TickInputs,
    TickOutputs,
    VehicleAction,
    output_schema,
)
from companion.core.mission import OFFBOARD_MODES, Action, Mode
from companion.core.proximity import obstacle_distance_fields
from companion.core.record import TickRecord, timed
from companion.core.scene import Scene
from companion.core.throttle import Throttle
from companion.core.tunables import values
from companion.core.types import Setpoint
from companion.errors import LinkError
from companion.shell.config import CompanionConfig
from companion.shell.ports import BusPort, Item, Subscription, VehiclePort
from companion.shell.zenoh_link import Keys

log = logging.getLogger(__name__)

STATUSTEXT_INTERVAL_S = 1.0
STATUSTEXT_CHARS = 50
"""What one STATUSTEXT holds."""
INFO, WARNING = 6, 4
"""MAV_SEVERITY_INFO, MAV_SEVERITY_WARNING."""

ACCEPTED_LOG_INTERVAL_S = 0.5
"""An authorised sender repeating one command is logged at most this often."""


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


@dataclass
class GuardView:
    """What the stall guard needs, written by the loop and read by the guard under a lock."""

    last_tick: float = math.inf
    """Monotonic time the last tick began."""
    streaming: bool = False
    setpoint: Setpoint | None = None
    """The last setpoint sent; None once braked for this stall."""


class Daemon:
    """One running companion: the core, and what arrived for it since its last tick."""

    def __init__(
        self,
        config: CompanionConfig,
        recorder: Callable[[TickRecord], None] | None = None,
        epoch: float = 0.0,
        clock: Callable[[], float] = time.time,
    ) -> None:
        """``recorder`` gets the flight-log record of every tick, its times from ``epoch`` (on
        ``clock``)."""
        self.config = config
        self.recorder = recorder
        self.clock = clock
        self.keys = Keys(config.vehicle.prefix, config.vehicle.id)
        self.core = Companion(config, epoch if recorder is not None else None)
        self.stats = LoopStats()
        self.reports: list[Arrival] = []
        self.reported = asyncio.Event()
        """Set when an obstacle report arrives: an early tick (``control.early_ticks``)."""
        self.commands: list[Arrival] = []
        self.sources_lost: list[str] = []
        self.neighbours: list[Arrival] = []
        self.neighbours_lost: list[str] = []
        self.listening: tuple[list[str], list[Subscription]] = ([], [])
        """The fleet's key expressions subscribed to, and their subscriptions."""
        self.results: list[ActionResult] = []
        self.parameters: list[tuple[str, float]] = []
        """Parameters a ground station set since the last tick."""
        self.counters: dict[str, int] = {
            "setpoints": 0,
            "setpoint_failed": 0,
            "stall_brakes": 0,
            "mavlink_failed": 0,
        }
        self.bus: BusPort | None = None
        self.vehicle: VehiclePort | None = None
        self.refusals = Throttle(config.ingest.log_interval_s)
        """At most one log line per kind of refused command per interval."""
        self.accepted = Throttle(ACCEPTED_LOG_INTERVAL_S)
        self._guard = GuardView()
        self._guard_lock = threading.Lock()
        self._stop_guard = threading.Event()
        self._group: asyncio.TaskGroup | None = None
        self.scene_sinks: list[tuple[Callable[[Scene], None], Cadence]] = []
        self.said = Throttle(STATUSTEXT_INTERVAL_S)
        if config.mavlink.obstacle_distance_hz > 0:
            self.show_scenes(self._obstacle_distance, 1.0 / config.mavlink.obstacle_distance_hz)

    def show_scenes(self, sink: Callable[[Scene], None], period_s: float = 0.0) -> None:
        """Hand a tick's :class:`Scene` to ``sink`` after its setpoint has gone out: every
        tick's, or one every ``period_s``. The core makes a scene only on the ticks some sink
        is due (at 20 Hz, OBSTACLE_DISTANCE's 5 Hz alone made one every tick: 5 % of a step)."""
        self.scene_sinks.append((sink, Cadence(period_s)))

    # -- the MAVLink component: what the autopilot and the ground station see ---------------

    def _mavlink(self, name: str, fields: dict[str, object]) -> None:
        """Send on the side: a message that does not go out is counted, never waited for."""
        vehicle, group = self.vehicle, self._group
        if vehicle is None or group is None:
            return

        async def send() -> None:
            try:
                await vehicle.send_message(name, fields)
            except LinkError as exc:
                self.counters["mavlink_failed"] += 1
                log.debug("%s: %s", name, exc)

        group.create_task(send(), name=name.lower())

    def _statustext(self, text: str, severity: int) -> None:
        """``companion: <text>`` to the autopilot, which shows it on the ground station; at
        most one a second per kind (the first 40 characters)."""
        if self.config.mavlink.statustext and self.said.allow(text[:40], self.clock()):
            line = f"companion: {text}"[:STATUSTEXT_CHARS]
            self._mavlink(
                "STATUSTEXT", {"severity": severity, "text": line, "id": 0, "chunk_seq": 0}
            )

    def _obstacle_distance(self, scene: Scene) -> None:
        if scene.window is None or scene.position is None:
            return
        inflation = self.config.vehicle.radius_m + self.config.grid.safety_margin_m
        at = (scene.position[0], scene.position[1])
        self._mavlink(
            "OBSTACLE_DISTANCE",
            obstacle_distance_fields(scene.window, at, inflation, int(scene.t * 1e6)),
        )

    # -- inputs, on the loop --------------------------------------------------------------

    def on_obstacles(self, items: list[Item]) -> None:
        self._report(Arrival(Keys.last(k), p, at) for k, p, at, _ in items)

    def on_ros(self, sensor: str) -> Callable[[list[Item]], None]:
        """Deliveries for ROS 2 sensor ``sensor``: judged with their key and attachment."""

        def deliver(items: list[Item]) -> None:
            self._report(Arrival(sensor, p, at, k, extra) for k, p, at, extra in items)

        return deliver

    def on_autopilot_sensor(self, name: str, fields: bytes, at: float) -> None:
        """The flight controller's range sensors (``companion/core/autopilot_sensors.py``)."""
        key = autopilot_sensors.key(name)
        self._report([Arrival(autopilot_sensors.ARRIVAL_NAME, fields, at, key)])

    def _report(self, arrivals: Iterable[Arrival]) -> None:
        self.reports.extend(arrivals)
        self.reported.set()

    def on_command(self, items: list[Item]) -> None:
        self.commands.extend(Arrival(self.keys.command_topic(k), p, at) for k, p, at, _ in items)

    def on_source(self, key: str, alive: bool) -> None:
        if not alive:
            self.sources_lost.append(Keys.last(key))

    def on_neighbour(self, items: list[Item]) -> None:
        """Fleet messages, judged by the core (``companion/core/fleet.py``)."""
        self.neighbours.extend(Arrival("fleet", p, at, k) for k, p, at, _ in items)

    def on_vehicle(self, key: str, alive: bool) -> None:
        """A vehicle's liveliness token (``<prefix>/<id>/alive``) came or went."""
        if not alive:
            self.neighbours_lost.append(key.split("/")[-2])

    def _listen_to_neighbours(self, bus: BusPort) -> None:
        """Subscribe to the cells around the vehicle, again when it has moved to another."""
        keys = self.core.subscriptions()
        if keys == self.listening[0]:
            return
        for old in self.listening[1]:
            old.undeclare()
        listened = [bus.subscribe(k, self.on_neighbour, remote_only=True) for k in keys]
        self.listening = (keys, listened)  # its own state is not a neighbour's

    # -- the control tick -----------------------------------------------------------------

    async def tick(self, vehicle: VehiclePort) -> TickOutputs:
        """Step the core with everything that arrived, and carry out what it returns."""
        inputs = TickInputs(
            vehicle.telemetry,
            self.reports,
            self.commands,
            self.sources_lost,
            self.results,
            self.parameters,
            self.neighbours,
            self.neighbours_lost,
            self.bus is not None and not self.bus.reachable,
        )
        self.reports, self.commands, self.sources_lost, self.results = [], [], [], []
        self.parameters, self.neighbours, self.neighbours_lost = [], [], []
        now = self.clock()
        due = [sink for sink, cadence in self.scene_sinks if cadence.due(now)]
        self.core.scenes = bool(due)
        out = self.core.step(inputs, now)
        sent = None  # first: what follows can wait, the setpoint cannot
        if out.setpoint is not None:
            try:
                await vehicle.send(out.setpoint)
                sent = out.setpoint
                self.counters["setpoints"] += 1
            except LinkError as exc:
                self.counters["setpoint_failed"] += 1
                log.debug("setpoint: %s", exc)
        with self._guard_lock:
            self._guard.streaming = self.core.mission.mode in OFFBOARD_MODES
            if sent is not None:
                self._guard.setpoint = sent
        for change in out.changes:
            log.info("%s", change)
            if change.startswith("state "):  # not "autopilot says": it would echo its own words
                self._statustext(change, WARNING if "failsafe" in change else INFO)
        for ack in out.acks:
            if ack.get("parameter") is not None:  # what the ground station reads back
                assert self._group is not None
                name, value = ack["parameter"]
                self._group.create_task(self._provide(vehicle, name, value), name=name)
            if ack["accepted"]:
                if self.accepted.allow((ack["by"], ack["command"]), now):
                    log.info("command %s from %s accepted", ack["command"], ack["by"])
            elif self.refusals.allow(ack["why"][:40], now):
                log.warning("command %s refused: %s", ack["command"], ack["why"])
                self._statustext(f"refused {ack['command']}: {ack['why']}", WARNING)
        for request in out.actions:
            assert self._group is not None
            self._group.create_task(self._perform(vehicle, request), name=request.action.value)
        if self.bus is not None:
            for publication in out.publish:
                body = publication.body
                if publication.topic == "status":
                    body = body | self._shell_status()
                key = publication.key or self.keys.topic(publication.topic)
                self.bus.publish(key, json.dumps(body).encode(), publication.schema)
            self._listen_to_neighbours(self.bus)
        if out.scene is not None:
            for sink in due:
                sink(out.scene)
        return out

    async def _provide(self, vehicle: VehiclePort, name: str, value: float) -> None:
        try:
            await vehicle.provide_parameter(name, value)
        except LinkError as exc:
            self.counters["mavlink_failed"] += 1
            log.debug("parameter %s: %s", name, exc)

    def on_parameter(self, name: str, value: float) -> None:
        self.parameters.append((name, value))

    async def _perform(self, vehicle: VehiclePort, request: VehicleAction) -> None:
        try:
            await vehicle.perform(request)
            self.results.append(ActionResult(request.action, True))
        except LinkError as exc:
            log.warning("%s failed: %s", request.action.value, exc)
            self.results.append(ActionResult(request.action, False, str(exc)))

    async def control_loop(self, vehicle: VehiclePort) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.control.rate_hz
        next_tick = loop.time()
        last_ping = -math.inf
        while True:
            began = loop.time()
            with self._guard_lock:
                self._guard.last_tick = time.monotonic()
            out = await self.tick(vehicle)
            elapsed = loop.time() - began
            self.stats.ticks.append(elapsed * 1e3)
            if self.recorder is not None and out.record is not None:
                self.recorder(timed(out.record, elapsed * 1e3))
            if elapsed > period:
                self.stats.overruns += 1
            if began - last_ping >= 1.0:
                notify("WATCHDOG=1")
                last_ping = began
            next_tick += period
            if next_tick < loop.time():  # fell behind: do not burst to catch up
                next_tick = loop.time()
            elif self.config.control.early_ticks and await self._reported(
                began + period / 2, next_tick
            ):
                next_tick = loop.time()  # an early tick: the schedule goes on from it
            await asyncio.sleep(next_tick - loop.time())

    async def _reported(self, earliest: float, until: float) -> bool:
        """Whether an obstacle report came before ``until`` (loop time), waited for until
        then, but answered no sooner than ``earliest``. The tick answers it at once, not up to
        a period later: the reaction's p99 had been a period and 3 ms (``docs/speed.md``)."""
        loop = asyncio.get_running_loop()
        await asyncio.sleep(min(earliest, until) - loop.time())
        self.reported.clear()
        if not self.reports:
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout_at(until):
                    await self.reported.wait()
        return loop.time() < until

    def stall_guard(self, vehicle: VehiclePort) -> None:
        """On its own thread: a late tick means the stale setpoint is replaced by a brake."""
        stall = self.config.control.stall_s
        while not self._stop_guard.wait(stall / 4):
            with self._guard_lock:
                view = self._guard
                late = time.monotonic() - view.last_tick
                if late <= stall or view.setpoint is None or not view.streaming:
                    continue
                view.setpoint = None  # once per stall
            tel = vehicle.telemetry
            try:
                vehicle.send_now(Setpoint.brake(tel.position, tel.yaw))
                self.counters["stall_brakes"] += 1
                self.stats.stalls += 1
            except LinkError as exc:
                log.warning("stall: the brake setpoint did not go out: %s", exc)

    # -- status ---------------------------------------------------------------------------

    def _shell_status(self) -> dict[str, Any]:
        dropped = self.bus_dropped()
        return {
            "loop": self.stats.summary()
            | {"overruns": self.stats.overruns, "stalls": self.stats.stalls},
            "shell": self.counters
            | {"dropped_samples": dropped, "ignored_systems": self.ignored_systems()},
            "access": {
                "authentication": self.config.zenoh.authenticates or "none",
                "commanders": self.config.command.commanders,
                "sensors": self.config.ingest.sources or "any",
            },
        }

    def status(self) -> dict[str, Any]:
        return self.core.status(self.clock()) | self._shell_status()

    def ignored_systems(self) -> list[int]:
        """MAVLink system ids heard on the autopilot link that are not the configured one."""
        return sorted(self.vehicle.ignored_systems) if self.vehicle is not None else []

    # -- the whole ------------------------------------------------------------------------

    def _status_payload(self) -> bytes:
        return json.dumps(self.status()).encode()

    async def run(
        self, vehicle: VehiclePort, bus: BusPort, ready: asyncio.Event | None = None
    ) -> None:
        """Fly until cancelled, on the ports given (opened by the caller)."""
        c = self.config
        self.vehicle, self.bus = vehicle, bus
        bus.subscribe(self.keys.obstacles, self.on_obstacles)
        for sensor in c.ros.sensors:
            bus.subscribe(c.ros.key(sensor), self.on_ros(sensor.name))
        bus.watch_liveliness(self.keys.obstacles, self.on_source)
        if c.fleet.enabled:
            bus.watch_liveliness(f"{c.vehicle.prefix}/*/alive", self.on_vehicle)
        bus.subscribe(self.keys.commands, self.on_command)
        bus.answer(self.keys.status, self._status_payload, output_schema("status"))
        while not await vehicle.wait_for_autopilot(c.mavlink.connect_timeout_s):
            log.warning("no autopilot on %s yet; still waiting", c.mavlink.url)
        bus.announce(self.keys.alive)
        # Everything built so far lives as long as the process: keep the collector from
        # rescanning it, which otherwise costs the control tick ~10 ms pauses.
        gc.freeze()
        notify("READY=1")
        if ready is not None:
            ready.set()
        guard = threading.Thread(
            target=self.stall_guard, args=(vehicle,), name="stall-guard", daemon=True
        )
        guard.start()
        try:
            async with asyncio.TaskGroup() as self._group:
                self._group.create_task(vehicle.stream_telemetry(), name="telemetry")
                self._group.create_task(
                    vehicle.serve_parameters(values(self.core.config), self.on_parameter),
                    name="parameters",
                )
                if c.mavlink.sensors:
                    self._group.create_task(
                        vehicle.receive_messages(c.mavlink.sensors, self.on_autopilot_sensor),
                        name="autopilot-sensors",
                    )
                self._group.create_task(self.control_loop(vehicle), name="control")
        finally:
            notify("STOPPING=1")
            self._stop_guard.set()
            guard.join(timeout=1.0)
            await self.stop_safely(vehicle)
            log.info("stopped in %s: %s", self.core.mission.mode.value, self.tally())

    def tally(self) -> str:
        """The counters worth a line on shutdown: the core's, the shell's, the loop's."""
        loop = self.stats.summary()
        figures = {**self.core.counters, **self.counters, "stalls": self.stats.stalls}
        figures |= {"overruns": self.stats.overruns, "dropped_samples": self.bus_dropped()}
        ticks = f"tick p50 {loop.get('p50_ms')} ms, p99 {loop.get('p99_ms')} ms"
        return ", ".join(f"{k} {v}" for k, v in figures.items() if v) + f"; {ticks}"

    def bus_dropped(self) -> int:
        return self.bus.dropped if self.bus is not None else 0

    async def stop_safely(self, vehicle: VehiclePort) -> None:
        """On the way out (SIGTERM, systemd stop) while the companion flies the vehicle: brake,
        then ask the autopilot to HOLD, confirmed or timed out. Without it the autopilot flies
        the last setpoint until its offboard-loss timeout. A landing is left to finish."""
        if self.core.mission.mode not in OFFBOARD_MODES | {Mode.TAKEOFF}:
            return
        tel = vehicle.telemetry
        limit = self.config.control.stop_timeout_s
        try:
            async with asyncio.timeout(limit):
                await vehicle.send(Setpoint.brake(tel.position, tel.yaw))
                await vehicle.perform(VehicleAction(Action.HOLD))
            log.info(
                "stopping: braked and holding at %s", [round(float(v), 2) for v in tel.position]
            )
        except (LinkError, TimeoutError) as exc:
            log.error("stopping: HOLD not confirmed within %.1f s (%s)", limit, exc or "timeout")


BLOCKING_WORKERS = 6
"""Threads for blocking calls: MAVSDK's async API runs every call on the loop's executor."""


def started_pool(workers: int) -> ThreadPoolExecutor:
    """A pool whose ``workers`` threads all exist when it is returned. asyncio's default pool
    starts a thread whenever all of its threads are busy, so mid-flight: the soak saw one start
    in its second minute, with a step in the daemon's memory."""
    pool = ThreadPoolExecutor(workers, thread_name_prefix="blocking")
    everyone = threading.Barrier(workers + 1)  # each task waits until every thread holds one
    for _ in range(workers):
        pool.submit(everyone.wait)
    everyone.wait()
    return pool


async def serve(daemon: Daemon, ready: asyncio.Event | None = None) -> None:
    """``daemon`` on the real adapters, Zenoh and MAVSDK, opened here and closed on the way out."""
    from companion.shell.vehicle_link import VehicleLink  # MAVSDK loads only for a real flight
    from companion.shell.zenoh_link import ZenohLink

    asyncio.get_running_loop().set_default_executor(started_pool(BLOCKING_WORKERS))
    c = daemon.config
    view = None
    if c.view.enabled:
        from companion.shell.live_view import LiveView  # foxglove loads only for a view

        view = LiveView(c.view.port, c.view.grid_period_s)
        daemon.show_scenes(view.show)
        log.info("live view: %s (Foxglove: Open connection, Foxglove WebSocket)", view.url)
    bus = await ZenohLink.open(c.zenoh, daemon.keys, daemon.clock, c.access_policy())
    try:
        async with VehicleLink(c.mavlink.url, daemon.clock, c.mavlink.system_id) as vehicle:
            await daemon.run(vehicle, bus, ready)
    finally:
        await bus.close()
        if view is not None:
            view.close()
