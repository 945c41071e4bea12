"""Replans off the control path, measured: what a replan costs in NMPC steps and how close it comes
to a re-solve from scratch, whether a worker thread keeps the feedback free while it solves, and
how long the companion's states wait for their controls with and without replans.

Run: python benchmarks/replan_latency.py [--json FILE] [--runs 20] [--skip-link] [--link-seeds 0,1]

1. `replan_cost`: per paper system (car-paper at ε = 0.1, trailers-paper at 0.05, quadrotor at
   0.2: where replans happen), NMPC's online time per step over its first NMPC_EPISODES episodes
   (`tpfc bench`'s `online_per_step_s` is episode 0's; one episode's time moves with the
   machine's load) and, per replanning method, the replans of a Monte Carlo batch (seed 0):
   their mean time with their gains (`replan_mean_s`), that in NMPC steps, their iterations, and
   the mean relative cost gap to a cold re-solve at tolerance 1e-10 from the same state and primal
   start (`replanning.cost_gaps`).
2. `candidates`: cheaper ways to replan, on car-paper's replans of tpfc-active: the warm Ipopt
   solve (the default), uncapped, the cold backend from the first-order start, and 1, 2 or 4 SQP
   steps of nmpc-rti's machinery (HPIPM) from it; mean time, mean and largest cost gap, and the
   share of replans within 1e-3 of the re-solve. `moved`: the default's replans split by how far
   the re-solved path leaves the warm start's (the largest distance of their first model points,
   the one the goal tolerance is measured on): beyond the scenario's goal tolerance the optimum is
   another manoeuvre than the one the warm start holds (backing out of a barrier, passing an
   obstacle on its other side); their count, mean time, in NMPC steps, and share of the time.
3. `feedback_step`: a feedback step of the policy on the main thread (median, p99, max) alone and
   while a worker thread solves replans back to back (`app.runtime.replan_worker`).
4. `link`: `tpfc run car --eps 0.3 --gcs none` per seed, in lockstep and in real time, with the
   scenario's replans and without (a copy of it whose threshold, 100, the largest allowed, never
   fires): the vehicle's state → control latency (median, p99, max over every step), replans,
   late replans (real time: taken over after their step), stale controls dropped, the goal reached.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from replan_fallback import Start, recorded_starts  # a sibling script's recorder of replan starts

from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.app.runtime.jsonio import write_json
from tpfc.app.runtime.replan_worker import ReplanWorker
from tpfc.controllers.planner import Plan, Planner, PlanningError
from tpfc.controllers.problem import Problem
from tpfc.controllers.replanning import Replanning, cost_gaps
from tpfc.controllers.rti import SQPStep

SYSTEMS = {"car-paper": 0.1, "trailers-paper": 0.05, "quadrotor": 0.2}
METHODS = ("tpfc", "tpfc-active", "tlqr")
TIGHT = 1e-10  # the re-solve a replan is compared with
NMPC_EPISODES = 3  # NMPC's time per step is averaged over this many episodes


def tight_planner(policy: Replanning) -> Planner:
    planner = Planner(policy.problem, policy.planner.solver, tol=TIGHT)
    planner.build()
    return planner


def replan_cost(name: str, eps: float, runs: int) -> dict[str, object]:
    sc = load_scenario(name)
    pb, guess = sc.problem, scenario_guess(sc)
    nmpc = planned_policy(sc, "nmpc", guess)
    episodes = range(NMPC_EPISODES)
    step_s = run_episodes(pb, nmpc, ModelPlant(pb, eps, 0), episodes).online_s / (pb.N * len(episodes))
    methods = {}
    for method in METHODS:
        policy = planned_policy(sc, method, guess)
        assert isinstance(policy, Replanning)
        policy.recording = True
        run_episodes(pb, policy, ModelPlant(pb, eps, 0), range(runs))
        stats, records = policy.stats(), policy.records
        its, times = np.array([r.iterations for r in records]), np.array([r.time_s for r in records])
        gaps = cost_gaps(records, tight_planner(policy)) if records else np.zeros(0)
        mean_s, median_s = stats.replan_mean_s, float(np.median(times)) if times.size else None
        methods[method] = {
            "eps": eps,
            "nmpc_step_s": step_s,
            "replans": int(stats.replans.sum()),
            "failures": int(stats.replan_failures.sum()),
            "replan_mean_s": mean_s,
            "in_nmpc_steps": mean_s / step_s if mean_s is not None else None,
            "replan_median_s": median_s,
            "median_in_nmpc_steps": median_s / step_s if median_s is not None else None,
            "iterations_median": float(np.median(its)) if its.size else None,
            "iterations_max": int(its.max()) if its.size else None,
            "cost_gap_mean": float(np.nanmean(gaps)) if gaps.size else None,
        }
        print(f"{name} {method}: {methods[method]}", flush=True)
    return {"eps": eps, "runs": runs, "nmpc_step_s": step_s, "methods": methods}


def tail_cost(pb: Problem, plan: Plan, t0: int) -> float:
    """The tail problem's objective of a plan from t0 (an SQP iterate's `cost` counts every stage)."""
    return float(pb.stage_costs(plan.x[: pb.N], plan.u)[t0:].sum() + pb.terminal_costs(plan.x[pb.N :])[0])


def path_distance(pb: Problem, a: Plan, b: Plan, t0: int) -> float:
    """The largest distance between two plans' first model points from t0 on."""
    point = next(iter(pb.model.points.values())).map(pb.N + 1 - t0)
    return float(np.max(np.linalg.norm(np.asarray(point(a.x[t0:].T) - point(b.x[t0:].T)), axis=0)))


