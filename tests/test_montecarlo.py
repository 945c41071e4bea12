"""Closed loop on the noisy model: common random numbers, ε = 0, feedback, replanning (and not), NaNs."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import planned, scenario
from tpfc.app.domain.initial_guess import Guess
from tpfc.app.domain.methods import make_policy
from tpfc.app.experiments.runner import batch_json, run_episodes
from tpfc.app.experiments.summary import summary
from tpfc.app.plants.model import ModelPlant, episode_noise
from tpfc.controllers.nmpc import NMPC
from tpfc.controllers.replanning import ReplanRule
from tpfc.controllers.tpfc import TPFC


def fresh(name: str, method: str = "tpfc", threshold: float | None = None) -> TPFC:
    """A policy sharing the cached nominal and planner, with its own per-episode state."""
    base = planned(name, method)
    assert isinstance(base, TPFC)
    rule = base.rule if threshold is None else ReplanRule(threshold, base.rule.min_interval)
    policy = TPFC(base.problem, base.guess, base.variant, rule=rule, planner=base.planner)
    policy.adopt(base.nominal)
    return policy


def test_the_same_seed_gives_identical_episodes_and_another_seed_does_not() -> None:
    pb = planned("car-paper").problem
    a = run_episodes(pb, fresh("car-paper"), ModelPlant(pb, 0.05, seed=7), range(12))
    b = run_episodes(pb, fresh("car-paper"), ModelPlant(pb, 0.05, seed=7), range(12))
    c = run_episodes(pb, fresh("car-paper"), ModelPlant(pb, 0.05, seed=8), range(12))
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.cost, b.cost)
    assert not np.allclose(a.cost, c.cost)


def test_an_episode_sees_the_same_noise_whatever_batch_it_runs_in() -> None:
    pb = planned("car-paper").problem
    whole = run_episodes(pb, fresh("car-paper", threshold=0), ModelPlant(pb, 0.1, 3), range(6))
    part = run_episodes(pb, fresh("car-paper", threshold=0), ModelPlant(pb, 0.1, 3), [4, 2])
    np.testing.assert_allclose(part.x, whole.x[[4, 2]], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(episode_noise(3, 4, 5, 2), episode_noise(3, 4, 5, 2))


def test_antithetic_episodes_come_in_mirrored_pairs_of_standard_normal_draws() -> None:
    pairs = [episode_noise(3, e, 400, 3, antithetic=True) for e in range(6)]
    for k in range(3):
        np.testing.assert_array_equal(pairs[2 * k + 1], -pairs[2 * k])
    np.testing.assert_array_equal(pairs[0], episode_noise(3, 0, 400, 3))
    assert not np.allclose(pairs[2], pairs[0]) and not np.allclose(pairs[2], episode_noise(3, 2, 400, 3))
    draws = np.concatenate(pairs[0::2]).ravel()
    assert abs(draws.mean()) < 0.05 and draws.std() == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("name", ["car-paper", "trailers-paper", "quadrotor"])
def test_without_noise_the_closed_loop_is_the_nominal(name: str) -> None:
    policy = fresh(name)
    pb = policy.problem
    batch = run_episodes(pb, policy, ModelPlant(pb, 0.0), range(3))
    np.testing.assert_allclose(batch.x, np.repeat(policy.nominal.x[None], 3, axis=0), atol=1e-6)
    np.testing.assert_allclose(batch.cost, policy.nominal.cost, rtol=1e-6)
    assert batch.reached.all() and batch.replans.sum() == 0


def open_loop_costs(policy: TPFC, eps: float, runs: int) -> np.ndarray:
    """The nominal controls applied blindly: what feedback has to beat."""
    pb, nom = policy.problem, policy.nominal
    plant = ModelPlant(pb, eps, seed=0)
    X = [plant.reset(range(runs))]
    for t in range(pb.N):
        X.append(plant.step(np.tile(nom.u[t], (runs, 1))))
    return pb.trajectory_cost(np.stack(X, axis=1), np.tile(nom.u[None], (runs, 1, 1)))


@pytest.mark.parametrize("name", ["car-paper", "quadrotor"])
def test_feedback_beats_the_open_loop_nominal_under_noise(name: str) -> None:
    policy = fresh(name, "tpfc-active", threshold=0)
    pb = policy.problem
    batch = run_episodes(pb, policy, ModelPlant(pb, 0.05, seed=0), range(40))
    blind = open_loop_costs(policy, 0.05, 40)
    assert np.median(batch.cost) < 0.5 * np.median(blind)
    assert batch.reached.mean() >= 0.8


def test_replanning_fires_on_the_cost_fraction_and_resets_it() -> None:
    policy = fresh("car-paper", "tpfc-active", threshold=0.01)
    pb = policy.problem
    batch = run_episodes(pb, policy, ModelPlant(pb, 0.1, seed=1), range(4))
    assert batch.replans.sum() > 0
    assert policy.stats().replan_failures.sum() == 0
    assert summary(batch).replans_mean == pytest.approx(batch.replans.mean())
    t = pb.N - 1
    assert np.all(policy.cost_fraction(t, policy._x[:, t]) == 0.0)


class NaNAfter(ModelPlant):
    """The model plant, except episode 0's state turns NaN at step 5 (a simulator blow-up)."""

    def step(self, U: np.ndarray) -> np.ndarray:
        X = super().step(U)
        if self._t >= 5:
            self._X[0] = np.nan
            X[0] = np.nan
        return X


def test_a_diverged_episode_is_reported_and_spares_the_others() -> None:
    policy = fresh("car-paper", threshold=0.1)
    pb = policy.problem
    batch = run_episodes(pb, policy, NaNAfter(pb, 0.02, seed=0), range(3))
    assert batch.diverged.tolist() == [True, False, False]
    assert np.isnan(batch.cost[0]) and np.isfinite(batch.cost[1:]).all()
    stats = summary(batch)
    payload = batch_json(method="tpfc", eps=0.02, stats=stats, batch=batch, wall_time_s=0.0)
    assert stats.diverged_rate == pytest.approx(1 / 3) and payload["costs"] == [None, *batch.cost[1:]]
    assert stats.cost_mean == pytest.approx(np.mean(batch.cost[1:])) and stats.cost_mean_excluded == 1
    assert stats.cost_median == max(batch.cost[1:])  # the lost episode ranks worst, not dropped
    assert stats.runs == 3 and stats.diverged_rate_ci[0] > 0


def test_without_replanning_the_feedback_stays_on_its_own_nominal() -> None:
    base = planned("car-paper", "tpfc-active")
    sc, pb = scenario("car-paper"), base.problem
    policy = make_policy(sc, "tpfc-active", Guess(*base.guess, 0.0), replan=False)
    assert isinstance(policy, TPFC) and policy.rule.threshold == 0
    policy.adopt(base.nominal)
    still = run_episodes(pb, policy, ModelPlant(pb, 0.1, seed=1), range(4))
    replanned = run_episodes(pb, fresh("car-paper", "tpfc-active"), ModelPlant(pb, 0.1, seed=1), range(4))
    assert still.replans.sum() == 0 < replanned.replans.sum()
    assert isinstance(
        make_policy(sc, "nmpc", Guess(*base.guess, 0.0), replan=False), NMPC
    )  # re-solves anyway


def test_negative_noise_is_refused() -> None:
    with pytest.raises(ValueError, match="eps"):
        ModelPlant(planned("car-paper").problem, -0.1)
