"""`tpfc`: the command line of DESIGN.md (scenarios, plan, mc, run, sim, control, sweep, bench)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from tpfc.app.jsonio import write_json
from tpfc.app.methods import METHODS

if TYPE_CHECKING:
    import numpy as np

    from tpfc.app.guessing import Guess
    from tpfc.app.scenarios import Scenario

# Commands import what they use when they run: `tpfc control` must print its port at once.

GCS_DEFAULT = "udpout:127.0.0.1:14550"  # PX4 SITL's ground-station port


def _write_json(path: Path | None, payload: dict[str, object]) -> None:
    if path is not None:
        write_json(path, payload, indent=1)


def cmd_scenarios(args: argparse.Namespace) -> None:
    from tpfc.app.scenarios import bundled_names, load_scenario

    for name in bundled_names():
        sc = load_scenario(name)
        print(f"{name:16s} {sc.spec.model.name:10s} N={sc.spec.problem.N:<4d} {sc.spec.description}")


def _scenario(args: argparse.Namespace) -> Scenario:
    """The command's scenario, planned by `--solver` where given."""
    from tpfc.app.scenarios import load_scenario, with_solver

    sc = load_scenario(args.scenario)
    return sc if getattr(args, "solver", None) is None else with_solver(sc, args.solver)


def _warn_missed_goal(sc: Scenario, x: np.ndarray, guess: Guess | None = None) -> None:
    """One line on stderr when the nominal ends outside the goal tolerance (every episode will miss)."""
    from tpfc.app.guessing import missed_goal

    warning = missed_goal(sc.problem, x, guess)
    if warning is not None:
        print(f"tpfc: warning: {warning}", file=sys.stderr)


def cmd_plan(args: argparse.Namespace) -> None:
    from tpfc.app.api import plan as plan_nominal
    from tpfc.app.report.plots import plot_run

    nominal = plan_nominal(_scenario(args))
    sc, plan, gains, guess = nominal.scenario, nominal.plan, nominal.gains, nominal.guess
    indefinite = nominal.indefinite_nodes
    print(
        f"{sc.name}: {plan.status} ({nominal.solver}), cost {plan.cost:.6g}, {plan.iterations} iterations, "
        f"solve {plan.solve_time_s:.3f} s, gains {nominal.gain_time_s * 1e3:.1f} ms, "
        f"guess {guess.time_s:.3f} s ({guess.label}); S_t indefinite at "
        + ", ".join(f"{len(nodes)} nodes ({variant})" for variant, nodes in indefinite.items())
    )
    _warn_missed_goal(sc, plan.x, guess)
    _write_json(
        args.json,
        {
            "scenario": sc.name,
            "status": plan.status,
            "solver": nominal.solver,
            "cost": plan.cost,
            "solve_time_s": plan.solve_time_s,
            "guess_time_s": guess.time_s,
            "guess": {"label": guess.label, "solves": guess.solves},
            "iterations": plan.iterations,
            "gain_time_s": nominal.gain_time_s,
            "reaches_goal": nominal.reaches_goal,
            "goal_distance_m": float(sc.problem.goal_distance(plan.x[-1])),
            "state_names": list(sc.problem.model.state_names),
            "control_names": list(sc.problem.model.control_names),
            "x": plan.x,
            "u": plan.u,
            "K": gains.K,
            "G0": gains.G[0],
            "indefinite_nodes": indefinite,
        },
    )
    if args.plot:
        plot_run(sc.problem, sc.summary_meshes(), plan.x, plan.u, args.plot, title=f"{sc.name}: nominal")


def _with_null_count(payload: dict[str, object]) -> dict[str, object]:
    """The payload and how many of its values are not finite (written as null by the strict writer)."""
    from tpfc.app.jsonio import strict

    return payload | {"non_finite_nulled": strict(payload)[1]}


def cmd_mc(args: argparse.Namespace) -> None:
    from tpfc.app.api import monte_carlo
    from tpfc.app.experiments.runner import describe
    from tpfc.app.report.plots import plot_run

    sc = _scenario(args)
    progress = sys.stderr.isatty()
    mc = monte_carlo(sc, args.method, args.eps, args.runs, args.seed, progress, not args.no_replan)
    s, nom = mc.summary, mc.nominal
    _warn_missed_goal(sc, nom.x)
    print(
        f"{sc.name} {args.method} eps={args.eps} runs={args.runs} seed={args.seed}"
        f"{' no replanning' if args.no_replan else ''}: {describe(s)}; "
        f"nominal {nom.cost:.6g}, {s['wall_time_s']:.2f} s"
    )
    _write_json(args.json, _with_null_count(s))
    if args.plot:
        title = f"{sc.name}: {args.method}, ε = {args.eps}"
        plot_run(
            sc.problem, sc.summary_meshes(), nom.x, nom.u, args.plot, mc.episodes.x, mc.episodes.u, title
        )


