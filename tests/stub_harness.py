"""A PX4 stub on a simulated clock, fed real MAVLink packets by a client (no sockets)."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from sim.autopilot import HOLD, Autopilot, AutopilotConfig

GCS_SYSID, GCS_COMPID = 245, 190
POSITION_ONLY = 0x9F8
VELOCITY_ONLY = 0x9C7


class Capture:
    def __init__(self) -> None:
        self.packets: list[bytes] = []

    def write(self, packet: bytes) -> None:
        self.packets.append(packet)

    def messages(self) -> list[object]:
        parser = mavlink.MAVLink(None)
        out = [m for p in self.packets for m in (parser.parse_buffer(p) or [])]
        self.packets.clear()
        return out


class Harness:
    """An autopilot, a client's MAVLink encoder, and a clock that moves only when told."""

    def __init__(self, **config: object) -> None:
        self.out = Capture()
        self.gcs = Capture()
        self.now = 0.0
        self.ap = Autopilot(
            AutopilotConfig(**config),  # type: ignore[arg-type]
            {"api": self.out, "gcs": self.gcs},
            self.now,
        )
        self.client = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)

    def send(self, message: object, link: str = "api") -> None:
        self.ap.receive(message.pack(self.client), self.now, link)  # type: ignore[attr-defined]

    def said(self) -> list[str]:
        return [text for _, _, text in self.ap.texts]

    def command(self, command: int, *params: float) -> int:
        p = list(params) + [math.nan] * (7 - len(params))
        self.send(self.client.command_long_encode(1, 1, command, 0, *p))
        (ack,) = [m for m in self.out.messages() if m.get_type() == "COMMAND_ACK"]
        assert ack.command == command
        assert (ack.target_system, ack.target_component) == (GCS_SYSID, GCS_COMPID)
        return int(ack.result)

    def setpoint(
        self,
        mask: int,
        n: float = 0.0,
        e: float = 0.0,
        d: float = 0.0,
        vn: float = 0.0,
        ve: float = 0.0,
        vd: float = 0.0,
    ) -> None:
        self.send(
            self.client.set_position_target_local_ned_encode(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, n, e, d, vn, ve, vd, 0, 0, 0, 0, 0
            )
        )

    def run(self, seconds: float, stream: tuple[int, ...] | None = None) -> None:
        """Advance the clock; with ``stream``, send that setpoint at 20 Hz meanwhile."""
        end = self.now + seconds
        for tick in range(round(seconds / 0.01)):  # the real server's loop period
            self.now = round(self.now + 0.01, 6)
            if stream is not None and tick % 5 == 0:
                self.setpoint(*stream)
            self.ap.advance(self.now)
        self.now = end

    def airborne(self) -> None:
        assert self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF) == 0
        self.run(8.0)
        assert self.ap.mode == HOLD

    def offboard(self, n: float, e: float) -> None:
        target = (POSITION_ONLY, n, e, -self.ap.params["MIS_TAKEOFF_ALT"])
        self.setpoint(*target)
        assert self.command(mavlink.MAV_CMD_DO_SET_MODE, 129, 6, 0) == 0
        self.run(8.0, stream=target)
