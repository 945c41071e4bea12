"""The T-PFC policy (the paper's Algorithm 1): the Ipopt nominal, its decoupled feedback gains
(`controllers.gains`, the paper's or the active-set variant) and cost-fraction replanning
(`controllers.replanning`)."""

from __future__ import annotations

import numpy as np

from tpfc.controllers.gains import Gains, Variant
from tpfc.controllers.planner import Plan, Planner
from tpfc.controllers.problem import Problem
from tpfc.controllers.replanning import Replanning, ReplanRule


class TPFC(Replanning):
    """Trajectory-optimised perturbation feedback control with cost-fraction replanning."""

    def __init__(
        self,
        problem: Problem,
        guess: tuple[np.ndarray, np.ndarray],
        variant: Variant = "paper",
        *,
        rule: ReplanRule | None = None,
        planner: Planner | None = None,
        name: str = "TPFC",
    ) -> None:
        super().__init__(problem, guess, name=name, rule=rule or ReplanRule(), planner=planner)
        self.variant = variant

    def expansion(self, plan: Plan) -> Gains:
        """The decoupled gains of the paper's backward recursion about the plan (also applied)."""
        return self.gain_computer.compute(plan, self.variant)
