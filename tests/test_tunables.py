"""Parameters from the ground station: taken by the config's rules, in force at once, or refused
with the old value kept (the MAVLink side is tests/test_daemon_in_the_loop.py)."""

from __future__ import annotations

import pytest

from companion.core.companion import Companion, TickInputs
from companion.core.config import CoreConfig
from companion.core.tunables import TUNABLES, tuned, values
from companion.core.types import Telemetry
from companion.errors import ConfigError
from companion.shell.config import CompanionConfig

pytestmark = pytest.mark.own_clock


def step(core: Companion, *parameters: tuple[str, float]) -> list[dict[str, object]]:
    out = core.step(TickInputs(Telemetry.unknown(), parameters=parameters), 1.0)
    return list(out.acks)


def test_a_value_the_config_takes_is_in_force_at_once_for_the_navigator_and_governor() -> None:
    core = Companion(CoreConfig())
    (ack,) = step(core, ("CA_CRUISE_SPD", 1.25), ("CA_MAX_ACC", 1.5))[:1]
    assert ack["accepted"] is True
    assert ack["parameter"] == ("CA_CRUISE_SPD", 1.25)
    assert core.pipeline.navigator.config.cruise_speed_mps == 1.25
    assert core.pipeline.governor.max_accel_mps2 == 1.5
    assert values(core.config)["CA_CRUISE_SPD"] == 1.25


@pytest.mark.parametrize(("name", "value"), [("CA_CRUISE_SPD", -3.0), ("CA_MAX_SPD", 1e9)])
def test_a_value_the_config_refuses_keeps_the_old_one_and_says_why(name: str, value: float) -> None:
    core = Companion(CoreConfig())
    before = values(core.config)[name]
    (ack,) = step(core, (name, value))
    assert ack["accepted"] is False
    assert f"parameter {name}" in str(ack["why"])
    assert ack["parameter"] == (name, before)  # what the ground station reads back
    assert values(core.config)[name] == before


def test_an_unknown_parameter_is_refused_by_name() -> None:
    core = Companion(CoreConfig())
    (ack,) = step(core, ("NO_SUCH", 1.0))
    assert ack["accepted"] is False
    assert "NO_SUCH is not a parameter" in str(ack["why"])
    assert ack["parameter"] is None


def test_every_tunable_names_a_config_key_and_fits_mavlink() -> None:
    config = CompanionConfig()
    for name, (section, key) in TUNABLES.items():
        assert len(name) <= 16  # MAVLink's param_id
        assert key in type(getattr(config, section)).model_fields
    with pytest.raises(ConfigError, match="cruise_speed_mps"):
        tuned(config, "CA_CRUISE_SPD", float("nan"))
