"""Configuration: the shipped file is the defaults; bad values are one line naming the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.errors import ConfigError
from companion.study.config import StudyConfig
from companion.tomlfile import load_toml
from tests.conftest import REPO

pytestmark = pytest.mark.own_clock


def test_shipped_planner_config_is_the_defaults() -> None:
    assert load_toml(StudyConfig, REPO / "configs/planner.toml") == StudyConfig()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[field]\np_max = -1\n", "field.p_max = -1: Input should be greater than 0"),
        ("[field]\np_max = nan\n", "field.p_max"),
        ("[field]\npmax = 3\n", "unknown key 'field.pmax'"),
        ("[descent]\nmax_steps = 1.5\n", "descent.max_steps = 1.5"),
        ("[field\n", "not valid TOML"),
    ],
    ids=["negative", "nan", "typo", "not-int", "syntax"],
)
def test_bad_config_names_file_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as error:
        load_toml(StudyConfig, path)
    assert message in str(error.value)
    assert str(path) in str(error.value)
    assert "\n" not in str(error.value)
