"""The statistics of results: intervals against known values and scipy, lost episodes ranking worst,
the slope fit on data with a known exponent, strict JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from tests.helpers import strict_load
from tpfc.app.experiments.outcomes import Outcomes
from tpfc.app.experiments.statistics import (
    gap_slopes,
    loglog_slope,
    median_ci,
    paired_ratio,
    rate,
    trimmed_mean,
    wilson,
)
from tpfc.app.experiments.summary import summary
from tpfc.app.runtime.jsonio import write_json


def outcomes(costs: np.ndarray, reached: np.ndarray | None = None) -> Outcomes:
    """Episodes with these costs, a NaN one diverged, none collided nor replanned."""
    n = costs.size
    return Outcomes(
        keys=[(0, k) for k in range(n)],
        cost=costs,
        collided=np.zeros(n, bool),
        reached=np.zeros(n, bool) if reached is None else reached,
        diverged=np.isnan(costs),
        replans=np.zeros(n, int),
        online_solves=np.zeros(n, int),
        solver_failures=np.zeros(n, int),
    )


def count_nulls(value: object) -> int:
    if isinstance(value, dict):
        return sum(count_nulls(v) for v in value.values())
    if isinstance(value, list):
        return sum(count_nulls(v) for v in value)
    return int(value is None)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    # Newcombe (1998), "Two-sided confidence intervals for the single proportion", Table I (Wilson score)
    [(81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718)],
)
def test_wilson_intervals_are_newcombes_and_scipys(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson(k, n)
    assert got == pytest.approx((lo, hi), abs=1e-4)
    ref = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    assert got == pytest.approx((ref.low, ref.high), abs=1e-12)
    assert rate([True] * k + [False] * (n - k)) == (pytest.approx(k / n), got)


def test_the_median_interval_covers_the_true_median_about_95_times_in_100() -> None:
    rng = np.random.default_rng(1)
    covered = 0
    for trial in range(300):
        sample = rng.exponential(1.0, 40)  # true median ln 2
        _, (lo, hi) = median_ci(sample, resamples=1000, seed=trial)
        covered += lo <= np.log(2) <= hi
    assert 0.90 <= covered / 300 <= 0.99


def test_the_median_interval_is_scipys_percentile_bootstrap_and_reproducible() -> None:
    sample = np.random.default_rng(2).lognormal(10.0, 0.5, 60)
    median, (lo, hi) = median_ci(sample, resamples=20_000)
    # scipy's own percentile bootstrap, seeded (an unseeded reference made this test fail at random);
    # 20 000 resamples put both intervals on the same or the neighbouring order statistics
    ref = stats.bootstrap(
        (sample,), np.median, confidence_level=0.95, n_resamples=20_000, method="percentile",
        rng=np.random.default_rng(0),
    )  # fmt: skip
    assert median == np.median(sample)
    assert lo == pytest.approx(ref.confidence_interval.low, rel=0.01)
    assert hi == pytest.approx(ref.confidence_interval.high, rel=0.01)
    assert median_ci(sample, resamples=20_000) == (median, (lo, hi))


def test_a_diverged_episode_ranks_as_the_worst_cost_and_is_never_dropped() -> None:
    costs = np.array([1.0, 2.0, 3.0, np.nan, np.nan])  # two lost episodes out of five
    median, (_, hi) = median_ci(costs)
    assert median == 3.0  # dropping them would say 2.0
    assert hi == np.inf  # so many lost that the median's upper bound is unbounded
    assert trimmed_mean([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, np.nan]) == (5.5, 2)
    s = summary(outcomes(costs, reached=np.ones(5, bool)))
    assert s.runs == 5 and s.cost_mean == 2.0 and s.cost_mean_excluded == 2
    assert s.diverged_rate == 0.4 and s.to_json()["diverged_rate_ci"] == list(wilson(2, 5))


def test_the_paired_ratio_sees_a_small_gain_that_unpaired_noise_would_hide() -> None:
    rng = np.random.default_rng(3)
    common = rng.lognormal(8.0, 1.0, 50)  # the same noise draws dominate both methods' costs
    ref, better = common * 1.02, common
    ratio, (_, hi) = paired_ratio(better, ref)
    assert ratio == pytest.approx(1 / 1.02) and hi < 1.0
    unpaired = paired_ratio(better, rng.permutation(ref))[1]
    assert unpaired[0] < 1.0 < unpaired[1]
    with pytest.raises(ValueError, match="paired"):
        paired_ratio(better, ref[:10])


def test_the_slope_fit_recovers_a_known_exponent_with_an_interval_around_it() -> None:
    eps = np.array([0.02, 0.04, 0.06, 0.08, 0.1])
    assert loglog_slope(eps, 7.0 * eps**3) == pytest.approx(3.0)
    assert loglog_slope(np.r_[0.0, eps], np.r_[5.0, 2 * eps**2]) == pytest.approx(2.0)  # ε = 0 is left out
    rng = np.random.default_rng(4)
    K = 200
    omega = rng.standard_normal(K)
    # per-episode differences: a mean of c ε^p plus noise of the same episode at every ε
    cubic = 50 * eps[:, None] ** 3 * (1 + 0.5 * omega[None])
    square = 5 * eps[:, None] ** 2 * (1 + 0.5 * rng.standard_normal(K)[None])
    clean = np.ones((len(eps), K), dtype=bool)
    clean[-1, :10] = False  # excluded episodes never enter, whatever they hold
    cubic[-1, :10] = np.inf
    fits = gap_slopes(eps, {"cubic": cubic, "square": square}, clean)
    assert fits["cubic"].slope == pytest.approx(3.0, abs=0.05)
    assert fits["cubic"].ci[0] < 3.0 < fits["cubic"].ci[1]
    assert fits["square"].ci[0] < 2.0 < fits["square"].ci[1] < fits["cubic"].ci[0]
    assert fits["cubic"].clean.tolist() == [K, K, K, K, K - 10]


def test_json_of_infinite_and_nan_statistics_is_strict(tmp_path) -> None:
    costs = np.array([1e31, np.inf, np.nan, 5.0])
    s = summary(outcomes(costs)).to_json()
    nulled = write_json(tmp_path / "s.json", s | {"costs": costs})
    text = (tmp_path / "s.json").read_text()
    loaded = strict_load(text)
    assert isinstance(loaded, dict) and loaded["costs"] == [1e31, None, None, 5.0]
    assert loaded["cost_median"] is None and loaded["cost_mean"] == pytest.approx(5e30)  # ∞ median: null
    assert nulled == count_nulls(loaded) >= 4  # each null is a non-finite value, and counted
    with pytest.raises(ValueError, match="Infinity"):
        strict_load(json.dumps({"x": float("inf")}))


def test_grouped_bootstrap_resamples_pairs_so_duplicates_add_no_false_precision() -> None:
    costs = np.random.default_rng(2).lognormal(size=150)
    twice, pairs = np.repeat(costs, 2), np.repeat(np.arange(150), 2)
    width = lambda ci: ci[1] - ci[0]  # noqa: E731
    alone = median_ci(costs, seed=3)[1]
    grouped = median_ci(twice, seed=3, groups=pairs)[1]
    naive = median_ci(twice, seed=3)[1]
    # each pair is one draw: resampling pairs gives the single-draw interval, resampling episodes
    # pretends 300 draws and shrinks it by about √2
    assert width(grouped) == pytest.approx(width(alone), rel=0.15)
    assert width(naive) < 0.85 * width(grouped)
    ratio, ci = paired_ratio(twice, twice * 1.1, groups=pairs)
    assert ratio == pytest.approx(1 / 1.1) and ci[0] == pytest.approx(ci[1])


def test_an_antithetic_slope_is_tight_and_a_pair_missing_its_mirror_is_left_out() -> None:
    eps = np.array([0.02, 0.04, 0.06, 0.08, 0.1])
    K = 40
    z = np.repeat(np.random.default_rng(5).standard_normal(K // 2), 2) * np.tile([1.0, -1.0], K // 2)
    # a mean gap of ε⁴ under an odd ε³ term ten times its size at ε = 0.1: mirrored pairs cancel it
    d = eps[:, None] ** 4 + 10 * eps[:, None] ** 3 * z[None]
    clean = np.ones((len(eps), K), dtype=bool)
    clean[-1, 3] = False  # the mirror of episode 2 is lost at the last ε: episode 2 leaves with it
    pairs = np.arange(K) // 2
    fit = gap_slopes(eps, {"m": d}, clean, groups=pairs)["m"]
    assert fit.slope == pytest.approx(4.0, abs=1e-6) and fit.ci[1] - fit.ci[0] < 1e-6
    assert fit.clean.tolist() == [K, K, K, K, K - 2]
    loose = gap_slopes(eps, {"m": d}, clean)["m"]  # the same episodes taken one by one
    assert loose.ci[1] - loose.ci[0] > 0.5
