"""Initial guesses for the planner: which strategy, in which order, and what to say if all fail.

Ipopt converges to a local optimum; with barrier costs the basin depends on which side of each
obstacle the guess passes. Ground vehicles get the cheapest path through the problem's cost field
(`cost_field`), on a finer and wider grid if the first finds none, and as a last resort a bounded
kinodynamic RRT (`rrt`), forward, then reversing, then with another seed; the quadrotor gets a
hover-state line bent around each ellipsoid. Every strategy is bounded, so a guess either comes
back or raises a GuessError naming each strategy tried and why it failed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np

from tpfc.controllers.guess.base import Candidate, GuessError
from tpfc.controllers.guess.cost_field import path_candidates
from tpfc.controllers.guess.rrt import kinodynamic_rrt
from tpfc.controllers.problem import Problem

__all__ = ["Candidate", "GuessError", "GuessSettings", "detour_line", "guess_candidates"]


@dataclass(frozen=True, kw_only=True)
class GuessSettings:
    """A scenario's `[guess]` knobs: the path grid's resolution and the fallback RRT's budget."""

    cells: int = 100  # grid cells along the longer side of the start–goal box
    seed: int = 0  # the RRT's first seed
    max_barrier: float = 1.0  # the RRT keeps every barrier term at most this
    max_nodes: int = 2000  # the RRT's node budget (and five draws per node)
    reverse: bool = False  # the RRT may reverse from its first try on


def guess_candidates(problem: Problem, settings: GuessSettings = GuessSettings()) -> list[Candidate]:
    """Candidates of the first strategy that yields any, cheapest proxy first."""
    if problem.model.point_dim != 2:
        x, u = detour_line(problem)
        return [Candidate.of(problem, x, u, label="detour line")]
    s = settings
    strategies: list[Callable[[], list[Candidate]]] = [
        partial(path_candidates, problem, s.cells),
        partial(path_candidates, problem, 2 * s.cells, pad=4.0),
    ]
    for seed, reverse in dict.fromkeys([(s.seed, s.reverse), (s.seed, True), (s.seed + 1, True)]):
        strategies.append(partial(_rrt, problem, s, seed, reverse))
    tried = []
    for strategy in strategies:
        try:
            return strategy()
        except GuessError as err:
            tried.append(str(err))
    raise GuessError(
        "no initial guess: " + "; ".join(tried) + ". Check that a path joins start and goal clear of "
        "the obstacles' solids; a larger [guess] max_barrier or max_nodes lets the RRT pass closer "
        "or search longer"
    )


def _rrt(problem: Problem, settings: GuessSettings, seed: int, reverse: bool) -> list[Candidate]:
    s = settings
    return [
        kinodynamic_rrt(problem, seed=seed, max_barrier=s.max_barrier, reverse=reverse, max_nodes=s.max_nodes)
    ]


def detour_line(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Hover-state path from start to goal, bent sideways around each ellipsoid it would cross."""
    model, N = problem.model, problem.N
    p0, pg = problem.x0[:3], problem.cost.goal[:3]
    stops = [p0]
    for b in problem.cost.barriers:
        ell = b.ellipsoid
        line = p0 + np.linspace(0, 1, 200)[:, None] * (pg - p0)
        levels = ell.level(line)
        if levels.min() >= 2.0:
            continue
        closest = line[int(np.argmin(levels))]
        side = np.cross(pg - p0, [0.0, 0.0, 1.0])
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
        if np.dot(closest - ell.center, side) < 0:
            side = -side
        while ell.level(closest) < 2.0:
            closest = closest + 0.05 * side
        stops.append(closest)
    way = np.array([*stops, pg])
    seg = np.r_[0, np.cumsum(np.linalg.norm(np.diff(way, axis=0), axis=1))]
    s = np.linspace(0, seg[-1], N + 1)
    pos = np.column_stack([np.interp(s, seg, way[:, i]) for i in range(3)])
    x = np.zeros((N + 1, model.nx))
    x[:, :3] = pos
    x[:-1, 6:9] = np.diff(pos, axis=0) / model.dt
    u = np.zeros((N, model.nu))
    u[:, 0] = model.params["mass"] * model.params["g"]
    return x, problem.clip(u)