def split_by_move(
    pb: Problem, starts: list[Start], resolved: list[Plan], times: list[float], step_s: float
) -> dict[str, dict[str, float | None]]:
    """The replans' times split by whether the re-solve leaves the warm start by more than the
    goal tolerance (module docstring, `moved`)."""
    moved = np.array(
        [path_distance(pb, p, s[2], s[1]) > pb.goal_tolerance for s, p in zip(starts, resolved, strict=True)]
    )
    t = np.array(times)
    out = {}
    for label, part in (("another manoeuvre", moved), ("the warm start's manoeuvre", ~moved)):
        mean_s = float(t[part].mean()) if part.any() else None
        out[label] = {
            "replans": int(part.sum()),
            "mean_s": mean_s,
            "in_nmpc_steps": mean_s / step_s if mean_s is not None else None,
            "time_share": float(t[part].sum() / t.sum()) if t.size else None,
        }
    return out


def candidates(runs: int, step_s: float) -> dict[str, dict[str, dict[str, float | None]]]:
    policy, starts = recorded_starts("car-paper", "tpfc-active", runs, SYSTEMS["car-paper"])
    pb, planner = policy.problem, policy.planner
    del planner.solve  # the recorder's wrapper: its own solves are not replans
    tight = tight_planner(policy)
    resolved = [tight.solve(x, t0=t0, guess=(warm.x, warm.u)) for x, t0, warm in starts]
    best = [plan.cost for plan in resolved]
    uncapped = Planner(pb, planner.solver, warm_max_iter=planner.max_iter)
    uncapped.build()
    sqp = SQPStep(planner.transcription)

    def steps(k: int) -> Callable[[Start], Plan]:
        def run(start: Start) -> Plan:
            x, t0, plan = start
            for _ in range(k):
                plan = sqp.step(plan, x, t0)
            return plan

        return run

    ways: dict[str, Callable[[Start], Plan]] = {
        "warm (default)": lambda s: planner.solve(s[0], t0=s[1], warm=s[2]),
        "warm, uncapped": lambda s: uncapped.solve(s[0], t0=s[1], warm=s[2]),
        "cold from the first-order start": lambda s: planner.solve(s[0], t0=s[1], guess=(s[2].x, s[2].u)),
        **{f"{k} SQP step{'s' if k > 1 else ''} (HPIPM)": steps(k) for k in (1, 2, 4)},
    }
    out: dict[str, dict[str, float | None]] = {}
    default_times: list[float] = []
    for way, solve in ways.items():
        times, gaps = [], []
        for start, cost in zip(starts, best, strict=True):
            began = time.perf_counter()
            try:
                plan = solve(start)
            except PlanningError:
                times.append(time.perf_counter() - began)
                gaps.append(np.inf)
                continue
            times.append(time.perf_counter() - began)
            gaps.append(abs(tail_cost(pb, plan, start[1]) - cost) / abs(cost))
        g = np.array(gaps)
        if way == "warm (default)":
            default_times = times
        out[way] = {
            "replans": len(starts),
            "mean_s": float(np.mean(times)),
            "gap_mean": float(np.mean(g)),
            "gap_max": float(np.max(g)),
            "within_1e-3": float(np.mean(g <= 1e-3)),
        }
    return {"ways": out, "moved": split_by_move(pb, starts, resolved, default_times, step_s)}


