"""The ``companion`` command's start: a sub-command imports only its own module, help only the
table of sub-commands, which names what each module registers; Ctrl-C while starting is one
line."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from companion import cli
from tests.conftest import REPO

pytestmark = pytest.mark.own_clock


def registered(parser: argparse.ArgumentParser) -> set[str]:
    """The sub-commands ``parser`` knows."""
    (commands,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return set(commands.choices)


def in_a_fresh_interpreter(parse: str) -> tuple[str, set[str]]:
    """What ``parse`` (Python, given ``build_parser``) prints, and the ``companion.`` modules
    loaded by then, in an interpreter of its own."""
    probe = (
        f"import sys\nfrom companion.cli import build_parser\n{parse}\n"
        "print(' '.join(sorted(m for m in sys.modules if m.startswith('companion.'))))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe], cwd=REPO, capture_output=True, text=True, check=True
    )
    printed, _, loaded = done.stdout.rstrip("\n").rpartition("\n")
    return printed, set(loaded.split())


COMMAND_MODULES = {f"companion.cli.{c.module}" for c in cli.COMMANDS.values()}


def test_a_sub_command_imports_only_its_own_module() -> None:
    _, loaded = in_a_fresh_interpreter("build_parser('suite').parse_args(['suite', '--lockstep'])")
    assert "companion.cli.sim" in loaded
    assert not (COMMAND_MODULES - {"companion.cli.sim"}) & loaded
    assert not {m for m in loaded if m.startswith(("companion.core.", "companion.shell."))}


def test_help_is_every_command_and_its_line_with_no_command_imported() -> None:
    shown, loaded = in_a_fresh_interpreter("print(' '.join(build_parser().format_help().split()))")
    for name, command in cli.COMMANDS.items():
        assert f"{name} {command.help}" in shown
    assert not COMMAND_MODULES & loaded


def test_help_says_what_the_command_is_in_a_users_words() -> None:
    shown = " ".join(cli.build_parser().format_help().split())
    assert cli.DESCRIPTION in shown
    assert cli.EPILOG in shown
    assert ":class:" not in shown  # no docstring markup
    assert "``" not in shown


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_the_table_names_the_commands_each_module_registers(command: str) -> None:
    module = cli.COMMANDS[command].module
    assert registered(cli.build_parser(command)) == {
        name for name, where in cli.COMMANDS.items() if where.module == module
    }


def test_help_and_an_unknown_command_know_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert registered(cli.build_parser()) == set(cli.COMMANDS)
    assert cli.main(["fly-me"]) == 2
    assert "invalid choice: 'fly-me'" in capsys.readouterr().err


def test_ctrl_c_while_starting_is_one_line_and_exit_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(command: str | None = None) -> argparse.ArgumentParser:
        raise KeyboardInterrupt  # as Ctrl-C does in the middle of a module's imports

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["sim"]) == 130
    assert capsys.readouterr().err == "companion: interrupted\n"
