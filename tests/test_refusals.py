"""Issue 17, finding 15: what ``check-config`` passes, ``run`` can use; absurd inputs to ``plan``,
``sim`` and ``python -m sim`` are one line and exit 2, before they cost anything."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from companion.cli import main
from tests.conftest import REPO

SIM = REPO / "configs" / "sim.toml"


def refused(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    """The one line ``companion`` printed when it refused ``argv`` with exit status 2."""
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    return err


@pytest.fixture
def busy_tcp_port() -> Iterator[int]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield int(s.getsockname()[1])


@pytest.mark.parametrize(
    ("override", "why"),
    [
        ('[mavlink]\nurl = "garbage://x"', "not a MAVSDK 4 URL"),
        ('[mavlink]\nurl = "udpin://127.0.0.1:99999"', "port 99999 is not 1-65535"),
        ("[grid]\nsize_m = 500\nresolution_m = 0.01", "50000 cells a side"),
        ("[mission]\ngoal = [1e308, 0]", "outside the geofence"),
    ],
)
def test_check_config_refuses_what_run_cannot_use(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], override: str, why: str
) -> None:
    path = tmp_path / "companion.toml"
    path.write_text(_replace_table(SIM.read_text(), override))
    assert why in refused(capsys, "check-config", str(path))
    assert why in refused(capsys, "run", "--config", str(path))


def _replace_table(text: str, table: str) -> str:
    """``text`` with the TOML table that ``table`` opens replaced by ``table``."""
    name = table.split("\n", 1)[0]
    out, skipping = [], False
    for line in text.splitlines():
        if line.strip().startswith("["):
            skipping = line.strip() == name
        if not skipping:
            out.append(line)
    return "\n".join(out) + "\n" + table + "\n"


def test_a_zenoh_listen_port_in_use_is_refused_by_both(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], busy_tcp_port: int
) -> None:
    path = tmp_path / "companion.toml"
    path.write_text(
        _replace_table(
            SIM.read_text(), f'[zenoh]\nlisten = ["tcp/127.0.0.1:{busy_tcp_port}"]\nconnect = []'
        )
    )
    for argv in (["check-config", str(path)], ["run", "--config", str(path)]):
        assert f"tcp/127.0.0.1:{busy_tcp_port} is in use" in refused(capsys, *argv)


@pytest.mark.parametrize(
    "argv",
    [
        ["check-config", "/dev/zero"],
        ["plan", "/dev/zero", "--start", "1,1", "--goal", "2,2"],
        ["sim", "--scenario", "/dev/zero", "--lockstep"],
    ],
)
def test_a_device_named_as_a_file_is_refused_unread(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    assert "/dev/zero: not a regular file" in refused(capsys, *argv)


def test_a_map_too_large_to_plan_is_refused_from_its_header(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    huge = tmp_path / "huge.map"
    huge.write_text("type octile\nheight 20000\nwidth 20000\nmap\n" + "." * 100 + "\n")
    err = refused(capsys, "plan", str(huge), "--start", "1,1", "--goal", "2,2")
    assert "20000 x 20000 cells" in err


def test_an_absurd_pace_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert "give a pace" in refused(capsys, "sim", "--lockstep", "--speed", "1e-300")


def test_a_plot_into_a_new_folder_makes_the_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "new" / "deeper" / "plan.png"
    argv = ["plan", "movingai:maze-32-32-2.map", "--start", "1,1", "--goal", "1,3"]
    assert main([*argv, "--plot", str(out)]) == 0
    assert out.is_file()


def test_the_simulator_on_a_busy_port_says_so_in_one_line() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 14580 + 39))  # instance 39's autopilot port, taken
        done = subprocess.run(
            [sys.executable, "-m", "sim", "u-trap", "--instance", "39"],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert "pick another --instance" in line