def feedback_step(seconds: float = 2.0) -> dict[str, dict[str, float]]:
    sc = load_scenario("car-paper")
    policy = planned_policy(sc, "tpfc-active", scenario_guess(sc))
    assert isinstance(policy, Replanning)
    nom, pb = policy.nominal, sc.problem
    x = nom.x[24] + np.array([-0.25, 0.12, 0.15, 0.0])  # a replan of 100+ iterations

    def feedback(until: float) -> np.ndarray:
        policy.start(1)
        policy.rule = dataclasses.replace(policy.rule, threshold=0.0)
        times, t = [], 0
        while time.perf_counter() < until:
            began = time.perf_counter()
            policy.act(t % pb.N, nom.x[t % pb.N][None])
            times.append(time.perf_counter() - began)
            t += 1
            time.sleep(0.0005)
        return np.array(times)

    alone = feedback(time.perf_counter() + seconds)
    worker, stop, solves = ReplanWorker(waits=False), threading.Event(), [0]

    def solve_until_stopped() -> None:
        while not stop.is_set():
            policy.planner.solve(x, t0=24, warm=nom)
            solves[0] += 1

    worker.submit(solve_until_stopped)
    time.sleep(0.05)
    beside = feedback(time.perf_counter() + seconds)
    stop.set()
    worker.close()
    out: dict[str, dict[str, float]] = {}
    for label, t in (("alone", alone), ("beside a solving worker", beside)):
        out[label] = {"steps": t.size, "median_s": float(np.median(t)), "p99_s": float(np.percentile(t, 99))}
        out[label] |= {"max_s": float(t.max()), "solves_meanwhile": solves[0] if t is beside else 0}
    return out


def without_replans(name: str, folder: Path) -> Path:
    """A copy of a bundled scenario whose replanning threshold never fires (mesh paths made absolute)."""
    path = load_scenario(name).path
    text = re.sub(r'"(\.\./[^"]+)"', lambda m: f'"{(path.parent / m.group(1)).resolve()}"', path.read_text())
    text = re.sub(r"(?ms)^\[replan\].*?(?=^\[|\Z)", "", text) + "\n[replan]\nthreshold = 100.0\n"
    copy = folder / f"{name}.toml"
    copy.write_text(text)
    return copy


def link_episode(scenario: str, *, eps: float, seed: int, realtime: bool, out: Path) -> dict[str, object]:
    summary = out / "run-summary.json"
    cmd = [sys.executable, "-m", "tpfc.app.cli", "run", scenario, "--eps", str(eps), "--seed", str(seed),
           "--gcs", "none", "--out", str(out), "--json", str(summary)]  # fmt: skip
    cmd += ["--realtime"] if realtime else []
    subprocess.run(cmd, check=True, capture_output=True, timeout=900)
    vehicle = json.loads(next(out.glob("episode-*.json")).read_text())
    companion = json.loads(next(out.glob("companion-*.json")).read_text())
    return {
        "latencies_s": vehicle["latencies_s"],
        "replans": companion["replans"],
        "late": companion.get("replans_late", 0),
        "stale": vehicle["dropped"]["companion"].get("stale_control", 0),
        "reached_goal": json.loads(summary.read_text())["reached_goal"],
    }


def link(seeds: list[int], eps: float) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scenarios = {"replans": "car", "no replans": str(without_replans("car", folder))}
        for mode, realtime in (("lockstep", False), ("real time", True)):
            for kind, scenario in scenarios.items():
                runs = [
                    link_episode(
                        scenario, eps=eps, seed=s, realtime=realtime, out=folder / f"{mode}-{kind}-{s}"
                    )
                    for s in seeds
                ]
                lat = np.concatenate([np.asarray(r["latencies_s"]) for r in runs])
                out[f"{mode}, {kind}"] = {
                    "episodes": len(runs),
                    "latency_median_ms": float(np.median(lat)) * 1e3,
                    "latency_p99_ms": float(np.percentile(lat, 99)) * 1e3,
                    "latency_max_ms": float(lat.max()) * 1e3,
                    "replans": sum(int(str(r["replans"])) for r in runs),
                    "late": sum(int(str(r["late"])) for r in runs),
                    "stale_controls": sum(int(str(r["stale"])) for r in runs),
                    "reached_goal": sum(bool(r["reached_goal"]) for r in runs),
                }
                print(f"link {mode}, {kind}: {out[f'{mode}, {kind}']}", flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=20, help="Monte Carlo episodes per method")
    parser.add_argument("--link-seeds", default="0,1")
    parser.add_argument("--link-eps", type=float, default=0.3)
    parser.add_argument("--skip-link", action="store_true", help="leave out the `tpfc run` episodes")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result: dict[str, object] = {"date": datetime.date.today().isoformat(), "runs": args.runs}
    result["replan_cost"] = costs = {name: replan_cost(name, eps, args.runs) for name, eps in SYSTEMS.items()}
    step_s = costs["car-paper"]["nmpc_step_s"]
    assert isinstance(step_s, float)
    found = candidates(args.runs, step_s)
    result["candidates"], result["moved"] = found["ways"], found["moved"]
    for way, row in {**found["ways"], **found["moved"]}.items():
        print(f"candidate {way}: {row}", flush=True)
    result["feedback_step"] = feedback = feedback_step()
    print(f"feedback step: {feedback}", flush=True)
    if not args.skip_link:
        result["link"] = link([int(s) for s in args.link_seeds.split(",")], args.link_eps)
    if args.json is not None:
        write_json(args.json, result, indent=1)


if __name__ == "__main__":
    main()
