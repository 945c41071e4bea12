"""The T-PFC policy (the paper's Algorithm 1), batched over episodes.

Online it is `u = ū_t + K_t (x − x̄_t)`, clipped to the bounds. Replanning: at each step the
policy predicts the cost-to-go of the measured state with the second-order expansion
`Ĵ_t = J̄_t + G_t δx + ½ δxᵀ P_t δx` and replans an episode when its *cost fraction*
`max(|Ĵ_t − J̄_t|, l(x_t) − l(x̄_t)) / J̄_0` exceeds the scenario's threshold, J̄_0 being the
first nominal's total cost and l the state part of the stage cost.
Normalising by J̄_0 rather than by the remaining J̄_t keeps the rule from firing on every step
near the goal, where J̄_t → 0. Replans of an episode are at least `min_interval` steps apart:
near an obstacle the barrier's curvature makes ½ δxᵀ P δx jump past the threshold after a single
noisy step, and replanning every step would turn T-PFC into a costly NMPC. A replan
warm-starts Ipopt from the episode's remaining nominal.
"""

from __future__ import annotations

import time

import numpy as np

from tpfc.controllers.gains import GainComputer, Gains, Variant
from tpfc.controllers.planner import Plan, Planner, PlanningError
from tpfc.controllers.problem import Problem


class TPFC:
    """Trajectory-optimised perturbation feedback control with cost-fraction replanning."""

    def __init__(
        self,
        problem: Problem,
        guess: tuple[np.ndarray, np.ndarray],
        variant: Variant = "paper",
        threshold: float = 0.1,
        planner: Planner | None = None,
        min_interval: int = 5,
    ) -> None:
        self.problem, self.guess, self.variant, self.threshold = problem, guess, variant, threshold
        self.min_interval = min_interval
        self.name = "tpfc" if variant == "paper" else "tpfc-active"
        self._planner = planner
        self.gain_computer = GainComputer(problem)
        self.nominal: Plan | None = None
        self.gains: Gains | None = None
        self.plan_time_s = self.gain_time_s = self.replan_time_s = 0.0

    @property
    def planner(self) -> Planner:
        """The NLP solver, built on first use (iLQG's policy never needs one)."""
        if self._planner is None:
            self._planner = Planner(self.problem)
        return self._planner

    def plan(self, x0: np.ndarray) -> None:
        start = time.perf_counter()
        self.nominal = self.planner.solve(x0, guess=self.guess)
        self.plan_time_s = time.perf_counter() - start
        start = time.perf_counter()
        self.gains = self.feedback(self.nominal, t0=0)
        self.gain_time_s = time.perf_counter() - start

    def feedback(self, plan: Plan, t0: int) -> Gains:
        """Gains about a plan from t0 on (T-PFC's decoupled gains; baselines override K)."""
        return self.gain_computer.compute(plan.x, plan.u, self.variant, t0=t0)

    def start(self, episodes: int) -> None:
        if self.nominal is None or self.gains is None:
            raise RuntimeError("plan() must run before start()")
        M, nom, g = episodes, self.nominal, self.gains
        self._plans: list[Plan] = [nom] * M
        self._x = np.repeat(nom.x[None], M, axis=0)
        self._u = np.repeat(nom.u[None], M, axis=0)
        self._K = np.repeat(g.K[None], M, axis=0)
        self._G = np.repeat(g.G[None], M, axis=0)
        self._P = np.repeat(g.P[None], M, axis=0)
        self._V = np.repeat(g.cost_to_go[None], M, axis=0)
        self.replans = np.zeros(M, dtype=int)
        self.replan_failures = np.zeros(M, dtype=int)
        self._last_replan = np.full(M, -self.min_interval)
        self.replan_time_s = 0.0

    def cost_fraction(self, t: int, X: np.ndarray) -> np.ndarray:
        """max(|Ĵ_t(x) − J̄_t|, l(x) − l(x̄_t)) / J̄_0 per episode.

        The second term is the measured excess of the state cost over the nominal's: a state that
        has slid into a barrier or a steering limit, whose exponential growth the quadratic
        expansion of the cost-to-go cannot see, triggers a replan as well."""
        dx = X - self._x[:, t]
        pred_delta = np.einsum("mi,mi->m", self._G[:, t], dx)
        pred_delta += 0.5 * np.einsum("mi,mij,mj->m", dx, self._P[:, t], dx)
        zero_u = np.zeros((len(X), self.problem.model.nu))
        excess = self.problem.stage_costs(X, zero_u) - self.problem.stage_costs(self._x[:, t], zero_u)
        return np.maximum(np.abs(pred_delta), excess) / max(abs(self.nominal.cost), 1e-12)

    def _replan(self, i: int, t: int, x: np.ndarray) -> None:
        start = time.perf_counter()
        try:
            plan = self.planner.solve(x, t0=t, warm=self._plans[i])
        except PlanningError:
            self.replan_failures[i] += 1
            return
        finally:
            self.replan_time_s += time.perf_counter() - start
        g = self.feedback(plan, t0=t)
        self._plans[i] = plan
        self._x[i, t:], self._u[i, t:], self._K[i, t:] = plan.x[t:], plan.u[t:], g.K[t:]
        self._G[i, t:], self._P[i, t:], self._V[i, t:] = g.G[t:], g.P[t:], g.cost_to_go[t:]
        self.replans[i] += 1

    def act(self, t: int, X: np.ndarray) -> np.ndarray:
        finite = np.all(np.isfinite(X), axis=1)
        if t > 0 and self.threshold > 0:
            fraction = self.cost_fraction(t, X)
            rested = t - self._last_replan >= self.min_interval
            for i in np.flatnonzero(finite & rested & (fraction > self.threshold)):
                self._replan(int(i), t, X[i])
                self._last_replan[i] = t
        dx = X - self._x[:, t]
        u = self._u[:, t] + np.einsum("mij,mj->mi", self._K[:, t], dx)
        return self.problem.clip(u)

    def stats(self) -> dict[str, object]:
        return {
            "replans": self.replans.copy(),
            "replan_failures": self.replan_failures.copy(),
            "plan_time_s": self.plan_time_s,
            "gain_time_s": self.gain_time_s,
            "replan_time_s": self.replan_time_s,
        }
