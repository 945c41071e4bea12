"""What one closed-loop episode left behind, wherever it ran (in this process or over MAVLink)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tpfc.app.domain.initial_guess import reaches_goal
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.experiments.runner import Episodes, summarize


@dataclass(frozen=True)
class NominalPath:
    """The plan a run followed (from the policy here, or from the companion's record)."""

    x: np.ndarray
    u: np.ndarray
    cost: float


@dataclass(frozen=True)
class LinkStats:
    """How the MAVLink exchange of an episode went (from the vehicle's record)."""

    latency_median_s: float | None  # state sent → its control received
    latency_p99_s: float | None
    dropped: dict[str, dict[str, int]]  # per link, per reason
    lockstep: bool


@dataclass(frozen=True)
class EpisodeRun:
    """One episode of `tpfc run`: its outcome as a batch of one, the nominal it tracked, its wall time."""

    scenario: Scenario
    method: str
    plant: str  # "model" or "physics"
    link: str  # "none" or "mavlink"
    eps: float
    seed: int
    episode: Episodes
    nominal: NominalPath
    wall_time_s: float
    link_stats: LinkStats | None = None  # over MAVLink only

    def summary(self) -> dict[str, object]:
        """The `run` JSON (docs/commands.md): the `mc` summary of one episode plus what happened in it."""
        sc, ep = self.scenario, self.episode
        out: dict[str, object] = {
            "scenario": sc.name,
            "seed": self.seed,
            "nominal_cost": self.nominal.cost,
            "nominal_reaches_goal": reaches_goal(sc.problem, self.nominal.x),
        }
        out |= summarize(self.method, self.eps, ep, self.wall_time_s)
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
