"""Replans' warm solves with and without the planner's cold fallback (`controllers.planner`).

Run: python benchmarks/replan_fallback.py [--scenarios car-paper,trailers-paper]
     [--methods tpfc,tpfc-active,tlqr] [--runs 20] [--eps 0.05] [--repeats 3]

Per scenario and method: a Monte Carlo batch (the bench's noise, seed 0) records the warm start of
every replan; each is then solved again warm without an iteration cap and with the default cap
(`WARM_MAX_ITER`, then cold from the same primal). Reported per replan: the iterations of each
(warm, or warm + cold), the mean CPU time of this process (best of the repeats, steadier than wall
time on a shared machine) and whether both reach the same optimum.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.planner import Plan, Planner
from tpfc.controllers.replanning import Replanning

Start = tuple[np.ndarray, int, Plan]  # measured state, replanning time, warm start


def recorded_starts(scenario: str, method: str, runs: int, eps: float) -> tuple[Replanning, list[Start]]:
    """The planned policy and the warm starts of its replans in one batch."""
    sc = load_scenario(scenario)
    policy = planned_policy(sc, method, scenario_guess(sc))
    assert isinstance(policy, Replanning)
    starts: list[Start] = []
    solve = policy.planner.solve

    def recording(
        x: np.ndarray,
        t0: int = 0,
        guess: tuple[np.ndarray, np.ndarray] | None = None,
        warm: Plan | None = None,
    ) -> Plan:
        if warm is not None:
            starts.append((x.copy(), t0, warm))
        return solve(x, t0=t0, guess=guess, warm=warm)

    policy.planner.solve = recording  # type: ignore[method-assign]
    run_episodes(sc.problem, policy, ModelPlant(sc.problem, eps, 0), range(runs))
    return policy, starts


def timed(planner: Planner, starts: list[Start], repeats: int) -> tuple[list[int], float, list[float]]:
    """Iterations per start, the mean best-of-repeats CPU seconds, and the costs."""
    iterations, cpu, costs = [], 0.0, []
    for x, t0, warm in starts:
        best = np.inf
        for _ in range(repeats):
            start = time.process_time()
            plan = planner.solve(x, t0=t0, warm=warm)
            best = min(best, time.process_time() - start)
        iterations.append(plan.iterations)
        costs.append(plan.cost)
        cpu += best
    return iterations, cpu / max(len(starts), 1), costs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenarios", default="car-paper,trailers-paper")
    parser.add_argument("--methods", default="tpfc,tpfc-active,tlqr")
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--eps", type=float, default=0.05)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for scenario in args.scenarios.split(","):
        for method in args.methods.split(","):
            policy, starts = recorded_starts(scenario, method, args.runs, args.eps)
            solver = policy.planner.solver
            uncapped = Planner(policy.problem, solver, warm_max_iter=policy.planner.max_iter)
            capped = Planner(policy.problem, solver)
            (its_u, cpu_u, cost_u), (its_c, cpu_c, cost_c) = (
                timed(p, starts, args.repeats) for p in (uncapped, capped)
            )
            same = np.allclose(cost_u, cost_c, rtol=1e-6)
            print(
                f"{scenario} {method}: {len(starts)} replans; uncapped {cpu_u * 1e3:.1f} ms, "
                f"{np.mean(its_u) if its_u else 0:.1f} its {its_u}; capped at {capped.warm_max_iter} "
                f"{cpu_c * 1e3:.1f} ms, {np.mean(its_c) if its_c else 0:.1f} its {its_c}; same optima: {same}"
            )


if __name__ == "__main__":
    main()
