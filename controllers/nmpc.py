"""NMPC (the paper's Algorithm 2): re-solve the same NLP over the remaining horizon N − t from the
measured state at every step and apply its first control.

One compiled solver serves every horizon (see `controllers.planner`), and each solve is warm-
started from the episode's previous solution — whose tail, in absolute time indices, is the
shifted plan. `dual_warm=False` passes the primal values only (Ipopt's default start for the
duals), to measure what the dual warm start buys. A failed solve falls back to the previous
plan's control for this step and is counted.
"""

from __future__ import annotations

import time

import numpy as np

from tpfc.controllers.planner import Plan, Planner, PlanningError
from tpfc.controllers.problem import Problem


class NMPC:
    """Shrinking-horizon nonlinear MPC, batched over episodes (one Ipopt solve per episode-step)."""

    def __init__(
        self,
        problem: Problem,
        guess: tuple[np.ndarray, np.ndarray],
        planner: Planner | None = None,
        dual_warm: bool = True,
    ) -> None:
        self.problem, self.guess, self.dual_warm = problem, guess, dual_warm
        self.name = "nmpc" if dual_warm else "nmpc-primal"
        self.planner = planner or Planner(problem)
        self.nominal: Plan | None = None
        self.plan_time_s = 0.0

    def plan(self, x0: np.ndarray) -> None:
        start = time.perf_counter()
        self.nominal = self.planner.solve(x0, guess=self.guess)
        self.plan_time_s = time.perf_counter() - start

    def start(self, episodes: int) -> None:
        if self.nominal is None:
            raise RuntimeError("plan() must run before start()")
        self._plans: list[Plan] = [self.nominal] * episodes
        self.replans = np.zeros(episodes, dtype=int)
        self.failures = np.zeros(episodes, dtype=int)
        self.iterations = np.zeros(episodes, dtype=int)
        self.solve_time_s = 0.0

    def _solve(self, x: np.ndarray, t: int, previous: Plan) -> Plan:
        if self.dual_warm:
            return self.planner.solve(x, t0=t, warm=previous)
        return self.planner.solve(x, t0=t, guess=(previous.x, previous.u))

    def act(self, t: int, X: np.ndarray) -> np.ndarray:
        U = np.empty((X.shape[0], self.problem.model.nu))
        for i, x in enumerate(X):
            previous = self._plans[i]
            if not np.all(np.isfinite(x)):
                U[i] = previous.u[t]
                continue
            if t > 0 or not np.allclose(x, self.nominal.x[0], rtol=0, atol=1e-9):
                start = time.perf_counter()
                try:
                    self._plans[i] = self._solve(x, t, previous)
                    self.iterations[i] += self._plans[i].iterations
                except PlanningError:
                    self.failures[i] += 1
                self.solve_time_s += time.perf_counter() - start
                self.replans[i] += 1
            U[i] = self._plans[i].u[t]
        return self.problem.clip(U)

    def stats(self) -> dict[str, object]:
        return {
            "replans": self.replans.copy(),
            "replan_failures": self.failures.copy(),
            "plan_time_s": self.plan_time_s,
            "gain_time_s": 0.0,
            "replan_time_s": self.solve_time_s,
            "iterations": self.iterations.copy(),
        }
