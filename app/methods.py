"""The control methods of the command line: one registry, method name → how to build its policy.

Light to import: argument parsing lists `METHODS` before any solver loads (`tpfc control` prints
its port first), so nothing here imports CasADi until a factory or `scenario_guess` runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tpfc.app.scenarios import Scenario
    from tpfc.controllers.gains import Variant
    from tpfc.controllers.policy import Policy
    from tpfc.controllers.replanning import ReplanRule

Factory = Callable[["Scenario", tuple[np.ndarray, np.ndarray]], "Policy"]


@dataclass(frozen=True)
class Method:
    """A method: its factory (scenario, initial guess (x, u)) → a fresh policy with its own solver."""

    name: str
    factory: Factory
    solves_every_step: bool = False  # an NLP per episode-step: hundreds of solves an episode


def _rule(sc: Scenario) -> ReplanRule:
    from tpfc.controllers.replanning import ReplanRule

    return ReplanRule(sc.spec.replan.threshold, sc.spec.replan.min_interval)


def _tpfc(variant: Variant, sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.tpfc import TPFC

    return TPFC(sc.problem, guess, variant, _rule(sc))


def _tlqr(sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.tlqr import TLQR

    return TLQR(sc.problem, guess, sc.tlqr_weights(), _rule(sc))


def _ilqg(sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.ilqg import ILQGPolicy

    return ILQGPolicy(sc.problem, guess, sc.spec.ilqg.max_iter)


def _nmpc(dual_warm: bool, sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.nmpc import NMPC

    return NMPC(sc.problem, guess, dual_warm=dual_warm)


REGISTRY: dict[str, Method] = {
    m.name: m
    for m in (
        Method("tpfc", partial(_tpfc, "paper")),
        Method("tpfc-active", partial(_tpfc, "active-set")),
        Method("tlqr", _tlqr),
        Method("ilqg", _ilqg),
        Method("nmpc", partial(_nmpc, True), solves_every_step=True),
        Method("nmpc-primal", partial(_nmpc, False), solves_every_step=True),
    )
}
METHODS: tuple[str, ...] = tuple(REGISTRY)


def find_method(name: str) -> Method:
    """The registered method of this name; ValueError naming the known ones otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}") from None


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


def make_policy(scenario: Scenario, method: str, guess: Guess) -> Policy:
    """A fresh policy (its own compiled solver) for `method` on `scenario`."""
    return find_method(method).factory(scenario, (guess.x, guess.u))
