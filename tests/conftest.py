"""Shared fixtures: bundled scenarios and their solved nominals, built once per test session."""

from __future__ import annotations

import functools
import subprocess
import sys
from pathlib import Path

import pytest

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import make_policy
from tpfc.app.domain.scenarios import Scenario, load_scenario
from tpfc.controllers.replanning import Replanning


@functools.cache
def scenario(name: str) -> Scenario:
    return load_scenario(name)


@functools.cache
def planned(name: str, method: str = "tpfc") -> Replanning:
    """A planner-based policy with its nominal and gains computed (shared: tests must not mutate it)."""
    sc = scenario(name)
    policy = make_policy(sc, method, scenario_guess(sc))
    assert isinstance(policy, Replanning)
    policy.plan(sc.problem.x0)
    return policy


@pytest.fixture(scope="session")
def car_paper() -> Replanning:
    return planned("car-paper")


def python(code: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Run `python -c code` in a fresh interpreter from `cwd` (outside the checkout: only what is
    installed is importable)."""
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )
