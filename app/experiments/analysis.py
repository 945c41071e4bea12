"""What a sweep's store says: the table of robust statistics and the theory's fingerprint.

The table gives, per method and ε, the statistics of `statistics.summary` over every stored
episode (the lost ones ranking worst) and, against the reference (NMPC), the ratio of medians on
the paired episodes with its paired bootstrap interval.

The fingerprint is the paper's claim made measurable: |J_method − J_NMPC| = O(ε³) for T-PFC and
O(ε²) for T-LQR and iLQG. The statistic is the **mean paired difference over the clean
episodes**: at each ε, the mean over episodes k of J_method,k − J_NMPC,k, where episode k is the
same noise stream for every method and every ε, and k counts only if *every* method of the sweep
kept it finite, collision-free and not diverged at that ε. Why this statistic:

* the theory is an expansion of the expected cost about the nominal, so it speaks of a mean;
* an episode that slid into a barrier or a steering limit (costs of 10¹⁷ and more) lies outside
  the small-noise regime the expansion describes, and one such episode would set the mean alone:
  leaving it out is what keeps the mean defined and finite;
* the exclusion is paired — the same episodes for every method — so it never favours one
  method's gap over another's, and how many episodes remain at each ε is reported with it.

The slope is the least-squares slope of log |gap| against log ε over the grid's ε > 0; its
interval is a percentile bootstrap that resamples the noise streams jointly for all ε and all
methods (`statistics.gap_slopes`), so it carries the correlation across ε and is paired.

Antithetic pairs cancel the odd terms of the *mean* gap by design, T-PFC's ε³ among them: the
mean gap's slope says nothing of the order of the gap itself. `episode_gaps` measures that: per ε
the **median over paired episodes of |J_method − J_NMPC|**, and its log-log slope with a bootstrap
interval over episodes (pairs), jointly across ε — 3 for T-PFC, whose leading error term is odd in
the noise, 2 for a law whose gains are wrong at first order. Like the states' separation it needs
no clean rule: a lost episode ranks worst.

Both leave out the episodes where the reference itself failed a solve (a failed NMPC step reuses
the previous control: its cost is not the reference's), and say how many: the mean gap at each ε,
the per-episode gaps every ε of a stream (so that its bootstrap stays paired across ε).

A store of antithetic episodes (`tpfc.app.plants.model`; the sweep's default) is read in pairs: an episode
is clean only with its mirror, and every bootstrap — the medians', the ratios', the slopes' —
resamples pairs, since the two episodes of a pair are not independent. A `Selection` restricts
what is read to the sweep that was asked for (its ε grid, seed and runs), whatever else the
store holds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpfc.app.experiments.outcomes import Key, Outcomes
from tpfc.app.experiments.query import Query, groups
from tpfc.app.experiments.statistics import Interval, Slope, gap_slopes, median_slopes, paired_ratio
from tpfc.app.experiments.summary import PairedRatio, Summary, summary


@dataclass(frozen=True, kw_only=True)
class Row:
    """One method at one ε: the statistics of its episodes and, against the reference, the
    ratio of medians on the paired episodes (None for the reference, or with none paired)."""

    method: str
    eps: float
    summary: Summary
    ratio: PairedRatio | None = None

    def to_json(self) -> dict[str, object]:
        """The row of `sweep --json`'s table."""
        out = {"method": self.method, "eps": self.eps} | self.summary.to_json()
        if self.ratio is not None:
            r = self.ratio
            out |= {"median_ratio": r.value, "median_ratio_ci": list(r.ci), "paired_runs": r.runs}
        return out


def paired(a: Outcomes, b: Outcomes) -> tuple[np.ndarray, np.ndarray, list[Key]]:
    """The costs of the episodes (seed, episode) both have, in one order, and their keys."""
    where = {k: i for i, k in enumerate(b.keys)}
    ia = np.array([i for i, k in enumerate(a.keys) if k in where], dtype=int)
    ib = np.array([where[a.keys[i]] for i in ia], dtype=int)
    return a.cost[ia], b.cost[ib], [a.keys[i] for i in ia]


def table(q: Query) -> list[Row]:
    """Per (method, ε) in stored order: the `mc` statistics, and the paired ratio of medians
    against the reference when it is among the query's methods."""
    ref = q.read(q.reference) if q.reference in q.methods else {}
    rows = []
    for method in q.methods:
        for eps, o in sorted(q.read(method).items()):
            ratio = None
            if method != q.reference and eps in ref:
                mine, theirs, keys = paired(o, ref[eps])
                if mine.size:
                    value, ci = paired_ratio(mine, theirs, groups=groups(q.store, keys))
                    ratio = PairedRatio(value=value, ci=ci, runs=int(mine.size))
            stats = summary(o, groups(q.store, o.keys))
            rows.append(Row(method=method, eps=eps, summary=stats, ratio=ratio))
    return rows


