"""Episode time of a Monte Carlo batch on the model, without replanning: the runner's own cost.

Run: python benchmarks/montecarlo_speed.py [--scenarios car-paper,...] [--runs 100] [--repeats 5]
Plans each scenario once (tpfc-active), then times `run_episodes` on `--runs` model episodes at
ε = 0.05 with the replanning threshold at 0, so that what is measured is the feedback law, the
batched model step with its noise, and the scoring (costs, collisions, goal) of the whole batch.
Reports the best and the median of the repeats in wall and CPU time (CPU time is steadier on a
shared machine), and the best wall time per batched step and per episode-step.
"""

from __future__ import annotations

import argparse
import statistics
import time

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.replanning import Replanning, ReplanRule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenarios", default="car-paper,trailers-paper,quadrotor")
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--eps", type=float, default=0.05)
    args = parser.parse_args()
    print(f"{args.runs} episodes, ε = {args.eps}, no replanning; best / median of {args.repeats}")
    print(
        f"{'scenario':15s} {'N':>4s} {'wall s':>15s} {'cpu s':>15s} {'µs/step':>8s} {'µs/episode-step':>16s}"
    )
    for name in args.scenarios.split(","):
        sc = load_scenario(name)
        pb = sc.problem
        policy = planned_policy(sc, "tpfc-active", scenario_guess(sc))
        assert isinstance(policy, Replanning)
        policy.rule = ReplanRule(threshold=0.0)
        walls, cpus = [], []
        for _ in range(args.repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            run_episodes(pb, policy, ModelPlant(pb, args.eps, seed=0), range(args.runs))
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
        best = min(walls)
        print(
            f"{name:15s} {pb.N:4d} {best:7.3f} {statistics.median(walls):7.3f} "
            f"{min(cpus):7.3f} {statistics.median(cpus):7.3f} {best / pb.N * 1e6:8.0f} "
            f"{best / (pb.N * args.runs) * 1e6:16.2f}"
        )


if __name__ == "__main__":
    main()
