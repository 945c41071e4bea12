"""The numpy paths of the batched problem functions against the CasADi functions they translate."""

from __future__ import annotations

import operator
import pickle
import warnings
from collections.abc import Callable

import casadi as ca
import numpy as np
import pytest

from tests.helpers import scenario
from tpfc.app.domain.scenarios import bundled_names
from tpfc.controllers.batched import (
    EXPRESSIONS,
    NumpyFunction,
    UnsupportedOperationError,
    batched,
    casadi_rows,
)
from tpfc.controllers.problem import Problem

TOL = {"rtol": 1e-12, "atol": 1e-12}  # numpy's exp and tan may differ from the C library's in the last ulp


def states_around_the_path(pb: Problem, M: int, rng: np.random.Generator) -> np.ndarray:
    """States between start and goal with their spread: inside obstacles, near them and clear,
    angles beyond ±π and steering past its soft limit."""
    along = rng.uniform(0.0, 1.0, (M, 1))
    return pb.x0 + along * (pb.cost.goal - pb.x0) + rng.normal(0.0, 0.6, (M, pb.model.nx))


def barrier_function(pb: Problem) -> ca.Function:
    """The barrier and state-limit part of the stage cost alone."""
    x = ca.SX.sym("x", pb.model.nx)
    return ca.Function("barriers", [x], [pb.cost.barrier_sum(pb.model, x)])


@pytest.mark.parametrize("name", bundled_names())
def test_the_batched_problem_equals_its_casadi_functions(name: str) -> None:
    pb = scenario(name).problem
    rng = np.random.default_rng(5)
    X = states_around_the_path(pb, 400, rng)
    U = rng.uniform(pb.u_lower, pb.u_upper, (400, pb.model.nu))
    np.testing.assert_allclose(pb.step(X, U), casadi_rows(pb.F, X, U)[0], **TOL)
    np.testing.assert_allclose(pb.stage_costs(X, U), casadi_rows(pb.stage, X, U)[0][:, 0], **TOL)
    np.testing.assert_allclose(pb.terminal_costs(X), casadi_rows(pb.terminal, X)[0][:, 0], **TOL)
    for point, f in pb.model.points.items():
        np.testing.assert_allclose(pb.point_positions(X)[point], casadi_rows(f, X)[0], **TOL)
    barriers = barrier_function(pb)
    values = NumpyFunction(barriers)(X)[0]
    np.testing.assert_allclose(values, casadi_rows(barriers, X)[0], **TOL)
    assert values.max() > 1e3 * values.min()  # deep inside some barrier, far from all of them elsewhere


def test_the_scenarios_above_cover_every_kind_of_cost_term() -> None:
    costs = [scenario(name).problem.cost for name in bundled_names()]
    assert all(c.barriers for c in costs) and any(c.limits for c in costs) and any(c.wrapped for c in costs)
    assert {scenario(name).problem.model.name for name in bundled_names()} == {"car", "trailers", "quadrotor"}


def test_trajectories_collisions_and_goals_match_casadi_on_episode_shapes() -> None:
    pb = scenario("trailers").problem
    rng = np.random.default_rng(8)
    X = states_around_the_path(pb, 6 * 11, rng).reshape(6, 11, -1)
    U = rng.uniform(pb.u_lower, pb.u_upper, (6, 10, pb.model.nu))
    flat_x, flat_u = X[:, :10].reshape(60, -1), U.reshape(60, -1)
    stage = casadi_rows(pb.stage, flat_x, flat_u)[0].reshape(6, 10).sum(axis=1)
    expected = stage + casadi_rows(pb.terminal, X[:, 10])[0][:, 0]
    np.testing.assert_allclose(pb.trajectory_cost(X, U), expected, **TOL)
    flat = X.reshape(66, -1)
    positions = {k: casadi_rows(f, flat)[0].reshape(6, 11, -1) for k, f in pb.model.points.items()}
    hit = np.zeros((6, 11), dtype=bool)
    for b in pb.cost.barriers:
        hit |= b.collides(positions[b.point])
    np.testing.assert_array_equal(pb.collisions(X), hit)
    assert hit.any() and not hit.all()


