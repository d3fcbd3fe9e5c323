"""Issue 20: the service installed as the README says, under a real systemd, flying the simulator.

One systemd machine for the module (``tests/systemd_machine.py``: its own PID and mount namespace,
the host's network, every directory an install writes an overlay on this test's folder). The
README's service commands run in it word for word, as root with sudo's clean ``PATH`` (this image
has no sudo): the wheel built by ``make wheel``, a venv from ``/usr/bin/python3`` in
``/opt/companion/venv``, ``companion service install``, ``systemctl enable --now``. The simulator
runs here, in the test, on loopback; the service flies it through the real MAVSDK over UDP, then
over a pseudo-terminal standing in for a UART.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.shell.config import as_toml
from companion.shell.zenoh_session import ZenohConfig, free_local_port, loopback
from sim.app import SimOptions
from sim.companion_config import companion_config
from sim.realtime import SimThread
from sim.scenario import load, resolve
from tests.aio import condition, run
from tests.conftest import REPO
from tests.systemd_machine import INSIDE, Machine, booted

pytestmark = pytest.mark.xdist_group("systemd")  # one machine booted, on one worker

SECURE_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"
"""The PATH sudo gives root on Debian (``secure_path``)."""
UDP_INSTANCE, SERIAL_INSTANCE = 36, 37
CONFIG = "/etc/companion/companion.toml"
DROP_INS = "/etc/systemd/system/companion.service.d"
SOURCES = ("pyproject.toml", "README.md", "Makefile", "companion", "sim", "systemd", "configs")


def readme_service_commands() -> list[str]:
    """The shell lines of the README's "Running it as a service" block, comments cut."""
    text = (REPO / "README.md").read_text()
    section = text.split("### Running it as a service", 1)[1]
    block = section.split("```sh\n", 1)[1].split("```", 1)[0]
    return [line.split("  #", 1)[0].strip() for line in block.splitlines() if line.strip()]


def as_root(command: str) -> str:
    """A README line as root runs it with sudo: ``sudo`` dropped, sudo's clean environment."""
    plain = re.sub(r"(^|&& )sudo ", r"\1", command)
    keep = " ".join(f"{k}={shlex.quote(v)}" for k, v in os.environ.items() if k.startswith("PIP_"))
    return (
        f"cd {INSIDE}/src && env -i HOME=/root PATH={SECURE_PATH} {keep} sh -c {shlex.quote(plain)}"
    )


def write_config(machine: Machine, text: str) -> None:
    """What the README's ``sudoedit`` step stands for: the operator's config in place."""
    staged = machine.folder / "companion.toml"
    staged.write_text(text)
    machine.run(f"install -m 644 {INSIDE}/companion.toml {CONFIG}")


def service_config(instance: int, endpoint: str, **sections: Any) -> str:
    scenario, _ = load(resolve("u-trap"))
    logs = {"enabled": True}  # relative: under the unit's StateDirectory
    return as_toml(companion_config(scenario, instance, endpoint, log=logs, **sections))


@pytest.fixture(scope="module")
def machine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Machine]:
    """The machine with the README's commands run up to the editor: built, installed."""
    with booted(tmp_path_factory.mktemp("systemd")) as m:
        src = m.folder / "src"
        src.mkdir()
        for name in SOURCES:
            (shutil.copytree if (REPO / name).is_dir() else shutil.copy2)(REPO / name, src / name)
        venv = Path(sys.executable).parent.parent
        for line in readme_service_commands():
            if line.startswith("sudoedit"):
                break
            if line.startswith("make "):  # on the host: the checkout's own build tools
                # never set up again from the copy (a pyproject.toml edited since `make setup`
                # would reinstall the running venv's package from this temporary folder)
                keep = f"--old-file={venv}/.installed"
                subprocess.run(
                    [*shlex.split(line), f"VENV={venv}", keep],
                    cwd=src,
                    check=True,
                    capture_output=True,
                )
                continue
            m.run(as_root(line), timeout=600)
        yield m


def readme_line(starting: str) -> str:
    (line,) = [x for x in readme_service_commands() if x.startswith(starting)]
    return line


class Flight:
    """The simulator on loopback for the service to fly (instance ``i``, UDP or a UART)."""

    def __init__(self, machine: Machine, instance: int, serial: bool = False) -> None:
        scenario, world = load(resolve("u-trap"))
        self.endpoint = loopback(free_local_port())
        self.device = machine.folder / "dev" / "ttySIM0" if serial else None
        options = SimOptions(instance, ZenohConfig(listen=[self.endpoint]), serial=self.device)
        self.thread = SimThread(options, scenario, world)

    def __enter__(self) -> Flight:
        self.thread.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.thread.__exit__(*exc)

    @property
    def autopilot(self) -> Any:
        assert self.thread.sim is not None
        return self.thread.sim.server.autopilot

    def flying_offboard(self, timeout: float = 60.0) -> None:
        def fast() -> bool:
            speed = float(np.hypot(*self.autopilot.state.velocity[:2]))
            return bool(self.autopilot.mode_name == "OFFBOARD" and speed > 0.8)

        run(condition(fast, timeout, every=0.1), timeout + 5)


