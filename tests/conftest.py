"""Shared fixtures; the helpers that tests import are in tests/helpers.py."""

from __future__ import annotations

import pytest

from tests.helpers import planned
from tpfc.controllers.replanning import Replanning


@pytest.fixture
def car_paper() -> Replanning:
    """car-paper's T-PFC policy, planned once per process, a copy of its own per test."""
    return planned("car-paper")
