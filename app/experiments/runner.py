"""The closed-loop episode runner: any policy on any plant, one batch of episodes.

It knows nothing about which controller it runs. Per episode it records the incurred cost
(the same stage and terminal cost the planner minimises, on the controls the plant actually
applied: the physics plant adds actuator noise and saturates),
whether a guarded point entered an obstacle, whether the goal was reached at the end, and
whether the state stopped being finite (a diverged episode: its cost is NaN, and the statistics
rank it as the worst cost, never dropping it — see `statistics`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from tpfc.app.experiments.statistics import summary
from tpfc.controllers.policy import BatchPlant, Policy
from tpfc.controllers.problem import Problem


@dataclass(frozen=True)
class Episodes:
    """Outcomes of a batch: trajectories x (M, N+1, n), controls u (M, N, m), per-episode arrays."""

    indices: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: np.ndarray
    collided: np.ndarray
    reached: np.ndarray
    diverged: np.ndarray
    replans: np.ndarray
    online_s: float  # wall time spent inside policy.act


def run_episodes(
    problem: Problem,
    policy: Policy,
    plant: BatchPlant,
    episodes: Sequence[int],
    progress: bool = False,
) -> Episodes:
    """Run the episodes with these indices in lockstep; `policy.plan` must have run already."""
    N, M = problem.N, len(episodes)
    X = np.empty((M, N + 1, problem.model.nx))
    U = np.empty((M, N, problem.model.nu))
    X[:, 0] = plant.reset(episodes)
    policy.start(M)
    online = 0.0
    for t in tqdm(range(N), desc=policy.name, disable=not progress, leave=False):
        start = time.perf_counter()
        command = policy.act(t, X[:, t])
        online += time.perf_counter() - start
        X[:, t + 1] = plant.step(command)
        U[:, t] = plant.applied
    replans = policy.stats().replans
    return evaluate(problem, X, U, plant.collided(np.nan_to_num(X, nan=np.inf)), replans, episodes, online)


def evaluate(
    problem: Problem,
    X: np.ndarray,
    U: np.ndarray,
    collided: np.ndarray,
    replans: np.ndarray,
    episodes: Sequence[int],
    online_s: float,
) -> Episodes:
    """Costs, goal and divergence of recorded trajectories (from this runner or a MAVLink vehicle)."""
    N = problem.N
    diverged = ~np.all(np.isfinite(X), axis=(1, 2))
    with np.errstate(all="ignore"):  # diverged rows hold NaN/inf; they are masked below
        cost = problem.trajectory_cost(np.nan_to_num(X), U)
    cost[diverged] = np.nan
    return Episodes(
        indices=np.asarray(episodes),
        x=X,
        u=U,
        cost=cost,
        collided=np.asarray(collided, dtype=bool),
        reached=(problem.goal_distance(X[:, N]) < problem.goal_tolerance) & ~diverged,
        diverged=diverged,
        replans=np.asarray(replans),
        online_s=online_s,
    )


def summarize(method: str, eps: float, batch: Episodes, wall_time_s: float) -> dict[str, object]:
    """The `mc` JSON summary (docs/commands.md): robust statistics over every episode, the lost ones
    ranking worst; `costs` per episode (None where the cost is not finite)."""
    stats = summary(batch.cost, batch.collided, batch.reached, batch.diverged, batch.replans)
    return (
        {"method": method, "eps": eps}
        | stats
        | {
            "wall_time_s": wall_time_s,
            "costs": [float(c) if np.isfinite(c) else None for c in batch.cost],
        }
    )


def describe(s: dict[str, Any]) -> str:
    """One line of an `mc` summary: which statistic each number is, with its interval."""

    def ci(key: str, fmt: str = ".3f") -> str:
        lo, hi = s[f"{key}_ci"]
        return f"{s[key]:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"

    return (
        f"cost median {ci('cost_median', '.6g')} (95 % bootstrap), cost mean {s['cost_mean']:.6g} "
        f"(std {s['cost_std']:.4g}; {s['cost_mean_excluded']} non-finite left out), trimmed mean "
        f"{s['cost_trimmed_mean']:.6g} ({s['cost_trimmed_excluded']} trimmed); collision rate "
        f"{ci('collision_rate')}, goal rate {ci('goal_rate')}, diverged {ci('diverged_rate')} "
        f"(Wilson 95 %); replans/episode {s['replans_mean']:.2f}"
    )
