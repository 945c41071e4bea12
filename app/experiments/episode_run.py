"""What one closed-loop episode left behind, wherever it ran (in this process or over MAVLink)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tpfc.app.domain.initial_guess import reaches_goal
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.outcomes import Episodes
from tpfc.app.experiments.runner import batch_json
from tpfc.app.experiments.summary import summary
from tpfc.app.plants import Link, Plant


@dataclass(frozen=True)
class NominalPath:
    """The plan a run followed (from the policy here, or from the companion's record)."""

    x: np.ndarray
    u: np.ndarray
    cost: float


@dataclass(frozen=True, kw_only=True)
class LinkStats:
    """How the MAVLink exchange of an episode went (from the vehicle's record)."""

    latency_median_s: float | None  # state sent → its control received
    latency_p99_s: float | None
    dropped: dict[str, dict[str, int]]  # per link, per reason
    lockstep: bool
    retries: int = 0  # lockstep: states the vehicle re-sent because their control had not come

    @property
    def dropped_text(self) -> str:
        """What the vehicle dropped, for a person: `none`, or `companion: stale 2; gcs: malformed 1`."""
        links = [
            f"{name}: " + ", ".join(f"{why} {n}" for why, n in sorted(reasons.items()))
            for name, reasons in sorted(self.dropped.items())
            if reasons
        ]
        return "; ".join(links) or "none"


@dataclass(frozen=True, kw_only=True)
class EpisodeRun:
    """One episode of `tpfc run`: its outcome as a batch of one, the nominal it tracked, its wall time."""

    scenario: Scenario
    method: str
    plant: Plant
    link: Link
    eps: float
    seed: int
    episode: Episodes
    nominal: NominalPath
    wall_time_s: float
    link_stats: LinkStats | None = None  # over MAVLink only

    def to_json(self) -> dict[str, object]:
        """The `run` JSON (docs/commands.md): the `mc` summary of one episode plus what happened in it."""
        sc, ep = self.scenario, self.episode
        out: dict[str, object] = {
            "scenario": sc.name,
            "seed": self.seed,
            "replan": True,  # as `mc` says it: a run has no --no-replan, its method replans by its rule
            "nominal_cost": self.nominal.cost,
            "nominal_reaches_goal": reaches_goal(sc.problem, self.nominal.x),
        }
        out |= batch_json(
            method=self.method, eps=self.eps, stats=summary(ep), batch=ep, wall_time_s=self.wall_time_s
        )
        return out | {
            "plant": self.plant,
            "link": self.link,
            "reached_goal": bool(ep.reached[0]),
            "collisions": int(ep.collided[0]),
            "replans": int(ep.replans[0]),
            "final_state": ep.x[0, -1],
            "goal_distance_m": float(sc.problem.goal_distance(ep.x[0, -1])),
            **(asdict(self.link_stats) if self.link_stats else {}),
        }
