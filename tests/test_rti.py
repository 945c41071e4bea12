"""`nmpc-rti`: one SQP step per period with HPIPM, against the nominal and against full NMPC on
common noise."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import planned, scenario
from tpfc.app.domain.methods import find_method
from tpfc.app.experiments.runner import run_episodes
from tpfc.app.plants.model import ModelPlant
from tpfc.controllers.nmpc import NMPC
from tpfc.controllers.rti import QP_OPTIONS, RTI


def rti_and_nmpc(name: str) -> tuple[RTI, NMPC]:
    base = planned(name)
    rti, nmpc = RTI(base.problem, base.guess), NMPC(base.problem, base.guess)
    for policy in (rti, nmpc):
        policy.adopt(base.nominal)
    return rti, nmpc


@pytest.mark.parametrize("name", ["car-paper", "quadrotor"])
def test_rti_at_zero_noise_reproduces_the_nominal_with_one_qp_a_step(name: str) -> None:
    """Up to the QP's capped interior point iterations, which leave a control on its bound a few
    thousandths inside it on car-paper."""
    rti, _ = rti_and_nmpc(name)
    pb, nom = rti.problem, rti.nominal
    batch = run_episodes(pb, rti, ModelPlant(pb, 0.0, 0), [0])
    np.testing.assert_allclose(batch.u[0], nom.u, atol=1e-2)
    assert batch.cost[0] == pytest.approx(nom.cost, rel=5e-4)
    stats = rti.stats()
    assert stats.solves == pb.N - 1 and stats.replan_failures.sum() == 0  # every step but the first
    assert stats.iterations.sum() <= stats.solves * QP_OPTIONS["iter_max"]


def test_rti_is_within_two_percent_of_nmpc_on_common_noise_on_the_quadrotor() -> None:
    rti, nmpc = rti_and_nmpc("quadrotor")
    pb = rti.problem
    costs = [run_episodes(pb, p, ModelPlant(pb, 0.05, 0), range(4)).cost for p in (rti, nmpc)]
    assert np.mean(costs[0]) == pytest.approx(np.mean(costs[1]), rel=0.02)


@pytest.mark.slow
def test_rti_is_within_two_percent_of_nmpc_on_common_noise_on_car_paper() -> None:
    rti, nmpc = rti_and_nmpc("car-paper")
    pb = rti.problem
    costs = [run_episodes(pb, p, ModelPlant(pb, 0.05, 0), range(6)).cost for p in (rti, nmpc)]
    assert np.mean(costs[0]) == pytest.approx(np.mean(costs[1]), rel=0.02)


def test_nmpc_rti_is_a_registered_method_solving_every_step() -> None:
    method = find_method("nmpc-rti")
    assert method.solves_every_step
    policy = method.build(scenario("quadrotor"), planned("quadrotor").guess)
    assert isinstance(policy, RTI) and policy.name == "nmpc-rti"
