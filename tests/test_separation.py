"""The fingerprint in the states (`experiments.separation`): on a generated quadrotor world T-PFC's
closed loop parts from NMPC's at O(ε²) and iLQG's at a lower order, already at 8 episodes per ε;
the median slope is exact on exact data and a diverged episode ranks worst instead of vanishing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.worldgen import generate_world
from tpfc.app.domain.scenarios import load_scenario
from tpfc.app.experiments.query import Selection
from tpfc.app.experiments.report import report
from tpfc.app.experiments.separation import largest_state_difference
from tpfc.app.experiments.statistics import median_slopes
from tpfc.app.experiments.sweep import sweep


def test_medians_that_scale_as_eps_squared_have_slope_two_in_every_resample() -> None:
    eps = np.array([0.01, 0.02, 0.05])
    c = np.random.default_rng(3).lognormal(size=40)
    fit, intervals = median_slopes(eps, c[None] * eps[:, None] ** 2, groups=np.arange(40) // 2)
    assert fit.slope == pytest.approx(2.0) and fit.ci == pytest.approx((2.0, 2.0))
    np.testing.assert_allclose(fit.gap, np.median(c) * eps**2)
    assert np.all(intervals[:, 0] <= fit.gap) and np.all(fit.gap <= intervals[:, 1])


def test_a_diverged_episode_ranks_worst_and_moves_the_median() -> None:
    x = np.zeros((5, 2))
    lost = x.copy()
    lost[3, 1] = np.nan
    assert largest_state_difference(lost, x) == np.inf
    values = np.array([[1.0, 2.0, 3.0, np.nan], [1.0, 2.0, 3.0, -np.inf]])
    fit, _ = median_slopes([0.1, 0.2], values)
    np.testing.assert_array_equal(fit.gap, [2.5, 2.5])  # (2 + 3) / 2: the lost one sits above 3


def test_a_median_lost_to_divergence_makes_the_slope_unbounded_not_shorter() -> None:
    eps = np.array([0.01, 0.02, 0.04])
    values = np.random.default_rng(1).lognormal(size=20)[None] * eps[:, None] ** 2
    values[2, :11] = np.nan  # more than half lost at the largest ε: its median is +∞
    fit, _ = median_slopes(eps, values)
    assert fit.slope == np.inf and fit.ci[1] == np.inf
    values[2, :11], values[0, :11] = 1.0, np.nan  # … and at the smallest ε instead: −∞
    assert median_slopes(eps, values)[0].slope == -np.inf


@pytest.mark.parametrize("seed", [1, 2])
def test_on_a_generated_world_t_pfc_parts_from_nmpc_at_eps_squared_and_ilqg_sooner(
    tmp_path: Path, seed: int
) -> None:
    path = str(generate_world("quadrotor", seed, tmp_path))
    methods = ["tpfc-active", "ilqg", "nmpc"]
    store = sweep(
        path,
        methods=methods,
        grid=[0.02, 0.04, 0.08],
        runs=8,
        store_path=tmp_path / "s.sqlite",
        workers=2,
        progress=False,
        replan=False,
    )
    rep = report(store, load_scenario(path).name, methods, replan=False)
    ours, ilqg = rep.separation["tpfc-active"], rep.separation["ilqg"]
    assert 1.7 < ours.slope < 2.3 and ours.ci[0] > ilqg.ci[1]
    assert ours.episodes == 8 and rep.theory_separation_slope == {"tpfc-active": 2.0, "ilqg": 1.0}
    assert np.ptp(ours.spread) < 0.5 * np.mean(ours.spread)  # the distribution keeps its shape
    first = report(store, rep.scenario, methods, replan=False, selection=Selection(runs=4))
    assert {s.episodes for s in first.separation.values()} == {4}  # two whole pairs, for both
