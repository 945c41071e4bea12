"""The deterministic optimal control problem: model, cost, horizon, start and control bounds.

The planner and the gains use the CasADi functions (`F`, `stage`, `terminal`); the batched
numeric methods (`step`, the costs, the points and collisions that the Monte Carlo runner calls on
every step and episode) evaluate the same functions through numpy (`controllers.batched`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from tpfc.controllers.batched import batched
from tpfc.controllers.costs import Cost
from tpfc.controllers.models import Model

Batched = Callable[..., Sequence[np.ndarray]]


@dataclass(frozen=True, kw_only=True)
class Problem:
    """Everything the planner, the gains and the policies share about one scenario."""

    model: Model
    cost: Cost
    N: int
    x0: np.ndarray
    u_lower: np.ndarray
    u_upper: np.ndarray
    goal_tolerance: float  # metres, on the first model point

    @cached_property
    def F(self) -> ca.Function:
        return self.model.F()

    @cached_property
    def stage(self) -> ca.Function:
        return self.cost.stage(self.model)

    @cached_property
    def terminal(self) -> ca.Function:
        return self.cost.terminal(self.model)

    @cached_property
    def _batched(self) -> tuple[Batched, Batched, Batched]:
        """F, the stage and the terminal cost, translated once for batches."""
        return batched(self.F), batched(self.stage), batched(self.terminal)

    @cached_property
    def _points(self) -> dict[str, Batched]:
        return {k: batched(f) for k, f in self.model.points.items()}

    def clip(self, u: np.ndarray) -> np.ndarray:
        """Controls (..., m) clipped to the bounds. By min/max rather than np.clip: the feedback
        policies clip on every step, where for a single vehicle np.clip's per-call overhead is
        most of the work and min/max carry much less of it; the values are np.clip's (but for the
        sign of a zero control on a zero bound)."""
        return np.minimum(np.maximum(u, self.u_lower), self.u_upper)

    def step(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Noise-free discrete dynamics for a batch: X (M, n), U (M, m) -> (M, n)."""
        return self._batched[0](X, U)[0]

    def stage_costs(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Stage cost for a batch of states and controls: (M, n), (M, m) -> (M,)."""
        return self._batched[1](X, U)[0][:, 0]

    def terminal_costs(self, X: np.ndarray) -> np.ndarray:
        return self._batched[2](X)[0][:, 0]

    def trajectory_cost(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Total cost of trajectories X (M, T+1, n) under controls U (M, T, m) -> (M,)."""
        M, T = U.shape[:2]
        stage = self.stage_costs(X[:, :T].reshape(M * T, -1), U.reshape(M * T, -1))
        return stage.reshape(M, T).sum(axis=1) + self.terminal_costs(X[:, T])

    def point_positions(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Each barrier point's position for states of shape (..., n) -> (..., d)."""
        flat = X.reshape(-1, X.shape[-1])
        return {k: f(flat)[0].reshape(*X.shape[:-1], -1) for k, f in self._points.items()}

    def collisions(self, X: np.ndarray) -> np.ndarray:
        """True where a guarded point lies inside an obstacle; X (..., n) -> (...)."""
        pos = self.point_positions(X)
        hit = np.zeros(X.shape[:-1], dtype=bool)
        for b in self.cost.barriers:
            hit |= b.collides(pos[b.point])
        return hit

    def barrier_exceeds(self, X: np.ndarray, limit: float) -> np.ndarray:
        """True where some barrier Γ exp(ρ (1 − level)) is above `limit` (the RRT's clearance)."""
        pos = self.point_positions(X)
        hit = np.zeros(X.shape[:-1], dtype=bool)
        for b in self.cost.barriers:
            hit |= b.ellipsoid.level(pos[b.point]) < 1.0 - np.log(limit / b.gamma) / b.rho
        return hit

    def goal_distance(self, X: np.ndarray) -> np.ndarray:
        """Distance of the first model point from the goal's, for states (..., n)."""
        name = next(iter(self.model.points))
        goal = self.point_positions(self.cost.goal[None])[name][0]
        return np.linalg.norm(self.point_positions(X)[name] - goal, axis=-1)
