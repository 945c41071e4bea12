"""The last-resort guess for ground vehicles: a goal-biased kinodynamic RRT on a fixed budget.

Its edges integrate the model under a fan of full-speed controls, keeping every barrier below
`max_barrier`; it draws at most `max_samples` targets and keeps at most `max_nodes` nodes, then
gives up with a GuessError (a start boxed in by barriers can never add a node).
"""

from __future__ import annotations

import numpy as np

from tpfc.controllers.guess.base import Candidate, GuessError
from tpfc.controllers.problem import Problem

STEPS_PER_EDGE = 5
GOAL_BIAS = 0.15
MAX_HITCH = 1.2  # rad: trailer hitch angles stay below this (no jack-knifing)
SAMPLES_PER_NODE = 5  # the sample budget is this many draws per node of the node budget


def _clear(problem: Problem, X: np.ndarray, max_barrier: float) -> np.ndarray:
    """Batch validity of states (..., n): clear of every ellipsoid, inside the state limits."""
    ok = ~problem.barrier_exceeds(X, max_barrier)
    for lim in problem.cost.limits:
        ok &= lim.level(np.moveaxis(X, -1, 0)) < 1.0
    for i, j in problem.model.hitches:
        ok &= np.abs(X[..., i] - X[..., j]) < MAX_HITCH
    return ok


def kinodynamic_rrt(
    problem: Problem, *, seed: int = 0, max_barrier: float = 1.0, reverse: bool = False, max_nodes: int = 2000
) -> Candidate:
    """The RRT's branch to the goal, resampled onto N steps; GuessError when the budget runs out."""
    rng = np.random.default_rng(seed)
    n, m = problem.model.nx, problem.model.nu
    x0, goal = problem.x0, problem.cost.goal
    lo, hi = np.minimum(x0[:2], goal[:2]) - 1.5, np.maximum(x0[:2], goal[:2]) + 1.5
    speeds = [problem.u_upper[0], problem.u_lower[0]] if reverse else [problem.u_upper[0]]
    steer = np.linspace(problem.u_lower[1], problem.u_upper[1], 7)
    fan = np.column_stack([np.repeat(speeds, len(steer)), np.tile(steer, len(speeds))])
    nodes, parent, edge_u = np.zeros((max_nodes, n)), np.full(max_nodes, -1), np.zeros((max_nodes, m))
    nodes[0], count = x0, 1
    radius = max(problem.goal_tolerance, 0.25)
    gear = "forward and reversing" if reverse else "forward"
    for _ in range(SAMPLES_PER_NODE * max_nodes):
        target = goal[:2] if rng.random() < GOAL_BIAS else rng.uniform(lo, hi)
        near = int(np.argmin(np.sum((nodes[:count, :2] - target) ** 2, axis=1)))
        path = [np.tile(nodes[near], (len(fan), 1))]
        for _ in range(STEPS_PER_EDGE):
            path.append(problem.step(path[-1], fan))
        ok = _clear(problem, np.stack(path[1:]), max_barrier).all(axis=0)
        if not ok.any():
            continue
        best = int(np.argmin(np.where(ok, np.sum((path[-1][:, :2] - target) ** 2, axis=1), np.inf)))
        nodes[count], parent[count], edge_u[count] = path[-1][best], near, fan[best]
        count += 1
        if np.linalg.norm(nodes[count - 1, :2] - goal[:2]) < radius:
            xs, us = _trace(problem, parent, edge_u, count - 1)
            x, u = resample(problem, xs, us)
            return Candidate.of(
                problem, x, u, label=f"RRT ({gear}, seed {seed})", arrives=len(us) <= problem.N
            )
        if count == max_nodes:
            break
    raise GuessError(
        f"RRT ({gear}, seed {seed}): no path within {max_nodes} nodes and "
        f"{SAMPLES_PER_NODE * max_nodes} samples ({count} nodes added) keeping barriers below {max_barrier:g}"
    )


def _trace(
    problem: Problem, parent: np.ndarray, edge_u: np.ndarray, leaf: int
) -> tuple[np.ndarray, np.ndarray]:
    """Re-integrate the branch from the root to `leaf` step by step: (x (T+1, n), u (T, m))."""
    chain = []
    while leaf > 0:
        chain.append(edge_u[leaf])
        leaf = parent[leaf]
    controls = np.repeat(np.array(chain[::-1]), STEPS_PER_EDGE, axis=0)
    xs = [problem.x0]
    for u in controls:
        xs.append(problem.step(xs[-1][None], u[None])[0])
    return np.array(xs), controls


def resample(problem: Problem, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stretch or pad a guess of T steps onto the planner's N steps."""
    N, T = problem.N, len(us)
    if T <= N:
        pad = N - T
        return np.vstack([xs, np.tile(xs[-1], (pad, 1))]), np.vstack([us, np.zeros((pad, us.shape[1]))])
    s = np.linspace(0, T, N + 1)
    x = np.column_stack([np.interp(s, np.arange(T + 1), xs[:, i]) for i in range(xs.shape[1])])
    u = problem.clip(us[np.minimum(s[:-1].astype(int), T - 1)] * T / N)
    return x, u
