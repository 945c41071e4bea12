"""The method registry against what its policies do: every record builds a policy that plans and
runs, its online-solve kind is what the policy does online, one reference; a method added by one
record runs through the command line; importing the names loads no solver."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import scenario
from tpfc.app.cli import main
from tpfc.app.domain.initial_guess import Guess, scenario_guess
from tpfc.app.domain.methods import (
    METHODS,
    REFERENCE,
    REGISTRY,
    Method,
    find_method,
    make_policy,
    planned_policy,
    register,
)
from tpfc.app.domain.scenarios import Scenario
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.feedback import AffineFeedback
from tpfc.controllers.online import OwnPlanner
from tpfc.controllers.planner import Plan, Planner
from tpfc.controllers.policy import Policy
from tpfc.controllers.replanning import ReplanRule

STEPS = 4  # control periods driven per policy: enough to see what it solves online
KICK = 0.6  # metres the quadrotor is pushed sideways after the first period


def drive(policy: Policy, sc: Scenario) -> tuple[list[np.ndarray], np.ndarray | None]:
    """STEPS periods of one episode on the model from x0, pushed by KICK in x and y after the
    first: the controls applied and the replanning rule's cost fraction at the pushed state."""
    pb = sc.problem
    kick = np.zeros(pb.model.nx)
    kick[:2] = KICK
    X, controls, fraction = pb.x0[None].copy(), [], None
    policy.start(1)
    for t in range(STEPS):
        if t == 1:
            fraction = policy.cost_fraction(t, X)
        U = policy.act(t, X)
        controls.append(U)
        X = pb.step(X, U) + (kick if t == 0 else 0.0)
    return controls, fraction


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_plans_runs_and_solves_online_what_its_record_says(name: str) -> None:
    method, sc = find_method(name), scenario("quadrotor")
    pb, guess = sc.problem, scenario_guess(sc)
    for replan in (True, False):
        policy = planned_policy(sc, name, guess, replan=replan)
        assert policy.name == name and policy.nominal.x.shape == (pb.N + 1, pb.model.nx)
        if method.online_solves != "none":  # compiled before it plans: no online solve's time includes it
            assert isinstance(policy, OwnPlanner) and policy.planner.built
        controls, fraction = drive(policy, sc)
        for U in controls:
            assert U.shape == (1, pb.model.nu) and np.isfinite(U).all()
            np.testing.assert_array_equal(U, pb.clip(U))  # within the bounds
        stats = policy.stats()
        if method.replans:  # the rule fires on the pushed state, and never under --no-replan
            assert fraction is not None and fraction[0] > sc.spec.replan.threshold
            assert (stats.solves, int(stats.replans[0])) == ((1, 1) if replan else (0, 0))
        elif method.solves_every_step:  # every period but the first, at the nominal's own x0
            assert fraction is None and stats.solves == STEPS - 1
        else:  # follows its own gains whatever the state
            assert method.online_solves == "none"
            assert fraction is None and stats.solves == 0 and stats.replans.sum() == 0


def test_exactly_one_reference_solves_every_step_and_a_second_is_refused() -> None:
    """The reference is the deterministic optimal feedback law: an NLP re-solved every period."""
    assert [m for m in REGISTRY.values() if m.reference] == [REFERENCE]
    assert REFERENCE.solves_every_step
    second = Method("nmpc-again", REFERENCE.factory, "every_step", reference=True)
    with pytest.raises(ValueError, match="only one"):
        register(second)
    with pytest.raises(ValueError, match="registered already"):
        register(Method("tpfc", REFERENCE.factory, "every_step"))
    assert "nmpc-again" not in METHODS


class OpenLoop(OwnPlanner, AffineFeedback):
    """A toy method: the nominal's controls whatever the state (the affine law with K = 0)."""

    def __init__(self, sc: Scenario, guess: tuple[np.ndarray, np.ndarray], name: str) -> None:
        super().__init__(sc.problem, guess, name)
        self.planner = Planner(sc.problem, sc.spec.solver.name)

    def adopt(self, nominal: Plan) -> None:
        pb = self.problem
        self._set_nominal(nominal, np.zeros((pb.N, pb.model.nu, pb.model.nx)))


@pytest.fixture
def open_loop() -> Iterator[Method]:
    """The toy method, registered for one test (the registry is the process's)."""
    method = register(Method("open-loop", lambda sc, guess, name, rule: OpenLoop(sc, guess, name), "none"))
    yield method
    del REGISTRY[method.name]


def test_a_method_added_by_one_record_runs_through_tpfc_mc(open_loop: Method, tmp_path: Path) -> None:
    """Its record is all `tpfc mc` needs: the episodes are the nominal's controls applied blindly
    to the noisy model, as an independent roll-out of the same nominal gives them."""
    out = tmp_path / "mc.json"
    argv = ["mc", "quadrotor", "--method", "open-loop", "--eps", "0.05", "--runs", "3", "--seed", "2"]
    assert main([*argv, "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    sc = scenario("quadrotor")
    pb, guess = sc.problem, scenario_guess(sc)
    nominal = Planner(pb, sc.spec.solver.name).solve(pb.x0, guess=(guess.x, guess.u))
    plant = ModelPlant(pb, 0.05, seed=2)
    X, U = [plant.reset(range(3))], []
    for t in range(pb.N):
        X.append(plant.step(np.tile(pb.clip(nominal.u[t]), (3, 1))))
        U.append(plant.applied)
    blind = pb.trajectory_cost(np.stack(X, axis=1), np.stack(U, axis=1))
    assert result["method"] == "open-loop" and result["runs"] == 3
    assert result["nominal_cost"] == pytest.approx(nominal.cost, rel=1e-12)
    np.testing.assert_allclose(result["costs"], blind, rtol=1e-12)
    assert result["replans_mean"] == 0


def test_without_replanning_a_method_that_replans_gets_the_rule_that_never_fires() -> None:
    sc, guess = scenario("quadrotor"), Guess(np.zeros(1), np.zeros(1), 0.0)
    rule = ReplanRule(sc.spec.replan.threshold, sc.spec.replan.min_interval)
    assert make_policy(sc, "tlqr", guess).rule == rule
    assert make_policy(sc, "tlqr", guess, replan=False).rule == ReplanRule(0.0, rule.min_interval)


def test_an_unknown_method_is_refused_with_the_known_names() -> None:
    with pytest.raises(ValueError, match="unknown method 'lqg'; expected one of tpfc, tpfc-active"):
        make_policy(scenario("car-paper"), "lqg", Guess(np.zeros(1), np.zeros(1), 0.0))


def test_importing_the_method_names_loads_no_solver() -> None:
    """`tpfc control` parses its arguments, and prints its port, before any solver loads."""
    code = (
        "import sys; from tpfc.app.domain.methods import METHODS; assert METHODS; "
        "print('casadi' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
