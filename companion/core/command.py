"""Operator commands: who may send them, what a valid one is, and which one wins a tick.

A command arrives on ``<prefix>/<vehicle>/cmd/<principal>/<command>``: ``principal`` names the
sender (a certificate's common name or a Zenoh user name; Zenoh's access control, generated
from the same list, lets each identity put only under its own name, see docs/security.md), and
only the configured commanders are obeyed. A goal is ``{"position": [north, east]}``, two JSON
numbers (not strings, not booleans), finite and inside the geofence. Work is bounded and nothing
queues: of a tick's goals only the latest is judged (the others are superseded), and a single
mission command is pending at a time: land pre-empts hold, hold pre-empts goal and resume, and
among equals the latest wins.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, ValidationError

from companion.core.section import Section

COMMANDS = ("goal", "hold", "land", "resume")
PRIORITY = {"goal": 1, "resume": 1, "hold": 2, "land": 3}
"""Which pending command a newer one may replace: one of equal or higher priority."""
PRINCIPAL = r"^[A-Za-z0-9_.-]{1,64}$"


class CommandConfig(Section):
    """Who may command this vehicle."""

    commanders: list[Annotated[str, Field(pattern=PRINCIPAL)]] = Field(
        default_factory=lambda: ["gcs"],
        description="principals obeyed on cmd/<principal>/<command> (certificate CN or user)",
    )


class GoalCommand(BaseModel):
    """The body of a goal: ``{"position": [north, east]}`` in metres, local frame."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    position: tuple[StrictFloat | StrictInt, StrictFloat | StrictInt]


@dataclass(frozen=True)
class Command:
    """An authorised, well-formed command: its name, its sender, and a goal's position."""

    name: str
    by: str
    goal: tuple[float, float] | None = None


def is_goal(topic: str) -> bool:
    """Whether a command topic (``gcs/goal``) carries a goal."""
    return topic.endswith("/goal")


def parse(topic: str, payload: bytes, commanders: list[str]) -> Command | str:
    """``topic`` is the key below ``cmd/``; the command, or why it is refused (one line)."""
    parts = topic.split("/")
    if len(parts) != 2:
        return f"commands go on cmd/<principal>/<command>, not cmd/{topic[:80]}"
    by, name = parts
    if by not in commanders:
        return f"{by[:64]!r} may not command this vehicle (commanders: {', '.join(commanders)})"
    if name not in COMMANDS:
        return f"unknown command {name[:32]!r} ({', '.join(COMMANDS)})"
    if name != "goal":
        return Command(name, by)
    try:
        body = GoalCommand.model_validate(json.loads(payload))
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:  # ValidationError is one
        detail = exc.errors()[0]["msg"] if isinstance(exc, ValidationError) else str(exc)
        return f"goal needs {{'position': [north, east]}} in metres: {detail[:120]}"
    try:
        north, east = (float(v) for v in body.position)
    except OverflowError:  # an integer beyond any float
        return "goal position is beyond any plausible distance"
    return Command(name, by, (north, east))


def preempts(new: str, pending: str | None) -> bool:
    """Whether ``new`` replaces the pending command (land > hold > goal, resume)."""
    return pending is None or PRIORITY[new] >= PRIORITY[pending]