def fingerprint(q: Query) -> dict[str, Slope]:
    """Per method other than the reference, the slope of |mean paired J − J_ref| on the clean
    episodes against ε (module docstring); {} when the reference is not among the methods."""
    data, grid = q.shared_grid()
    if not grid:
        return {}
    streams = sorted({k for d in data.values() for e in grid for k in d[e].keys})
    if q.store.noise() == "antithetic":  # a mirror stored for no method is a lost episode of its pair
        streams = sorted(set(streams) | {(s, e ^ 1) for s, e in streams})
    column = {k: j for j, k in enumerate(streams)}
    shape = (len(grid), len(streams))
    clean = np.ones(shape, dtype=bool)
    costs = {}
    for method, by_eps in data.items():
        cost, kept = np.full(shape, np.nan), np.zeros(shape, dtype=bool)
        for i, eps in enumerate(grid):
            o = by_eps[eps]
            cols = [column[k] for k in o.keys]
            cost[i, cols] = o.cost
            kept[i, cols] = np.isfinite(o.cost) & ~o.diverged & ~(o.collided & q.selection.collision_free)
            if method == q.reference:
                kept[i, cols] &= ~failed(o)
        costs[method], clean = cost, clean & kept
    with np.errstate(invalid="ignore"):
        diffs = {m: costs[m] - costs[q.reference] for m in q.methods if m != q.reference}
    return gap_slopes(grid, diffs, clean, groups=groups(q.store, streams))


def failed(o: Outcomes) -> np.ndarray:
    """The episodes in which a solve failed (counts a store did not record: none)."""
    return np.asarray(o.solver_failures, dtype=float) > 0


def reference_failures(q: Query) -> np.ndarray:
    """Per ε of the fingerprint's grid, the reference's episodes with a failed solve (left out)."""
    data, grid = q.shared_grid()
    return np.array([int(failed(data[q.reference][e]).sum()) for e in grid], dtype=int)


@dataclass(frozen=True, kw_only=True)
class EpisodeGaps:
    """One method's per-episode gap to the reference over the grid (module docstring)."""

    slope: float
    ci: Interval
    eps: np.ndarray
    median_abs_gap: np.ndarray  # per ε
    median_ci: np.ndarray  # (E, 2)
    episodes: int  # paired episodes at every ε, the same for every method
    reference_failed: int  # episodes left out: the reference failed a solve at some ε


def episode_gaps(q: Query) -> dict[str, EpisodeGaps]:
    """Per method other than the reference, the median over paired episodes of |J − J_ref| per ε
    and its slope, on the episodes every method holds at every ε > 0 of the grid (whole antithetic
    pairs), less those where the reference failed a solve. {} without the reference."""
    data, grid = q.shared_grid()
    if not grid:
        return {}
    keys, ref = q.paired_streams(data, grid), data[q.reference]
    lost = {k for e in grid for k, bad in zip(ref[e].keys, failed(ref[e]), strict=True) if bad}
    if q.store.noise() == "antithetic":  # a pair is kept whole or not at all
        lost |= {(s, e ^ 1) for s, e in lost}
    order = sorted(keys - lost)
    if not order:
        return {}
    cost = {m: _costs(data[m], grid, order) for m in q.methods}
    out = {}
    for m in q.methods:
        if m == q.reference:
            continue
        with np.errstate(invalid="ignore"):  # a lost episode's NaN ranks worst in the median
            gaps = np.abs(cost[m] - cost[q.reference])
        fit, intervals = median_slopes(grid, gaps, groups=groups(q.store, order))
        out[m] = EpisodeGaps(
            slope=fit.slope,
            ci=fit.ci,
            eps=fit.eps,
            median_abs_gap=fit.gap,
            median_ci=intervals,
            episodes=len(order),
            reference_failed=len(keys & lost),
        )
    return out


def _costs(by_eps: dict[float, Outcomes], grid: list[float], order: list[Key]) -> np.ndarray:
    """The costs (E, K) of the episodes `order` at each ε of the grid."""
    rows = []
    for e in grid:
        where = {k: i for i, k in enumerate(by_eps[e].keys)}
        rows.append(by_eps[e].cost[[where[k] for k in order]])
    return np.array(rows)
