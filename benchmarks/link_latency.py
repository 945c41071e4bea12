"""The MAVLink link's cost: control-loop latency and lockstep episode wall time vs in-process.

Run: python benchmarks/link_latency.py [--scenarios car,trailers,quadrotor] [--eps 0.05] [--repeats 2]
                                      [--json F]
For each scenario, in one run of this script: the episode over MAVLink (`tpfc run`: vehicle and
companion processes, lockstep, loopback) and the same episode in this process (policy and
PyBullet plant, no link). Latency is measured at the vehicle, from sending a state to receiving
the control stamped for it; episode wall time is arming → last step on the link and the
`run_episodes` call in process. The best of the repeats of each is reported.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.physics import SinglePhysics
from tpfc.app.runtime.jsonio import write_json


def linked(name: str, eps: float, out: Path) -> dict[str, float]:
    cmd = [
        sys.executable,
        "-m",
        "tpfc.app.cli",
        "run",
        name,
        "--eps",
        str(eps),
        "--gcs",
        "none",
        "--out",
        str(out),
    ]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, timeout=1800)
    total = time.perf_counter() - start
    rec = json.loads((out / "episode-000.json").read_text())
    return {
        "episode_s": rec["wall_time_s"],
        "total_s": total,
        "latency_median_ms": rec["latency_median_s"] * 1e3,
        "latency_p99_ms": rec["latency_p99_s"] * 1e3,
        "steps": rec["steps"],
    }


def in_process(name: str, eps: float) -> dict[str, float]:
    start = time.perf_counter()
    sc = load_scenario(name)
    policy = planned_policy(sc, "tpfc-active", scenario_guess(sc))
    plant = SinglePhysics(sc, eps, 0)
    t0 = time.perf_counter()
    run_episodes(sc.problem, policy, plant, [0])
    end = time.perf_counter()
    return {"episode_s": end - t0, "total_s": end - start}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenarios", default="car,trailers,quadrotor")
    parser.add_argument("--eps", type=float, default=0.05)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", type=Path, help="write the table here")
    args = parser.parse_args()
    table = {}
    print(
        f"{'scenario':10s} {'steps':>5s} {'latency median':>15s} {'p99':>8s} {'episode link':>13s} "
        f"{'in-process':>11s} {'ratio':>6s} {'command link':>13s} {'in-process':>11s}"
    )
    for name in args.scenarios.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            runs = [linked(name, args.eps, Path(tmp) / str(i)) for i in range(args.repeats)]
        link = min(runs, key=lambda r: r["episode_s"])
        local = min((in_process(name, args.eps) for _ in range(args.repeats)), key=lambda r: r["episode_s"])
        ratio = link["episode_s"] / local["episode_s"]
        print(
            f"{name:10s} {link['steps']:5d} {link['latency_median_ms']:12.2f} ms "
            f"{link['latency_p99_ms']:5.2f} ms {link['episode_s']:11.2f} s {local['episode_s']:9.2f} s "
            f"{ratio:5.2f}x {min(r['total_s'] for r in runs):11.2f} s {local['total_s']:9.2f} s"
        )
        table[name] = {
            "steps": link["steps"],
            "latency_median_ms": link["latency_median_ms"],
            "latency_p99_ms": link["latency_p99_ms"],
            "episode_link_s": link["episode_s"],
            "episode_in_process_s": local["episode_s"],
            "ratio": ratio,
            "command_link_s": min(r["total_s"] for r in runs),
            "command_in_process_s": local["total_s"],
        }
    if args.json is not None:
        write_json(args.json, {"eps": args.eps, "repeats": args.repeats, "scenarios": table}, indent=1)


if __name__ == "__main__":
    main()
