"""In-memory fakes of the daemon's two ports (``companion/shell/ports.py``), for fast tests of the
daemon shell's own logic. The real adapters keep their integration tests on loopback."""

from __future__ import annotations

import asyncio
import json
import re
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from companion.core.companion import VehicleAction
from companion.core.mission import Action
from companion.core.types import Setpoint, Telemetry
from companion.core.wire import ObstacleReport
from companion.errors import LinkError
from companion.shell.ports import Item, Subscription


class FakeVehicle:
    """An autopilot that does at once what it is asked: arm, take off (to the altitude asked),
    OFFBOARD, hold, land. Tests set :attr:`state` to inject faults."""

    def __init__(self) -> None:
        self.state = Telemetry(
            position=np.zeros(3),
            velocity=np.zeros(3),
            yaw=0.0,
            armed=False,
            flight_mode="HOLD",
            in_air=False,
            healthy=True,
            connected=True,
        )
        self.performed: list[VehicleAction] = []
        self.performed_at: list[float] = []
        self.sent: list[Setpoint] = []
        self.first_sent_at = float("inf")
        self.braked: list[Setpoint] = []
        self.messages: list[tuple[str, dict[str, object]]] = []
        self.parameters: dict[str, float] = {}
        self.set_parameter: Callable[[str, float], None] | None = None
        self.receiving: list[str] = []
        self.deliver: Callable[[str, bytes, float], None] | None = None
        self.refuse: set[Action] = set()
        self.ignored_systems: set[int] = set()
        self.explode: set[Action] = set()
        """Actions that raise an error the daemon does not expect (a bug in an adapter)."""
        self._lock = threading.Lock()

    @property
    def telemetry(self) -> Telemetry:
        with self._lock:
            return replace(self.state, stamp_s=time.time())

    def set(self, **values: object) -> None:
        with self._lock:
            self.state = replace(self.state, **values)  # type: ignore[arg-type]

    async def wait_for_autopilot(self, timeout_s: float) -> bool:
        return True

    async def stream_telemetry(self) -> None:
        await asyncio.Event().wait()

    async def perform(self, request: VehicleAction) -> None:
        self.performed.append(request)
        self.performed_at.append(time.monotonic())
        action = request.action
        if action in self.explode:
            raise RuntimeError(f"adapter bug during {action.value}")
        if action in self.refuse:
            raise LinkError(f"{action.value}: COMMAND_DENIED")
        if action == Action.ARM:
            self.set(armed=True)
        elif action == Action.TAKEOFF:
            altitude = request.altitude_m or 2.5
            self.set(in_air=True, position=np.array([0.0, 0.0, -altitude]))
        elif action == Action.START_OFFBOARD:
            self.set(flight_mode="OFFBOARD")
        elif action == Action.HOLD:
            self.set(flight_mode="HOLD")
        elif action == Action.LAND:
            self.set(flight_mode="LAND", in_air=False, armed=False)

    async def send(self, setpoint: Setpoint) -> None:
        self.sent.append(setpoint)
        self.first_sent_at = min(self.first_sent_at, time.monotonic())

    def send_now(self, setpoint: Setpoint) -> None:
        self.braked.append(setpoint)

    async def send_message(self, name: str, fields: dict[str, object]) -> None:
        self.messages.append((name, fields))

    async def receive_messages(
        self, names: Sequence[str], deliver: Callable[[str, bytes, float], None]
    ) -> None:
        self.receiving = list(names)
        self.deliver = deliver  # a test plays the flight controller's sensors with it
        await asyncio.Event().wait()

    async def serve_parameters(
        self, values: dict[str, float], changed: Callable[[str, float], None]
    ) -> None:
        self.parameters = dict(values)
        self.set_parameter = changed  # a test plays the ground station with it
        await asyncio.Event().wait()

    async def provide_parameter(self, name: str, value: float) -> None:
        self.parameters[name] = value


def _pattern(key_expr: str) -> re.Pattern[str]:
    """A Zenoh key expression as a regular expression (``*`` one chunk, ``**`` any)."""
    parts = [
        ".*" if chunk == "**" else "[^/]+" if chunk == "*" else re.escape(chunk)
        for chunk in key_expr.split("/")
    ]
    return re.compile("/".join(parts) + "$")


class Undeclare:
    def __init__(self, undeclare: Callable[[], None]) -> None:
        self.undeclare = undeclare


class FakeBus:
    """A network of one: :meth:`put` delivers to matching subscriptions at once."""

    def __init__(self) -> None:
        self.subscriptions: list[tuple[re.Pattern[str], Callable[[list[Item]], None]]] = []
        self.watchers: list[tuple[re.Pattern[str], Callable[[str, bool], None]]] = []
        self.answers: dict[str, Callable[[], bytes]] = {}
        self.announced: list[str] = []
        self.published: list[tuple[str, bytes]] = []
        self.dropped = 0
        self.reachable = True

    def subscribe(
        self, key: str, deliver: Callable[[list[Item]], None], remote_only: bool = False
    ) -> Subscription:
        entry = (_pattern(key), deliver)
        self.subscriptions.append(entry)
        return Undeclare(lambda: self.subscriptions.remove(entry))

    def watch_liveliness(self, key: str, changed: Callable[[str, bool], None]) -> None:
        self.watchers.append((_pattern(key), changed))

    def announce(self, key: str) -> None:
        self.announced.append(key)

    def publish(self, key: str, payload: bytes, schema: str) -> None:
        assert json.loads(payload)["schema"] == schema
        self.published.append((key, payload))

    def answer(self, key: str, reply: Callable[[], bytes], schema: str) -> None:
        self.answers[key] = reply

    # -- the test's side ------------------------------------------------------------------

    def put(self, key: str, payload: bytes) -> None:
        for pattern, deliver in self.subscriptions:
            if pattern.match(key):
                deliver([(key, payload, time.time(), None)])

    def liveliness(self, key: str, alive: bool) -> None:
        for pattern, changed in self.watchers:
            if pattern.match(key):
                changed(key, alive)


async def sensor(bus: FakeBus, key: str, period_s: float = 0.02) -> None:
    """A sensor that sees nothing, reporting on ``key`` until cancelled."""
    seq = 0
    while True:
        source = key.rsplit("/", 1)[-1]
        bus.put(key, ObstacleReport(source=source, seq=seq, stamp_s=time.time()).to_json())
        seq += 1
        await asyncio.sleep(period_s)
