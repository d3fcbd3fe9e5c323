"""The companion core: one construction path, pure steps, the defects found in the redesign."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from companion.core.companion import (
    Arrival,
    Companion,
    PoseHistory,
    TickInputs,
)
from companion.core.config import CoreConfig
from companion.core.ingest import Ingest, Rejection
from companion.core.mission import Mode
from companion.core.section import validate
from companion.core.types import Telemetry
from companion.core.wire import DetectedObject, ObstacleReport
from companion.errors import ConfigError
from companion.shell.config import CompanionConfig, with_environment
from companion.shell.flight_log import FlightLogWriter
from sim import lockstep
from sim.recording import header_for
from sim.scenario import SHIPPED, load

pytestmark = pytest.mark.own_clock

CORE = Path(__file__).resolve().parents[1] / "companion" / "core"


def flying(position: tuple[float, float, float] = (0.0, 0.0, -5.0), yaw: float = 0.0) -> Telemetry:
    return Telemetry(
        np.array(position), np.zeros(3), yaw, True, "OFFBOARD", True, True, True, stamp_s=0.0
    )


def flying_at(
    t: float, position: tuple[float, float, float] = (0.0, 0.0, -5.0), yaw: float = 0.0
) -> Telemetry:
    """:func:`flying`, its position fresh at ``t``."""
    return Telemetry(**{**flying(position, yaw).__dict__, "stamp_s": t})


def test_nothing_in_the_core_reads_a_clock() -> None:
    clock = re.compile(
        r"\btime\.(time|monotonic|perf_counter)\(|\bdatetime\.now\("
        r"|^(import|from) (asyncio|time)\b",
        re.M,
    )
    offenders = [p.name for p in CORE.glob("*.py") if clock.search(p.read_text())]
    assert offenders == []


def test_the_same_inputs_give_byte_identical_flight_logs(monkeypatch: pytest.MonkeyPatch) -> None:
    """Record what lockstep fed the core on a flight; feed it to two fresh cores."""
    fed: list[tuple[TickInputs, float]] = []

    class Recording(Companion):
        def step(self, inputs: TickInputs, now: float):  # type: ignore[no-untyped-def]
            fed.append((inputs, now))
            return super().step(inputs, now)

    monkeypatch.setattr(lockstep, "Companion", Recording)
    path = SHIPPED / "u-trap.toml"
    scenario, world = load(path)
    config = lockstep.companion_config(scenario)
    with FlightLogWriter(header_for(scenario, path.parent, "lockstep", 0.5)) as log:
        lockstep.fly(scenario, world, log, config)
    assert len(fed) > 100

    def replay() -> str:
        core = Companion(config, record_epoch_s=0.0)
        lines = []
        for inputs, now in fed:
            record = core.step(inputs, now).record
            assert record is not None
            lines.append(record.model_dump_json())
        return "\n".join(lines)

    first = replay()
    assert first == replay()
    assert '"state":"navigating"' in first


def test_descent_budgets_in_the_config_reach_the_navigator() -> None:
    """``[planner.descent]`` used to be replaced by the navigator's own budgets."""
    config = CompanionConfig.model_validate({"planner": {"descent": {"max_steps": 7}}})
    core = Companion(config)
    assert core.pipeline.navigator.planner.descent.max_steps == 7


def test_the_navigator_has_no_second_set_of_budgets() -> None:
    with pytest.raises(ValueError, match="max_steps"):
        CompanionConfig.model_validate({"navigator": {"max_steps": 7}})


def test_nested_tables_take_one_double_underscore_per_level() -> None:
    """``COMPANION_PLANNER__FIELD__P_MAX`` used to be refused as ``planner.field__p_max``."""
    data = with_environment({}, {"COMPANION_PLANNER__FIELD__P_MAX": "4.5"})
    config = CompanionConfig.model_validate(data)
    assert config.planner.field.p_max == 4.5


def test_a_body_frame_report_is_placed_where_the_vehicle_was_at_its_stamp() -> None:
    """The daemon used to build its ingest without a pose: every body report was ``no_pose``."""
    core = Companion(CoreConfig())
    for k in range(5):  # flying north at 1 m/s, facing east
        t = k * 0.1
        core.step(TickInputs(flying_at(t, (t, 0.0, -5.0), yaw=math.pi / 2)), t)
    ahead = DetectedObject(position_m=(3.0, 0.0), size_m=(1.0, 1.0))
    report = ObstacleReport(source="cam", seq=0, stamp_s=0.25, frame="body", objects=(ahead,))
    verdict = core.perception.take([("cam", report.to_json(), 0.4)], 0.4)
    (accepted,) = verdict
    assert isinstance(accepted, ObstacleReport)
    (obj,) = accepted.objects
    assert obj.position_m == pytest.approx((0.25, 3.0))  # 3 m east of where it was at 0.25 s


