"""Method names of the command line → policies built for a scenario."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from app.scenarios import Scenario
from controllers.guess import initial_guess
from controllers.ilqg import ILQGPolicy
from controllers.nmpc import NMPC
from controllers.policy import Policy
from controllers.tlqr import TLQR
from controllers.tpfc import TPFC

METHODS = ("tpfc", "tpfc-active", "tlqr", "ilqg", "nmpc", "nmpc-primal")


@dataclass(frozen=True)
class Guess:
    """The planner's starting point for a scenario, and how long it took to make."""

    x: np.ndarray
    u: np.ndarray
    time_s: float


def scenario_guess(scenario: Scenario) -> Guess:
    start = time.perf_counter()
    g = scenario.spec.guess
    x, u = initial_guess(scenario.problem, g.seed, g.max_barrier, g.max_nodes)
    return Guess(x, u, time.perf_counter() - start)


def make_policy(scenario: Scenario, method: str, guess: Guess) -> Policy:
    """A fresh policy (its own compiled solver) for `method` on `scenario`."""
    pb, start, threshold = scenario.problem, (guess.x, guess.u), scenario.spec.replan.threshold
    if method in ("tpfc", "tpfc-active"):
        return TPFC(pb, start, "paper" if method == "tpfc" else "active-set", threshold)
    if method == "tlqr":
        return TLQR(pb, start, scenario.tlqr_weights(), threshold)
    if method == "ilqg":
        return ILQGPolicy(pb, start, scenario.spec.ilqg.max_iter)
    if method in ("nmpc", "nmpc-primal"):
        return NMPC(pb, start, dual_warm=method == "nmpc")
    raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
