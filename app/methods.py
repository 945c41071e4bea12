"""The control methods of the command line: one registry, method name → how to build its policy.

Light to import: argument parsing lists `METHODS` before any solver loads (`tpfc control` prints
its port first), so nothing here imports CasADi until a factory runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tpfc.app.guessing import Guess
    from tpfc.app.scenarios import Scenario
    from tpfc.controllers.gains import Variant
    from tpfc.controllers.planner import Planner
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


def _planner(sc: Scenario) -> Planner:
    """The scenario's planner, on its `[solver]` backend."""
    from tpfc.controllers.planner import Planner

    return Planner(sc.problem, sc.spec.solver.name)


def _tpfc(variant: Variant, sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.tpfc import TPFC

    return TPFC(sc.problem, guess, variant, _rule(sc), _planner(sc))


def _tlqr(sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.tlqr import TLQR

    return TLQR(sc.problem, guess, sc.tlqr_weights(), _rule(sc), _planner(sc))


def _ilqg(sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.ilqg import ILQGPolicy

    return ILQGPolicy(sc.problem, guess, sc.spec.ilqg.max_iter, _planner(sc))


def _nmpc(dual_warm: bool, sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.nmpc import NMPC

    return NMPC(sc.problem, guess, _planner(sc), dual_warm=dual_warm)


def _nmpc_rti(sc: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
    from tpfc.controllers.rti import RTI

    return RTI(sc.problem, guess, _planner(sc))


REGISTRY: dict[str, Method] = {
    m.name: m
    for m in (
        Method("tpfc", partial(_tpfc, "paper")),
        Method("tpfc-active", partial(_tpfc, "active-set")),
        Method("tlqr", _tlqr),
        Method("ilqg", _ilqg),
        Method("nmpc", partial(_nmpc, True), solves_every_step=True),
        Method("nmpc-primal", partial(_nmpc, False), solves_every_step=True),
        Method("nmpc-rti", _nmpc_rti, solves_every_step=True),
    )
}
METHODS: tuple[str, ...] = tuple(REGISTRY)


def find_method(name: str) -> Method:
    """The registered method of this name; ValueError naming the known ones otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}") from None


def make_policy(scenario: Scenario, method: str, guess: Guess, replan: bool = True) -> Policy:
    """A fresh policy (its own compiled solver) for `method` on `scenario`.

    `replan=False` (`--no-replan`) gives the methods that follow a nominal with a replanning rule
    (T-PFC, T-LQR) the rule with threshold 0: their feedback about their own nominal, never
    re-solved, which is the closed loop the paper's theory speaks of. iLQG never replans anyway,
    and NMPC is by its nature a re-solve at every step: it is left as it is, the reference the
    linear feedbacks are measured against.
    """
    from tpfc.controllers.replanning import Replanning, ReplanRule

    policy = find_method(method).factory(scenario, (guess.x, guess.u))
    if not replan and isinstance(policy, Replanning):
        policy.rule = ReplanRule(0.0, policy.rule.min_interval)
    return policy
