"""The method registry: one source of the names, light to import, every factory builds its method."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import scenario
from tpfc.app.domain.initial_guess import Guess
from tpfc.app.domain.methods import METHODS, REGISTRY, make_policy


def test_the_names_are_the_registrys_and_each_factory_builds_the_policy_of_its_name() -> None:
    assert tuple(REGISTRY) == METHODS and all(m.name == name for name, m in REGISTRY.items())
    sc = scenario("car-paper")
    pb = sc.problem
    guess = Guess(np.tile(pb.x0, (pb.N + 1, 1)), np.zeros((pb.N, pb.model.nu)), 0.0)
    for name in METHODS:
        policy = make_policy(sc, name, guess)
        assert policy.name == name
        with pytest.raises(RuntimeError, match="plan"):
            _ = policy.nominal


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
