"""The planner on every bundled scenario and every backend, its warm start, its tail problems and
its failures."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from tests.helpers import planned, scenario
from tpfc.app.domain.scenarios import ScenarioError, bundled_names, with_solver
from tpfc.controllers.backends import SOLVERS, find_solver
from tpfc.controllers.planner import ACCEPTED, Plan, Planner, PlanningError


@functools.cache
def nominal_by(name: str, solver: str) -> Plan:
    """The nominal that `solver` reaches from the scenario's guess."""
    policy = planned(name)
    return Planner(policy.problem, solver).solve(policy.problem.x0, guess=policy.guess)


@pytest.mark.parametrize("name", bundled_names())
def test_every_bundled_scenario_plans_to_ipopt_success_near_its_goal(name: str) -> None:
    policy = planned(name)
    nom, pb = policy.nominal, policy.problem
    assert nom.status in ACCEPTED
    assert np.isfinite(nom.cost) and nom.cost > 0
    np.testing.assert_allclose(nom.x[0], pb.x0, atol=1e-9)
    assert pb.goal_distance(nom.x[-1]) < pb.goal_tolerance
    slack = 1e-7 * np.maximum(1.0, np.abs(pb.u_upper - pb.u_lower))  # Ipopt's bound_relax_factor
    assert np.all(nom.u >= pb.u_lower - slack) and np.all(nom.u <= pb.u_upper + slack)
    # the nominal obeys the model: x̄_{t+1} = F(x̄_t, ū_t)
    np.testing.assert_allclose(pb.step(nom.x[:-1], nom.u), nom.x[1:], atol=1e-7)
    assert not pb.collisions(nom.x).any() or name == "trailers-paper"


def test_trailers_paper_nominal_grazes_the_authors_ellipse_only_briefly() -> None:
    policy = planned("trailers-paper")
    assert policy.problem.collisions(policy.nominal.x).sum() <= 8


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", ["car-paper", "quadrotor"])
def test_every_backend_reaches_ipopts_optimum_from_the_same_guess(name: str, solver: str) -> None:
    reference, plan = nominal_by(name, "ipopt"), nominal_by(name, solver)
    assert plan.solver == find_solver(solver).cold.name and plan.optimal
    assert abs(plan.cost - reference.cost) <= 1e-4 * reference.cost
    np.testing.assert_allclose(plan.u, reference.u, atol=1e-3)
    np.testing.assert_allclose(
        plan.lam_g, reference.lam_g, rtol=1e-3, atol=1e-3 * np.abs(reference.lam_g).max()
    )


@pytest.mark.parametrize("solver", SOLVERS)
def test_tail_problem_from_the_nominal_reproduces_the_nominal_tail(solver: str) -> None:
    """Bellman: re-solving from x̄_t at time t, warm from the nominal, gives back (x̄, ū) from t on,
    in a fraction of the nominal's iterations."""
    nom = nominal_by("car-paper", solver)
    tail = Planner(scenario("car-paper").problem, solver).solve(nom.x[100], t0=100, warm=nom)
    np.testing.assert_allclose(tail.u[100:], nom.u[100:], atol=1e-4)
    np.testing.assert_allclose(tail.x[100:], nom.x[100:], atol=1e-4)
    assert tail.iterations <= nom.iterations // 4


def test_shifted_dual_warm_start_resolves_the_nominal_tail_in_a_step_or_two(car_paper) -> None:
    """The warm start is the nominal shifted to t0, multipliers included: at the nominal's own
    state the tail problem is solved already, up to the barrier's last decrease."""
    nom = car_paper.nominal
    assert car_paper.planner.solve(nom.x[60], t0=60, warm=nom).iterations <= 3


def test_warm_start_needs_fewer_iterations_than_a_cold_start_from_the_same_state(car_paper) -> None:
    nom, planner = car_paper.nominal, car_paper.planner
    x = nom.x[60] + np.array([0.05, -0.05, 0.02, 0.0])
    warm = planner.solve(x, t0=60, warm=nom)
    cold = planner.solve(x, t0=60, guess=(nom.x, nom.u))
    assert warm.iterations < cold.iterations


def test_a_warm_solve_stopped_by_its_cap_goes_on_cold_to_the_same_optimum(car_paper) -> None:
    """Its iterations are the warm ones and the cold ones; the plan is the cold backend's."""
    nom, pb = car_paper.nominal, car_paper.problem
    x = nom.x[60] + np.array([0.05, -0.05, 0.02, 0.0])
    uncapped = car_paper.planner.solve(x, t0=60, warm=nom)
    capped = Planner(pb, car_paper.planner.solver, warm_max_iter=2)
    plan = capped.solve(x, t0=60, warm=nom)
    assert uncapped.iterations > 2 and uncapped.solver == capped.solvers.warm.name
    assert plan.optimal and plan.solver == capped.solvers.cold.name
    assert plan.iterations == 2 + capped.solve(x, t0=60, guess=(nom.x, nom.u)).iterations
    assert plan.cost == pytest.approx(uncapped.cost, rel=1e-7)
    np.testing.assert_allclose(plan.u[60:], uncapped.u[60:], atol=1e-4)


@pytest.mark.parametrize("solver", SOLVERS)
def test_solver_failure_is_an_error_carrying_the_status(solver: str) -> None:
    pb = scenario("car-paper").problem
    with pytest.raises(PlanningError, match="Maximum_Iterations_Exceeded") as info:
        Planner(pb, solver, max_iter=3).solve(pb.x0)
    assert info.value.status == "Maximum_Iterations_Exceeded"


def test_unknown_solver_is_an_error_naming_those_offered() -> None:
    with pytest.raises(ValueError, match="ipopt"):
        Planner(scenario("quadrotor").problem, "snopt")
    with pytest.raises(ScenarioError, match="ipopt"):
        with_solver(scenario("quadrotor"), "snopt")


def test_non_finite_start_state_is_refused_before_ipopt_runs(car_paper) -> None:
    with pytest.raises(PlanningError, match="non-finite"):
        car_paper.planner.solve(np.array([0.0, np.nan, 0.0, 0.0]))


def test_the_notebook_plan_reports_its_solver_and_where_each_variant_is_ill_posed() -> None:
    import tpfc

    nominal = tpfc.plan(scenario("car-paper"), "active-set", solver="ipopt")
    assert nominal.solver == "ipopt" == nominal.plan.solver and nominal.plan.optimal
    assert nominal.gains.variant == "active-set"
    assert nominal.indefinite_nodes["paper"] and nominal.indefinite_nodes["active-set"] == []
