"""MAVProxy, the ground station many operators use, on the stub's GCS link (real UDP loopback).

MAVProxy runs as its own process, listening where the stub's GCS link sends, and is driven on
its console as an operator types (its ``--cmd`` runs before the vehicle is heard, so the test
waits for each answer before the next command). The companion's MAVSDK flies beside it on the
API link and must keep its telemetry throughout.
"""

from __future__ import annotations

import asyncio
import os
import re
import socket
import sys
from pathlib import Path

from sim import px4_params
from sim.autopilot import AutopilotConfig
from sim.udp_links import AutopilotServer
from tests.aio import condition, drone, first, run

INSTANCE = 8
MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


class MAVProxy:
    """A MAVProxy console: ``type`` a command, ``expect`` a line of what it prints."""

    def __init__(self, process: asyncio.subprocess.Process) -> None:
        self.process = process
        self.printed: list[str] = []

    @classmethod
    async def start(cls, port: int, target_system: int, folder: Path) -> MAVProxy:
        process = await asyncio.create_subprocess_exec(
            sys.executable,
            str(MAVPROXY),
            f"--master=udpin:127.0.0.1:{port}",
            f"--target-system={target_system}",
            f"--state-basedir={folder}",  # its tlog and parameter files, out of the repo
            cwd=folder,
            stdin=asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.STDOUT,
            env=os.environ | {"PYTHONUNBUFFERED": "1"},
        )
        return cls(process)

    def type(self, line: str) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(f"{line}\n".encode())

    async def expect(self, pattern: str, timeout: float = 10.0) -> re.Match[str]:
        """The first line printed from now on that matches ``pattern``."""
        assert self.process.stdout is not None
        try:
            async with asyncio.timeout(timeout):
                while True:
                    line = (await self.process.stdout.readline()).decode(errors="replace")
                    if not line:
                        raise AssertionError("MAVProxy exited")
                    self.printed.append(line.rstrip())
                    found = re.search(pattern, line)
                    if found:
                        return found
        except TimeoutError:
            tail = "\n".join(self.printed[-15:])
            raise AssertionError(
                f"MAVProxy printed no {pattern!r} in {timeout} s:\n{tail}"
            ) from None

    async def close(self) -> None:
        if self.process.returncode is None:
            self.process.kill()
        await self.process.wait()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_mavproxy_arms_takes_off_switches_modes_and_sets_parameters(tmp_path: Path) -> None:
    port = free_udp_port()
    # rc: the simulated radio, centred, that POSCTL needs (MAVProxy flies by RC override, not
    # MANUAL_CONTROL, which the stub does not model)
    config = AutopilotConfig(instance=INSTANCE, takeoff_alt_m=2.5, rc=True)

    async def session() -> None:
        gcs = await MAVProxy.start(port, config.sysid, tmp_path)
        try:
            async with AutopilotServer(config, port) as server, drone(INSTANCE) as d:
                ap = server.autopilot
                await gcs.expect(rf"Detected vehicle {config.sysid}:1", 20)
                await gcs.expect(r"Mode LOITER")  # PX4's HOLD, as pymavlink names it
                gcs.type("arm throttle")
                await gcs.expect(r"AP: Armed by external command")
                await gcs.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")

                gcs.type(f"takeoff {config.origin_alt_m + 5:.1f}")  # AMSL, as PX4 reads it
                await gcs.expect(r"NAV_TAKEOFF: ACCEPTED")
                await gcs.expect(r"AP: HOLD: takeoff altitude reached", 20)
                assert ap.state.position[2] < -4.9
                gcs.type("param show MIS_TAKEOFF_ALT")
                await gcs.expect(r"MIS_TAKEOFF_ALT\s+2\.5\b")  # the take-off did not touch it

                # MAVProxy's `mode POSCTL` fails for PX4 in pymavlink 2.4 (it passes PX4's
                # mode tuple where a number goes), so the operator sends DO_SET_MODE itself.
                gcs.type("long DO_SET_MODE 1 3")
                await gcs.expect(r"Mode POSCTL")
                gcs.type("long DO_SET_MODE 1 4 3")
                await gcs.expect(r"Mode LOITER")

                gcs.type("param set COM_LOW_BAT_ACT 3")  # INT32, sent bytewise as PX4 wants
                await condition(lambda: ap.params["COM_LOW_BAT_ACT"] == 3, 5)
                # read back from the autopilot (`param show` prints MAVProxy's cache, which the
                # set's echo may not have reached yet)
                gcs.type("param fetch COM_LOW_BAT_ACT")
                await gcs.expect(r"COM_LOW_BAT_ACT = 3\b")

                # The companion's MAVSDK heard it all as telemetry.
                pv = await first(d.telemetry.subscribe_position_velocity_ned(), lambda p: True, 2)
                assert pv.position.down_m < -4.9
                await condition(lambda: ap.mode_name == "HOLD", 1)
                assert (await d.telemetry.flight_mode()).name == "HOLD"
                assert px4_params.PARAMS["COM_LOW_BAT_ACT"].default != 3  # a real change
        finally:
            await gcs.close()

    run(session(), timeout=90)
