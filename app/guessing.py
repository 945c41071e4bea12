"""A scenario's initial guess for the planner: the guess strategy its file asks for, timed.

Every command that plans starts here, so the guess's cost (`guess_time_s`) and the basin it
leads Ipopt into are decided in one place.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tpfc.app.scenarios import Scenario


@dataclass(frozen=True)
class Guess:
    """The planner's starting point for a scenario, and how long it took to make."""

    x: np.ndarray
    u: np.ndarray
    time_s: float


def scenario_guess(scenario: Scenario) -> Guess:
    """The scenario's RRT guess; with `[guess] starts = K`, the one of seeds seed … seed+K−1 from
    which Ipopt reaches the lowest cost (an RRT branch can wind a loop that Ipopt keeps)."""
    from tpfc.controllers.guess import initial_guess
    from tpfc.controllers.planner import Planner, PlanningError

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
