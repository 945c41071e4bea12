"""Method names of the command line → policies built for a scenario."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from app.scenarios import Scenario
from controllers.guess import initial_guess
from controllers.policy import Policy
from controllers.tpfc import TPFC

METHODS = ("tpfc", "tpfc-active")


@dataclass(frozen=True)
class Guess:
    """The planner's starting point for a scenario, and how long it took to make."""

    x: np.ndarray
    u: np.ndarray
    time_s: float


def scenario_guess(scenario: Scenario) -> Guess:
    start = time.perf_counter()
    g = scenario.spec.guess
    x, u = initial_guess(scenario.problem, g.seed, g.clearance, g.max_nodes)
    return Guess(x, u, time.perf_counter() - start)


def make_policy(scenario: Scenario, method: str, guess: Guess) -> Policy:
    """A fresh policy (its own compiled solver) for `method` on `scenario`."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    variant = "paper" if method == "tpfc" else "active-set"
    return TPFC(scenario.problem, (guess.x, guess.u), variant, scenario.spec.replan.threshold)
