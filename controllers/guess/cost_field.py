"""The ground vehicles' initial guess: the cheapest path through the problem's own cost field.

At full speed a path's stage cost is a function of position alone — goal tracking, barriers and
the speed's control cost, per metre driven — so the cheapest path under that density (Dijkstra on
a 16-connected grid) is the homotopy class the optimal nominal most likely lies in, found in tens
of milliseconds. The path leaves the start along its heading (forward or reversing) and reaches
the goal along the goal heading (driving in or backing in), over an approach long enough for a
towed train to straighten. Every combination is a candidate, ranked by the problem's cost of the
trajectory that drives it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from tpfc.controllers.guess.base import Candidate, GuessError
from tpfc.controllers.problem import Problem

NEIGHBOURS = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2))  # 16-connected
PATH_STATES = ("x", "y", "theta", "phi")  # what the path sets; the rest follow the model
SMOOTHING = 5  # moving-average window (steps) over the grid's corners
MAX_EXPONENT = 50.0  # barriers are capped at e^50 per point, deep inside a soft obstacle


@dataclass(frozen=True, kw_only=True)
class CostField:
    """A grid over the start–goal box with the cost per metre of driving through each cell."""

    lo: np.ndarray
    h: float
    shape: tuple[int, int]
    density: np.ndarray  # (cells,) cost per metre at full speed
    blocked: np.ndarray  # (cells,) inside an obstacle's solid

    @cached_property
    def points(self) -> np.ndarray:
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        return self.lo + self.h * np.column_stack([ix.ravel(), iy.ravel()])

    def index(self, p: np.ndarray) -> int:
        i = np.clip(np.round((p - self.lo) / self.h).astype(int), 0, np.array(self.shape) - 1)
        return int(i[0] * self.shape[1] + i[1])

    @cached_property
    def graph(self) -> sp.csr_array:
        """Edges both ways between free cells, weighted by length × mean density."""
        nx, ny = self.shape
        idx = np.arange(nx * ny).reshape(nx, ny)
        rows, cols, weights = [], [], []
        for dx, dy in NEIGHBOURS:
            a = idx[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)].ravel()
            b = a + dx * ny + dy
            ok = ~(self.blocked[a] | self.blocked[b])
            rows.append(a[ok])
            cols.append(b[ok])
            weights.append(self.h * np.hypot(dx, dy) * 0.5 * (self.density[a[ok]] + self.density[b[ok]]))
        a, b, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
        return sp.csr_array((np.r_[w, w], (np.r_[a, b], np.r_[b, a])), (nx * ny,) * 2)


def cost_field(problem: Problem, cells: int, pad: float = 2.0) -> CostField:
    """The stage cost per metre at full speed on a grid of about `cells` along its longer side; the
    barriers of every guarded point are charged at the first point (a train follows its car)."""
    p0, pg = problem.x0[:2], problem.cost.goal[:2]
    pad = max(pad, 0.25 * float(np.linalg.norm(pg - p0)))
    lo, hi = np.minimum(p0, pg) - pad, np.maximum(p0, pg) + pad
    h = float(np.max(hi - lo)) / cells
    shape = (int(np.ceil((hi[0] - lo[0]) / h)) + 1, int(np.ceil((hi[1] - lo[1]) / h)) + 1)
    field = CostField(lo=lo, h=h, shape=shape, density=np.zeros(0), blocked=np.zeros(0, dtype=bool))
    P, cost = field.points, problem.cost
    e = P - pg
    density = np.sum((e @ cost.W_x[:2, :2]) * e, axis=1) + cost.W_u[0, 0] * problem.u_upper[0] ** 2
    blocked = np.zeros(len(P), dtype=bool)
    for b in cost.barriers:
        d = P - b.ellipsoid.center
        level = np.sum((d @ b.ellipsoid.shape) * d, axis=1)
        density += b.gamma * np.exp(np.minimum(b.rho * (1.0 - level), MAX_EXPONENT))
        blocked |= b.collides(P)
    return replace(field, density=density / (problem.u_upper[0] * problem.model.dt), blocked=blocked)


def steering_max(problem: Problem) -> float:
    """The steering angle a guess may use: inside the soft limit, if the scenario sets one."""
    iph = problem.model.state_names.index("phi")
    return min((0.95 * lim.upper for lim in problem.cost.limits if lim.index == iph), default=0.7)


def _heading(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


def drive(problem: Problem, waypoints: np.ndarray, gears: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """The trajectory (x (N+1, n), u (N, m)) that drives a polyline at full speed, each segment in
    its gear (+1 forward, −1 reversing), and then waits at its end; heading from the tangent,
    steering from the curvature, the other states (trailer angles) integrated by the model. The
    flag says whether full speed gets there within the horizon (else the guess goes faster)."""
    model, N, dt = problem.model, problem.N, problem.model.dt
    ix, iy, ith, iph = (model.state_names.index(s) for s in PATH_STATES)
    seg = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    steps = int(np.ceil(s[-1] / (problem.u_upper[0] * dt)))
    T = int(np.clip(steps, 1, N))
    st = np.linspace(0.0, s[-1], T + 1)
    pos = np.column_stack([np.interp(st, s, waypoints[:, i]) for i in range(2)])
    gear = gears[np.clip(np.searchsorted(s, 0.5 * (st[1:] + st[:-1])) - 1, 0, len(gears) - 1)]
    if T > SMOOTHING:
        kernel = np.ones(SMOOTHING) / SMOOTHING
        padded = np.pad(pos, ((SMOOTHING // 2, SMOOTHING // 2), (0, 0)), mode="edge")
        pos[1:-1] = np.column_stack([np.convolve(padded[:, i], kernel, "valid") for i in range(2)])[1:-1]
    d = np.diff(pos, axis=0)
    theta = np.unwrap(np.r_[problem.x0[ith], np.arctan2(gear * d[:, 1], gear * d[:, 0])])
    ds = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
    phi_max = steering_max(problem)
    phi = np.clip(np.arctan(model.params["L"] * gear * np.diff(theta) / ds), -phi_max, phi_max)
    x = np.tile(problem.x0, (N + 1, 1))
    u = np.zeros((N, model.nu))
    x[1 : T + 1, ix], x[1 : T + 1, iy], x[1 : T + 1, ith] = pos[1:, 0], pos[1:, 1], theta[1:]
    x[1 : T + 1, iph] = phi
    u[:T, 0], u[:T, 1] = gear * ds / dt, np.diff(x[: T + 1, iph]) / dt
    u = problem.clip(u)
    x[T + 1 :] = x[T]
    rest = [i for i in range(model.nx) if i not in (ix, iy, ith, iph)]
    if rest:
        z = _follower(problem, rest)(problem.x0[rest], x[:-1, [ix, iy, ith, iph]].T, u.T)
        x[1:, rest] = np.asarray(z).T
    return x, u, steps <= N


def _follower(problem: Problem, rest: list[int]) -> ca.Function:
    """`(z_0, path states (4, N), u (m, N)) -> z_1..z_N`: the states the path does not set (trailer
    angles), integrated by the model along the path in one call."""
    model = problem.model
    z, p, u = ca.SX.sym("z", len(rest)), ca.SX.sym("p", len(PATH_STATES)), ca.SX.sym("u", model.nu)
    x = ca.SX.zeros(model.nx)
    for k, name in enumerate(PATH_STATES):
        x[model.state_names.index(name)] = p[k]
    for k, i in enumerate(rest):
        x[i] = z[k]
    step = ca.Function("follow", [z, p, u], [problem.F(x, u)[rest]])
    return step.mapaccum(problem.N)


def path_candidates(problem: Problem, cells: int = 100, pad: float = 2.0) -> list[Candidate]:
    """Every departure gear × arrival gear × approach length, cheapest first; GuessError when the
    grid holds no path from start to goal."""
    model = problem.model
    if model.point_dim != 2 or not set(PATH_STATES) <= set(model.state_names) or "L" not in model.params:
        raise GuessError(f"cost-field path: model {model.name} is not a planar car-like vehicle")
    field = cost_field(problem, cells, pad)
    ith = model.state_names.index("theta")
    p0, pg = problem.x0[:2], problem.cost.goal[:2]
    turn = model.params["L"] / np.tan(steering_max(problem))
    goal_points = problem.point_positions(problem.cost.goal[None])
    train = max(float(np.linalg.norm(p[0] - pg)) for p in goal_points.values())
    out = []
    for approach in sorted({turn, turn + 1.5 * train}):
        for arrive in (1, -1):
            a = pg - arrive * approach * _heading(problem.cost.goal[ith])
            if field.blocked[field.index(a)]:
                continue
            cost_to_go, pred = dijkstra(field.graph, indices=field.index(a), return_predecessors=True)
            for depart in (1, -1):
                ways = [p0 + depart * r * _heading(problem.x0[ith]) for r in (turn, 0.5 * turn)]
                free = [w for w in ways if not field.blocked[field.index(w)]]
                if not free or not np.isfinite(cost_to_go[field.index(free[0])]):
                    continue
                b, node = free[0], field.index(free[0])
                chain = [node]
                while pred[chain[-1]] >= 0:
                    chain.append(int(pred[chain[-1]]))
                way = np.vstack([p0, b, field.points[chain[1:-1]], a, pg])
                gears = np.r_[depart, np.ones(len(way) - 3), arrive].astype(float)
                x, u, arrives = drive(problem, way, gears)
                label = f"path (depart {'forward' if depart > 0 else 'reversing'}, arrive "
                label += f"{'forward' if arrive > 0 else 'reversing'}, approach {approach:.1f} m)"
                out.append(Candidate.of(problem, x, u, label=label, arrives=arrives))
    if not out:
        raise GuessError(
            f"cost-field path: no path from start to goal on a {field.shape[0]}×{field.shape[1]} grid"
        )
    return sorted(out, key=lambda c: c.proxy)
