"""Shared fixtures: the Moving AI benchmark files the package ships, hypothesis profiles."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from companion.study.movingai import benchmark_folder

REPO = Path(__file__).resolve().parents[1]
MOVINGAI = benchmark_folder()

# Derandomized so a CI failure reproduces; no deadline because these machines are noisy.
settings.register_profile(
    "default", derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("default")


@pytest.fixture(scope="session")
def movingai() -> Path:
    """The folder of Moving AI maps and scenarios the package ships."""
    return MOVINGAI


def map_names() -> list[str]:
    """Every ``.map`` in the benchmark folder, for parametrize (its absence fails collection)."""
    names = sorted(p.name for p in MOVINGAI.glob("*.map"))
    if not names:
        raise RuntimeError(f"no Moving AI maps in {MOVINGAI}: the package data is missing")
    return names
