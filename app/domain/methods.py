"""The control methods of the command line: one registry, method name → how to build its policy.

Light to import: argument parsing lists `METHODS` before any solver loads (`tpfc control` prints
its port first), so nothing here imports CasADi until a factory runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from tpfc.app.domain.initial_guess import Guess
    from tpfc.app.domain.scenarios import Scenario
    from tpfc.controllers.gains import Variant
    from tpfc.controllers.planner import Planner
    from tpfc.controllers.policy import Policy
    from tpfc.controllers.replanning import ReplanRule

Factory = Callable[["Scenario", tuple[np.ndarray, np.ndarray], str], "Policy"]
# What a method solves online: replans of its nominal (T-PFC, T-LQR), an NLP (or one SQP step)
# every control period (NMPC), or nothing (iLQG follows its own gains)
OnlineSolves = Literal["replans", "every_step", "none"]


@dataclass(frozen=True)
class Method:
    """Everything the application knows of one method, in one record that every caller reads.

    `factory(scenario, guess (x, u), name)` builds a fresh policy with its own solver. The one
    `reference` method is the deterministic optimal feedback law the others are measured against
    (paired ratios, the fingerprint). `cost_slope` is the order in ε of the gap of its expected
    cost to the reference's that the paper claims (O(ε³) for T-PFC, O(ε²) for laws whose gains are
    not the optimal policy's derivative); `state_slope` the order of its states' separation from
    the reference's closed loop that the same expansion implies (2 against 1); None where the
    theory says nothing.
    """

    name: str
    factory: Factory
    online_solves: OnlineSolves
    reference: bool = False
    cost_slope: float | None = None
    state_slope: float | None = None

    @property
    def solves_every_step(self) -> bool:
        """An NLP per episode-step: hundreds of solves an episode, so episodes run one at a time."""
        return self.online_solves == "every_step"

    @property
    def replans(self) -> bool:
        """Follows a nominal with a replanning rule (`--no-replan` gives it threshold 0)."""
        return self.online_solves == "replans"

    def build(self, scenario: Scenario, guess: tuple[np.ndarray, np.ndarray]) -> Policy:
        """A fresh policy of this method for `scenario`, starting from `guess`."""
        return self.factory(scenario, guess, self.name)


def _rule(sc: Scenario) -> ReplanRule:
    from tpfc.controllers.replanning import ReplanRule

    return ReplanRule(sc.spec.replan.threshold, sc.spec.replan.min_interval)


def _planner(sc: Scenario) -> Planner:
    """The scenario's planner, on its `[solver]` backend."""
    from tpfc.controllers.planner import Planner

    return Planner(sc.problem, sc.spec.solver.name)


def _tpfc(variant: Variant, sc: Scenario, guess: tuple[np.ndarray, np.ndarray], name: str) -> Policy:
    from tpfc.controllers.tpfc import TPFC

    return TPFC(sc.problem, guess, variant, _rule(sc), _planner(sc), name=name)


def _tlqr(sc: Scenario, guess: tuple[np.ndarray, np.ndarray], name: str) -> Policy:
    from tpfc.controllers.tlqr import TLQR

    return TLQR(sc.problem, guess, sc.tlqr_weights(), _rule(sc), _planner(sc), name=name)


def _ilqg(sc: Scenario, guess: tuple[np.ndarray, np.ndarray], name: str) -> Policy:
    from tpfc.controllers.ilqg import ILQGPolicy

    return ILQGPolicy(sc.problem, guess, sc.spec.ilqg.max_iter, _planner(sc), name=name)


def _nmpc(dual_warm: bool, sc: Scenario, guess: tuple[np.ndarray, np.ndarray], name: str) -> Policy:
    from tpfc.controllers.nmpc import NMPC

    return NMPC(sc.problem, guess, _planner(sc), dual_warm=dual_warm, name=name)


def _nmpc_rti(sc: Scenario, guess: tuple[np.ndarray, np.ndarray], name: str) -> Policy:
    from tpfc.controllers.rti import RTI

    return RTI(sc.problem, guess, _planner(sc), name=name)


REGISTRY: dict[str, Method] = {
    m.name: m
    for m in (
        # the paper's gains separate from NMPC as ε² where no control bound is active on the nominal
        # (there they equal the active-set ones) and as ε where one is: no single state slope
        Method("tpfc", partial(_tpfc, "paper"), "replans", cost_slope=3.0),
        Method("tpfc-active", partial(_tpfc, "active-set"), "replans", cost_slope=3.0, state_slope=2.0),
        Method("tlqr", _tlqr, "replans", cost_slope=2.0, state_slope=1.0),
        Method("ilqg", _ilqg, "none", cost_slope=2.0, state_slope=1.0),
        Method("nmpc", partial(_nmpc, True), "every_step", reference=True),
        Method("nmpc-primal", partial(_nmpc, False), "every_step"),
        Method("nmpc-rti", _nmpc_rti, "every_step"),
    )
}
METHODS: tuple[str, ...] = tuple(REGISTRY)
(REFERENCE,) = (m for m in REGISTRY.values() if m.reference)  # exactly one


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

    policy = find_method(method).build(scenario, (guess.x, guess.u))
    if not replan and isinstance(policy, Replanning):
        policy.rule = ReplanRule(0.0, policy.rule.min_interval)
    return policy
