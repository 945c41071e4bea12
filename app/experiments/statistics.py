"""Honest statistics of Monte Carlo episodes: robust centres with intervals, never a dropped episode.

Barrier and steering penalties are exponential, so a handful of episodes can cost 10¹⁷–10³¹ and
an episode whose state blew up has no cost at all. Means of such samples say nothing, so every
table leads with the **median and its 95 % percentile-bootstrap interval**. A diverged episode
(or one whose cost overflowed) is not dropped: it *ranks as the worst cost* (+∞), which moves
the median and its upper bound as much as such an episode deserves (an upper bound of +∞ means
too many were lost to bound it). Rates come with **Wilson score intervals**, which stay inside
[0, 1] and are not degenerate at 0 of n. Means are offered as a finite-only mean and a 10 %
trimmed mean, each saying how many episodes it leaves out. Methods run on common random numbers
are compared **paired**: a ratio of medians whose bootstrap resamples the same episodes for both.
Episodes that are not independent of each other — a sweep's antithetic pairs, whose noise draws
are ω and −ω — are resampled as **groups** (`groups`: a label per episode), so an interval
carries their correlation.

Every bootstrap is seeded, so the same episodes always give the same intervals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 2000
SEED = 0
TRIM = 0.1  # the trimmed mean drops this fraction of episodes at each end

Interval = tuple[float, float]
Groups = np.ndarray | Sequence[int] | None  # a label per episode: episodes resampled together


def ranked(costs: Sequence[float] | np.ndarray) -> np.ndarray:
    """Costs as floats with every non-finite one (diverged: NaN; overflowed: ∞) as +∞, the worst."""
    c = np.asarray(costs, dtype=float)
    return np.where(np.isfinite(c), c, np.inf)


def _tails(confidence: float) -> tuple[float, float]:
    alpha = 1.0 - confidence
    return alpha / 2, 1.0 - alpha / 2


def _percentiles(values: np.ndarray, confidence: float) -> Interval:
    """Percentile interval of bootstrap replicates, by order statistics (no interpolation through ∞);
    replicates that are undefined (NaN) are left out."""
    values = values[~np.isnan(values)]
    if values.size == 0:
        return (float("nan"), float("nan"))
    lo, hi = np.quantile(values, _tails(confidence), method="inverted_cdf")
    return (float(lo), float(hi))


def resample_indices(n: int, resamples: int = RESAMPLES, seed: int = SEED) -> np.ndarray:
    """Bootstrap resamples of n episodes: indices (resamples, n), the same for the same seed."""
    return np.random.default_rng(seed).integers(0, n, size=(resamples, n))


def group_labels(episodes: int, groups: Groups = None) -> tuple[np.ndarray, int]:
    """Each episode's group as 0..G−1 (every episode its own group without `groups`), and G."""
    if groups is None:
        return np.arange(episodes), episodes
    _, label = np.unique(np.asarray(groups, dtype=int), return_inverse=True)
    if label.size != episodes:
        raise ValueError(f"groups label {label.size} episodes, the costs are {episodes}")
    return label, int(label.max()) + 1 if label.size else 0


def bootstrap_weights(
    episodes: int, resamples: int = RESAMPLES, seed: int = SEED, groups: Groups = None
) -> np.ndarray:
    """How often each episode is drawn in each resample: counts (resamples, episodes).

    With `groups` (a label per episode), the resample draws whole groups with replacement and an
    episode counts as often as its group is drawn."""
    label, count = group_labels(episodes, groups)
    idx = resample_indices(count, resamples, seed)
    drawn = np.zeros((resamples, count))
    np.add.at(drawn, (np.arange(resamples)[:, None], idx), 1.0)
    return drawn[:, label]


