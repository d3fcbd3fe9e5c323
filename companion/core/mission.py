"""The mission state machine, pure: what the daemon should be doing, and why it changed.

``waiting_for_link -> ready -> arming -> takeoff -> navigating -> holding | landing -> landed``,
with ``failsafe_hold`` reachable from every flying state. Start-up never arms by itself unless
``auto_arm`` is configured, and never without fresh obstacle data. When the autopilot leaves
OFFBOARD (the pilot, or its own failsafe) the daemon does not fight it: it holds off
(``holding``) and re-enters only on a ``resume`` command; the reason says whose doing it was:
``pilot_override``, ``autopilot_failsafe`` (it has just warned, and chose a mode the pilot's
sticks do not fly), or ``companion_stall`` when the companion's own ticks had stopped just
before (the autopilot's offboard-loss failsafe). A lost position estimate brakes and holds
(``position_lost``): no flying on old information. A refused arm goes back to ``ready``, and
``auto_arm`` tries again only after a pause. Each step returns the new state, the reason for a
change, and the actions the shell must take.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum


class Mode(StrEnum):
    WAITING_FOR_LINK = "waiting_for_link"
    READY = "ready"
    ARMING = "arming"
    TAKEOFF = "takeoff"
    NAVIGATING = "navigating"
    HOLDING = "holding"
    FAILSAFE_HOLD = "failsafe_hold"
    LANDING = "landing"
    LANDED = "landed"


FLYING = {Mode.TAKEOFF, Mode.NAVIGATING, Mode.HOLDING, Mode.FAILSAFE_HOLD, Mode.LANDING}
OFFBOARD_MODES = {Mode.NAVIGATING, Mode.FAILSAFE_HOLD}
"""States in which the daemon streams its own setpoints."""


class Action(StrEnum):
    ARM = "arm"
    TAKEOFF = "takeoff"
    START_OFFBOARD = "start_offboard"
    HOLD = "hold"
    LAND = "land"


@dataclass(frozen=True)
class Inputs:
    """What the shell knows this tick."""

    connected: bool
    healthy: bool
    armed: bool
    in_air: bool
    offboard: bool
    """The autopilot reports OFFBOARD."""
    altitude_m: float
    goal_set: bool
    goal_reached: bool
    data_lost: bool
    command: str | None = None
    """``hold``, ``land``, ``resume`` or ``goal`` (a new goal arrived)."""
    stalled: bool = False
    """The companion's own ticks stopped for longer than the stall limit, recently."""
    position_lost: bool = False
    """No position has arrived for longer than the position timeout."""
    failsafe: bool = False
    """The autopilot warned just now, and is in a mode of its own (not the pilot's sticks)."""
    arm_refused: bool = False
    """The autopilot refused to arm, recently: wait before asking again (``arming`` is only
    entered once it is not, so while arming it means this arming was refused)."""


@dataclass(frozen=True)
class Mission:
    mode: Mode = Mode.WAITING_FOR_LINK
    reason: str = "start-up"
    auto_arm: bool = False
    altitude_m: float = 5.0
    offboard_requested: bool = False
    offboard_active: bool = False
    """The autopilot has been in OFFBOARD since the daemon asked for it."""


def _to(m: Mission, mode: Mode, reason: str, offboard: bool | None = None) -> Mission:
    requested = m.offboard_requested if offboard is None else offboard
    return replace(
        m,
        mode=mode,
        reason=reason,
        offboard_requested=requested,
        offboard_active=m.offboard_active and requested,
    )


def step(m: Mission, i: Inputs) -> tuple[Mission, list[Action]]:
    """The next state and the actions that take the vehicle there."""
    if not i.connected:
        if m.mode != Mode.WAITING_FOR_LINK:
            return _to(m, Mode.WAITING_FOR_LINK, "autopilot link lost", False), []
        return m, []
    if m.mode == Mode.WAITING_FOR_LINK:
        if not i.healthy:
            return m, []
        if i.in_air:  # the link came back mid-flight: hold, wait for the operator's resume
            return _to(m, Mode.HOLDING, "link regained in flight", False), []
        return _to(m, Mode.READY, "autopilot connected and healthy"), []

    if i.command == "land" and m.mode in FLYING:
        return _to(m, Mode.LANDING, "land command", False), [Action.LAND]
    if i.command == "hold" and m.mode in FLYING and m.mode != Mode.LANDING:
        return _to(m, Mode.HOLDING, "hold command", False), [Action.HOLD]

    if m.mode in OFFBOARD_MODES and m.offboard_requested:
        if i.offboard and not m.offboard_active:
            m = replace(m, offboard_active=True)
        elif m.offboard_active and not i.offboard and i.in_air:
            reason = (
                "companion_stall"
                if i.stalled
                else "autopilot_failsafe"
                if i.failsafe
                else "pilot_override"
            )
            return _to(m, Mode.HOLDING, reason, False), []
    if m.mode in OFFBOARD_MODES and i.position_lost:
        # just after the companion's own freeze its telemetry is old because it was frozen:
        # hold all the same, and blame the freeze
        reason = "companion_stall" if i.stalled else "position_lost"
        return _to(m, Mode.HOLDING, reason, False), [Action.HOLD]

    if m.mode == Mode.READY:
        if i.in_air and i.goal_set and i.command in ("resume", "goal"):
            return _to(m, Mode.NAVIGATING, "goal set in flight", True), [Action.START_OFFBOARD]
        if m.auto_arm and i.goal_set and i.healthy:
            if i.data_lost:
                return _to(m, Mode.READY, "waiting for fresh obstacle data before arming"), []
            if i.arm_refused:
                return m, []
            return _to(m, Mode.ARMING, "auto_arm with a goal"), [Action.ARM]
        return m, []
    if m.mode == Mode.ARMING:
        if i.armed:
            return _to(m, Mode.TAKEOFF, "armed"), [Action.TAKEOFF]
        if i.arm_refused:
            return _to(m, Mode.READY, "arm_refused"), []
        return m, []
    if m.mode == Mode.TAKEOFF:
        if i.altitude_m >= m.altitude_m - 0.3:
            return _to(m, Mode.NAVIGATING, "takeoff altitude reached", True), [
                Action.START_OFFBOARD
            ]
        return m, []
    if m.mode == Mode.NAVIGATING:
        if i.data_lost:
            return _to(m, Mode.FAILSAFE_HOLD, "obstacles_lost"), []
        if i.goal_reached:
            return _to(m, Mode.HOLDING, "goal reached", False), [Action.HOLD]
        return m, []
    if m.mode == Mode.FAILSAFE_HOLD:
        if not i.data_lost:
            return _to(m, Mode.NAVIGATING, "obstacle data back"), []
        return m, []
    if m.mode == Mode.HOLDING:
        if i.command in ("resume", "goal") and i.goal_set and i.in_air:
            return _to(m, Mode.NAVIGATING, f"{i.command} command", True), [Action.START_OFFBOARD]
        if not i.in_air and not i.armed:
            return _to(m, Mode.LANDED, "on the ground, disarmed"), []
        return m, []
    if m.mode == Mode.LANDING:
        if not i.in_air and not i.armed:
            return _to(m, Mode.LANDED, "landed and disarmed"), []
        return m, []
    if m.mode == Mode.LANDED:
        if i.command == "goal" and m.auto_arm:
            return _to(m, Mode.READY, "new goal"), []
        return m, []
    return m, []
