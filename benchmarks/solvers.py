"""The planner's solvers against Ipopt, measured as ratios in one run: what picks the default.

Run: python benchmarks/solvers.py [--scenarios car-paper,quadrotor,...] [--repeats 5] [--json F]

Per scenario and solver (`controllers.backends.SOLVERS`): the cold plan from the scenario's guess
(the nominal every method starts from), repeated with the solvers interleaved, and warm re-solves
from states one noisy step (ε = 0.05) off Ipopt's nominal at eight times, warm from it (what an
NMPC step and a replan do); reported are the cost against Ipopt's from the same guess, iterations,
and the median CPU time of this process (steadier than wall time on a shared machine; the wall
time ratio beside it) as a ratio to Ipopt's.

The rule (controllers/backends.py keeps its outcome as DEFAULT_SOLVER): of the solvers whose cold
plan reaches Ipopt's optimum from the same guess on car-paper (relative cost ≤ 1e-4) in at most
half Ipopt's time, the one that re-solves warm fastest; if none plans that fast, Ipopt stays.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.scenarios import load_scenario
from tpfc.controllers.backends import SOLVERS
from tpfc.controllers.planner import Plan, Planner, PlanningError

SAME_OPTIMUM, SPEEDUP = 1e-4, 2.0
REFERENCE, DECIDING = "ipopt", "car-paper"
Timing = tuple[Plan | None, float, float]  # plan (None: failed), CPU s, wall s


@dataclasses.dataclass(frozen=True)
class Row:
    """One backend on one scenario; ratios are to Ipopt's medians in the same run."""

    status: str
    cost: float | None
    relative_cost: float | None
    iterations: int | None
    cpu_s: float
    wall_s: float
    time_ratio: float
    wall_ratio: float
    warm_iterations: float | None
    warm_failures: int
    warm_time_ratio: float


def timed(solve: Callable[[], Plan]) -> Timing:
    cpu, wall = time.process_time(), time.perf_counter()
    try:
        plan: Plan | None = solve()
    except PlanningError:
        plan = None
    return plan, time.process_time() - cpu, time.perf_counter() - wall


def median(timings: list[Timing], wall: bool = False) -> float:
    return float(np.median([t[2] if wall else t[1] for t in timings]))


def bench_scenario(name: str, repeats: int) -> dict[str, Row]:
    """Every backend's cold plan and warm re-solves on one scenario."""
    sc = load_scenario(name)
    pb, guess = sc.problem, scenario_guess(sc)
    planners = {s: Planner(pb, s) for s in SOLVERS}
    for planner in planners.values():
        planner.build()
    cold: dict[str, list[Timing]] = {s: [] for s in SOLVERS}
    for r in range(repeats):  # interleaved, the order rotating: load drifts hit every backend alike
        for s in SOLVERS[r % len(SOLVERS) :] + SOLVERS[: r % len(SOLVERS)]:
            cold[s].append(timed(lambda s=s: planners[s].solve(pb.x0, guess=(guess.x, guess.u))))
    reference = cold[REFERENCE][0][0]
    if reference is None:
        raise SystemExit(f"{name}: Ipopt fails from the guess; nothing to compare with")
    times = np.linspace(1, pb.N - 2, 8).astype(int)
    noise = 0.05 * np.sqrt(pb.model.dt) * np.random.default_rng(0).standard_normal((len(times), pb.model.nx))
    warm: dict[str, list[Timing]] = {s: [] for s in SOLVERS}
    for t, w in zip(times, noise, strict=True):
        for s in SOLVERS:
            x = reference.x[t] + w
            warm[s].append(timed(lambda s=s, t=int(t), x=x: planners[s].solve(x, t0=t, warm=reference)))
    rows = {}
    for s in SOLVERS:
        plan = cold[s][0][0]
        solved = [p for p, _, _ in warm[s] if p is not None]
        rows[s] = Row(
            status=plan.status if plan else "failed",
            cost=plan.cost if plan else None,
            relative_cost=(plan.cost - reference.cost) / reference.cost if plan else None,
            iterations=plan.iterations if plan else None,
            cpu_s=median(cold[s]),
            wall_s=median(cold[s], wall=True),
            time_ratio=median(cold[s]) / median(cold[REFERENCE]),
            wall_ratio=median(cold[s], wall=True) / median(cold[REFERENCE], wall=True),
            warm_iterations=float(np.mean([p.iterations for p in solved])) if solved else None,
            warm_failures=len(warm[s]) - len(solved),
            warm_time_ratio=median(warm[s]) / median(warm[REFERENCE]),
        )
    return rows


def default_solver(results: dict[str, dict[str, Row]]) -> tuple[str, str]:
    """The rule of the module docstring applied to the deciding scenario: (solver, why)."""
    rows = results[DECIDING]
    fast = {
        s: r
        for s, r in rows.items()
        if r.relative_cost is not None
        and abs(r.relative_cost) <= SAME_OPTIMUM
        and r.time_ratio <= 1 / SPEEDUP
    }
    if fast:
        s, r = min(fast.items(), key=lambda item: item[1].warm_time_ratio)
        return s, (
            f"{s} plans to Ipopt's optimum on {DECIDING} in {r.time_ratio:.2f}x its time and re-solves warm "
            f"in {r.warm_time_ratio:.2f}x, the fastest of {', '.join(fast)}"
        )
    why = "; ".join(
        f"{s}: relative cost {relative(r)}, time {r.time_ratio:.2f}x"
        for s, r in rows.items()
        if s != REFERENCE
    )
    return REFERENCE, f"none reaches Ipopt's optimum on {DECIDING} in half its time ({why})"


def relative(r: Row) -> str:
    return "—" if r.relative_cost is None else f"{r.relative_cost:+.1e}"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenarios", default="car-paper,trailers-paper,quadrotor,car,trailers")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    names = args.scenarios.split(",")
    if DECIDING not in names:
        names.insert(0, DECIDING)
    results = {name: bench_scenario(name, args.repeats) for name in names}
    print(
        f"{'scenario':15s} {'solver':12s} {'status':16s} {'rel. cost':>10s} {'its':>5s} {'CPU s':>7s} "
        f"{'x Ipopt':>8s} {'wall x':>7s} {'warm its':>9s} {'warm x':>7s}"
    )
    for name, rows in results.items():
        for s, r in rows.items():
            warm_its = "—" if r.warm_iterations is None else f"{r.warm_iterations:.1f}"
            print(
                f"{name:15s} {s:12s} {r.status:16.16s} {relative(r):>10s} {r.iterations!s:>5s} "
                f"{r.cpu_s:7.3f} {r.time_ratio:7.2f}x {r.wall_ratio:6.2f}x {warm_its:>9s} "
                f"{r.warm_time_ratio:6.2f}x"
            )
    solver, why = default_solver(results)
    print(f"default solver: {solver} — {why}")
    if args.json:
        table = {n: {s: dataclasses.asdict(r) for s, r in rows.items()} for n, rows in results.items()}
        args.json.write_text(json.dumps({"results": table, "default": solver, "why": why}, indent=1))


if __name__ == "__main__":
    main()
