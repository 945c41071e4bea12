"""The statistics of one batch of episodes (`statistics`), as the `mc` JSON, `sweep`'s table and
`bench` give them, and the one way every table prints a value with its interval."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from tpfc.app.experiments.outcomes import Outcomes
from tpfc.app.experiments.statistics import Groups, Interval, finite_mean, median_ci, rate, trimmed_mean


def with_interval(value: float, interval: Interval, fmt: str = ".6g") -> str:
    """`value [lo, hi]` in one format."""
    lo, hi = interval
    return f"{value:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


@dataclass(frozen=True, kw_only=True)
class Summary:
    """Robust statistics over every episode of a batch, the lost ones ranking worst: the median
    cost with its percentile-bootstrap interval, the finite-only and trimmed means with the
    episodes they leave out, and the rates with their Wilson intervals (`statistics`)."""

    runs: int
    cost_median: float
    cost_median_ci: Interval
    cost_mean: float
    cost_mean_excluded: int
    cost_trimmed_mean: float
    cost_trimmed_excluded: int
    cost_std: float
    collision_rate: float
    collision_rate_ci: Interval
    goal_rate: float
    goal_rate_ci: Interval
    diverged_rate: float
    diverged_rate_ci: Interval
    replans_mean: float

    def to_json(self) -> dict[str, object]:
        """The statistics under the keys of the `mc` JSON, in its order (intervals as lists)."""
        out: dict[str, object] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    def describe(self) -> str:
        """One line: which statistic each number is, with its interval."""
        return (
            f"cost median {with_interval(self.cost_median, self.cost_median_ci)} (95 % bootstrap), "
            f"cost mean {self.cost_mean:.6g} (std {self.cost_std:.4g}; {self.cost_mean_excluded} "
            f"non-finite left out), trimmed mean {self.cost_trimmed_mean:.6g} "
            f"({self.cost_trimmed_excluded} trimmed); collision rate "
            f"{with_interval(self.collision_rate, self.collision_rate_ci, '.3f')}, goal rate "
            f"{with_interval(self.goal_rate, self.goal_rate_ci, '.3f')}, diverged "
            f"{with_interval(self.diverged_rate, self.diverged_rate_ci, '.3f')} (Wilson 95 %); "
            f"replans/episode {self.replans_mean:.2f}"
        )


@dataclass(frozen=True, kw_only=True)
class PairedRatio:
    """median(costs) / median(the reference's) over the episodes both ran, with its paired
    bootstrap interval (`statistics.paired_ratio`)."""

    value: float
    ci: Interval
    runs: int  # the paired episodes


def summary(o: Outcomes, groups: Groups = None) -> Summary:
    """The statistics of one batch; the median's bootstrap resamples `groups` when given (the
    Wilson intervals treat episodes as independent)."""
    median, median_interval = median_ci(o.cost, groups=groups)
    mean, std, mean_excluded = finite_mean(o.cost)
    trimmed, trimmed_excluded = trimmed_mean(o.cost)
    collision, collision_ci = rate(o.collided)
    goal, goal_ci = rate(o.reached)
    diverged, diverged_ci = rate(o.diverged)
    return Summary(
        runs=int(np.size(o.cost)),
        cost_median=median,
        cost_median_ci=median_interval,
        cost_mean=mean,
        cost_mean_excluded=mean_excluded,
        cost_trimmed_mean=trimmed,
        cost_trimmed_excluded=trimmed_excluded,
        cost_std=std,
        collision_rate=collision,
        collision_rate_ci=collision_ci,
        goal_rate=goal,
        goal_rate_ci=goal_ci,
        diverged_rate=diverged,
        diverged_rate_ci=diverged_ci,
        replans_mean=float(np.mean(o.replans)) if np.size(o.replans) else float("nan"),
    )
