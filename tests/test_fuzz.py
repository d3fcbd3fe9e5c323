"""The parsers under fuzzing for a bounded time (tests/fuzzing.py says what and why)."""

from __future__ import annotations

import os

import pytest

from tests.fuzzing import TARGETS, fuzz

pytestmark = pytest.mark.own_clock

SECONDS = float(os.environ.get("COMPANION_FUZZ_SECONDS", "40"))
"""In all, shared by the targets: 40 s in CI (which has 20 minutes for everything);
``python -m tests.fuzzing`` runs longer."""


@pytest.mark.parametrize("target", list(TARGETS))
def test_no_input_crashes_the_parser_or_leaves_the_envelope(target: str) -> None:
    assert fuzz(target, SECONDS / len(TARGETS)) > 0
