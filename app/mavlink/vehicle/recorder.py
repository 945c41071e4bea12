"""The episode recorder: what one armed run did, written to `episode-NNN.json` when it ends.

The record is what `tpfc run` reads back to score the run (trajectory, applied controls,
collision and failsafe steps, latencies, retries, drop counters), so it is written atomically and as
strict JSON even when the episode is interrupted or diverged. Records are numbered on from the
highest already in the folder, so a restarted vehicle never overwrites an earlier session's.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tpfc.app.domain.scenarios import Scenario
from tpfc.app.mavlink.link import Endpoint
from tpfc.app.mavlink.vehicle.arming import Clock
from tpfc.app.mavlink.vehicle.params import Params
from tpfc.app.runtime.jsonio import write_json
from tpfc.app.runtime.sessions import claim


@dataclass
class Episode:
    """What one armed run recorded so far."""

    number: int
    scenario: Scenario  # with the goal and bounds it was armed with
    started: float  # the clock's seconds at arming
    x: list[np.ndarray]
    u: list[np.ndarray] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)
    retries: int = 0  # lockstep: states re-sent because their control had not come
    collision_step: int | None = None
    failsafe_step: int | None = None
    end: str = "running"

    @property
    def failed(self) -> bool:
        """It diverged, or the companion never flew it (the failsafe took over before a step)."""
        return self.end == "diverged" or (self.end == "failsafe" and self.failsafe_step == 0)


class EpisodeRecorder:
    """The episode running now (if any), and the records of those that ended, in `out`."""

    def __init__(
        self,
        name: str,
        out: Path,
        lockstep: bool,
        params: Params,
        links: Mapping[str, Endpoint],
        clock: Clock,
        session: str = "",
    ) -> None:
        self.name, self.out, self.lockstep, self.params = name, out, lockstep, params
        self.links, self.clock, self.session = links, clock, session
        self.current: Episode | None = None
        self.done = 0  # episodes of this session ended so far: the next one's number
        self.failed = 0

    @property
    def episode(self) -> Episode:
        if self.current is None:
            raise RuntimeError("no episode is running")
        return self.current

    @property
    def steps(self) -> int:
        return 0 if self.current is None else len(self.current.u)

    def start(self, scenario: Scenario, x0: np.ndarray) -> Episode:
        if self.current is not None:
            raise RuntimeError(f"episode {self.current.number} is still running")
        self.current = Episode(self.done, scenario, self.clock(), [x0.copy()])
        return self.current

    def step(self, x: np.ndarray, applied: np.ndarray) -> int:
        """One period's state and applied control; returns the step count."""
        ep = self.episode
        ep.x.append(x.copy())
        ep.u.append(applied.copy())
        return len(ep.u)

    def finish(self, end: str) -> Path:
        """End the episode with the reason `end` and write its record; returns the file."""
        ep = self.episode
        ep.end = end
        self.current, self.done, self.failed = None, self.done + 1, self.failed + ep.failed
        path = claim(self.out, "episode")
        write_json(path, self.record(ep, int(path.stem.rsplit("-", 1)[1])))
        return path

    def record(self, ep: Episode, number: int) -> dict[str, object]:
        """The record of file `episode-<number>.json`; the noise stream is (SIM_SEED, the
        episode's number in its session)."""
        pb = ep.scenario.problem
        x, u = np.array(ep.x), np.array(ep.u).reshape(-1, pb.model.nu)
        lat = np.array(ep.latencies)
        return {
            "scenario": self.name,
            "episode": number,
            "session": self.session,
            "session_episode": ep.number,
            "end": ep.end,
            "failed": ep.failed,
            "lockstep": self.lockstep,
            "eps": self.params["TPFC_EPS"],
            "seed": int(self.params["SIM_SEED"]),
            "friction": self.params["SIM_FRICTION"],
            "goal": pb.cost.goal,
            "u_lower": pb.u_lower,
            "u_upper": pb.u_upper,
            "steps": len(u),
            "collision_step": ep.collision_step,
            "failsafe_step": ep.failsafe_step,
            "goal_distance_m": float(pb.goal_distance(x[-1])) if np.all(np.isfinite(x[-1])) else None,
            "wall_time_s": self.clock() - ep.started,
            "latency_median_s": float(np.median(lat)) if lat.size else None,
            "latency_p99_s": float(np.percentile(lat, 99)) if lat.size else None,
            "retries": ep.retries,
            "dropped": {name: dict(link.dropped) for name, link in self.links.items()},
            "received": {name: link.received for name, link in self.links.items()},
            "x": x,
            "u": u,
            "latencies_s": lat,
        }
