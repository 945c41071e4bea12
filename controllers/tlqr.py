"""T-LQR (the paper's first baseline): time-varying LQR about the same optimal nominal.

Its weights Q, Q_f, R are tuned apart from the nominal's cost (the authors' code used
Q = I, Q_f = 25 I, R = diag(0.5, 1) for the car). Only the feedback K differs from T-PFC: the
nominal, the clipping and the cost-fraction replanning rule (with T-PFC's cost-to-go
expansion, which predicts the cost the episode is charged) are shared, so a comparison
isolates the gains.
"""

from __future__ import annotations

import numpy as np

from tpfc.controllers.gains import Gains
from tpfc.controllers.planner import Plan, Planner
from tpfc.controllers.problem import Problem
from tpfc.controllers.replanning import Replanning, ReplanRule


def lqr_gains(
    A: np.ndarray, B: np.ndarray, *, Q: np.ndarray, R: np.ndarray, Qf: np.ndarray, t0: int = 0
) -> np.ndarray:
    """Finite-horizon discrete Riccati recursion on (A_t, B_t), t ≥ t0: K (N, m, n), zeros before t0."""
    N, n, m = A.shape[0], A.shape[1], B.shape[2]
    K = np.zeros((N, m, n))
    P = Qf
    for t in range(N - 1, t0 - 1, -1):
        BtP = B[t].T @ P
        K[t] = -np.linalg.solve(R + BtP @ B[t], BtP @ A[t])
        Acl = A[t] + B[t] @ K[t]
        P = Q + K[t].T @ R @ K[t] + Acl.T @ P @ Acl
    return K


class TLQR(Replanning):
    """T-PFC's nominal with LQR feedback of separately tuned weights."""

    def __init__(
        self,
        problem: Problem,
        guess: tuple[np.ndarray, np.ndarray],
        weights: tuple[np.ndarray, np.ndarray, np.ndarray],
        *,
        rule: ReplanRule | None = None,
        planner: Planner | None = None,
        name: str = "TLQR",
    ) -> None:
        super().__init__(problem, guess, name=name, rule=rule or ReplanRule(), planner=planner)
        self.Q, self.Qf, self.R = weights

    def expansion(self, plan: Plan) -> Gains:
        """T-PFC's (paper) gains: their G and P for the replanning rule, their K for warm starts."""
        return self.gain_computer.compute(plan, "paper")

    def feedback_gain(self, plan: Plan, expansion: Gains) -> np.ndarray:
        """Riccati gains of (Q, Q_f, R) along the plan."""
        A, B = self.gain_computer.expand(plan.x, plan.u)[:2]
        return lqr_gains(A, B, Q=self.Q, R=self.R, Qf=self.Qf, t0=plan.t0)
