"""The paper's cost: quadratic tracking of the goal plus exponential ellipsoid barriers.

Stage `l(x) + uᵀ W_u u`, `l(x) = eᵀ W_x e + Σ_m barrier_m(x)`; terminal `eᵀ W_f e + Σ_m
barrier_m(x)`; barrier `Γ exp(−ρ (p − c)ᵀ E (p − c) + ρ)` on the model point `p` it names (equal
to Γ on the ellipsoid's surface). The goal error e is `x − x_g`, except on the wrapped states
(headings), where it is the chord `2 sin((x_i − x_g,i) / 2)`: smooth, 2π-periodic, equal to the
difference to second order, so a heading written 2π away is the same goal and a nominal gains
nothing by winding. The authors' problems keep their plain quadratic (no wrapped states).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tpfc.controllers.ellipsoids import ConvexBody, Ellipsoid
from tpfc.controllers.models import Model


@dataclass(frozen=True, kw_only=True)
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


@dataclass(frozen=True, kw_only=True)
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


@dataclass(frozen=True, kw_only=True)
class Cost:
    """Weights and barriers of the optimal control problem; all matrices are dense."""

    goal: np.ndarray
    W_x: np.ndarray
    W_u: np.ndarray
    W_f: np.ndarray
    barriers: tuple[Barrier, ...]
    limits: tuple[StateLimit, ...] = ()
    wrapped: tuple[int, ...] = ()  # state indices whose goal error is the chord 2 sin(Δ/2)

    def error(self, x: ca.SX) -> ca.SX:
        """The goal error e: `x − x_g`, the chord `2 sin(Δ/2)` on wrapped states."""
        e = x - self.goal
        if not self.wrapped:
            return e
        return ca.vertcat(*[2 * ca.sin(e[i] / 2) if i in self.wrapped else e[i] for i in range(x.shape[0])])

    def exponential_terms(self, model: Model, x: ca.SX) -> list[tuple[str, ca.SX]]:
        """Each obstacle barrier and state-limit penalty with a label (`obstacle i`, `limit on NAME`)."""
        terms = []
        for i, b in enumerate(self.barriers):
            d = model.points[b.point](x) - b.ellipsoid.center
            level = ca.mtimes([d.T, b.ellipsoid.shape, d])
            terms.append((f"obstacle {i}", b.gamma * ca.exp(-b.rho * level + b.rho)))
        for lim in self.limits:
            name = model.state_names[lim.index]
            terms.append((f"limit on {name}", lim.gamma * ca.exp(lim.rho * lim.level(x) - lim.rho)))
        return terms

    def barrier_sum(self, model: Model, x: ca.SX) -> ca.SX:
        """Obstacle barriers plus state-limit penalties: the state-only, non-quadratic part of l."""
        total = ca.SX(0)
        for _, term in self.exponential_terms(model, x):
            total += term
        return total

    def stage(self, model: Model) -> ca.Function:
        """`(x, u) -> l(x) + uᵀ W_u u`."""
        x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
        e = self.error(x)
        val = ca.mtimes([e.T, self.W_x, e]) + ca.mtimes([u.T, self.W_u, u])
        return ca.Function("stage", [x, u], [val + self.barrier_sum(model, x)])

    def terminal(self, model: Model) -> ca.Function:
        """`x -> eᵀ W_f e + Σ barriers`."""
        x = ca.SX.sym("x", model.nx)
        e = self.error(x)
        return ca.Function("terminal", [x], [ca.mtimes([e.T, self.W_f, e]) + self.barrier_sum(model, x)])


def point_behind(model: Model, name: str, *, of: str, heading: str, behind: float) -> Model:
    """The model with one more point, `behind` metres behind point `of` along the heading state
    `heading` (a planar model): the authors' trailer barriers guard such points."""
    x = ca.SX.sym("x", model.nx)
    h = x[model.state_names.index(heading)]
    pos = model.points[of](x) - behind * ca.vertcat(ca.cos(h), ca.sin(h))
    return dataclasses.replace(model, points={**model.points, name: ca.Function(f"p_{name}", [x], [pos])})


def periodic_states(model: Model) -> tuple[int, ...]:
    """States the model is 2π-periodic in: F(x + 2π e_i, u) = F(x, u) + 2π e_i and every point
    unchanged (headings, steering and Euler angles; not positions, rates or velocities)."""
    rng = np.random.default_rng(0)
    X, U = rng.uniform(-1.0, 1.0, (model.nx, 8)), rng.uniform(-1.0, 1.0, (model.nu, 8))
    F = model.F()
    base, out = np.asarray(F(X, U)), []
    for i in range(model.nx):
        shifted = X.copy()
        shifted[i] += 2 * np.pi
        step = np.asarray(F(shifted, U)) - base
        step[i] -= 2 * np.pi
        points = model.points.values()
        same = all(np.allclose(np.asarray(f(shifted)), np.asarray(f(X)), atol=1e-9) for f in points)
        if same and np.allclose(step, 0.0, atol=1e-9):
            out.append(i)
    return tuple(out)