def test_one_episode_gets_the_same_bits_alone_as_in_a_batch() -> None:
    pb = scenario("quadrotor").problem
    rng = np.random.default_rng(2)
    X = states_around_the_path(pb, 30, rng)
    U = rng.uniform(pb.u_lower, pb.u_upper, (30, pb.model.nu))
    alone = np.vstack([pb.step(X[i : i + 1], U[i : i + 1]) for i in range(30)])
    np.testing.assert_array_equal(alone, pb.step(X, U))
    costs = np.concatenate([pb.stage_costs(X[i], U[i]) for i in range(30)])  # a vector: a batch of one
    np.testing.assert_array_equal(costs, pb.stage_costs(X, U))


def test_non_finite_states_give_casadis_nan_and_inf_without_warnings() -> None:
    pb = scenario("car-paper").problem
    X = np.array([[np.nan, 0.0, 0.0, 0.0], [np.inf, 1.0, 0.5, 0.2], [1e200, -1e200, 1e10, 1.5707963]])
    U = np.array([[0.5, 0.1], [np.inf, 0.0], [1e300, 1e300]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = pb.step(X, U), pb.stage_costs(X, U)
    np.testing.assert_allclose(got[0], casadi_rows(pb.F, X, U)[0], **TOL)
    np.testing.assert_allclose(got[1], casadi_rows(pb.stage, X, U)[0][:, 0], **TOL)


x, y = ca.SX.sym("x"), ca.SX.sym("y")
UNARY: list[Callable[[ca.SX], ca.SX]] = [
    *(ca.sqrt, ca.exp, ca.expm1, ca.log, ca.log1p, ca.sin, ca.cos, ca.tan, ca.asin, ca.acos, ca.atan),
    *(ca.sinh, ca.cosh, ca.tanh, ca.asinh, ca.acosh, ca.atanh, ca.fabs, ca.sign, ca.floor, ca.ceil),
    *(ca.logic_not, operator.neg, lambda x: 2 * x, lambda x: x * x, lambda x: 1 / x, lambda x: x**2.5),
]
BINARY: list[Callable[[ca.SX, ca.SX], ca.SX]] = [
    *(operator.add, operator.sub, operator.mul, operator.truediv, operator.pow),
    *(operator.lt, operator.le, operator.eq, operator.ne, ca.logic_and, ca.logic_or),
    *(ca.atan2, ca.hypot, ca.copysign, ca.fmod, ca.fmin, ca.fmax, lambda x, y: ca.if_else(x, y, x)),
]


def test_every_translated_operation_equals_casadi_including_nan_and_zero() -> None:
    values = np.r_[np.random.default_rng(3).normal(0.0, 2.0, 200), 0.0, -0.0, 1.0, -1.0, np.nan, np.inf]
    X, Y = np.meshgrid(values, values[::-1] * 0.7)
    args = X.reshape(-1, 1), Y.reshape(-1, 1)
    covered = set()
    for expression in [op(x) for op in UNARY] + [op(x, y) for op in BINARY]:
        f = ca.Function("f", [x, y], [expression])
        covered |= {f.instruction_id(k) for k in range(f.n_instructions())}
        got, want = NumpyFunction(f)(*args)[0], casadi_rows(f, *args)[0]
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=0, equal_nan=True, err_msg=str(expression))
    assert covered - {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST} == set(EXPRESSIONS)


def test_an_operation_without_a_numpy_twin_falls_back_to_casadi() -> None:
    f = ca.Function("f", [x, y], [ca.erf(x) + ca.remainder(x, y)])
    with pytest.raises(UnsupportedOperationError, match="no numpy twin"):
        NumpyFunction(f)
    args = np.array([[0.3], [-1.2], [4.0]]), np.array([[0.7], [0.5], [1.5]])
    np.testing.assert_array_equal(batched(f)(*args)[0], casadi_rows(f, *args)[0])
    z = ca.MX.sym("z")
    mx = ca.Function("mx", [z], [ca.sin(z) * z])
    np.testing.assert_array_equal(batched(mx)(args[0])[0], casadi_rows(mx, args[0])[0])


def test_a_used_problem_pickles_with_its_numpy_functions() -> None:
    pb = scenario("trailers-paper").problem
    X = states_around_the_path(pb, 5, np.random.default_rng(0))
    costs = pb.terminal_costs(X)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(pb)).terminal_costs(X), costs)
