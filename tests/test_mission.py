"""The mission state machine, step by step (pure)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from companion.core.mission import FLYING, Action, Inputs, Mission, Mode, step

pytestmark = pytest.mark.own_clock

CALM = Inputs(
    connected=True,
    healthy=True,
    armed=False,
    in_air=False,
    offboard=False,
    altitude_m=0.0,
    goal_set=True,
    goal_reached=False,
    data_lost=False,
)


def run(mission: Mission, *inputs: Inputs) -> tuple[Mission, list[Action]]:
    actions: list[Action] = []
    for i in inputs:
        mission, done = step(mission, i)
        actions += done
    return mission, actions


def test_auto_arm_takes_off_and_navigates() -> None:
    m, actions = run(
        Mission(auto_arm=True, altitude_m=5.0),
        CALM,
        CALM,
        replace(CALM, armed=True),
        replace(CALM, armed=True, in_air=True, altitude_m=4.8),
    )
    assert m.mode == Mode.NAVIGATING
    assert actions == [Action.ARM, Action.TAKEOFF, Action.START_OFFBOARD]


def test_without_auto_arm_it_never_arms_by_itself() -> None:
    m, actions = run(Mission(auto_arm=False), CALM, CALM, CALM)
    assert m.mode == Mode.READY
    assert actions == []


@pytest.mark.parametrize("mode", sorted(FLYING | {Mode.READY, Mode.LANDED}))
def test_a_lost_link_always_leads_to_waiting(mode: Mode) -> None:
    m, _ = step(Mission(mode=mode), replace(CALM, connected=False))
    assert m.mode == Mode.WAITING_FOR_LINK


def test_the_pilot_leaving_offboard_is_not_fought_until_resume() -> None:
    flying = replace(CALM, armed=True, in_air=True, offboard=True, altitude_m=5.0)
    m = Mission(mode=Mode.NAVIGATING, offboard_requested=True)
    m, _ = step(m, flying)
    assert m.offboard_active
    m, actions = step(m, replace(flying, offboard=False))  # the RC switch
    assert (m.mode, m.reason, actions) == (Mode.HOLDING, "pilot_override", [])
    m, actions = step(m, replace(flying, offboard=False))
    assert m.mode == Mode.HOLDING
    assert actions == []
    m, actions = step(m, replace(flying, offboard=False, command="resume"))
    assert m.mode == Mode.NAVIGATING
    assert actions == [Action.START_OFFBOARD]


def test_not_yet_granted_offboard_is_no_override() -> None:
    m = Mission(mode=Mode.NAVIGATING, offboard_requested=True)
    m, _ = step(m, replace(CALM, armed=True, in_air=True, offboard=False))
    assert m.mode == Mode.NAVIGATING


def test_lost_obstacle_data_is_a_failsafe_hold_and_its_return_resumes() -> None:
    flying = replace(CALM, armed=True, in_air=True, offboard=True)
    m, _ = step(Mission(mode=Mode.NAVIGATING), replace(flying, data_lost=True))
    assert (m.mode, m.reason) == (Mode.FAILSAFE_HOLD, "obstacles_lost")
    m, _ = step(m, flying)
    assert m.mode == Mode.NAVIGATING


def test_land_lands_and_ends_landed() -> None:
    flying = replace(CALM, armed=True, in_air=True, offboard=True)
    m, actions = step(Mission(mode=Mode.NAVIGATING), replace(flying, command="land"))
    assert (m.mode, actions) == (Mode.LANDING, [Action.LAND])
    m, _ = step(m, replace(CALM, armed=False, in_air=False))
    assert m.mode == Mode.LANDED


def test_the_link_regained_in_flight_holds() -> None:
    m, _ = step(Mission(mode=Mode.WAITING_FOR_LINK), replace(CALM, armed=True, in_air=True))
    assert (m.mode, m.reason) == (Mode.HOLDING, "link regained in flight")


def test_a_refused_arm_goes_back_to_ready_and_waits_out_the_backoff() -> None:
    m, actions = run(Mission(auto_arm=True), CALM, CALM)
    assert (m.mode, actions) == (Mode.ARMING, [Action.ARM])
    m, actions = run(m, replace(CALM, arm_refused=True))
    assert (m.mode, m.reason) == (Mode.READY, "arm_refused")
    m, actions = run(m, replace(CALM, arm_refused=True), replace(CALM, arm_refused=True))
    assert (m.mode, actions) == (Mode.READY, [])
    m, actions = run(m, CALM)
    assert (m.mode, actions) == (Mode.ARMING, [Action.ARM])


FLYING_OFFBOARD = replace(CALM, armed=True, in_air=True, offboard=True, altitude_m=5.0)


def navigating() -> Mission:
    m = Mission(mode=Mode.NAVIGATING, offboard_requested=True)
    return run(m, FLYING_OFFBOARD)[0]


def test_a_lost_position_brakes_into_holding_and_asks_the_autopilot_to_hold() -> None:
    m, actions = run(navigating(), replace(FLYING_OFFBOARD, position_lost=True))
    assert (m.mode, m.reason, actions) == (Mode.HOLDING, "position_lost", [Action.HOLD])
    m, actions = run(m, FLYING_OFFBOARD)  # the position is back: still holding
    assert m.mode == Mode.HOLDING


def test_an_old_position_just_after_the_companions_own_freeze_holds_and_blames_the_freeze() -> None:
    lost = replace(FLYING_OFFBOARD, position_lost=True, stalled=True)
    m, actions = run(navigating(), lost)
    assert (m.mode, m.reason, actions) == (Mode.HOLDING, "companion_stall", [Action.HOLD])


@pytest.mark.parametrize(
    ("failsafe", "stalled", "reason"),
    [
        (False, False, "pilot_override"),
        (True, False, "autopilot_failsafe"),
        (True, True, "companion_stall"),
    ],
)
def test_leaving_offboard_is_blamed_on_whoever_did_it(
    failsafe: bool, stalled: bool, reason: str
) -> None:
    left = replace(FLYING_OFFBOARD, offboard=False, failsafe=failsafe, stalled=stalled)
    m, actions = run(navigating(), left)
    assert (m.mode, m.reason, actions) == (Mode.HOLDING, reason, [])