def cmd_run(args: argparse.Namespace) -> None:
    from tpfc.app.limits import check_options
    from tpfc.app.report.plots import plot_run

    check_options({"eps": args.eps, "seed": args.seed})
    sc = _scenario(args)
    if args.link == "mavlink":
        from tpfc.app.mavlink.run import run_linked_episode
        from tpfc.app.mavlink.shutdown import interruptible

        if args.plant != "physics":
            raise ValueError("--link mavlink drives the physics plant; use --link none for the model plant")
        if args.video is not None:
            raise ValueError("--video films the episode in this process: add --link none")
        with interruptible():  # SIGTERM too stops both processes the way Ctrl-C does
            run = run_linked_episode(
                sc,
                args.method,
                args.eps,
                args.seed,
                args.out,
                args.gcs,
                not args.realtime,
                args.signing_key,
                solver=args.solver,
            )
    else:
        from tpfc.app.api import run_episode

        progress = sys.stderr.isatty()
        run = run_episode(sc, args.method, args.plant, args.eps, args.seed, progress, args.video)
    summary = run.summary()
    _warn_missed_goal(sc, run.nominal.x)
    if args.video is not None:
        print(f"video: {args.video}")
    print(
        f"{sc.name} {args.method} on {args.plant} (link {args.link}), eps={args.eps} seed={args.seed}: "
        f"cost {summary['cost_mean']:.6g} "
        f"(nominal {run.nominal.cost:.6g}); reached goal {summary['reached_goal']} "
        f"({summary['goal_distance_m']:.3f} m off), collision {bool(summary['collisions'])}, "
        f"replans {summary['replans']}, {summary['wall_time_s']:.2f} s"
    )
    link = run.link_stats
    if link is not None and link.latency_median_s is not None and link.latency_p99_s is not None:
        from tpfc.app.mavlink.sessions import newest

        print(
            f"link: state → control latency median {link.latency_median_s * 1e3:.2f} ms, "
            f"p99 {link.latency_p99_s * 1e3:.2f} ms; dropped {link.dropped}; "
            f"log {newest(args.out, 'vehicle', '.tlog')}"
        )
    _write_json(args.json, summary)
    args.out.mkdir(parents=True, exist_ok=True)
    title = f"{sc.name}: {args.method} on {args.plant} ({args.link}), ε = {args.eps}"
    ep = run.episode
    plot_run(
        sc.problem, sc.summary_meshes(), run.nominal.x, run.nominal.u, args.out / "run.png", ep.x, ep.u, title
    )
    _write_json(args.out / "run.json", summary | {"x": ep.x[0], "u": ep.u[0]})


def cmd_sim(args: argparse.Namespace) -> None:
    from tpfc.app.mavlink.serve import serve_vehicle

    serve_vehicle(args)


def cmd_control(args: argparse.Namespace) -> None:
    from tpfc.app.mavlink.serve import serve_companion  # light: it prints its port before planning

    serve_companion(args)


def cmd_sweep(args: argparse.Namespace) -> None:
    from tpfc.app.experiments.analysis import Selection, print_report, report
    from tpfc.app.experiments.sweep import nominal_collides, parse_grid, stored_name, sweep
    from tpfc.app.report.figures import write_figures
    from tpfc.app.scenarios import load_scenario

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
            not args.no_replan,
            args.noise,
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
    rep = report(store, sc.name, methods, not args.no_replan, selection)
    print_report(rep)
    _write_json(args.json, _with_null_count(rep | {"seed": args.seed, "runs": args.runs, "eps_grid": grid}))
    if args.plots:
        for path in write_figures(store, sc, args.plots, labels, selection):
            print(f"wrote {path}")
    store.close()


def cmd_bench(args: argparse.Namespace) -> None:
    from tpfc.app.experiments.bench import bench

    sc, methods = _scenario(args), args.methods.split(",")
    result = bench(sc, methods, args.runs, args.eps, args.seed, not args.no_replan)
    _write_json(args.json, _with_null_count(result))


def _no_replan_option(s: argparse.ArgumentParser) -> None:
    s.add_argument(
        "--no-replan",
        action="store_true",
        help="T-PFC and T-LQR never replan: each feedback about its own nominal (NMPC re-solves anyway)",
    )