def test_a_stamp_outside_the_pose_history_is_no_pose() -> None:
    history = PoseHistory()
    assert history.at(1.0) is None
    history.add(flying_at(1.0))
    history.add(flying_at(2.0, (1.0, 0.0, -5.0)))
    assert history.at(0.5) is None
    assert history.at(1.5) == pytest.approx((0.5, 0.0, 0.0))
    assert history.at(3.0) is None


def test_leaving_the_offboard_states_stops_the_stream_even_during_the_warmup() -> None:
    config = CoreConfig.model_validate(
        {"control": {"offboard_warmup_s": 5.0}, "mission": {"goal": [20.0, 0.0]}}
    )
    core = Companion(config)
    core.mission = dataclasses.replace(core.mission, mode=Mode.TAKEOFF)
    report = ObstacleReport(source="s", seq=0, stamp_s=0.0).to_json()
    out = core.step(TickInputs(flying(), [Arrival("s", report, 0.0)]), 0.0)
    assert core.mission.mode == Mode.NAVIGATING
    assert out.setpoint is not None
    lost = Telemetry(**{**flying().__dict__, "connected": False})
    out = core.step(TickInputs(lost), 0.05)
    assert core.mission.mode == Mode.WAITING_FOR_LINK
    assert out.setpoint is None
    assert core.offboard_since is None


def test_until_the_autopilot_flies_offboard_the_setpoints_ramp_from_the_vehicles_velocity() -> None:
    """The warm-up streams setpoints the autopilot does not fly yet: their change of velocity
    is limited from the vehicle's own, so OFFBOARD starts with a setpoint one acceleration step
    from how the vehicle moves (it began with a step to cruise speed, the stream having ramped
    while the vehicle hovered); once OFFBOARD, from the last setpoint, as before."""
    config = CoreConfig.model_validate(
        {"control": {"offboard_warmup_s": 5.0}, "mission": {"goal": [40.0, 0.0]}}
    )
    core = Companion(config)
    core.mission = dataclasses.replace(core.mission, mode=Mode.TAKEOFF)
    step = config.governor.max_accel_mps2 / config.control.rate_hz
    speeds = []
    for k in range(40):
        t = k / config.control.rate_hz
        autopilot = flying_at(t)
        if k < 20:  # hovering at the end of the take-off, the stream not flown yet
            autopilot = Telemetry(**{**autopilot.__dict__, "flight_mode": "TAKEOFF"})
        report = ObstacleReport(source="s", seq=k, stamp_s=t).to_json()
        out = core.step(TickInputs(autopilot, [Arrival("s", report, t)]), t)
        assert out.setpoint is not None
        speeds.append(float(np.linalg.norm(out.setpoint.velocity)))
    assert core.mission.mode == Mode.NAVIGATING
    assert max(speeds[:20]) <= step + 1e-9  # never more than one step from the hovering vehicle
    assert np.diff(speeds[19:]).max() <= step + 1e-9
    assert speeds[-1] > 10 * step  # flying offboard, it ramps up from the last setpoint


def test_a_goal_outside_the_geofence_is_refused_in_the_config_with_one_line() -> None:
    with pytest.raises(ConfigError, match=r"^here: mission.goal \[1e\+308, 0.0\] is outside"):
        validate(CompanionConfig, {"mission": {"goal": [1e308, 0]}}, "here")


@pytest.mark.parametrize(
    ("covariance", "ok"),
    [
        ([[1.0, 0.0], [0.0, 1.0]], True),
        ([[1e308, 0.0], [0.0, 1e308]], False),
        ([[1.0, 2.0], [2.0, 1.0]], False),  # not positive semi-definite
        ([[1.0, 0.5], [0.4, 1.0]], False),  # not symmetric
        ([[-1.0, 0.0], [0.0, 1.0]], False),
    ],
    ids=["fine", "huge", "indefinite", "asymmetric", "negative"],
)
def test_a_covariance_must_be_symmetric_psd_and_bounded(
    covariance: list[list[float]], ok: bool
) -> None:
    obj = {"position_m": [1, 1], "size_m": [1, 1], "covariance_m2": covariance}
    payload = json.dumps({"source": "s", "seq": 0, "stamp_s": 0.0, "objects": [obj]}).encode()
    verdict = Ingest().accept("s", payload, 0.0)
    assert isinstance(verdict, ObstacleReport) == ok
    if not ok:
        assert isinstance(verdict, Rejection)
        assert verdict.reason == "implausible"
