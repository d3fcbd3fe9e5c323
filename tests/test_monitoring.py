"""The README's monitoring command, run exactly as written (the real zenoh-cli) against a flight.

The command is read from the README, so the README cannot drift from what works; only the
endpoint is changed to the test's own port, so two runs never meet.
"""

from __future__ import annotations

import asyncio
import json
import re
import shlex
import sys
from pathlib import Path

from tests.aio import run
from tests.flying import flying

README = Path(__file__).parents[1] / "README.md"
INSTANCE = 9


def readme_command() -> list[str]:
    """The README's terminal-3 line, as arguments, with the venv's ``zenoh``."""
    found = re.search(r"^(\.venv/bin/zenoh .*?)\s+# terminal 3$", README.read_text(), re.M)
    assert found, "README has no terminal-3 zenoh command"
    words = shlex.split(found.group(1))
    return [str(Path(sys.executable).with_name("zenoh")), *words[1:]]


def test_the_readmes_monitoring_command_prints_the_status_as_json() -> None:
    async def watch() -> None:
        async with flying("u-trap", INSTANCE) as f:
            command = [
                w.replace("tcp/127.0.0.1:7447", f.endpoint).replace("drone0", f"drone{INSTANCE}")
                for w in readme_command()
            ]
            cli = await asyncio.create_subprocess_exec(
                *command, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
            )
            try:
                assert cli.stdout is not None
                async with asyncio.timeout(20):
                    line = await cli.stdout.readline()
            finally:
                cli.kill()
                _, errors = await cli.communicate()
            assert line, errors.decode()
            status = json.loads(line)
            assert status["schema"] == "companion.status/1"
            assert status["vehicle"] == f"drone{INSTANCE}"
            assert {"counters", "perception"} <= set(status)

    run(watch(), timeout=60)
