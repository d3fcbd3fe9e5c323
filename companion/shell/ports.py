"""The daemon's two narrow ports: the vehicle and the network, as small Protocols.

The real adapters are :class:`~companion.shell.vehicle_link.VehicleLink` (MAVSDK 4) and
:class:`~companion.shell.zenoh_link.ZenohLink`; tests pass in-memory fakes of the same shape, so
the daemon's own behaviour is tested in milliseconds and the adapters on loopback.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from companion.core.companion import VehicleAction
from companion.core.types import Setpoint, Telemetry

Item = tuple[str, bytes, float, bytes | None]
"""``(key, payload, arrival, attachment)``: arrival on the daemon's clock, taken where the sample
came in; the attachment, if the sender put one (rmw_zenoh does)."""


class VehiclePort(Protocol):
    """The autopilot. Every method but :meth:`send_now` runs on the daemon's loop."""

    @property
    def telemetry(self) -> Telemetry:
        """The latest of everything the autopilot streams, stamped when it arrived."""
        ...

    @property
    def ignored_systems(self) -> set[int]:
        """System ids heard on the link that are not the configured autopilot's."""
        ...

    async def wait_for_autopilot(self, timeout_s: float) -> bool: ...

    async def stream_telemetry(self) -> None:
        """Keep :attr:`telemetry` current; runs until cancelled."""
        ...

    async def perform(self, request: VehicleAction) -> None:
        """Ask the autopilot; raise :class:`~companion.errors.LinkError` if it refuses."""
        ...

    async def send(self, setpoint: Setpoint) -> None: ...

    def send_now(self, setpoint: Setpoint) -> None:
        """The same, blocking, from any thread (the stall guard's, when the loop is stuck)."""
        ...

    async def send_message(self, name: str, fields: dict[str, object]) -> None:
        """Any MAVLink message to the autopilot (``OBSTACLE_DISTANCE``, ``STATUSTEXT``)."""
        ...

    async def receive_messages(
        self, names: Sequence[str], deliver: Callable[[str, bytes, float], None]
    ) -> None:
        """Each of the autopilot's messages named in ``names`` to ``deliver``: its name, its
        fields (JSON) and its arrival. Runs until cancelled."""
        ...

    async def serve_parameters(
        self, values: dict[str, float], changed: Callable[[str, float], None]
    ) -> None:
        """Serve ``values`` as MAVLink parameters; each one a ground station sets goes to
        ``changed``. Runs until cancelled."""
        ...

    async def provide_parameter(self, name: str, value: float) -> None:
        """The value in force for ``name`` (what a ground station reads back)."""
        ...


class Subscription(Protocol):
    def undeclare(self) -> None:
        """No more deliveries from it."""
        ...


class BusPort(Protocol):
    """The network. Deliveries and answers run on the daemon's loop."""

    def subscribe(
        self, key: str, deliver: Callable[[list[Item]], None], remote_only: bool = False
    ) -> Subscription:
        """``remote_only``: not what this process itself publishes there."""
        ...

    def watch_liveliness(self, key: str, changed: Callable[[str, bool], None]) -> None: ...

    def announce(self, key: str) -> None: ...

    def publish(self, key: str, payload: bytes, schema: str) -> None:
        """Put a JSON ``payload`` whose body follows ``schema`` (``companion.status/1``)."""
        ...

    def answer(self, key: str, reply: Callable[[], bytes], schema: str) -> None: ...

    @property
    def dropped(self) -> int:
        """Samples dropped because the loop fell behind."""
        ...

    @property
    def reachable(self) -> bool:
        """Whether others can be heard: a client needs a router; a peer or a router is on the
        network by itself."""
        ...
