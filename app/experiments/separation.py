"""The fingerprint in the states: how far each law's closed loop strays from NMPC's on the same noise.

T-PFC's control is NMPC's to first order in the state deviation, so on the same noise its states
part from NMPC's at O(ε²); a law whose gain is wrong at first order — T-LQR's own weights, iLQG's
gains without the dynamics' second-order terms, the paper's gains where a bound is active — parts
at O(ε). Per episode the statistic is the largest difference of any state at any step,
max_t ‖x_t − x_t^NMPC‖_∞ (+∞ if either diverged); per ε its **median** over the paired episodes,
and the least-squares slope of log median against log ε, with a bootstrap interval that resamples
episodes (antithetic pairs) jointly across ε. It complements the cost fingerprint (`analysis`):

* a median needs no clean rule — an episode lost to a barrier ranks worst instead of being left
  out — and is not moved by the few episodes that set a mean of exponential barrier costs;
* the **spread** (the 90th percentile over the median, per ε) checks the small-noise regime: there
  the separation is ε² (or ε) times a distribution that does not depend on ε, so the spread stays
  put as ε changes. A spread that jumps says some episodes have left the regime — their NMPC
  answers the same state deviation in a way no linear law does — and a slope measured there is
  not yet the asymptotic one, however many episodes are run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpfc.app.experiments.query import Query, groups
from tpfc.app.experiments.statistics import median_slopes, ranked

SPREAD_QUANTILE = 0.9


@dataclass(frozen=True, kw_only=True)
class Separation:
    """One method's separation from the reference over the ε grid."""

    slope: float
    ci: tuple[float, float]
    eps: np.ndarray
    median: np.ndarray  # per ε
    median_ci: np.ndarray  # (E, 2)
    spread: np.ndarray  # per ε: the SPREAD_QUANTILE quantile / the median (∞ or NaN for a median of 0, ∞)
    episodes: int  # paired episodes at every ε, the same for every method


def largest_state_difference(x: np.ndarray, reference: np.ndarray) -> float:
    """max over steps and states of |x − reference|; +∞ where either is not finite."""
    d = np.abs(x - reference)
    return float(np.where(np.isfinite(d), d, np.inf).max())


def separations(q: Query) -> dict[str, Separation]:
    """Per method other than the reference, its separation over the ε > 0 every method of the sweep
    shares, on the episodes every one of them holds at each of those ε (with antithetic noise,
    whole pairs only), so every method's statistics and bootstrap draws are of the same episodes —
    paired, as the cost fingerprint's are. {} without the reference."""
    data, grid = q.shared_grid()
    if not grid:
        return {}
    keys = q.paired_streams(data, grid)
    order = sorted(keys)
    if not order:
        return {}
    others = [m for m in q.methods if m != q.reference]
    D = {m: np.empty((len(grid), len(order))) for m in others}
    for i, eps in enumerate(grid):
        ref = q.store.keyed_trajectories(q.scenario, q.reference, eps, keys)
        for m in others:
            mine = q.store.keyed_trajectories(q.scenario, m, eps, keys)
            D[m][i] = [largest_state_difference(mine[k], ref[k]) for k in order]
    out = {}
    for m in others:
        fit, intervals = median_slopes(grid, D[m], groups=groups(q.store, order))
        with np.errstate(divide="ignore", invalid="ignore"):  # a median of 0 or ∞: spread ∞ or NaN
            spread = np.quantile(ranked(D[m]), SPREAD_QUANTILE, axis=1, method="inverted_cdf") / fit.gap
        out[m] = Separation(
            slope=fit.slope,
            ci=fit.ci,
            eps=fit.eps,
            median=fit.gap,
            median_ci=intervals,
            spread=spread,
            episodes=len(order),
        )
    return out
