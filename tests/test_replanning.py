"""Replans warm-started from the first-order prediction of the new optimum: closer to it than the
nominal is, cheaper to converge from, and timed with their gains."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from tests.helpers import planned, scenario
from tpfc.app.experiments.bench import bench
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.planner import Planner
from tpfc.controllers.replanning import cost_gaps
from tpfc.controllers.warmstart import FirstOrderStart


@functools.cache
def drifted(method: str, eps: float = 0.05) -> np.ndarray:
    """Episode 0 of the noisy model (N+1, n) under a policy that never replans."""
    policy = planned("car-paper", method)  # a copy of its own: its rule is this test's to set
    policy.rule = dataclasses.replace(policy.rule, threshold=0.0)
    return run_episodes(policy.problem, policy, ModelPlant(policy.problem, eps, 0), [0]).x[0]


def drifted_state(method: str, t: int) -> np.ndarray:
    return drifted(method)[t]


def test_a_planned_policy_is_each_tests_own() -> None:
    """A rule set on one copy (as `drifted` sets it) leaves the next copy with the scenario's
    rule, on the same nominal and compiled planner."""
    mine = planned("car-paper", "tpfc-active")
    mine.rule = dataclasses.replace(mine.rule, threshold=0.0)
    other = planned("car-paper", "tpfc-active")
    assert other.rule.threshold == scenario("car-paper").spec.replan.threshold > 0
    assert other.nominal is mine.nominal and other.planner is mine.planner


def test_the_prediction_is_the_new_optimum_to_first_order() -> None:
    """Its error in the controls and the dynamics multipliers shrinks with the square of the
    perturbation (the nominal's only linearly)."""
    policy = planned("car-paper", "tpfc-active")
    nom, g, pb = policy.nominal, policy.gains, policy.problem
    t, tail, start = 60, slice(60 * pb.model.nx, None), FirstOrderStart(pb)
    errors = []
    for scale in (0.1, 0.01):
        x = nom.x[t] + scale * np.array([0.02, -0.02, 0.01, 0.01])
        exact = policy.planner.solve(x, t0=t, warm=nom)
        predicted = start.predict(nom, x, t, K=g.K, G=g.G, P=g.P)
        errors.append(
            [np.abs(w.u[t:] - exact.u[t:]).max() for w in (predicted, nom)]
            + [np.abs(w.lam_g[tail] - exact.lam_g[tail]).max() for w in (predicted, nom)]
        )
    shrink = np.array(errors[0]) / np.array(errors[1])  # u: prediction, nominal; λ: prediction, nominal
    assert shrink[0] > 50 and shrink[2] > 50
    assert 5 < shrink[1] < 20 and 5 < shrink[3] < 20


def test_replans_from_the_prediction_reach_the_same_optima_in_fewer_iterations() -> None:
    """From where a noisy episode has drifted at several times, summed over them."""
    policy = planned("car-paper", "tpfc-active")
    nom, g, pb = policy.nominal, policy.gains, policy.problem
    start, iterations = FirstOrderStart(pb), np.zeros(2, dtype=int)
    for t in (40, 80, 120, 160):
        x = drifted_state("tpfc-active", t)
        from_nominal = policy.planner.solve(x, t0=t, warm=nom)
        from_prediction = policy.planner.solve(x, t0=t, warm=start.predict(nom, x, t, K=g.K, G=g.G, P=g.P))
        assert from_prediction.cost == pytest.approx(from_nominal.cost, rel=1e-8)
        iterations += (from_prediction.iterations, from_nominal.iterations)
    assert iterations[0] < iterations[1]


@pytest.mark.parametrize("method", ["tpfc-active", "tpfc", "tlqr"])
def test_replans_are_timed_with_their_gains_and_counted(method: str) -> None:
    policy = planned("car-paper", method)
    pb = policy.problem
    batch = run_episodes(pb, policy, ModelPlant(pb, 0.08, 0), range(3))
    stats = policy.stats()
    assert stats.solves == int(batch.replans.sum() + stats.replan_failures.sum()) > 0
    assert stats.replan_mean_s == pytest.approx(stats.replan_time_s / stats.solves)
    assert stats.iterations.sum() > 0


def test_replans_cost_what_a_cold_tight_re_solve_from_the_same_state_costs() -> None:
    policy = planned("car-paper", "tpfc-active")
    policy.recording = True
    pb = policy.problem
    batch = run_episodes(pb, policy, ModelPlant(pb, 0.1, 0), range(3))
    records = policy.records
    assert len(records) == int(batch.replans.sum()) > 0
    tight = Planner(pb, policy.planner.solver, tol=1e-10)
    assert np.all(cost_gaps(records, tight) < 1e-6)
    dearer = [dataclasses.replace(r, cost=1.01 * r.cost) for r in records[:1]]
    assert cost_gaps(dearer, tight)[0] == pytest.approx(0.01, rel=1e-4)


def test_bench_reports_the_replans_cost_gap_beside_their_mean_time() -> None:
    rows = bench(scenario("quadrotor"), ["tpfc-active", "ilqg"], runs=8, eps=0.2, seed=0).to_json()["methods"]
    assert isinstance(rows, dict)
    active, ilqg = rows["tpfc-active"], rows["ilqg"]
    assert active["replans_mean"] > 0 and active["replan_mean_s"] > 0
    assert 0 <= active["replan_cost_gap"] < 1e-6
    assert ilqg["replan_cost_gap"] is None  # iLQG never replans