def test_the_readme_install_starts_a_service_that_flies_and_stop_leaves_it_holding(
    machine: Machine,
) -> None:
    with Flight(machine, UDP_INSTANCE) as flight:
        write_config(machine, service_config(UDP_INSTANCE, flight.endpoint))
        checked = machine.run(as_root(readme_line("sudo companion check-config")))
        assert f"{CONFIG}: ok (vehicle drone{UDP_INSTANCE}" in checked.stdout
        began = time.monotonic()
        machine.run(as_root(readme_line("sudo systemctl daemon-reload")))  # returns once READY
        ready_s = time.monotonic() - began
        shown = machine.show("companion", "ActiveState", "Type", "TimeoutStartUSec")
        assert shown["ActiveState"] == "active"
        assert shown["Type"] == "notify"
        assert ready_s < 300.0  # the unit's TimeoutStartSec (the kernels compiled, first start)
        flight.flying_offboard()
        machine.run("systemctl stop companion")  # returns when the process has exited
        assert flight.autopilot.mode_name == "HOLD"
    journal = machine.journal("companion")
    messages = [json.loads(line)["message"] for line in journal.splitlines() if line[:1] == "{"]
    assert any(m.startswith("companion 0.1.0 starting: vehicle drone36") for m in messages)
    assert any("stopping: braked and holding" in m for m in messages)
    logs = machine.run("ls /var/lib/private/companion/flights").stdout.split()
    assert any(name.endswith(".mcap") for name in logs)


def test_a_daemon_frozen_past_the_watchdog_is_killed_and_restarted(machine: Machine) -> None:
    with Flight(machine, UDP_INSTANCE) as flight:
        write_config(machine, service_config(UDP_INSTANCE, flight.endpoint))
        machine.run("systemctl restart companion && systemctl reset-failed companion")
        before = int(machine.show("companion", "NRestarts")["NRestarts"])
        pid = machine.show("companion", "MainPID")["MainPID"]
        machine.run(f"kill -STOP {pid}")

        def restarted() -> bool:
            shown = machine.show("companion", "NRestarts", "ActiveState", "MainPID")
            return int(shown["NRestarts"]) > before and shown["ActiveState"] == "active"

        run(condition(restarted, 30.0, every=0.5), 35.0)  # WatchdogSec=5, RestartSec=2
        assert machine.show("companion", "MainPID")["MainPID"] != pid
        assert "Watchdog timeout" in machine.run("journalctl -u companion --no-pager").stdout
        machine.run("systemctl stop companion")


def test_a_config_error_fails_the_start_with_its_reason_in_one_journal_line(
    machine: Machine,
) -> None:
    write_config(machine, "[control]\nrate_hz = -5\n")
    machine.run("journalctl --rotate --vacuum-time=1s", check=False)
    started = machine.run("systemctl restart companion", check=False)
    assert started.returncode != 0
    journal = machine.journal("companion")
    (reason,) = [line for line in journal.splitlines() if "rate_hz" in line]
    assert "companion: error:" in reason
    assert "-5" in reason
    assert "Traceback" not in journal
    machine.run("systemctl stop companion; systemctl reset-failed companion", check=False)


def test_a_serial_autopilot_flies_with_its_device_granted_and_not_without(
    machine: Machine,
) -> None:
    with Flight(machine, SERIAL_INSTANCE, serial=True) as flight:
        device = flight.thread.sim.server.autopilot_device if flight.thread.sim else None
        assert device is not None  # /dev/pts/N: root:dialout 0660, as udev makes a UART
        url = f"serial://{device}:921600"
        serial = {"url": url, "system_id": 1 + SERIAL_INSTANCE}
        write_config(machine, service_config(SERIAL_INSTANCE, flight.endpoint, mavlink=serial))
        installed = machine.run(as_root(readme_line("sudo /opt/companion/venv/bin/companion")))
        assert f"serial.conf ({device})" in installed.stdout
        grant = machine.run(f"cat {DROP_INS}/serial.conf").stdout
        assert f"DeviceAllow={device} rw" in grant
        assert "SupplementaryGroups=dialout" in grant
        machine.run("systemctl daemon-reload && systemctl restart companion")
        flight.flying_offboard()
        exposure = machine.run("systemd-analyze security companion --no-pager").stdout
        level = re.search(r"Overall exposure level for companion.service: ([0-9.]+)", exposure)
        assert level is not None, exposure[-800:]
        assert float(level.group(1)) <= 2.0
        machine.run("systemctl stop companion")
        assert flight.autopilot.mode_name == "HOLD"

        machine.run(f"rm {DROP_INS}/serial.conf && systemctl daemon-reload")
        refused = machine.run("systemctl restart companion", check=False)
        machine.run("systemctl stop companion; systemctl reset-failed companion", check=False)
        assert refused.returncode != 0
        last_start = machine.journal("companion").rsplit("starting: vehicle", 1)[1]
        assert f"cannot open the autopilot link {url}" in last_start
        assert "Traceback" not in last_start
        assert flight.autopilot.mode_name == "HOLD"
