"""Method names of the command line → policies built for a scenario."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tpfc.app.method_names import METHODS
from tpfc.app.scenarios import Scenario
from tpfc.controllers.guess import initial_guess
from tpfc.controllers.ilqg import ILQGPolicy
from tpfc.controllers.nmpc import NMPC
from tpfc.controllers.planner import Planner, PlanningError
from tpfc.controllers.policy import Policy
from tpfc.controllers.tlqr import TLQR
from tpfc.controllers.tpfc import TPFC


@dataclass(frozen=True)
class Guess:
    """The planner's starting point for a scenario, and how long it took to make."""

    x: np.ndarray
    u: np.ndarray
    time_s: float


def scenario_guess(scenario: Scenario) -> Guess:
    """The scenario's RRT guess; with `[guess] starts = K`, the one of seeds seed … seed+K−1 from
    which Ipopt reaches the lowest cost (an RRT branch can wind a loop that Ipopt keeps)."""
    start = time.perf_counter()
    g, pb = scenario.spec.guess, scenario.problem
    candidates = [
        initial_guess(pb, seed, g.max_barrier, g.max_nodes, g.reverse)
        for seed in range(g.seed, g.seed + g.starts)
    ]
    if len(candidates) > 1:
        planner = Planner(pb)
        costs = []
        for c in candidates:
            try:
                costs.append(planner.solve(pb.x0, guess=c).cost)
            except PlanningError:
                costs.append(np.inf)
        candidates = [candidates[int(np.argmin(costs))]]
    x, u = candidates[0]
    return Guess(x, u, time.perf_counter() - start)


def make_policy(scenario: Scenario, method: str, guess: Guess) -> Policy:
    """A fresh policy (its own compiled solver) for `method` on `scenario`."""
    pb, start, replan = scenario.problem, (guess.x, guess.u), scenario.spec.replan
    if method in ("tpfc", "tpfc-active"):
        variant = "paper" if method == "tpfc" else "active-set"
        return TPFC(pb, start, variant, replan.threshold, min_interval=replan.min_interval)
    if method == "tlqr":
        return TLQR(pb, start, scenario.tlqr_weights(), replan.threshold, min_interval=replan.min_interval)
    if method == "ilqg":
        return ILQGPolicy(pb, start, scenario.spec.ilqg.max_iter)
    if method in ("nmpc", "nmpc-primal"):
        return NMPC(pb, start, dual_warm=method == "nmpc")
    raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
