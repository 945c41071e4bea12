"""The decoupled gains against ground truth: re-solved NLPs, the NLP's multipliers, and LQR, for
every planner backend; where the paper's gains are ill-posed; plans the gains refuse."""

from __future__ import annotations

import copy
import functools

import numpy as np
import pytest

from tests.helpers import linear_quadratic_problem, planned, scenario
from tpfc.app.domain.initial_guess import scenario_guess
from tpfc.app.domain.methods import planned_policy
from tpfc.app.domain.scenarios import with_solver
from tpfc.controllers.backends import DEFAULT_SOLVER, SOLVERS, find_solver
from tpfc.controllers.gains import GainComputer, NotOptimalError, predicted_change
from tpfc.controllers.planner import Planner
from tpfc.controllers.replanning import Replanning
from tpfc.controllers.tpfc import TPFC

FD_STEP = 1e-4
TIGHT = 1e-11


@functools.cache
def _planned_by(name: str, method: str, solver: str) -> Replanning:
    sc = with_solver(scenario(name), solver)
    policy = planned_policy(sc, method, scenario_guess(sc))
    assert isinstance(policy, Replanning)
    return policy


def planned_by(name: str, method: str, solver: str) -> Replanning:
    """`planned`, on another backend than the scenario's: a copy per call, as `planned` gives."""
    if solver == DEFAULT_SOLVER:
        return planned(name, method)
    return copy.copy(_planned_by(name, method, solver))


def policy_jacobian(planner: Planner, policy: Replanning, t: int) -> np.ndarray:
    """∂u*_t/∂x_t by central differences of re-solved tail problems from x̄_t ± h e_j."""
    nom = policy.nominal
    cols = []
    for j in range(nom.x.shape[1]):
        step = np.zeros(nom.x.shape[1])
        step[j] = FD_STEP
        up = planner.solve(nom.x[t] + step, t0=t, warm=nom).u[t]
        down = planner.solve(nom.x[t] - step, t0=t, warm=nom).u[t]
        cols.append((up - down) / (2 * FD_STEP))
    return np.column_stack(cols)


def assert_rows_match(K: np.ndarray, J: np.ndarray, rtol: float = 0.02) -> None:
    """Per control row: ‖K − J‖ ≤ rtol ‖J‖ (rows of J that are zero must be zero in K)."""
    for row_k, row_j in zip(K, J, strict=True):
        scale = np.linalg.norm(row_j)
        assert np.linalg.norm(row_k - row_j) <= rtol * scale + 1e-6, (row_k, row_j)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", ["car-paper", "trailers-paper", "quadrotor"])
def test_active_set_gains_are_the_derivative_of_the_resolved_nlp(name: str, solver: str) -> None:
    active_policy = planned_by(name, "tpfc-active", solver)
    planner = Planner(scenario(name).problem, solver, tol=TIGHT)
    N = active_policy.problem.N
    for t in np.linspace(1, N - 2, 5).astype(int):
        J = policy_jacobian(planner, active_policy, int(t))
        assert_rows_match(active_policy.gains.K[t], J)


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", ["car-paper", "trailers-paper", "quadrotor"])
def test_paper_gains_equal_the_derivative_where_no_bound_is_active_from_t_on(name: str, solver: str) -> None:
    policy = planned_by(name, "tpfc", solver)
    planner = Planner(scenario(name).problem, solver, tol=TIGHT)
    active_after = np.flip(np.cumsum(np.flip(policy.gains.active.any(axis=1))))
    free_nodes = np.flatnonzero(active_after == 0)
    assert free_nodes.size >= 3, "scenario has no bound-free tail to test on"
    for t in free_nodes[np.linspace(0, free_nodes.size - 1, 3).astype(int)]:
        assert_rows_match(policy.gains.K[t], policy_jacobian(planner, policy, int(t)))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("name", ["car-paper", "trailers", "quadrotor"])
def test_co_state_g0_equals_the_nlp_dynamics_multiplier(name: str, solver: str) -> None:
    policy = planned_by(name, "tpfc", solver)
    assert policy.nominal.solver == find_solver(solver).cold.name
    np.testing.assert_allclose(policy.gains.G[0], -policy.nominal.initial_multiplier, rtol=1e-5, atol=1e-6)


def test_the_replanning_rules_prediction_of_the_cost_to_go_is_exact_to_second_order() -> None:
    """J̄_t + G_t δx + ½ δxᵀ P_t δx against the re-solved tail problem's optimal cost from x̄_t + δx:
    its error shrinks with the cube of δx, the first-order prediction's with the square."""
    policy = planned("quadrotor", "tpfc-active")
    nom, g, t = policy.nominal, policy.gains, 30
    direction = np.random.default_rng(0).standard_normal(nom.x.shape[1])
    errors = []
    for h in (0.1, 0.01):
        dx = h * direction
        exact = policy.planner.solve(nom.x[t] + dx, t0=t, warm=nom).cost - g.cost_to_go[t]
        second = predicted_change(g.G[t], 0.5 * g.P[t], dx[None])[0]
        errors.append([abs(exact - second), abs(exact - g.G[t] @ dx)])
    shrink = np.array(errors[0]) / np.array(errors[1])
    assert shrink[0] > 500 and 50 < shrink[1] < 200


