"""The systemd unit and the daemon's configuration files."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from companion.errors import ConfigError
from companion.shell.config import SECTION_ORDER, CompanionConfig, documented_defaults, load
from tests.conftest import REPO
from tests.processes import COMPANION

UNIT = REPO / "systemd/companion.service"


def analyze() -> str:
    tool = shutil.which("systemd-analyze")
    if tool is None:
        message = "systemd-analyze is not installed (apt-get install systemd)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return tool


def unit_here(tmp_path: Path) -> Path:
    """The shipped unit with ExecStart pointing at this checkout's companion (verify checks it)."""
    here = tmp_path / "companion.service"
    here.write_text(UNIT.read_text().replace("/opt/companion/venv/bin/companion", COMPANION))
    return here


def test_the_unit_verifies_without_a_word(tmp_path: Path) -> None:
    done = subprocess.run(
        [analyze(), "verify", str(unit_here(tmp_path))], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0
    assert done.stdout == ""
    assert done.stderr == ""


def test_the_unit_exposure_is_at_most_2(tmp_path: Path) -> None:
    done = subprocess.run(
        [analyze(), "security", "--offline=yes", str(unit_here(tmp_path))],
        capture_output=True,
        text=True,
        timeout=60,
    )
    level = re.search(r"Overall exposure level for \S+: ([0-9.]+)", done.stdout)
    assert level is not None, done.stdout[-500:]
    assert float(level.group(1)) <= 2.0


def test_the_unit_is_notify_with_a_watchdog_restarts_and_outweighs_others_for_the_cpu() -> None:
    text = UNIT.read_text()
    for line in (
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "CPUWeight=1000",
        "DynamicUser=yes",
        "ProtectSystem=strict",
        "NoNewPrivileges=yes",
        "CapabilityBoundingSet=\n",
        "RestrictAddressFamilies=AF_INET AF_INET6 AF_UNIX",
    ):
        assert line in text


def test_the_shipped_default_file_is_the_defaults() -> None:
    assert load(REPO / "configs/companion.toml", environ={}) == CompanionConfig()


def test_the_shipped_default_file_is_the_documented_defaults_word_for_word() -> None:
    assert set(SECTION_ORDER) == set(CompanionConfig.model_fields)
    assert (REPO / "configs/companion.toml").read_text() == documented_defaults()


def test_the_simulator_config_is_valid() -> None:
    config = load(REPO / "configs/sim.toml", environ={})
    assert config.vehicle.auto_arm
    assert config.mission.goal == (40.0, 0.0)


def test_the_environment_overrides_a_key() -> None:
    config = load(
        REPO / "configs/sim.toml",
        environ={
            "COMPANION_MAVLINK__URL": "udpin://0.0.0.0:14541",
            "COMPANION_CONTROL__RATE_HZ": "25",
        },
    )
    assert config.mavlink.url == "udpin://0.0.0.0:14541"
    assert config.control.rate_hz == 25.0


def test_a_bad_environment_value_names_the_key() -> None:
    with pytest.raises(ConfigError, match=r"control\.rate_hz = -3: Input should be greater"):
        load(REPO / "configs/sim.toml", environ={"COMPANION_CONTROL__RATE_HZ": "-3"})


@pytest.mark.parametrize("command", ["check-config", "run"])
def test_a_bad_config_stops_start_up_with_one_line(tmp_path: Path, command: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[governor]\nmax_speed_mps = 0\n")
    argv = [command, str(bad)] if command == "check-config" else [command, "--config", str(bad)]
    done = subprocess.run(
        [COMPANION, *argv],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert "governor.max_speed_mps = 0" in done.stderr
    assert "Traceback" not in done.stderr
