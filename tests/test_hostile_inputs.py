"""Issue 17's findings on the core: one hostile input is one refusal, state stays bounded, and
no sender can lock the real sensor out or queue the operator's land behind junk."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from companion.core.companion import Arrival, Companion, TickInputs
from companion.core.config import CoreConfig
from companion.core.ingest import Ingest, IngestConfig, Rejection
from companion.core.mission import Mission, Mode, step
from companion.core.perception import EVIDENCE_KEPT
from companion.core.section import validate
from companion.core.tracker import Tracker
from companion.core.types import Telemetry
from companion.core.wire import DetectedObject, ObstacleReport
from companion.errors import ConfigError
from tests.test_mission import CALM

pytestmark = pytest.mark.own_clock

NOW = 1_000.0


def report(source: str = "lidar", seq: int = 0, stamp: float = NOW, objects: int = 0) -> bytes:
    found = tuple(
        DetectedObject(position_m=(float(i), 0.0), size_m=(0.5, 0.5)) for i in range(objects)
    )
    return ObstacleReport(source=source, seq=seq, stamp_s=stamp, objects=found).to_json()


def flying(at: float = 0.0) -> Telemetry:
    """In the air in OFFBOARD, its position arrived ``at``."""
    return Telemetry(
        np.array([0.0, 0.0, -5.0]), np.zeros(3), 0.0, True, "OFFBOARD", True, True, True, at
    )


def navigating(**config: object) -> Companion:
    core = Companion(CoreConfig.model_validate({"mission": {"goal": [20.0, 0.0]}} | config))
    core.mission = dataclasses.replace(core.mission, mode=Mode.NAVIGATING)
    core.last_data_stamp = 0.0  # obstacle data fresh at the tests' times
    return core


def command(name: str, body: object = None, by: str = "gcs") -> Arrival:
    return Arrival(f"{by}/{name}", json.dumps(body or {}).encode(), 0.0)


# -- finding 2: a spoofed sequence never locks the real sensor out ------------------------------


def test_a_spoofer_far_ahead_in_seq_does_not_lock_the_real_sensor_out() -> None:
    """Empty reports at seq 2^40 + k used to get every real report rejected as seq_regress."""
    ingest = Ingest()
    accepted = 0
    for k in range(50):
        t = NOW + 0.05 * k
        ingest.accept("lidar", report(seq=2**40 + k, stamp=t), t)
        accepted += isinstance(ingest.accept("lidar", report(seq=k, stamp=t), t), ObstacleReport)
    assert accepted == 50
    assert ingest.sources["lidar"].new_streams == 1  # flagged on status
    assert ingest.sources["lidar"].lost == 0


def test_one_huge_seq_opens_a_stream_and_the_real_one_goes_on() -> None:
    """One report at seq 2^62 used to put the daemon in failsafe_hold for good."""
    ingest = Ingest()
    ingest.accept("lidar", report(seq=0), NOW)
    ingest.accept("lidar", report(seq=2**62), NOW)
    assert isinstance(ingest.accept("lidar", report(seq=1), NOW), ObstacleReport)
    assert ingest.status(NOW)["sources"]["lidar"]["new_streams"] == 1


def test_a_repeated_seq_is_still_a_regress() -> None:
    ingest = Ingest()
    ingest.accept("lidar", report(seq=5), NOW)
    verdict = ingest.accept("lidar", report(seq=5), NOW)
    assert isinstance(verdict, Rejection)
    assert verdict.reason == "seq_regress"


# -- finding 6: a report's size is bounded before it costs anything ---------------------------


def test_a_report_of_thousands_of_objects_is_refused_before_the_schema() -> None:
    """4000 objects (240 kB, under the payload limit) used to block the loop for seconds."""
    ingest = Ingest()
    verdict = ingest.accept("lidar", report(objects=4000), NOW)
    assert isinstance(verdict, Rejection)
    assert verdict.reason == "too_many"
    assert "4000 objects > 256" in verdict.detail


def test_a_detection_of_a_tracked_footprint_starts_no_track_a_touching_neighbour_does() -> None:
    """The same footprint seen again outside the gate, or twice in one scan, is one object;
    a tree touching another (forest-s60: its centre inside the other's footprint) is two."""
    tracker = Tracker()
    big = DetectedObject(position_m=(0.0, 0.0), size_m=(8.0, 8.0))
    tracker.step([ObstacleReport(source="s", seq=0, stamp_s=0.0, objects=(big,))], 0.0)
    again = DetectedObject(position_m=(1.5, 0.0), size_m=(8.0, 8.0))  # outside the gate
    touching = DetectedObject(position_m=(3.0, 3.0), size_m=(2.0, 2.0))  # its centre inside
    apart = DetectedObject(position_m=(20.0, 0.0), size_m=(2.0, 2.0))
    twice = DetectedObject(position_m=(20.2, 0.1), size_m=(2.0, 2.0))
    objects = (big, again, touching, apart, twice)
    tracker.step([ObstacleReport(source="s", seq=1, stamp_s=0.05, objects=objects)], 0.05)
    assert sorted(map(tuple, tracker.bank.x[:, :2])) == [
        pytest.approx((0.0, 0.0), abs=0.1),
        pytest.approx((3.0, 3.0), abs=0.1),
        pytest.approx((20.0, 0.0), abs=0.1),
    ]


def test_tracks_beyond_the_limit_are_counted_not_started() -> None:
    tracker = Tracker(Tracker().config.model_copy(update={"max_tracks": 10}))
    objects = tuple(DetectedObject(position_m=(3.0 * i, 0.0), size_m=(0.5, 0.5)) for i in range(30))
    tracker.step([ObstacleReport(source="s", seq=0, stamp_s=0.0, objects=objects)], 0.0)
    assert len(tracker.tracks) == 10
    assert tracker.not_started == 20


# -- finding 8: commands do not queue; land and hold pre-empt --------------------------------


def test_land_after_six_hundred_resumes_takes_effect_on_the_next_tick() -> None:
    """The queue used to be consumed one per tick: the land came 30 s later."""
    core = navigating()
    burst = [command("resume") for _ in range(600)] + [command("land")]
    core.step(TickInputs(flying(), commands=burst), 0.0)
    assert core.mission.mode == Mode.LANDING


def test_of_a_ticks_goals_only_the_latest_is_judged() -> None:
    core = navigating()
    goals = [command("goal", {"position": [float(k), 5.0]}) for k in range(100)]
    out = core.step(TickInputs(flying(), commands=goals), 0.0)
    assert core.goal == (99.0, 5.0)
    assert len(out.acks) == 1
    assert out.acks[0]["accepted"]
    assert core.counters["goals_superseded"] == 99


def test_a_hold_is_not_replaced_by_a_later_resume_in_the_same_tick() -> None:
    core = navigating()
    core.step(TickInputs(flying(), commands=[command("hold"), command("resume")]), 0.0)
    assert core.mission.mode == Mode.HOLDING


# -- findings 1 and 14: who may command, and what a goal is -----------------------------------


@pytest.mark.parametrize(
    ("arrival", "why"),
    [
        (command("land", by="lidar"), "may not command"),
        (Arrival("land", b"{}", 0.0), "cmd/<principal>/<command>"),
        (Arrival("x/y/goal", b'{"position": [1, 2]}', 0.0), "cmd/<principal>/<command>"),
        (command("goal", {"position": "12"}), "goal needs"),
        (command("goal", {"position": [True, False]}), "goal needs"),
        (command("goal", {"position": ["1", "2"]}), "goal needs"),
        (command("goal", {"position": [1, 2], "speed": 9}), "goal needs"),
        (Arrival("gcs/goal", b'{"position": [NaN, 0]}', 0.0), "goal needs"),
        (Arrival("gcs/goal", b'{"position": [1' + b"0" * 400 + b", 0]}", 0.0), "beyond"),
        (command("goal", {"position": [5000.0, 0.0]}), "outside the geofence"),
        (command("goal", {"position": [1e308, 0.0]}), "outside the geofence"),
        (command("warp"), "unknown command"),
    ],
)
def test_a_command_is_refused_with_the_reason(arrival: Arrival, why: str) -> None:
    core = navigating()
    out = core.step(TickInputs(flying(), commands=[arrival]), 0.0)
    (ack,) = out.acks
    assert not ack["accepted"]
    assert why in ack["why"]
    assert core.goal == (20.0, 0.0)
    assert core.mission.mode == Mode.NAVIGATING


def test_a_goal_inside_a_known_obstacle_is_refused() -> None:
    core = navigating()
    wall = ObstacleReport(
        source="lidar",
        seq=0,
        stamp_s=0.0,
        objects=(DetectedObject(position_m=(8.0, 3.0), size_m=(2.0, 2.0)),),
    )
    for k in range(4):  # confirmed after three hits
        data = wall.model_copy(update={"seq": k, "stamp_s": 0.05 * k}).to_json()
        core.step(TickInputs(flying(), [Arrival("lidar", data, 0.05 * k)]), 0.05 * k)
    out = core.step(TickInputs(flying(), commands=[command("goal", {"position": [8, 3]})]), 0.2)
    assert "inside an obstacle" in out.acks[0]["why"]
    out = core.step(TickInputs(flying(), commands=[command("goal", {"position": [8, 9]})]), 0.25)
    assert out.acks[0] == {"command": "goal", "by": "gcs", "at": 0.0, "accepted": True}


# -- finding 9: sources and counters stay bounded ---------------------------------------------


def test_a_flood_of_new_source_keys_keeps_state_and_status_bounded() -> None:
    """150k source keys in 30 s used to grow memory by 98 MB and status to 3.9 MB."""
    ingest = Ingest(IngestConfig(max_sources=8))
    for k in range(20_000):
        t = NOW + k * 0.0002
        ingest.accept(f"spoof{k}", report(f"spoof{k}", stamp=t), t)
        ingest.accept(f"junk{k}", b"{", t)
    assert len(ingest.sources) == 8
    assert len(ingest.rejected) <= 3 * 9  # reasons x (live sources + '*')
    assert len(json.dumps(ingest.status(NOW + 4))) < 5_000
    assert ingest.rejected[("too_many_sources", "*")] > 19_000


def test_a_silent_source_gives_its_place_to_a_new_one() -> None:
    ingest = Ingest(IngestConfig(max_sources=1, source_timeout_s=5.0))
    ingest.accept("old", report("old"), NOW)
    refused = ingest.accept("new", report("new", stamp=NOW + 1), NOW + 1)
    assert isinstance(refused, Rejection)
    assert refused.reason == "too_many_sources"
    later = NOW + 6
    assert isinstance(ingest.accept("new", report("new", stamp=later), later), ObstacleReport)
    assert list(ingest.sources) == ["new"]


def test_only_configured_sources_are_followed_when_named() -> None:
    ingest = Ingest(IngestConfig(sources=["lidar"]))
    verdict = ingest.accept("camera", report("camera"), NOW)
    assert isinstance(verdict, Rejection)
    assert verdict.reason == "unknown_source"
    assert isinstance(ingest.accept("lidar", report(), NOW), ObstacleReport)


def test_rejections_flood_the_log_at_a_bounded_rate(caplog: pytest.LogCaptureFixture) -> None:
    ingest = Ingest()
    with caplog.at_level("WARNING"):
        for k in range(5000):
            ingest.accept(f"s{k}", b"{", NOW)
            ingest.accept(f"s{k}", report(f"s{k}", stamp=NOW - 100), NOW)
    assert len(caplog.records) <= ingest.log_throttle.burst


# -- findings 10 and 12: no arming without data; a stall is reported as a stall ---------------


def test_it_never_arms_without_fresh_obstacle_data() -> None:
    inputs = dataclasses.replace(CALM, data_lost=True)
    mission, actions = step(Mission(mode=Mode.READY, auto_arm=True), inputs)
    assert (mission.mode, actions) == (Mode.READY, [])
    assert "obstacle data" in mission.reason
    mission, actions = step(mission, dataclasses.replace(inputs, data_lost=False))
    assert mission.mode == Mode.ARMING


def test_offboard_lost_after_the_companions_own_stall_is_reported_as_a_stall() -> None:
    """After a 2 s SIGSTOP the status used to say pilot_override."""
    core = navigating()
    core.mission = dataclasses.replace(core.mission, offboard_requested=True, offboard_active=True)
    core.step(TickInputs(flying()), 0.0)
    held = Telemetry(**{**flying().__dict__, "flight_mode": "HOLD"})
    core.step(TickInputs(held), 2.0)  # two seconds without a tick, then PX4 has left OFFBOARD
    assert (core.mission.mode, core.mission.reason) == (Mode.HOLDING, "companion_stall")


def test_offboard_lost_while_ticking_is_the_pilot() -> None:
    core = navigating()
    core.mission = dataclasses.replace(core.mission, offboard_requested=True, offboard_active=True)
    for k in range(100):
        core.step(TickInputs(flying(0.05 * k)), 0.05 * k)  # positions keep arriving
    held = Telemetry(**{**flying(5.0).__dict__, "flight_mode": "POSCTL"})
    core.step(TickInputs(held), 5.0)
    assert core.mission.reason == "pilot_override"


def test_point_evidence_stays_bounded_while_nothing_drains_it() -> None:
    """Evidence is drained by the navigation tick only: on the ground it used to pile up."""
    core = Companion(CoreConfig())  # waiting for its link: it does not navigate
    for k in range(EVIDENCE_KEPT + 100):
        t = NOW + 0.05 * k
        wall = ObstacleReport(source="lidar", seq=k, stamp_s=t, points_m=((5.0, 0.0),) * 50)
        core.step(TickInputs(flying(), [Arrival("lidar", wall.to_json(), t)]), t)
    assert len(core.perception.evidence) == EVIDENCE_KEPT
    assert core.perception.evidence[-1].stamp_s == pytest.approx(t)


def test_a_config_error_is_one_line_whatever_the_key_holds() -> None:
    """Found by the fuzzer: a key with a newline made a two-line error."""
    with pytest.raises(ConfigError) as raised:
        validate(CoreConfig, {"vehicle": {"\n": None}}, "fuzz")
    assert "\n" not in str(raised.value)
    assert "unknown key 'vehicle.\\n'" in str(raised.value)
