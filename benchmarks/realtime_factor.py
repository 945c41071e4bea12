"""Real-time factor of each vehicle in PyBullet DIRECT mode: simulated seconds per wall second.

Run: python benchmarks/realtime_factor.py [--repeats 3] [--json F]
Each vehicle replays its scenario's nominal controls for the whole horizon (N control periods
at the world's substep rate, contact checks included); the best of the repeats is reported, in
wall time and in this process's CPU time (steadier than wall time on a shared machine), with the
mean number of contact points the vehicle holds at the end of a period (each point is a few rows
in Bullet's solver, which is most of a ground vehicle's step).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pybullet as p

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.plants.physics import physics_specs
from tpfc.app.runtime.jsonio import write_json
from tpfc.physics.plant import PhysicsPlant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", type=Path, help="write the table here")
    args = parser.parse_args()
    vehicles = {}
    header = f"{'scenario':10s} {'sim s':>7s} {'wall s':>7s} {'real-time factor':>17s}"
    print(f"{header} {'CPU':>6s} {'contacts':>9s}")
    for name in ("car", "trailers", "quadrotor"):
        sc = load_scenario(name)
        policy = planned_policy(sc, "tpfc", scenario_guess(sc))
        plant = PhysicsPlant(*physics_specs(sc))
        wall = cpu = float("inf")
        for _ in range(args.repeats):
            plant.reset(0)
            start, start_cpu = time.perf_counter(), time.process_time()
            for u in policy.nominal.u:
                plant.step(u)
            wall, cpu = min(wall, time.perf_counter() - start), min(cpu, time.process_time() - start_cpu)
        contacts = mean_contacts(plant, policy.nominal.u)
        print(
            f"{name:10s} {plant.sim_time:7.1f} {wall:7.3f} {plant.sim_time / wall:16.0f}x "
            f"{plant.sim_time / cpu:5.0f}x {contacts:9.1f}"
        )
        vehicles[name] = {
            "sim_s": plant.sim_time,
            "wall_s": wall,
            "cpu_s": cpu,
            "realtime_factor_wall": plant.sim_time / wall,
            "realtime_factor_cpu": plant.sim_time / cpu,
            "contacts": contacts,
        }
    if args.json is not None:
        write_json(args.json, {"repeats": args.repeats, "vehicles": vehicles}, indent=1)


def mean_contacts(plant: PhysicsPlant, controls: np.ndarray) -> float:
    """Contact points of the vehicle after each control period of one more (untimed) replay."""
    plant.reset(0)
    assert plant.vehicle is not None
    counts = []
    for u in controls:
        plant.step(u)
        counts.append(len(p.getContactPoints(plant.vehicle.body, physicsClientId=plant.client)))
    return float(np.mean(counts))


if __name__ == "__main__":
    main()
