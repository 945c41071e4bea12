"""The statistics of one batch of episodes (`statistics`), as the `mc` JSON, `sweep`'s table and
`bench` give them, and the one way every table prints a value with its interval."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from tpfc.app.experiments.outcomes import Outcomes
from tpfc.app.experiments.statistics import (
    Groups,
    Interval,
    finite_mean,
    mean_ci,
    median_ci,
    rate,
    trimmed_mean,
    wilson,
)

FAILURES_NOTED = 0.01  # a text output says so when more of a method's online solves than this fail


def with_interval(value: float, interval: Interval, fmt: str = ".6g") -> str:
    """`value [lo, hi]` in one format."""
    lo, hi = interval
    return f"{value:{fmt}} [{lo:{fmt}}, {hi:{fmt}}]"


@dataclass(frozen=True, kw_only=True)
class Summary:
    """Robust statistics over every episode of a batch, the lost ones ranking worst: the median
    cost with its percentile-bootstrap interval, the finite-only and trimmed means with the
    episodes they leave out, and the rates with their Wilson intervals (`statistics`). The online
    solves are the NLP solves the method made in its episodes (T-PFC, T-LQR: replans; NMPC: one
    a step; iLQG: none), their mean per episode with its percentile-bootstrap interval; a failure
    is any status but success, Ipopt's acceptable level included, and the failure rate is over
    solves, with its Wilson interval (0 of none: 0, interval [0, 1]).
    Counts a store did not record are None, and their mean and rate NaN."""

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
    online_solves_mean: float
    online_solves_mean_ci: Interval
    solver_failures: int | None
    solver_failure_rate: float
    solver_failure_rate_ci: Interval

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

    def failure_note(self) -> str | None:
        """A warning when more than `FAILURES_NOTED` of the online solves failed, else None."""
        if not self.solver_failure_rate > FAILURES_NOTED:
            return None
        lo, hi = self.solver_failure_rate_ci
        rate = with_interval(100 * self.solver_failure_rate, (100 * lo, 100 * hi), ".3g")
        return f"{self.solver_failures} online solves failed, {rate} % of them (Wilson 95 %)"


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
    solves_mean, failures, failure_rate, failure_ci = _solves(o)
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
        online_solves_mean=solves_mean,
        online_solves_mean_ci=mean_ci(o.online_solves, groups=groups)[1],
        solver_failures=failures,
        solver_failure_rate=failure_rate,
        solver_failure_rate_ci=failure_ci,
    )


def _solves(o: Outcomes) -> tuple[float, int | None, float, Interval]:
    """Online solves per episode, failed solves, their rate over solves and its interval (unknown,
    NaN and None, where a store did not record the counts)."""
    solves = np.asarray(o.online_solves, dtype=float)
    failed = np.asarray(o.solver_failures, dtype=float)
    nan = float("nan")
    if np.isnan(solves).any() or np.isnan(failed).any():
        return nan, None, nan, (nan, nan)
    n, k = int(solves.sum()), int(failed.sum())
    return float(solves.mean()) if solves.size else nan, k, k / n if n else 0.0, wilson(k, n)
