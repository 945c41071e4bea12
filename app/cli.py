"""`tpfc`: the command line of DESIGN.md (scenarios, plan, mc, bench)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from app.methods import METHODS, make_policy, scenario_guess
from app.model_plant import ModelPlant
from app.plots import plot_run
from app.runner import run_episodes, summarize
from app.scenarios import ScenarioError, bundled_names, load_scenario
from controllers.guess import GuessError
from controllers.planner import PlanningError


def _write_json(path: Path | None, payload: dict[str, object]) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(payload, indent=1, default=_jsonable))
    tmp.replace(path)  # atomic: an interrupted run never leaves half a file


def _jsonable(obj: object) -> object:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def cmd_scenarios(args: argparse.Namespace) -> None:
    for name in bundled_names():
        sc = load_scenario(name)
        print(f"{name:16s} {sc.spec.model.name:10s} N={sc.spec.problem.N:<4d} {sc.spec.description}")


def cmd_plan(args: argparse.Namespace) -> None:
    sc = load_scenario(args.scenario)
    guess = scenario_guess(sc)
    policy = make_policy(sc, "tpfc", guess)
    policy.plan(sc.problem.x0)
    plan, gains = policy.nominal, policy.gains
    print(
        f"{sc.name}: {plan.status}, cost {plan.cost:.6g}, {plan.iterations} iterations, "
        f"solve {plan.solve_time_s:.3f} s, gains {policy.gain_time_s * 1e3:.1f} ms, "
        f"guess {guess.time_s:.2f} s"
    )
    _write_json(
        args.json,
        {
            "scenario": sc.name,
            "status": plan.status,
            "cost": plan.cost,
            "solve_time_s": plan.solve_time_s,
            "iterations": plan.iterations,
            "gain_time_s": policy.gain_time_s,
            "guess_time_s": guess.time_s,
            "state_names": list(sc.problem.model.state_names),
            "control_names": list(sc.problem.model.control_names),
            "x": plan.x,
            "u": plan.u,
            "K": gains.K,
            "G0": gains.G[0],
        },
    )
    if args.plot:
        plot_run(sc.problem, sc.summary_meshes(), plan.x, plan.u, args.plot, title=f"{sc.name}: nominal")


def cmd_mc(args: argparse.Namespace) -> None:
    sc = load_scenario(args.scenario)
    policy = make_policy(sc, args.method, scenario_guess(sc))
    start = time.perf_counter()
    policy.plan(sc.problem.x0)
    plant = ModelPlant(sc.problem, args.eps, args.seed)
    batch = run_episodes(sc.problem, policy, plant, range(args.runs), progress=sys.stderr.isatty())
    summary = {"scenario": sc.name, "seed": args.seed, "nominal_cost": policy.nominal.cost}
    summary |= summarize(args.method, args.eps, batch, time.perf_counter() - start)
    print(
        f"{sc.name} {args.method} eps={args.eps} runs={args.runs} seed={args.seed}: "
        f"cost mean {summary['cost_mean']:.6g} median {summary['cost_median']:.6g} "
        f"std {summary['cost_std']:.4g} (nominal {policy.nominal.cost:.6g}); "
        f"collision rate {summary['collision_rate']:.3f}, goal rate {summary['goal_rate']:.3f}, "
        f"replans/episode {summary['replans_mean']:.2f}, diverged {summary['diverged_rate']:.3f}, "
        f"{summary['wall_time_s']:.2f} s"
    )
    _write_json(args.json, summary)
    if args.plot:
        nom = policy.nominal
        title = f"{sc.name}: {args.method}, ε = {args.eps}"
        plot_run(sc.problem, sc.summary_meshes(), nom.x, nom.u, args.plot, batch.x, batch.u, title)


def cmd_run(args: argparse.Namespace) -> None:
    from app.physics_plant import SinglePhysics

    sc = load_scenario(args.scenario)
    policy = make_policy(sc, args.method, scenario_guess(sc))
    start = time.perf_counter()
    policy.plan(sc.problem.x0)
    plant = (
        SinglePhysics(sc, args.eps, args.seed)
        if args.plant == "physics"
        else ModelPlant(sc.problem, args.eps, args.seed)
    )
    batch = run_episodes(sc.problem, policy, plant, [0], progress=sys.stderr.isatty())
    summary = {"scenario": sc.name, "seed": args.seed, "nominal_cost": policy.nominal.cost}
    summary |= summarize(args.method, args.eps, batch, time.perf_counter() - start)
    summary |= {
        "plant": args.plant,
        "reached_goal": bool(batch.reached[0]),
        "collisions": int(batch.collided[0]),
        "replans": int(batch.replans[0]),
        "final_state": batch.x[0, -1],
        "goal_distance_m": float(sc.problem.goal_distance(batch.x[0, -1])),
    }
    print(
        f"{sc.name} {args.method} on {args.plant}, eps={args.eps} seed={args.seed}: "
        f"cost {summary['cost_mean']:.6g} "
        f"(nominal {policy.nominal.cost:.6g}); reached goal {summary['reached_goal']} "
        f"({summary['goal_distance_m']:.3f} m off), collision {bool(summary['collisions'])}, "
        f"replans {summary['replans']}, {summary['wall_time_s']:.2f} s"
    )
    _write_json(args.json, summary)
    args.out.mkdir(parents=True, exist_ok=True)
    nom = policy.nominal
    title = f"{sc.name}: {args.method} on {args.plant}, ε = {args.eps}"
    plot_run(sc.problem, sc.summary_meshes(), nom.x, nom.u, args.out / "run.png", batch.x, batch.u, title)
    _write_json(args.out / "run.json", summary | {"x": batch.x[0], "u": batch.u[0]})


def cmd_sweep(args: argparse.Namespace) -> None:
    from app.figures import fingerprint, write_figures
    from app.sweep import parse_grid, sweep

    sc = load_scenario(args.scenario)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    grid = parse_grid(args.eps)
    start = time.perf_counter()
    try:
        progress = sys.stderr.isatty()
        store = sweep(
            args.scenario,
            methods,
            grid,
            args.runs,
            args.store,
            args.seed,
            args.workers,
            args.cluster,
            progress,
        )
    except KeyboardInterrupt:
        from app.store import Store

        done = Store(args.store).count()
        print(
            f"tpfc: interrupted; {done} episodes are stored in {args.store}: rerun to resume", file=sys.stderr
        )
        raise
    print(
        f"{sc.name}: {store.count()} episodes in {args.store} ({time.perf_counter() - start:.1f} s this run)"
    )
    print(f"{'method':12s} {'eps':>6s} {'runs':>5s} {'cost mean':>12s} {'median':>12s} {'std':>10s} "
          f"{'collision':>9s} {'goal':>6s} {'replans':>8s}")  # fmt: skip
    for method, eps, runs, mean, median, std, coll, goal, replans in store.table(sc.name):
        print(f"{method:12s} {eps:6.3f} {runs:5d} {mean:12.6g} {median:12.6g} {std:10.4g} {coll:9.3f} "
              f"{goal:6.3f} {replans:8.2f}")  # fmt: skip
    if "nmpc" in methods:
        small = float(np.median([e for e in grid if e > 0]))
        low = fingerprint(store, sc.name, max_eps=small)
        for method, (_, _, slope) in fingerprint(store, sc.name).items():
            print(f"|J_{method} − J_nmpc| ~ ε^{slope:.2f} (all ε), ε^{low[method][2]:.2f} (ε ≤ {small:g})")
    if args.plots:
        for path in write_figures(store, sc, args.plots):
            print(f"wrote {path}")
    store.close()


def cmd_bench(args: argparse.Namespace) -> None:
    from app.bench import bench

    result = bench(load_scenario(args.scenario), args.methods.split(","), args.runs, args.eps, args.seed)
    _write_json(args.json, result)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tpfc", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scenarios", help="list the bundled scenarios")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("plan", help="solve the nominal and its gains once")
    s.add_argument("scenario", help="bundled name (see `tpfc scenarios`) or a TOML path")
    s.add_argument("--json", type=Path, help="write the plan (x, u, K, G0) here")
    s.add_argument("--plot", type=Path, help="write a PNG of the path and controls here")
    s.set_defaults(func=cmd_plan)

    s = sub.add_parser("mc", help="Monte Carlo episodes on the noisy model")
    s.add_argument("scenario")
    s.add_argument("--method", choices=METHODS, default="tpfc")
    s.add_argument("--eps", type=float, required=True, help="noise level ε")
    s.add_argument("--runs", type=int, required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", type=Path)
    s.add_argument("--plot", type=Path, help="PNG of nominal and closed-loop paths")
    s.set_defaults(func=cmd_mc)

    s = sub.add_parser("run", help="one closed-loop episode (physics or model plant)")
    s.add_argument("scenario")
    s.add_argument("--plant", choices=("model", "physics"), default="physics")
    s.add_argument(
        "--link",
        choices=("none",),
        default="none",
        help="none: policy and plant in one process (the MAVLink link is not built yet)",
    )
    s.add_argument(
        "--method",
        choices=METHODS,
        default="tpfc-active",
        help="default tpfc-active: the paper's gains ignore saturated controls (README)",
    )
    s.add_argument("--eps", type=float, default=0.0)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", type=Path)
    s.add_argument("--out", type=Path, default=Path("out"), help="directory for run.png and run.json")
    s.set_defaults(func=cmd_run)

    s = sub.add_parser("sweep", help="methods × noise grid × runs into a resumable SQLite store")
    s.add_argument("scenario")
    s.add_argument("--methods", required=True, help=f"comma list of {', '.join(METHODS)}")
    s.add_argument("--eps", required=True, help="LO:HI:STEP (inclusive) or a comma list")
    s.add_argument("--runs", type=int, required=True)
    s.add_argument("--store", type=Path, required=True, help="SQLite file; rerunning resumes it")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--workers", type=int, help="processes (default: one per core)")
    s.add_argument("--cluster", help="Dask scheduler address, e.g. tcp://127.0.0.1:8786")
    s.add_argument("--plots", type=Path, help="directory for the figures (PNG and PDF)")
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("bench", help="time planning, gains and online control per method")
    s.add_argument("scenario")
    s.add_argument("--methods", default="tpfc,tpfc-active,tlqr,ilqg,nmpc")
    s.add_argument("--runs", type=int, default=20, help="model episodes per method for the mean cost")
    s.add_argument("--eps", type=float, default=0.05)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", type=Path)
    s.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if getattr(args, "runs", 1) < 1:
        print("tpfc: error: --runs must be at least 1", file=sys.stderr)
        return 2
    handled: tuple[type[Exception], ...] = (
        ScenarioError,
        PlanningError,
        GuessError,
        ValueError,
        OSError,
    )
    func: Callable[[argparse.Namespace], None] = args.func
    try:
        func(args)
    except handled as err:
        print(f"tpfc: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("tpfc: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