@pytest.mark.parametrize("solver", SOLVERS)
def test_active_bounds_are_those_with_a_dominant_multiplier_of_the_right_sign(solver: str) -> None:
    """On car-paper every control the gains hold at a bound has its multiplier pushing outwards
    (CasADi's sign: positive at the upper bound), and every other multiplier is negligible."""
    policy = planned_by("car-paper", "tpfc-active", solver)
    nom, pb, active = policy.nominal, policy.problem, policy.gains.active
    at_upper = np.abs(nom.u - pb.u_upper) < np.abs(nom.u - pb.u_lower)
    assert active.any()
    assert np.all(np.sign(nom.lam_u[active]) == np.where(at_upper[active], 1.0, -1.0))
    assert np.abs(nom.lam_u[~active]).max() < 1e-3 * np.abs(nom.lam_u[active]).min()


def test_every_backend_gives_the_same_gains_at_the_same_optimum() -> None:
    reference = planned_by("quadrotor", "tpfc-active", "ipopt")
    for solver in SOLVERS:
        other = planned_by("quadrotor", "tpfc-active", solver)
        assert abs(other.nominal.cost - reference.nominal.cost) <= 1e-6 * reference.nominal.cost
        np.testing.assert_allclose(other.gains.K, reference.gains.K, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("solver", SOLVERS)
def test_both_variants_equal_finite_horizon_lqr_on_a_linear_quadratic_problem(solver: str) -> None:
    pb = linear_quadratic_problem()
    plan = Planner(pb, solver).solve(pb.x0)
    dt = pb.model.dt
    A = np.eye(4) + dt * np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -0.3 * np.eye(2)]])
    B = dt * np.vstack([np.zeros((2, 2)), np.eye(2)])
    Q, R, P = 2 * pb.cost.W_x, 2 * pb.cost.W_u, 2 * pb.cost.W_f
    K_lqr = np.zeros((pb.N, 2, 4))
    for t in range(pb.N - 1, -1, -1):
        K_lqr[t] = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A + B @ K_lqr[t])
    computer = GainComputer(pb)
    for variant in ("paper", "active-set"):
        gains = computer.compute(plan, variant)
        np.testing.assert_allclose(gains.K, K_lqr, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(gains.P[0], P, rtol=1e-9)
        assert not gains.indefinite.any()


def test_variants_differ_exactly_where_a_bound_is_active(car_paper: Replanning) -> None:
    active = planned("car-paper", "tpfc-active").gains
    paper = car_paper.gains
    assert active.active.any(), "car-paper saturates its speed on the nominal"
    np.testing.assert_array_equal(active.K[active.active], 0.0)
    assert np.abs(paper.K[active.active]).max() > 0.1


def test_the_paper_gains_invert_an_indefinite_s_on_car_paper_and_the_active_set_ones_do_not(
    car_paper: Replanning,
) -> None:
    """S_t = Q_uu over both controls is indefinite where the speed sits on its bound late in the
    nominal: the paper's K_t is a saddle point there; on the free controls S_t stays definite."""
    paper, active = car_paper.gains, planned("car-paper", "tpfc-active").gains
    nodes = paper.indefinite_nodes
    assert nodes and paper.min_eigenvalue[nodes].max() <= 0.0
    assert np.nanmin(paper.min_eigenvalue) < -1000.0
    assert all(active.active[t].any() for t in nodes), "indefinite only where a bound is active"
    assert active.indefinite_nodes == []


def test_gains_refuse_a_plan_solved_only_to_an_acceptable_level() -> None:
    """An acceptable-level stop is a usable control sequence, not an optimum: no gains about it."""
    pb = scenario("quadrotor").problem
    loose = Planner(pb, "ipopt", tol=1e-14, options={"acceptable_iter": 1, "acceptable_tol": 1e-2})
    plan = loose.solve(pb.x0, guess=(planned("quadrotor").nominal.x, planned("quadrotor").nominal.u))
    assert plan.status == "Solved_To_Acceptable_Level" and not plan.optimal
    with pytest.raises(NotOptimalError, match="Solved_To_Acceptable_Level"):
        GainComputer(pb).compute(plan)
    policy = TPFC(pb, (plan.x, plan.u), planner=loose)
    with pytest.raises(NotOptimalError):
        policy.plan(pb.x0)
