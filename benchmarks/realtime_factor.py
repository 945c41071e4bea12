"""Real-time factor of each vehicle in PyBullet DIRECT mode: simulated seconds per wall second.

Run: python benchmarks/realtime_factor.py [--repeats 3]
Each vehicle replays its scenario's nominal controls for the whole horizon (N control periods
at 240 Hz substeps, contact checks included); the best of the repeats is reported.
"""

from __future__ import annotations

import argparse
import time

from tpfc.app.experiments.physics_plant import physics_specs
from tpfc.app.guessing import scenario_guess
from tpfc.app.methods import make_policy
from tpfc.app.scenarios import load_scenario
from tpfc.physics.plant import PhysicsPlant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'scenario':10s} {'sim s':>7s} {'wall s':>7s} {'real-time factor':>17s}")
    for name in ("car", "trailers", "quadrotor"):
        sc = load_scenario(name)
        policy = make_policy(sc, "tpfc", scenario_guess(sc))
        policy.plan(sc.problem.x0)
        plant = PhysicsPlant(*physics_specs(sc))
        best = float("inf")
        for _ in range(args.repeats):
            plant.reset(0)
            start = time.perf_counter()
            for u in policy.nominal.u:
                plant.step(u)
            best = min(best, time.perf_counter() - start)
        print(f"{name:10s} {plant.sim_time:7.1f} {best:7.3f} {plant.sim_time / best:16.0f}x")


if __name__ == "__main__":
    main()
