"""``companion sim``, ``companion plot`` and ``companion suite`` as a user runs them."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from companion.cli.sim import as_ctrl_c
from companion.errors import FlightLogError
from companion.shell.flight_log import HEADER_TOPIC, TICK_TOPIC, read
from companion.shell.live_view import TOPICS
from sim.scenario import SHIPPED, load
from sim.suite import TARGET_STALL_S
from sim.summary import Summary
from tests.flying import assert_agrees_with_lockstep
from tests.processes import (
    COMPANION,
    descendants,
    from_a_terminal,
    still_running,
    wait_for_line,
)

REPO = Path(__file__).resolve().parents[1]
README_COMMAND = ".venv/bin/companion sim --json"
PNG = b"\x89PNG\r\n\x1a\n"


def companion(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [COMPANION, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )


def summary_of(result: subprocess.CompletedProcess[str]) -> dict[str, Any]:
    assert result.stdout.count("\n") == 1, result.stdout + result.stderr
    parsed: dict[str, Any] = json.loads(result.stdout)
    return parsed


def test_companion_sim_json_as_the_readme_says_flies_the_default_scenario(tmp_path: Path) -> None:
    readme = (REPO / "README.md").read_text()
    assert README_COMMAND in readme
    real = summary_of(companion(*README_COMMAND.split()[1:], cwd=tmp_path))
    expected = {"scenario", "reached", "collisions", "min_clearance_m", "time_s", "path_length_m"}
    expected |= {"optimal_length_m", "virtual_obstacles", "failsafes", "tick_p99_ms"}
    assert expected | {"setpoint_rate_hz", "plot", "log"} <= set(real)
    assert real["scenario"] == "u-trap"
    assert real["mode"] == "realtime"
    assert real["reached"]
    assert real["collisions"] == 0
    assert real["min_clearance_m"] > real["radius_m"]
    assert real["path_length_m"] >= 0.9 * real["optimal_length_m"]
    assert Path(real["plot"]).read_bytes().startswith(PNG)
    assert Path(real["plot"]).parent == tmp_path / "sim-out"
    assert read(Path(real["log"])).ticks
    assert real["longest_stall_s"] < TARGET_STALL_S
    stepped = summary_of(companion("sim", "--lockstep", "--json", cwd=tmp_path))
    assert stepped["timing"] == "realistic"  # lockstep's default: what real time does here
    flown = Summary.model_validate({k: real[k] for k in Summary.model_fields})
    scenario, _ = load(SHIPPED / "u-trap.toml")
    assert_agrees_with_lockstep(flown, scenario, SHIPPED)


def _udp_port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def test_a_stop_request_is_handed_to_whatever_handles_ctrl_c_now() -> None:
    seen: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: seen.append(signum))
    try:
        as_ctrl_c(signal.SIGTERM, None)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert seen == [signal.SIGINT]


def test_a_stop_request_stops_even_when_ctrl_c_is_ignored() -> None:
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with pytest.raises(KeyboardInterrupt):
            as_ctrl_c(signal.SIGTERM, None)
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize(
    ("stop", "instance"), [(signal.SIGINT, 30), (signal.SIGTERM, 12)], ids=["ctrl-c", "sigterm"]
)
def test_an_interrupted_flight_shuts_everything_down_and_reports(
    stop: signal.Signals, instance: int, tmp_path: Path
) -> None:
    args = [COMPANION, "sim", "--scenario", "forest", "--json", "--instance", str(instance)]
    # faulthandler on: if it hangs, SIGABRT makes it write every thread's stack (a CI run once
    # printed its summary and then did not exit within 20 s: a lock SIGTERM left held)
    process = from_a_terminal(args, tmp_path, env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    try:
        wait_for_line(process, "navigating", 60)
        process.send_signal(stop)
        try:
            out, err = process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGABRT)
            _, err = process.communicate(timeout=10)
            raise AssertionError(f"running 20 s after {stop.name}; its threads:\n{err}") from None
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert "interrupted" in err
    summary = json.loads(out)
    assert summary["scenario"] == "forest"
    assert not summary["reached"]
    assert Path(summary["plot"]).read_bytes().startswith(PNG)
    assert _udp_port_free(14580 + instance)  # the simulator's MAVLink port is released
    assert _udp_port_free(14540 + instance)  # and MAVSDK's


def test_a_stop_request_ends_a_lockstep_suite_and_its_workers(tmp_path: Path) -> None:
    args = [COMPANION, "suite", "--lockstep", "--seeds", "40", "--out", str(tmp_path / "out")]
    process = from_a_terminal(args, tmp_path)
    try:
        wait_for_line(process, "%", 120)  # a flight is in: the workers are flying the rest
        started = descendants(process.pid)
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert len(started) >= 3, started  # the fork server and its two workers at least
    assert process.returncode == 130, err
    assert "interrupted" in err
    assert not still_running(started, 10)


@pytest.mark.own_clock
def test_plot_redraws_a_saved_flight_log_with_the_same_summary(tmp_path: Path) -> None:
    flown = summary_of(
        companion("sim", "--lockstep", "--scenario", "symmetric", "--json", cwd=tmp_path)
    )
    out = tmp_path / "again.png"
    replayed = summary_of(
        companion("plot", flown["log"], "--out", str(out), "--json", cwd=tmp_path)
    )
    assert out.read_bytes() == Path(flown["plot"]).read_bytes()  # the same picture
    assert {k: v for k, v in replayed.items() if k != "plot"} == {
        k: v for k, v in flown.items() if k not in ("plot", "log")
    }
    with Path(flown["log"]).open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert summary.statistics is not None
        counts = summary.statistics.channel_message_counts
        by_topic = {c.topic: counts.get(i, 0) for i, c in summary.channels.items()}
        assert set(by_topic) == {HEADER_TOPIC, TICK_TOPIC, "/sim/truth", *TOPICS}
        assert all(by_topic.values())  # every channel has messages
        log = read(Path(flown["log"]))
        assert by_topic[TICK_TOPIC] == len(log.ticks)  # one decision trace per tick
        assert by_topic["/companion/pose"] == len([t for t in log.ticks if t.position])


@pytest.mark.own_clock
def test_suite_flies_a_folder_and_seeds_and_writes_table_csv_and_picture(tmp_path: Path) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    shutil.copy(SHIPPED / "paper-example.toml", folder)
    result = companion(
        "suite",
        "--lockstep",
        "--scenarios",
        str(folder),
        "--seeds",
        "2",
        "--out",
        str(tmp_path / "o"),
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert "| paper-example | yes | 0 |" in result.stdout
    assert "3/3 reachable goals reached" in result.stdout
    rows = (tmp_path / "o" / "suite.csv").read_text().splitlines()
    assert rows[0].startswith("scenario,reached,collisions")
    assert len(rows) == 4
    assert (tmp_path / "o" / "suite.png").read_bytes().startswith(PNG)
    assert len(list((tmp_path / "o" / "logs").glob("*.mcap"))) == 3


@pytest.mark.own_clock
@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["sim", "--scenario", "nowhere"], "no scenario 'nowhere'"),
        (["sim", "--speed", "2"], "--speed paces a --lockstep flight"),
        (["sim", "--lockstep", "--speed", "-1"], "give a positive number"),
        (["plot", "missing.jsonl"], "cannot read"),
        (["suite", "--scenarios", "missing"], "not a folder"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: list[str], says: str, tmp_path: Path) -> None:
    result = companion(*args, cwd=tmp_path, timeout=60)
    assert result.returncode == 2
    assert says in result.stderr
    assert result.stderr.count("\n") == 1, result.stderr


@pytest.mark.own_clock
def test_a_file_that_is_not_a_flight_log_names_the_record(tmp_path: Path) -> None:
    flown = summary_of(
        companion("sim", "--lockstep", "--scenario", "paper-example", "--json", cwd=tmp_path)
    )
    good = Path(flown["log"])
    log = read(good)
    broken = tmp_path / "broken.mcap"
    with broken.open("wb") as f:  # the header, three good ticks, then a bad one
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("any", "jsonschema", b"{}")
        header = writer.register_channel(HEADER_TOPIC, "json", schema)
        ticks = writer.register_channel(TICK_TOPIC, "json", schema)
        writer.add_message(header, 0, log.header.model_dump_json().encode(), 0)
        for i, record in enumerate(log.ticks[:3], 1):
            writer.add_message(ticks, i, record.model_dump_json().encode(), i)
        writer.add_message(ticks, 4, b'{"kind": "tick", "t": "soon"}', 4)
        writer.finish()
    with pytest.raises(FlightLogError, match=r"broken.mcap: /companion/tick message 4: t: "):
        read(broken)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(FlightLogError, match="not a complete MCAP flight log"):
        read(cut)
    old = tmp_path / "old.jsonl"
    old.write_text(log.header.model_dump_json() + "\n")
    with pytest.raises(FlightLogError, match="not a complete MCAP flight log"):
        read(old)


def test_a_simulator_port_in_use_is_one_line_naming_the_way_out(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 14580 + 31))  # another simulation's autopilot
        result = companion("sim", "--instance", "31", cwd=tmp_path, timeout=60)
    assert result.returncode == 2
    assert "udp 127.0.0.1:14611" in result.stderr
    assert "pick another --instance" in result.stderr
    assert result.stderr.count("\n") == 2  # the "flying ..." line, then the error
