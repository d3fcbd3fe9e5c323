"""Issue 17, finding 1, on loopback with real TLS: the daemon's Zenoh session (mutual TLS, access
control generated from its config) obeys only its commanders and hears only its sensors."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from companion.core.mission import Mode
from companion.core.wire import DetectedObject, ObstacleReport
from companion.errors import ConfigError
from companion.shell.certificates import identity, make_authority
from companion.shell.config import CompanionConfig, load
from companion.shell.daemon import Daemon
from companion.shell.zenoh_link import ZenohLink
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback, open_session
from tests.aio import condition, run
from tests.fakes import FakeVehicle
from tests.test_daemon import FAST

PREFIX = "fleet/drone0"


@dataclass
class Bench:
    daemon: Daemon
    port: int
    certs: Path
    rogue: Path

    def tls(self, folder: Path, name: str, mode: str = "client") -> ZenohConfig:
        me = identity(folder, name)
        return ZenohConfig(
            mode=mode,  # type: ignore[arg-type]
            connect=[f"tls/127.0.0.1:{self.port}"],
            listen=[],
            tls_root_ca=self.certs / "ca.pem",
            tls_certificate=me.certificate,
            tls_private_key=me.private_key,
        )


def daemon_config(certs: Path, port: int) -> CompanionConfig:
    me = identity(certs, "companion")
    zenoh_section = {
        "listen": [f"tls/127.0.0.1:{port}"],
        "tls_root_ca": str(certs / "ca.pem"),
        "tls_certificate": str(me.certificate),
        "tls_private_key": str(me.private_key),
    }
    data = FAST | {"zenoh": zenoh_section, "ingest": {"sources": ["lidar"]}}
    return CompanionConfig.model_validate(data)


async def report_forever(session: zenoh.Session, source: str, objects: int = 0) -> None:
    seq = 0
    found = tuple(DetectedObject(position_m=(4.0, 0.0), size_m=(1.0, 1.0)) for _ in range(objects))
    while True:
        report = ObstacleReport(source=source, seq=seq, stamp_s=time.time(), objects=found)
        session.put(f"{PREFIX}/obstacles/{source}", report.to_json())
        seq += 1
        await asyncio.sleep(0.02)


@contextlib.asynccontextmanager
async def bench(tmp_path: Path) -> AsyncIterator[Bench]:
    """The daemon on real Zenoh with TLS and access control, fed by the lidar, navigating."""
    certs, rogue = tmp_path / "certs", tmp_path / "rogue"
    make_authority(certs, ["companion", "gcs", "lidar"])
    make_authority(rogue, ["gcs"], "rogue-ca")
    port = free_local_port()
    config = daemon_config(certs, port)
    daemon = Daemon(config)
    bus = await ZenohLink.open(config.zenoh, daemon.keys, daemon.clock, config.access_policy())
    b = Bench(daemon, port, certs, rogue)
    lidar = open_session(b.tls(certs, "lidar"))
    task = asyncio.create_task(daemon.run(FakeVehicle(), bus))
    feed = asyncio.create_task(report_forever(lidar, "lidar"))
    try:
        await condition(lambda: daemon.core.mission.mode == Mode.NAVIGATING, 10.0)
        yield b
    finally:
        feed.cancel()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        lidar.close()
        await bus.close()


def attempt(config: ZenohConfig) -> zenoh.Session | None:
    """A client session, or None when the daemon refused it (within 2 s, not forever)."""
    document = json.loads(config.json5())
    document["connect"]["timeout_ms"] = 2000
    try:
        return zenoh.open(zenoh.Config.from_json5(json.dumps(document)))
    except zenoh.ZError:
        return None


def test_only_the_named_identities_get_through(tmp_path: Path) -> None:
    async def main() -> None:
        async with bench(tmp_path) as b:
            plain = ZenohConfig(mode="client", connect=[loopback(b.port)])
            no_certificate = ZenohConfig.model_validate(
                {"mode": "client", "connect": [f"tls/127.0.0.1:{b.port}"]}
                | {"tls_root_ca": str(b.certs / "ca.pem")}
            )
            loop = asyncio.get_running_loop()
            refused = {
                "plain TCP": await loop.run_in_executor(None, attempt, plain),
                "TLS without a certificate": await loop.run_in_executor(
                    None, attempt, no_certificate
                ),
                "a rogue CA's gcs": await loop.run_in_executor(
                    None, attempt, b.tls(b.rogue, "gcs")
                ),
            }
            assert refused == dict.fromkeys(refused)  # not one connected

            sensor = open_session(b.tls(b.certs, "lidar"))
            gcs = open_session(b.tls(b.certs, "gcs"))
            try:
                for command in ("land", "hold"):  # the sensor's identity commanding
                    sensor.put(f"{PREFIX}/cmd/lidar/{command}", b"{}")
                    sensor.put(f"{PREFIX}/cmd/gcs/{command}", b"{}")
                wall = ObstacleReport(
                    source="gcs",
                    seq=0,
                    stamp_s=time.time(),
                    objects=(DetectedObject(position_m=(3.0, 0.0), size_m=(12.0, 12.0)),),
                )
                gcs.put(f"{PREFIX}/obstacles/gcs", wall.to_json())  # the GCS publishing obstacles
                spoof = wall.model_copy(update={"source": "lidar", "seq": 2**40})
                gcs.put(f"{PREFIX}/obstacles/lidar", spoof.to_json())
                status = await loop.run_in_executor(None, query_status, gcs)  # outputs: readable
                assert status is not None
                assert status["access"]["authentication"] == "cert"
                gcs.put(f"{PREFIX}/cmd/gcs/hold", b"{}")  # the control: a commander is obeyed
                await condition(lambda: b.daemon.core.mission.mode == Mode.HOLDING, 5.0)
            finally:
                sensor.close()
                gcs.close()
            core = b.daemon.core
            assert [(a["command"], a["by"]) for a in core.acks] == [("hold", "gcs")]
            assert core.counters["commands_rejected"] == 0  # refused by Zenoh, never delivered
            assert core.mission.reason == "hold command"
            sources = core.perception.ingest.sources
            assert list(sources) == ["lidar"]
            assert sources["lidar"].new_streams == 0  # the spoofed seq never arrived
            assert core.perception.tracker.tracks == []  # nor the fake wall

    run(main(), timeout=60)


def query_status(session: zenoh.Session) -> dict[str, Any] | None:
    for reply in session.get(f"{PREFIX}/status", timeout=5.0):
        return dict(json.loads(reply.ok.payload.to_bytes()))
    return None


def test_tls_configured_with_a_plain_endpoint_is_a_config_error(tmp_path: Path) -> None:
    make_authority(tmp_path, ["companion"])
    me = identity(tmp_path, "companion")
    path = tmp_path / "companion.toml"
    path.write_text(
        "[zenoh]\n"
        'listen = ["tls/127.0.0.1:7448", "tcp/127.0.0.1:7447"]\n'
        f'tls_root_ca = "{tmp_path / "ca.pem"}"\n'
        f'tls_certificate = "{me.certificate}"\n'
        f'tls_private_key = "{me.private_key}"\n'
        '[ingest]\nsources = ["lidar"]\n'
    )
    with pytest.raises(ConfigError, match="every endpoint must be tls/"):
        load(path, environ={})


def test_authentication_without_named_sensors_is_a_config_error(tmp_path: Path) -> None:
    make_authority(tmp_path, ["companion"])
    authenticated = daemon_config(tmp_path, 7448).zenoh.model_dump(mode="json")
    with pytest.raises(ValueError, match=r"\[ingest\] sources"):
        CompanionConfig.model_validate({"zenoh": authenticated})


def test_the_certificates_verify_against_their_ca(tmp_path: Path) -> None:
    from cryptography import x509

    make_authority(tmp_path, ["companion", "gcs"])
    ca = x509.load_pem_x509_certificate((tmp_path / "ca.pem").read_bytes())
    leaf = x509.load_pem_x509_certificate((tmp_path / "gcs.pem").read_bytes())
    leaf.verify_directly_issued_by(ca)
    (common_name,) = leaf.subject.get_attributes_for_oid(x509.oid.NameOID.COMMON_NAME)
    assert common_name.value == "gcs"
    assert (tmp_path / "gcs.key").stat().st_mode & 0o077 == 0
