"""Initial guesses for the planner: a kinodynamic RRT for ground vehicles, a detour line in 3-D.

Ipopt converges to a local optimum; with barrier costs the basin depends on which side of each
obstacle the guess passes. The RRT (as in the paper) picks a homotopy class that avoids the
obstacles; the guess is then resampled onto the planner's N steps.
"""

from __future__ import annotations

import numpy as np

from tpfc.controllers.problem import Problem

RRT_STEPS_PER_EDGE = 5
RRT_GOAL_BIAS = 0.15
MAX_HITCH = 1.2  # rad: the RRT keeps trailer hitch angles below this (no jack-knifing)


class GuessError(RuntimeError):
    """No initial guess could be built (for example, the RRT found no path)."""


def initial_guess(
    problem: Problem, seed: int = 0, max_barrier: float = 1.0, max_nodes: int = 10_000, reverse: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(x (N+1, n), u (N, m)) to start Ipopt from; the RRT keeps every barrier ≤ max_barrier.

    Driving forward gives the natural homotopy; reversing is allowed when forward fails, or from
    the start with `reverse` (a car with trailers that must back out of its start)."""
    if problem.model.point_dim != 2:
        return detour_line(problem)
    if not reverse:
        try:
            return resample(problem, *kinodynamic_rrt(problem, seed, max_barrier, False, max_nodes))
        except GuessError:
            pass
    return resample(problem, *kinodynamic_rrt(problem, seed, max_barrier, True, max_nodes))


def _clear(problem: Problem, X: np.ndarray, max_barrier: float) -> np.ndarray:
    """Batch validity of states (..., n): clear of every ellipsoid, inside the state bounds."""
    ok = ~problem.barrier_exceeds(X, max_barrier)
    for lim in problem.cost.limits:
        ok &= lim.level(np.moveaxis(X, -1, 0)) < 1.0
    for i, j in problem.model.hitches:
        ok &= np.abs(X[..., i] - X[..., j]) < MAX_HITCH
    return ok


def kinodynamic_rrt(
    problem: Problem,
    seed: int = 0,
    max_barrier: float = 1.0,
    reverse: bool = True,
    max_nodes: int = 10_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Goal-biased RRT whose edges integrate the model under a fan of full-speed controls."""
    rng = np.random.default_rng(seed)
    n, m = problem.model.nx, problem.model.nu
    x0, goal = problem.x0, problem.cost.goal
    lo = np.minimum(x0[:2], goal[:2]) - 1.5
    hi = np.maximum(x0[:2], goal[:2]) + 1.5
    speeds = [problem.u_upper[0], problem.u_lower[0]] if reverse else [problem.u_upper[0]]
    steer = np.linspace(problem.u_lower[1], problem.u_upper[1], 7)
    fan = np.column_stack([np.repeat(speeds, len(steer)), np.tile(steer, len(speeds))])
    nodes = np.zeros((max_nodes, n))
    parent = np.full(max_nodes, -1)
    edge_u = np.zeros((max_nodes, m))
    nodes[0], count = x0, 1
    radius = max(problem.goal_tolerance, 0.25)
    while count < max_nodes:
        target = goal[:2] if rng.random() < RRT_GOAL_BIAS else rng.uniform(lo, hi)
        near = int(np.argmin(np.sum((nodes[:count, :2] - target) ** 2, axis=1)))
        path = [np.tile(nodes[near], (len(fan), 1))]
        for _ in range(RRT_STEPS_PER_EDGE):
            path.append(problem.step(path[-1], fan))
        X = path[-1]
        ok = _clear(problem, np.stack(path[1:]), max_barrier).all(axis=0)
        if not ok.any():
            continue
        dist = np.where(ok, np.sum((X[:, :2] - target) ** 2, axis=1), np.inf)
        best = int(np.argmin(dist))
        nodes[count], parent[count], edge_u[count] = X[best], near, fan[best]
        count += 1
        if np.linalg.norm(X[best, :2] - goal[:2]) < radius:
            return _trace(problem, nodes, parent, edge_u, count - 1)
    raise GuessError(
        f"RRT found no path to the goal in {max_nodes} nodes keeping barriers below {max_barrier}; "
        "a larger [guess] max_barrier lets it pass closer to the obstacles"
    )


def _trace(
    problem: Problem, nodes: np.ndarray, parent: np.ndarray, edge_u: np.ndarray, leaf: int
) -> tuple[np.ndarray, np.ndarray]:
    """Re-integrate the branch from the root to `leaf` step by step: (x (T+1, n), u (T, m))."""
    chain = []
    while leaf > 0:
        chain.append(edge_u[leaf])
        leaf = parent[leaf]
    controls = np.repeat(np.array(chain[::-1]), RRT_STEPS_PER_EDGE, axis=0)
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
        side /= np.linalg.norm(side)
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
