"""`tpfc run`, `tpfc sim` and `tpfc control`: one episode, the vehicle and the companion."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tpfc.app.cli.common import (
    GCS_DEFAULT,
    scenario_of,
    solver_option,
    warn_missed_goal,
    write_json_to,
)
from tpfc.app.domain.methods import METHODS
from tpfc.app.plants import LINKS, PLANTS


def cmd_run(args: argparse.Namespace) -> None:
    from tpfc.app.domain.limits import check_options
    from tpfc.app.graphics.plots import plot_run

    check_options({"eps": args.eps, "seed": args.seed})
    sc = scenario_of(args)
    if args.link == "mavlink":
        from tpfc.app.mavlink.run import run_linked_episode
        from tpfc.app.runtime.shutdown import interruptible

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
        run = run_episode(
            sc,
            args.method,
            plant=args.plant,
            eps=args.eps,
            seed=args.seed,
            progress=progress,
            video=args.video,
        )
    ep = run.episode
    warn_missed_goal(sc, run.nominal.x)
    if args.video is not None:
        print(f"video: {args.video}")
    print(
        f"{sc.name} {args.method} on {args.plant} (link {args.link}), eps={args.eps} seed={args.seed}: "
        f"cost {ep.cost[0]:.6g} "
        f"(nominal {run.nominal.cost:.6g}); reached goal {bool(ep.reached[0])} "
        f"({float(sc.problem.goal_distance(ep.x[0, -1])):.3f} m off), collision {bool(ep.collided[0])}, "
        f"replans {int(ep.replans[0])}, {run.wall_time_s:.2f} s"
    )
    link = run.link_stats
    if link is not None and link.latency_median_s is not None and link.latency_p99_s is not None:
        from tpfc.app.runtime.sessions import newest

        print(
            f"link: state → control latency median {link.latency_median_s * 1e3:.2f} ms, "
            f"p99 {link.latency_p99_s * 1e3:.2f} ms; dropped {link.dropped_text}; retries {link.retries}; "
            f"log {newest(args.out, 'vehicle', '.tlog')}"
        )
    summary = run.to_json()
    write_json_to(args.json, summary)
    args.out.mkdir(parents=True, exist_ok=True)
    title = f"{sc.name}: {args.method} on {args.plant} ({args.link}), ε = {args.eps}"
    plot_run(
        sc.problem,
        sc.summary_meshes(),
        run.nominal.x,
        run.nominal.u,
        out=args.out / "run.png",
        driven_x=ep.x,
        driven_u=ep.u,
        title=title,
    )
    write_json_to(args.out / "run.json", summary | {"x": ep.x[0], "u": ep.u[0]})


def cmd_sim(args: argparse.Namespace) -> None:
    from tpfc.app.mavlink.serve import serve_vehicle

    serve_vehicle(args)


def cmd_control(args: argparse.Namespace) -> None:
    from tpfc.app.mavlink.serve import serve_companion  # light: it prints its port before planning

    serve_companion(args)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add this module's subcommands to the `tpfc` parser."""
    s = sub.add_parser("run", help="one closed-loop episode: vehicle and companion over MAVLink by default")
    s.add_argument("scenario")
    solver_option(s)
    s.add_argument("--plant", choices=PLANTS, default="physics")
    s.add_argument(
        "--link",
        choices=LINKS,
        default="mavlink",
        help="mavlink: `tpfc sim` and `tpfc control` as two processes on loopback; none: one process",
    )
    s.add_argument(
        "--method",
        choices=METHODS,
        default="tpfc-active",
        help="default tpfc-active: the paper's gains ignore saturated controls (docs/concepts.md)",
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
    s.add_argument(
        "--retry-interval",
        type=float,
        default=0.1,
        help="initial CTL_RETRY, seconds: in lockstep, re-send the state whose control has not come "
        "after this long (a lost datagram), until FS_TIMEOUT",
    )
    s.add_argument("--origin", default="47.397742,8.545594,488", help="LAT,LON,ALT of the local origin")
    s.add_argument("--episodes", type=int, help="exit after this many episodes (default: serve forever)")
    s.add_argument("--out", type=Path, default=Path("out/sim"), help="vehicle[-NNN].tlog, episode-NNN.json")
    s.add_argument("--tlog-all", action="store_true", help="log idle telemetry and what goes to nobody too")
    s.set_defaults(func=cmd_sim)

    s = sub.add_parser("control", help="the policy as a MAVLink companion of a vehicle")
    s.add_argument("--connect", default="udpin:127.0.0.1:14540", help="link URL (udpin:… listens)")
    solver_option(s)
    s.add_argument("--scenario", required=True, help="the problem to plan (costs, model, obstacles)")
    s.add_argument("--method", choices=METHODS, default="tpfc-active")
    s.add_argument("--signing-key", type=Path)
    s.add_argument("--arm", action="store_true", help="arm the vehicle once planned")
    s.add_argument("--episodes", type=int, help="exit after this many episodes")
    s.add_argument("--out", type=Path, help="directory for companion-NNN.json (numbered on)")
    s.add_argument("--tlog", type=Path, help="log the companion's link here (FILE-NNN if it exists)")
    s.set_defaults(func=cmd_control)
