"""Online solves and failed ones are counted for every method, never hidden: a solve stopped by its
iteration cap and one that stops at Ipopt's acceptable level both count; the counts reach the
statistics and the store; a store from before the counts still opens and resumes; the fingerprint
leaves out the episodes where NMPC itself failed and says how many."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import fabricated, planned, scenario
from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.experiments.report import report
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.experiments.store import Store
from tpfc.app.experiments.summary import summary
from tpfc.app.experiments.sweep import sweep
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.backends import ACCEPTABLE
from tpfc.controllers.nmpc import NMPC
from tpfc.controllers.planner import Planner


def nmpc_on(planner: Planner) -> NMPC:
    """NMPC re-solving with `planner`, from the quadrotor's nominal solved by the usual one."""
    base = planned("quadrotor", "tpfc-active")
    policy = NMPC(base.problem, base.guess, planner)
    policy.adopt(base.nominal)
    return policy


def test_nmpc_solves_capped_at_two_iterations_fail_and_are_counted_not_hidden() -> None:
    pb = planned("quadrotor", "tpfc-active").problem
    policy = nmpc_on(Planner(pb, "ipopt", max_iter=2))
    batch = run_episodes(pb, policy, ModelPlant(pb, 0.05, seed=0), range(2))
    stats = policy.stats()
    assert np.all(batch.online_solves == pb.N - 1)  # one a step, but the first (on the nominal)
    assert np.all(batch.solver_failures > 0) and np.array_equal(batch.solver_failures, stats.replan_failures)
    s = summary(batch)
    assert s.solver_failures == int(batch.solver_failures.sum()) > 0
    assert s.online_solves_mean == pb.N - 1
    lo, hi = s.solver_failure_rate_ci
    assert lo <= s.solver_failure_rate == s.solver_failures / (2 * (pb.N - 1)) <= hi
    assert s.failure_note() is not None and "online solves failed" in str(s.failure_note())


def test_a_solve_stopped_at_ipopts_acceptable_level_is_used_and_counted_as_failed() -> None:
    pb = planned("quadrotor", "tpfc-active").problem
    loose = {"acceptable_iter": 1, "acceptable_tol": 1e10, "acceptable_dual_inf_tol": 1e10}
    loose |= {"acceptable_constr_viol_tol": 1e10, "acceptable_compl_inf_tol": 1e10}
    policy = nmpc_on(Planner(pb, "ipopt", options=loose))
    X = policy.nominal.x[1][None] + 0.05  # a state off the nominal: the warm start is no optimum
    policy.start(1)
    policy.act(1, X)
    plan = policy._plans[0]
    assert plan.status == ACCEPTABLE and plan is not policy.nominal  # its control is used
    stats = policy.stats()
    assert stats.online_solves.tolist() == [1] and stats.replan_failures.tolist() == [1]


def test_a_method_that_solves_nothing_online_has_no_failures_and_a_rate_of_zero() -> None:
    sc = scenario("quadrotor")
    policy = planned_policy(sc, "ilqg", scenario_guess(sc))
    batch = run_episodes(sc.problem, policy, ModelPlant(sc.problem, 0.05, seed=0), range(2))
    s = summary(batch)
    assert s.online_solves_mean == 0 and s.solver_failures == 0
    assert s.solver_failure_rate == 0.0 and s.solver_failure_rate_ci == (0.0, 1.0)
    assert s.failure_note() is None


def old_store(path: Path) -> None:
    """Make a store as it was before the online solves were recorded: drop their columns."""
    with sqlite3.connect(path) as db:
        for column in ("online_solves", "solver_failures"):
            db.execute(f"ALTER TABLE episodes DROP COLUMN {column}")


def test_a_store_from_before_the_counts_opens_resumes_and_says_they_are_unknown(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    args = {"methods": ["tpfc-active"], "grid": [0.05], "workers": 1, "progress": False}
    sweep("quadrotor", **args, runs=2, store_path=path).close()
    old_store(path)
    store = sweep("quadrotor", **args, runs=4, store_path=path)  # resumed: 2 more episodes
    o = store.outcomes("quadrotor", "tpfc-active")[0.05]
    assert o.keys == [(0, k) for k in range(4)]
    assert np.isnan(o.online_solves[:2]).all() and o.online_solves[2:].tolist() == [0, 0]
    row = report(store, "quadrotor", ["tpfc-active"]).table[0]
    assert row.summary.solver_failures is None and np.isnan(row.summary.online_solves_mean)
    assert row.to_json()["solver_failures"] is None


def test_the_fingerprint_leaves_out_the_episodes_where_nmpc_failed_and_says_how_many(
    tmp_path: Path,
) -> None:
    store = Store(tmp_path / "f.sqlite")
    store.claim_noise("independent")
    eps, K = [0.02, 0.04], 6
    for e in eps:
        failures = [1, 0, 0, 0, 0, 0] if e == 0.04 else [0] * K  # NMPC failed a solve in episode 0
        store.add(fabricated([100.0] * K, failures=failures), scenario="s", method="nmpc", eps=e)
        store.add(fabricated([100.0 + e**2 * (k + 1) for k in range(K)]), scenario="s", method="a", eps=e)
    rep = report(store, "s", ["a", "nmpc"])
    assert rep.slopes["a"].clean.tolist() == [6, 5] and rep.reference_failed.tolist() == [0, 1]
    gaps = rep.episode_gaps["a"]
    assert gaps.episodes == 5 and gaps.reference_failed == 1  # episode 0 left out at every ε
    assert gaps.slope == pytest.approx(2.0)
    nmpc = next(r for r in rep.table if r.method == "nmpc" and r.eps == 0.04)
    assert nmpc.summary.solver_failures == 1 and nmpc.summary.solver_failure_rate == pytest.approx(1 / 6)
    payload = rep.to_json()
    assert payload["reference_failed_episodes"].tolist() == [0, 1]  # type: ignore[attr-defined]
