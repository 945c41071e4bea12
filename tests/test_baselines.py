"""The baselines: iLQG on known optima, T-LQR's Riccati gains, NMPC without noise."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import linear_quadratic_problem, planned, scenario
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.gains import GainComputer
from tpfc.controllers.guess.rrt import kinodynamic_rrt
from tpfc.controllers.guess.strategies import detour_line
from tpfc.controllers.ilqg import CONVERGED, ILQG, ILQGPolicy, box_qp
from tpfc.controllers.nmpc import NMPC
from tpfc.controllers.planner import Planner
from tpfc.controllers.tlqr import TLQR


def test_ilqg_reaches_the_lq_optimum_and_its_gain_is_lqrs() -> None:
    pb = linear_quadratic_problem()
    plan = Planner(pb).solve(pb.x0)
    result = ILQG(pb).solve(pb.x0, (np.zeros((pb.N + 1, 4)), np.zeros((pb.N, 2))))
    assert result.converged
    assert result.cost == pytest.approx(plan.cost, rel=1e-9)
    np.testing.assert_allclose(result.u, plan.u, atol=1e-6)
    lqr = GainComputer(pb).compute(plan).K  # = finite-horizon LQR (test_gains)
    np.testing.assert_allclose(result.K, lqr, atol=1e-9)


def rrt_guess(name: str) -> tuple[np.ndarray, np.ndarray]:
    """A guess iLQG's tracker can follow: the kinodynamic RRT's branch (a dynamically consistent
    path) for the ground vehicles, the detour line for the quadrotor."""
    pb = scenario(name).problem
    if pb.model.point_dim != 2:
        return detour_line(pb)
    branch = kinodynamic_rrt(pb, seed=0, max_barrier=2000.0, max_nodes=10000)
    return branch.x, branch.u


@pytest.mark.parametrize("name", ["quadrotor", "trailers-paper"])
def test_ilqg_from_an_rrt_guess_converges_to_the_optimum_ipopt_reaches_from_it(name: str) -> None:
    pb, guess = scenario(name).problem, rrt_guess(name)
    ipopt = Planner(pb).solve(pb.x0, guess=guess)
    result = ILQG(pb, max_iter=300).solve(pb.x0, guess)
    assert result.converged, result.reason
    assert result.cost == pytest.approx(ipopt.cost, rel=1e-3)


def test_ilqg_on_car_paper_converges_to_ipopts_optimum_from_the_same_guess() -> None:
    """Its start is Ipopt's optimum from the guess (from the guess itself iLQG stops 0.5 % short of
    it, controllers.ilqg); iLQG must confirm that optimum and keep it as its nominal."""
    base = planned("car-paper")
    policy = ILQGPolicy(base.problem, base.guess)
    policy.plan(base.problem.x0)
    nominal = policy.nominal
    assert nominal.status in CONVERGED and nominal.iterations < 20
    assert nominal.cost == pytest.approx(base.nominal.cost, rel=1e-6)
    np.testing.assert_allclose(nominal.u, base.nominal.u, atol=1e-3)
    assert nominal.solve_time_s > 0  # Ipopt's solve and its own iterations


def test_box_qp_solves_a_bound_constrained_quadratic() -> None:
    H, g = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([-4.0, 1.0])
    x, free = box_qp(H, g, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), x0=np.zeros(2))
    # unconstrained optimum (2.43, -2.21) is outside: both bounds bind, x = (1, -1)
    np.testing.assert_allclose(x, [1.0, -1.0])
    assert not free.any()
    x, free = box_qp(H, np.array([-1.0, 0.0]), -np.ones(2) * 5, np.ones(2) * 5, x0=np.zeros(2))
    np.testing.assert_allclose(x, np.linalg.solve(H, [1.0, 0.0]), atol=1e-10)
    assert free.all()


def test_tlqr_gains_are_riccati_gains_of_its_own_weights() -> None:
    pb = linear_quadratic_problem()
    same = (2 * pb.cost.W_x, 2 * pb.cost.W_f, 2 * pb.cost.W_u)
    policy = TLQR(pb, (np.zeros((pb.N + 1, 4)), np.zeros((pb.N, 2))), same)
    policy.plan(pb.x0)
    # with the nominal's own (Hessian) weights on an LQ problem, T-LQR is T-PFC
    tpfc = GainComputer(pb).compute(policy.nominal).K
    np.testing.assert_allclose(policy.gains.K, tpfc, atol=1e-9)
    other = TLQR(pb, policy.guess, (np.eye(4), 25 * np.eye(4), np.diag([0.5, 1.0])))
    other.plan(pb.x0)
    assert np.abs(other.gains.K - tpfc).max() > 0.1


def test_nmpc_without_noise_reproduces_the_nominal() -> None:
    base = planned("trailers-paper")
    pb = base.problem
    nmpc = NMPC(pb, base.guess, base.planner)
    nmpc.adopt(base.nominal)
    batch = run_episodes(pb, nmpc, ModelPlant(pb, 0.0), range(1))
    np.testing.assert_allclose(batch.x[0], base.nominal.x, atol=1e-4)
    assert batch.cost[0] == pytest.approx(base.nominal.cost, rel=1e-5)
    stats = nmpc.stats()
    assert stats.replan_failures.sum() == 0 and stats.replans[0] == pb.N - 1