def weighted_medians(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The median of each resample given as integer counts `weights` (R, n) of `values` (n,): the
    middle order statistic, or the mean of the middle two for an even count (as `np.median`)."""
    order = np.argsort(values, kind="stable")
    v, cum = values[order], np.cumsum(weights[:, order], axis=1)
    total = cum[:, -1]
    lower = np.argmax(cum >= ((total + 1) // 2)[:, None], axis=1)
    upper = np.argmax(cum >= (total // 2 + 1)[:, None], axis=1)
    return np.where(total > 0, 0.5 * (v[lower] + v[upper]), np.nan)


def median_ci(
    costs: Sequence[float] | np.ndarray,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    groups: Groups = None,
) -> tuple[float, Interval]:
    """Median cost and its percentile-bootstrap interval, non-finite costs ranking worst."""
    c = ranked(costs)
    if c.size == 0:
        return float("nan"), (float("nan"), float("nan"))
    boot = weighted_medians(c, bootstrap_weights(c.size, resamples, seed, groups))
    return float(np.median(c)), _percentiles(boot, confidence)


def mean_ci(
    counts: Sequence[float] | np.ndarray,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    groups: Groups = None,
) -> tuple[float, Interval]:
    """Mean of per-episode counts (replans, solves: always finite, unlike costs) and its
    percentile-bootstrap interval; NaN where a count is unknown (NaN) or there are none."""
    c = np.asarray(counts, dtype=float)
    if c.size == 0 or np.isnan(c).any():
        return float("nan"), (float("nan"), float("nan"))
    weights = bootstrap_weights(c.size, resamples, seed, groups)
    return float(c.mean()), _percentiles(weights @ c / weights.sum(axis=1), confidence)


def wilson(successes: int, n: int, confidence: float = CONFIDENCE) -> Interval:
    """Wilson score interval of a binomial rate (without continuity correction); (0, 1) for n = 0."""
    if n == 0:
        return (0.0, 1.0)
    z = float(stats.norm.ppf(_tails(confidence)[1]))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the ends, not rounded off them
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (float(lo), float(hi))


def rate(flags: Sequence[bool] | np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, Interval]:
    """Fraction of True and its Wilson interval."""
    f = np.asarray(flags, dtype=bool)
    return (float(f.mean()) if f.size else float("nan")), wilson(int(f.sum()), int(f.size), confidence)


def finite_mean(costs: Sequence[float] | np.ndarray) -> tuple[float, float, int]:
    """Mean and standard deviation over the finite costs, and how many episodes they leave out."""
    c = np.asarray(costs, dtype=float)
    finite = c[np.isfinite(c)]
    if finite.size == 0:
        return float("nan"), float("nan"), int(c.size)
    with np.errstate(over="ignore"):  # 1e200-sized barrier costs square to ∞: the std is then ∞
        return float(finite.mean()), float(finite.std()), int(c.size - finite.size)


def trimmed_mean(costs: Sequence[float] | np.ndarray, proportion: float = TRIM) -> tuple[float, int]:
    """Mean after dropping ⌊proportion·n⌋ episodes at each end (non-finite ranking worst), and the
    number dropped; ∞ if a lost episode survives the trim."""
    c = ranked(costs)
    if c.size == 0:
        return float("nan"), 0
    cut = int(proportion * c.size)
    kept = np.sort(c)[cut : c.size - cut]
    return float(kept.mean()), 2 * cut


def paired_ratio(
    costs: Sequence[float] | np.ndarray,
    reference: Sequence[float] | np.ndarray,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    groups: Groups = None,
) -> tuple[float, Interval]:
    """median(costs) / median(reference) over the same episodes (common noise), with a paired
    bootstrap interval: each resample draws the same episodes (or groups) for both."""
    a, b = ranked(costs), ranked(reference)
    if a.shape != b.shape or a.size == 0:
        raise ValueError(f"paired costs need equal, non-empty shapes; got {a.shape} and {b.shape}")
    weights = bootstrap_weights(a.size, resamples, seed, groups)
    with np.errstate(invalid="ignore"):  # ∞/∞ is undefined: such replicates are left out
        boot = weighted_medians(a, weights) / weighted_medians(b, weights)
        value = float(np.median(a) / np.median(b))
    return value, _percentiles(boot, confidence)


def _ols_slopes(x: np.ndarray, Y: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Least-squares slopes of each row of Y (R, E) against x (E,) over its valid points; NaN for a
    row with fewer than two distinct valid x."""
    w = valid.astype(float)
    Y = np.where(valid, Y, 0.0)
    count = w.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = (w * x).sum(axis=1) / count
        ym = (w * Y).sum(axis=1) / count
        dx = x[None, :] - xm[:, None]
        sxx = (w * dx * dx).sum(axis=1)
        slope = (w * dx * (Y - ym[:, None])).sum(axis=1) / sxx
    return np.where((count >= 2) & (sxx > 1e-12), slope, np.nan)


def loglog_slope(eps: Sequence[float] | np.ndarray, gaps: Sequence[float] | np.ndarray) -> float:
    """Slope of log gap against log ε by least squares, over the points with ε > 0 and a gap > 0."""
    e, g = np.asarray(eps, dtype=float), np.asarray(gaps, dtype=float)
    ok = (e > 0) & np.isfinite(g) & (g > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = np.log(np.where(ok, e, 1.0)), np.log(np.where(ok, g, 1.0))
    return float(_ols_slopes(x, y[None], ok[None])[0])


@dataclass(frozen=True, kw_only=True)
class Slope:
    """A fitted log-log slope of a gap against ε, its bootstrap interval and the points it came from."""

    slope: float
    ci: Interval
    eps: np.ndarray
    gap: np.ndarray  # the fitted statistic per ε: |mean paired difference| (clean episodes) or a median
    clean: np.ndarray  # episodes used per ε


def gap_slopes(
    eps: Sequence[float] | np.ndarray,
    differences: dict[str, np.ndarray],
    clean: np.ndarray,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    groups: Groups = None,
) -> dict[str, Slope]:
    """Per method, the log-log slope of |mean over clean episodes of its paired difference| against ε.

    `differences[method]` is (E, K): J_method − J_reference per noise level and episode, where
    episode k is the same noise stream at every ε; `clean` (E, K) marks the episodes kept. With
    `groups`, an episode is kept at an ε only if its whole group is (an antithetic pair enters the
    mean whole or not at all: half of one would undo the cancellation it is drawn for). The
    bootstrap resamples the episodes (or groups) jointly for every ε and every method (the same
    draws for all), so the intervals carry the correlation across ε and are paired across methods.
    """
    e = np.asarray(eps, dtype=float)
    K = np.shape(clean)[1]
    label, count = group_labels(K, groups)
    unclean = ~np.asarray(clean, dtype=bool)
    lost = np.array([np.bincount(label, weights=row, minlength=count) for row in unclean])  # (E, groups)
    keep = (lost[:, label] == 0).astype(float)
    weights = np.vstack([np.ones(K), bootstrap_weights(K, resamples, seed, groups)])
    counts = weights @ keep.T  # (1 + R, E): episodes used per replicate and ε
    out = {}
    for method, d in differences.items():
        d = np.where(keep > 0, d, 0.0)  # an unkept difference may be NaN or ∞: it never enters
        with np.errstate(invalid="ignore", divide="ignore"):
            gaps = np.abs((weights @ d.T) / counts)
            ok = (counts > 0) & np.isfinite(gaps) & (gaps > 0) & (e > 0)
            logs = np.log(np.where(ok, gaps, 1.0))
        slopes = _ols_slopes(np.log(np.where(e > 0, e, 1.0)), logs, ok)
        out[method] = Slope(
            slope=float(slopes[0]),
            ci=_percentiles(slopes[1:], confidence),
            eps=e,
            gap=gaps[0],
            clean=counts[0],
        )
    return out


def median_slopes(
    eps: Sequence[float] | np.ndarray,
    values: np.ndarray,
    *,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    groups: Groups = None,
) -> tuple[Slope, np.ndarray]:
    """The log-log slope of the median of `values` (E, K) against ε > 0, and each ε's median
    interval (E, 2). Column k is the same episode (noise stream) at every ε, so the bootstrap
    resamples columns (or `groups` of them) jointly across ε. A non-finite value ranks worst (+∞);
    a median of +∞ (half the episodes lost) or 0 makes its fit unbounded, ±∞ by the side of the
    grid it lies on, rather than leaving its ε out (NaN if the unbounded points pull both ways)."""
    e = np.asarray(eps, dtype=float)
    if np.any(e <= 0):
        raise ValueError(f"a log-log slope needs ε > 0, got {e}")
    V = np.atleast_2d(ranked(values))
    K = V.shape[1]
    weights = np.vstack([np.ones(K), bootstrap_weights(K, resamples, seed, groups)])
    medians = np.array([weighted_medians(row, weights) for row in V]).T  # (1 + R, E)
    ok = np.isfinite(medians) & (medians > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.log(np.where(ok, medians, 1.0))
        slopes = _ols_slopes(np.log(e), logs, np.ones_like(ok))
        side = np.log(e) - np.log(e).mean()
        pull = np.where(ok, 0.0, np.sign(np.log(medians)) * np.sign(side)).astype(float)
        up, down = (pull > 0).any(axis=1), (pull < 0).any(axis=1)
        torn = (up & down) | (~ok & (side == 0)).any(axis=1)
    slopes = np.where(torn, np.nan, np.where(up, np.inf, np.where(down, -np.inf, slopes)))
    intervals = np.array([_percentiles(medians[1:, j], confidence) for j in range(e.size)])
    fit = Slope(
        slope=float(slopes[0]),
        ci=_percentiles(slopes[1:], confidence),
        eps=e,
        gap=medians[0],
        clean=np.full(e.size, K),
    )
    return fit, intervals
