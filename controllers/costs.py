"""The paper's cost: quadratic tracking of the goal plus exponential ellipsoid barriers.

Stage `l(x) + uᵀ W_u u`, `l(x) = (x − x_g)ᵀ W_x (x − x_g) + Σ_m barrier_m(x)`; terminal
`(x − x_g)ᵀ W_f (x − x_g) + Σ_m barrier_m(x)`; barrier `Γ exp(−ρ (p − c)ᵀ E (p − c) + ρ)` on the
model point `p` it names (equal to Γ on the ellipsoid's surface).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from tpfc.controllers.ellipsoids import ConvexBody, Ellipsoid
from tpfc.controllers.models import Model


@dataclass(frozen=True)
class Barrier:
    """One exponential barrier: an ellipsoid, its sharpness ρ, scale Γ and the point it guards.

    `body` is the obstacle's solid (a mesh's convex hull) for collision checks; the ellipsoid
    encloses it with margin and the barrier is soft, so nominals graze the ellipsoid's rim.
    Without a body the ellipsoid itself is the solid.
    """

    ellipsoid: Ellipsoid
    rho: float
    gamma: float
    point: str
    body: ConvexBody | None = None

    def collides(self, p: np.ndarray) -> np.ndarray:
        """True where positions p (..., d) are inside the obstacle."""
        if self.body is not None:
            return self.body.contains(p)
        return self.ellipsoid.level(p) < 1.0


@dataclass(frozen=True)
class StateLimit:
    """A soft box on one state, as the paper treats state constraints: an exponential penalty
    `Γ exp(ρ ((x_i − mid) / half)² − ρ)`, equal to Γ on the limit and steep beyond it."""

    index: int
    lower: float
    upper: float
    rho: float
    gamma: float = 1.0

    def level(self, x: ca.SX | np.ndarray) -> ca.SX | np.ndarray:
        mid, half = 0.5 * (self.upper + self.lower), 0.5 * (self.upper - self.lower)
        return ((x[self.index] - mid) / half) ** 2


@dataclass(frozen=True)
class Cost:
    """Weights and barriers of the optimal control problem; all matrices are dense."""

    goal: np.ndarray
    W_x: np.ndarray
    W_u: np.ndarray
    W_f: np.ndarray
    barriers: tuple[Barrier, ...]
    limits: tuple[StateLimit, ...] = ()

    def barrier_sum(self, model: Model, x: ca.SX) -> ca.SX:
        """Obstacle barriers plus state-limit penalties: the state-only, non-quadratic part of l."""
        total = ca.SX(0)
        for b in self.barriers:
            d = model.points[b.point](x) - b.ellipsoid.center
            total += b.gamma * ca.exp(-b.rho * ca.mtimes([d.T, b.ellipsoid.shape, d]) + b.rho)
        for lim in self.limits:
            total += lim.gamma * ca.exp(lim.rho * lim.level(x) - lim.rho)
        return total

    def stage(self, model: Model) -> ca.Function:
        """`(x, u) -> l(x) + uᵀ W_u u`."""
        x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
        e = x - self.goal
        val = ca.mtimes([e.T, self.W_x, e]) + ca.mtimes([u.T, self.W_u, u])
        return ca.Function("stage", [x, u], [val + self.barrier_sum(model, x)])

    def terminal(self, model: Model) -> ca.Function:
        """`x -> (x − x_g)ᵀ W_f (x − x_g) + Σ barriers`."""
        x = ca.SX.sym("x", model.nx)
        e = x - self.goal
        return ca.Function("terminal", [x], [ca.mtimes([e.T, self.W_f, e]) + self.barrier_sum(model, x)])
