"""`tpfc sim` and `tpfc control` from their parsed options to a served session.

Both check their options against the one table of limits, claim this session's own numbered
files in `--out` (never an earlier session's), and run inside the one shutdown path: SIGINT and
SIGTERM end the episode in progress as interrupted, tell the ground station and close the logs.
A vehicle whose `--episodes K` all failed exits non-zero. A vehicle done with its episodes says
goodbye more than once (FAREWELL_BEATS heartbeat rounds): its disarmed HEARTBEAT is the companion's
cue that the last episode is over, and on a lossy link that one datagram could be lost.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from tpfc.app.domain.limits import check_options
from tpfc.app.mavlink.link import COMPANION_ID, VEHICLE_ID, Link, Tlog, parse_address, read_key
from tpfc.app.runtime.sessions import claim, claim_beside
from tpfc.app.runtime.shutdown import interruptible

if TYPE_CHECKING:
    from tpfc.app.mavlink.vehicle import Vehicle

FAREWELL_BEATS = 5  # heartbeat rounds, FAREWELL_S apart, as the vehicle leaves
FAREWELL_S = 0.02


def _signing_key(path: Path | None) -> bytes | None:
    return None if path is None else read_key(path)


def _sim_options(args: argparse.Namespace) -> dict[str, float | None]:
    keys = ("eps", "friction", "seed", "failsafe_timeout", "retry_interval", "speed", "episodes")
    return {key: getattr(args, key) for key in keys}


def serve_vehicle(args: argparse.Namespace) -> None:
    """`tpfc sim`: the options checked, this session's files claimed, the vehicle served. What
    can be checked is checked before PyBullet loads (it prints a line of its own)."""
    from tpfc.app.domain.scenarios import load_scenario
    from tpfc.app.mavlink.frames import parse_origin

    check_options(_sim_options(args))
    key = _signing_key(args.signing_key)
    gcs_address = None if args.gcs == "none" else parse_address(args.gcs, "--gcs")
    companion_address = parse_address(args.companion, "--companion")
    origin = parse_origin(args.origin)
    sc = load_scenario(args.scenario)
    gcs = None if gcs_address is None else Link(gcs_address, *VEHICLE_ID, key, link_id=0)
    companion = Link(companion_address, *VEHICLE_ID, key, link_id=1)
    from tpfc.app.mavlink.vehicle import SimOptions, Vehicle

    # this session's own log, numbered after every earlier session's in the folder
    tlog = Tlog(claim(args.out, "vehicle", (".tlog", ".rejected.jsonl"), plain_first=True))
    tlog.everything = args.tlog_all
    for link in (gcs, companion):
        if link is not None:
            link.tlog = tlog
    opts = SimOptions(
        lockstep=args.lockstep,
        speed=args.speed,
        eps=args.eps,
        friction=args.friction,
        seed=args.seed,
        timeout=args.failsafe_timeout,
        retry=args.retry_interval,
        origin=origin,
        episodes=args.episodes,
        out=args.out,
        session=tlog.path.name,
    )
    print(
        f"tpfc sim: {sc.name} ({sc.problem.model.name}), GCS {args.gcs}, companion {args.companion}, "
        f"{'lockstep' if args.lockstep else 'real time'}, signing {'on' if key else 'off'}, log {tlog.path}",
        file=sys.stderr,
        flush=True,
    )
    try:
        with interruptible():
            vehicle = Vehicle(sc, gcs, companion, opts)
            vehicle.run()
            _farewell(vehicle)
    finally:
        tlog.close()
    failed = vehicle.recorder.failed
    if args.episodes is not None and failed == args.episodes:
        raise RuntimeError(
            f"every one of the {failed} episodes failed (diverged, or never flown); see {tlog.path}"
        )


def _farewell(vehicle: Vehicle) -> None:
    for _ in range(FAREWELL_BEATS):
        time.sleep(FAREWELL_S)
        vehicle.heartbeat()


def serve_companion(args: argparse.Namespace) -> None:
    """`tpfc control`: the link bound (its port printed at once), then the companion."""

    check_options({"episodes": args.episodes})
    address = parse_address(args.connect, "--connect")
    link = Link(address, *COMPANION_ID, _signing_key(args.signing_key), link_id=2)
    if address.mode == "udpin":
        print(f"listening on {link.bound}", flush=True)  # before the solver imports: `tpfc run` waits
    link.tlog = Tlog(claim_beside(args.tlog)) if args.tlog else None
    from tpfc.app.domain.scenarios import load_scenario, with_solver
    from tpfc.app.mavlink.companion.episodes import Companion, ControlOptions

    opts = ControlOptions(method=args.method, arm=args.arm, episodes=args.episodes, out=args.out)
    try:
        with interruptible():
            sc = load_scenario(args.scenario)
            Companion(sc if args.solver is None else with_solver(sc, args.solver), link, opts).run()
    finally:
        if link.tlog is not None:
            link.tlog.close()
