"""`tpfc sweep` and `tpfc bench`: the noise sweeps into a store, and Table I."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from tpfc.app.cli.common import (
    no_replan_option,
    plant_option,
    scenario_of,
    solver_option,
    write_json_to,
)
from tpfc.app.domain.methods import METHODS


def cmd_sweep(args: argparse.Namespace) -> None:
    from tpfc.app.domain.scenarios import load_scenario
    from tpfc.app.experiments.query import Selection
    from tpfc.app.experiments.report import print_report, report
    from tpfc.app.experiments.store import stored_name
    from tpfc.app.experiments.sweep import nominal_collides, parse_grid, sweep
    from tpfc.app.graphics.figures import write_figures

    sc = load_scenario(args.scenario)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    grid = parse_grid(args.eps)
    start = time.perf_counter()
    try:
        progress = sys.stderr.isatty()
        store = sweep(
            args.scenario,
            methods=methods,
            grid=grid,
            runs=args.runs,
            store_path=args.store,
            seed=args.seed,
            workers=args.workers,
            cluster=args.cluster,
            progress=progress,
            replan=not args.no_replan,
            noise=args.noise,
            plant=args.plant,
            tol=args.tol,
        )
    except KeyboardInterrupt:
        from tpfc.app.experiments.store import Store

        done = Store(args.store).count()
        print(
            f"tpfc: interrupted; {done} episodes are stored in {args.store}: rerun to resume", file=sys.stderr
        )
        raise
    print(
        f"{sc.name}: {store.count()} episodes in {args.store} ({time.perf_counter() - start:.1f} s this run)"
    )
    labels = [stored_name(m, not args.no_replan) for m in methods]
    selection = Selection(grid, args.seed, args.runs, not nominal_collides(store, args.scenario, labels))
    rep = report(store, sc.name, methods, replan=not args.no_replan, selection=selection)
    print_report(rep)
    sweep_args = {"seed": args.seed, "runs": args.runs, "eps_grid": grid}
    write_json_to(args.json, rep.to_json() | sweep_args)
    if args.plots:
        drawn = (None, replace(selection, runs=None)) if args.plot_stored else (labels, selection)
        for path in write_figures(store, sc, args.plots, methods=drawn[0], selection=drawn[1]):
            print(f"wrote {path}")
    store.close()


def cmd_bench(args: argparse.Namespace) -> None:
    from tpfc.app.experiments.bench import bench

    sc, methods = scenario_of(args), args.methods.split(",")
    result = bench(
        sc,
        methods,
        runs=args.runs,
        eps=args.eps,
        seed=args.seed,
        replan=not args.no_replan,
        plant=args.plant,
    )
    write_json_to(args.json, result.to_json())


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add this module's subcommands to the `tpfc` parser."""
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
    s.add_argument(
        "--plot-stored",
        action="store_true",
        help="the figures draw every method the store holds for the scenario, each over all its "
        "episodes at the grid and seed, not only --methods over the first --runs (a store filled "
        "by sweeps of different --runs, e.g. NMPC at fewer episodes than T-PFC)",
    )
    s.add_argument("--json", type=Path, help="write the table and the fingerprint's slopes here")
    s.add_argument(
        "--noise",
        choices=("antithetic", "independent"),  # experiments.sweep.NOISES, without importing it here
        help="antithetic: episodes 2k, 2k+1 draw ω and −ω (the mean gaps lose their odd terms; "
        "--runs even); independent: a stream per episode, as mc (default: antithetic on the model, "
        "independent on the physics plant, which has no antithetic draws)",
    )
    s.add_argument(
        "--tol",
        type=float,
        help="the tolerance of every solve of the sweep — the nominal, the replans, NMPC's steps — "
        "instead of the scenario's [solver] tol (default: the planner's 1e-8); the fingerprint's "
        "smallest-noise sweeps use 1e-11, since their gaps approach the solves' own accuracy. A "
        "store holds one tolerance; the JSON's floor is |J(tol) − J(tol/1000)| of the nominal",
    )
    plant_option(s)
    no_replan_option(s)
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("bench", help="time planning, gains and online control per method")
    s.add_argument("scenario")
    solver_option(s)
    s.add_argument("--methods", default="tpfc,tpfc-active,tlqr,ilqg,nmpc")
    s.add_argument("--runs", type=int, default=20, help="episodes per method for the cost statistics")
    s.add_argument("--eps", type=float, default=0.05)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", type=Path)
    no_replan_option(s)
    plant_option(s)
    s.set_defaults(func=cmd_bench)
