"""Shared fixtures: the Moving AI benchmark files beside the repo, hypothesis profiles."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

REPO = Path(__file__).resolve().parents[1]
MOVINGAI = Path(
    os.environ.get("COMPANION_MOVINGAI_DIR", REPO.parent / "shared/benchmarks/movingai")
)

# Derandomized so a CI failure reproduces; no deadline because these machines are noisy.
settings.register_profile(
    "default", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("default")


@pytest.fixture(scope="session")
def movingai() -> Path:
    """The folder of Moving AI maps and scenarios (``../shared/benchmarks/movingai``)."""
    if not MOVINGAI.is_dir():
        message = f"Moving AI benchmark files not found at {MOVINGAI}; set COMPANION_MOVINGAI_DIR"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return MOVINGAI


def map_names() -> list[str]:
    """Every ``.map`` in the benchmark folder, for parametrize.

    If the folder is missing, one placeholder keeps the test, whose ``movingai`` fixture then
    fails in CI and skips elsewhere with the reason, instead of vanishing as an empty set.
    """
    return sorted(p.name for p in MOVINGAI.glob("*.map")) or ["(no Moving AI maps found)"]