def _solver_option(s: argparse.ArgumentParser) -> None:
    s.add_argument(
        "--solver",
        help="the NLP backend, e.g. ipopt (the reference) or fatrop (default: the scenario's [solver])",
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tpfc", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scenarios", help="list the bundled scenarios")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("plan", help="solve the nominal and its gains once")
    s.add_argument("scenario", help="bundled name (see `tpfc scenarios`) or a TOML path")
    _solver_option(s)
    s.add_argument("--json", type=Path, help="write the plan (x, u, K, G0, indefinite_nodes) here")
    s.add_argument("--plot", type=Path, help="write a PNG of the path and controls here")
    s.set_defaults(func=cmd_plan)

    s = sub.add_parser("mc", help="Monte Carlo episodes on the noisy model")
    s.add_argument("scenario")
    _solver_option(s)
    s.add_argument("--method", choices=METHODS, default="tpfc")
    s.add_argument("--eps", type=float, required=True, help="noise level ε")
    s.add_argument("--runs", type=int, required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", type=Path)
    s.add_argument("--plot", type=Path, help="PNG of nominal and closed-loop paths")
    _no_replan_option(s)
    s.set_defaults(func=cmd_mc)

    s = sub.add_parser("run", help="one closed-loop episode: vehicle and companion over MAVLink by default")
    s.add_argument("scenario")
    _solver_option(s)
    s.add_argument("--plant", choices=("model", "physics"), default="physics")
    s.add_argument(
        "--link",
        choices=("mavlink", "none"),
        default="mavlink",
        help="mavlink: `tpfc sim` and `tpfc control` as two processes on loopback; none: one process",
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
    s.add_argument("--out", type=Path, default=Path("out"), help="directory for plots, records and the .tlog")
    s.add_argument("--gcs", default=GCS_DEFAULT, help="the vehicle's ground-station link (or none)")
    s.add_argument("--realtime", action="store_true", help="the vehicle on the wall clock, not lockstep")
    s.add_argument("--signing-key", type=Path, help="sign the link (32 raw bytes or a passphrase)")
    s.add_argument(
        "--video", type=Path, help="film the physics episode to FILE.mp4 or FILE.gif (--link none)"
    )
    s.set_defaults(func=cmd_run)

    s = sub.add_parser("sim", help="the PyBullet simulator as a MAVLink 2 vehicle")
    s.add_argument("scenario")
    s.add_argument("--gcs", default=GCS_DEFAULT, help="ground-station link URL, or none")
    s.add_argument("--companion", default="udpout:127.0.0.1:14540", help="companion link URL")
    s.add_argument("--lockstep", action="store_true", help="advance only when the step's control arrives")
    s.add_argument("--speed", type=float, help="lockstep at most this many times real time (to watch it)")
    s.add_argument("--signing-key", type=Path, help="accept only messages signed with this key")
    s.add_argument("--eps", type=float, default=0.0, help="initial TPFC_EPS (actuator noise)")
    s.add_argument("--friction", type=float, default=0.9, help="initial SIM_FRICTION")
    s.add_argument("--seed", type=int, default=0, help="initial SIM_SEED")
    s.add_argument("--failsafe-timeout", type=float, default=3.0, help="initial FS_TIMEOUT, seconds")
    s.add_argument("--origin", default="47.397742,8.545594,488", help="LAT,LON,ALT of the local origin")
    s.add_argument("--episodes", type=int, help="exit after this many episodes (default: serve forever)")
    s.add_argument("--out", type=Path, default=Path("out/sim"), help="vehicle[-NNN].tlog, episode-NNN.json")
    s.add_argument("--tlog-all", action="store_true", help="log idle telemetry and what goes to nobody too")
    s.set_defaults(func=cmd_sim)

    s = sub.add_parser("control", help="the policy as a MAVLink companion of a vehicle")
    s.add_argument("--connect", default="udpin:127.0.0.1:14540", help="link URL (udpin:… listens)")
    _solver_option(s)
    s.add_argument("--scenario", required=True, help="the problem to plan (costs, model, obstacles)")
    s.add_argument("--method", choices=METHODS, default="tpfc-active")
    s.add_argument("--signing-key", type=Path)
    s.add_argument("--arm", action="store_true", help="arm the vehicle once planned")
    s.add_argument("--episodes", type=int, help="exit after this many episodes")
    s.add_argument("--out", type=Path, help="directory for companion-NNN.json (numbered on)")
    s.add_argument("--tlog", type=Path, help="log the companion's link here (FILE-NNN if it exists)")
    s.set_defaults(func=cmd_control)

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
    s.add_argument("--json", type=Path, help="write the table and the fingerprint's slopes here")
    s.add_argument(
        "--noise",
        choices=("antithetic", "independent"),  # experiments.sweep.NOISES, without importing it here
        default="antithetic",
        help="antithetic: episodes 2k, 2k+1 draw ω and −ω (the mean gaps lose their odd terms; "
        "--runs even); independent: a stream per episode, as mc (default: %(default)s)",
    )
    _no_replan_option(s)
    s.set_defaults(func=cmd_sweep)

    s = sub.add_parser("bench", help="time planning, gains and online control per method")
    s.add_argument("scenario")
    _solver_option(s)
    s.add_argument("--methods", default="tpfc,tpfc-active,tlqr,ilqg,nmpc")
    s.add_argument("--runs", type=int, default=20, help="model episodes per method for the cost statistics")
    s.add_argument("--eps", type=float, default=0.05)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", type=Path)
    _no_replan_option(s)
    s.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if getattr(args, "runs", 1) < 1:
        print("tpfc: error: --runs must be at least 1", file=sys.stderr)
        return 2
    # scenario errors are ValueErrors; planning, guess and link failures RuntimeErrors
    handled: tuple[type[Exception], ...] = (ValueError, OSError, RuntimeError)
    func: Callable[[argparse.Namespace], None] = args.func
    try:
        func(args)
    except handled as err:
        print(f"tpfc: error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as err:
        from tpfc.app.mavlink.shutdown import exit_status, signal_name

        print(f"tpfc: interrupted ({signal_name(err)})", file=sys.stderr)
        return exit_status(err)
    return 0


if __name__ == "__main__":
    sys.exit(main())
