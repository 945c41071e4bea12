"""The affine feedback policy `u = ū_t + K_t (x − x̄_t)`, batched over episodes and clipped to the bounds.

T-PFC, T-LQR and iLQG all run this law online; they differ in how they get the nominal (x̄, ū)
and the gains K, and in whether an episode's nominal is replaced during the run (see
`controllers.replanning`). Each episode keeps its own copy of the nominal and the gains, so a
replan of one episode leaves the others on theirs.
"""

from __future__ import annotations

import numpy as np

from tpfc.controllers.planner import Plan
from tpfc.controllers.policy import PolicyStats, planned
from tpfc.controllers.problem import Problem


class AffineFeedback:
    """The online part shared by the feedback policies; subclasses plan and call `_set_nominal`."""

    def __init__(self, problem: Problem, guess: tuple[np.ndarray, np.ndarray], name: str) -> None:
        self.problem, self.guess, self.name = problem, guess, name
        self._nominal: Plan | None = None
        self._gain: np.ndarray | None = None  # K (N, m, n) about the nominal
        self.gain_time_s = 0.0
        self._episodes = 0

    @property
    def nominal(self) -> Plan:
        """The planned nominal (RuntimeError before `plan`)."""
        return planned(self._nominal, self.name)

    def _set_nominal(self, nominal: Plan, gain: np.ndarray) -> None:
        """Make (x̄, ū, K) the nominal that `start` hands every episode."""
        self._nominal, self._gain = nominal, gain

    def start(self, episodes: int) -> None:
        """Every episode starts on the nominal."""
        M, self._episodes = episodes, episodes
        self._x = np.repeat(self.nominal.x[None], M, axis=0)
        self._u = np.repeat(self.nominal.u[None], M, axis=0)
        self._K = np.repeat(planned(self._gain, self.name)[None], M, axis=0)

    def act(self, t: int, X: np.ndarray) -> np.ndarray:
        """ū_t + K_t (x − x̄_t) for each episode's own nominal, clipped to the control bounds."""
        return self._control(t, X - self._x[:, t])

    def _control(self, t: int, dx: np.ndarray) -> np.ndarray:
        """The law for the deviations dx (M, n) from the nominals at t, clipped by `Problem.clip`
        (made cheap for this per-step call on a single vehicle)."""
        u = self._u[:, t] + np.einsum("mij,mj->mi", self._K[:, t], dx)
        return self.problem.clip(u)

    def cost_fraction(self, t: int, X: np.ndarray) -> np.ndarray | None:
        """No replanning rule: None."""
        return None

    def stats(self) -> PolicyStats:
        """The offline times; no episode replans."""
        none = np.zeros(self._episodes, dtype=int)
        return PolicyStats(
            replans=none,
            replan_failures=none.copy(),
            online_solves=none.copy(),
            plan_time_s=self.nominal.solve_time_s,
            gain_time_s=self.gain_time_s,
        )
