"""The authors' problems, planned by this project's own guess: the basins of their nominals.

The references are the authors' published trajectories (tests/data): re-optimised under each
scenario's cost they give the best known nominal, and `tpfc plan` must land there."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.helpers import planned, scenario
from tpfc.controllers.planner import Planner

DATA = Path(__file__).parent / "data"
AUTHORS = {
    "car-paper-exact": "authors_car_tpfc_no_limit.txt",
    "car-paper": "authors_car_tpfc_no_limit.txt",
    "trailers-paper": "authors_trailers_tpfc_no_limit.txt",
}


def authors_nominal(name: str) -> tuple[np.ndarray, np.ndarray]:
    """The authors' (x (N+1, n), u (N, m)): their controls from x_0, through the model (the files
    hold x_{t+1} of the car's four states and u_t per row; the trailer angles follow from u)."""
    pb = scenario(name).problem
    rows = np.loadtxt(DATA / AUTHORS[name])
    u = rows[:, -2:]
    x = [pb.x0]
    for ut in u:
        x.append(pb.step(x[-1][None], ut[None])[0])
    x = np.array(x)
    np.testing.assert_allclose(x[1:, :4], rows[:, :4], atol=1e-8)  # the same model as theirs
    return x, u


def test_car_paper_exact_reproduces_the_authors_nominal_cost() -> None:
    x, u = authors_nominal("car-paper-exact")
    pb = scenario("car-paper-exact").problem
    theirs = pb.trajectory_cost(x[None], u[None])[0]
    ours = planned("car-paper-exact").nominal
    assert abs(ours.cost - theirs) <= 1e-4 * theirs, (ours.cost, theirs)
    assert abs(np.abs(ours.x[:, 3]).max() - np.abs(x[:, 3]).max()) < 1e-3  # φ peaks as theirs does


@pytest.mark.parametrize("name", ["car-paper", "trailers-paper"])
def test_plan_lands_in_the_basin_of_the_authors_nominal(name: str) -> None:
    """Ipopt from the authors' own trajectory and from our guess ends at the same optimum."""
    x, u = authors_nominal(name)
    pb = scenario(name).problem
    best = Planner(pb).solve(pb.x0, guess=(x, u))
    ours = planned(name).nominal
    assert abs(ours.cost - best.cost) <= 1e-6 * best.cost, (ours.cost, best.cost)
    np.testing.assert_allclose(ours.x, best.x, atol=1e-4)
