"""Guesses for scenarios users write: generated worlds plan or miss their goal visibly, the search
is bounded, and when nothing is found the error names every strategy tried."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tests.worldgen import generate_world
from tpfc.app.api import plan
from tpfc.app.domain.initial_guess import missed_goal, reaches_goal, scenario_guess
from tpfc.app.domain.scenarios import load_scenario
from tpfc.controllers.guess.rrt import SAMPLES_PER_NODE, STEPS_PER_EDGE, kinodynamic_rrt
from tpfc.controllers.guess.strategies import GuessError, guess_candidates
from tpfc.controllers.planner import ACCEPTED, Planner
from tpfc.controllers.problem import Problem

# (kind, seed): blocked starts (every third seed: 0, 3, 9) — the old RRT hung on car 3 and
# trailers 9 and gave up on car 10 — and a free start
WORLDS = [("car", 0), ("car", 3), ("car", 10), ("trailers", 9), ("trailers", 1)]


@pytest.mark.parametrize(("kind", "seed"), WORLDS)
def test_generated_worlds_plan_to_their_goal(tmp_path: Path, kind: str, seed: int) -> None:
    sc = load_scenario(str(generate_world(kind, seed, tmp_path)))
    pb = sc.problem
    guess = scenario_guess(sc)
    assert guess.solves == 0 and guess.arrives, guess.label
    nominal = Planner(pb).solve(pb.x0, guess=(guess.x, guess.u))
    assert nominal.status in ACCEPTED
    assert reaches_goal(pb, nominal.x), pb.goal_distance(nominal.x[-1])
    assert not pb.collisions(nominal.x).any()
    assert np.ptp(nominal.x[:, 2]) < 2 * np.pi  # no full loop of the heading


def test_a_goal_heading_written_2pi_away_plans_the_same_nominal(tmp_path: Path) -> None:
    path = generate_world("car", 1, tmp_path)
    turned = tmp_path / "turned.toml"
    text = path.read_text()
    goal = next(line for line in text.splitlines() if line.startswith("goal = "))
    values = [float(v) for v in goal[len("goal = [") : -1].split(",")]
    values[2] += 2 * np.pi
    turned.write_text(text.replace(goal, f"goal = {values}"))
    plans = []
    for file in (path, turned):
        sc = load_scenario(str(file))
        guess = scenario_guess(sc)
        plans.append(Planner(sc.problem).solve(sc.problem.x0, guess=(guess.x, guess.u)))
    assert plans[0].cost == pytest.approx(plans[1].cost, rel=1e-9)
    np.testing.assert_allclose(plans[0].x, plans[1].x, atol=1e-6)


def test_a_nominal_that_stops_short_of_its_goal_is_reported(tmp_path: Path) -> None:
    """Trailers world 2: the goal's pose takes longer than the horizon (Ipopt still succeeds)."""
    nominal = plan(str(generate_world("trailers", 2, tmp_path)))
    pb = nominal.scenario.problem
    assert nominal.plan.status in ACCEPTED
    assert pb.goal_distance(nominal.plan.x[-1]) > 0.3
    assert not nominal.reaches_goal
    warning = missed_goal(pb, nominal.plan.x, nominal.guess)
    assert warning is not None and "from the goal (tolerance 0.2 m) after N = 180 steps" in warning
    car = plan("car")
    assert car.reaches_goal and missed_goal(car.scenario.problem, car.plan.x, car.guess) is None


class Counting(Problem):
    """A problem that counts the model steps a search integrates (its work, deterministically)."""

    steps = 0

    def step(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        Counting.steps += 1
        return super().step(X, U)


BOXED = """
name = "boxed"
[model]
name = "car"
dt = 0.1
params = {{ L = 0.335 }}
[problem]
N = 229
x0 = [0.0, 0.0, 0.0, 0.0]
goal = [5.0, 5.0, 0.0, 0.0]
u_lower = [-0.7, -1.3]
u_upper = [0.7, 1.3]
[cost]
W_x = [12.0, 12.0, 2.2, 2.2]
W_u = [200.0, 200.0]
W_f = [5e4, 5e4, 5e4, 5e4]
[guess]
max_nodes = {nodes}
{walls}
"""
WALL = "[[obstacles]]\ncenter = [{x}, {y}]\nE = [[{a}, 0.0], [0.0, {b}]]\nrho = 15\n"


def test_a_boxed_in_start_fails_clearly_within_the_searchs_budget(tmp_path: Path) -> None:
    """Four walls (their ellipses are the solids) enclose the start: the path finds no way out on
    either grid, the RRT runs out of its budget forward, reversing and with another seed, and the
    error says so for each."""
    thin, long = 1 / 0.15**2, 1 / 1.6**2
    walls = [(1.2, 0.0, thin, long), (-1.2, 0.0, thin, long), (0.0, 1.2, long, thin), (0.0, -1.2, long, thin)]
    text = BOXED.format(nodes=40, walls="\n".join(WALL.format(x=x, y=y, a=a, b=b) for x, y, a, b in walls))
    path = tmp_path / "boxed.toml"
    path.write_text(text)
    sc = load_scenario(str(path))
    with pytest.raises(GuessError) as info:
        scenario_guess(sc)
    msg = str(info.value)
    for tried in ("cost-field path: no path", "RRT (forward, seed 0)", "RRT (forward and reversing, seed 0)"):
        assert tried in msg, msg
    assert "RRT (forward and reversing, seed 1)" in msg and "40 nodes and 200 samples" in msg, msg
    pb = sc.problem
    counting = Counting(**{f.name: getattr(pb, f.name) for f in dataclasses.fields(pb)})
    with pytest.raises(GuessError):
        kinodynamic_rrt(counting, reverse=True, max_nodes=40)
    assert Counting.steps <= SAMPLES_PER_NODE * 40 * STEPS_PER_EDGE


def test_candidates_come_cheapest_first_and_follow_the_model_where_the_path_does_not_reach() -> None:
    pb = load_scenario("trailers").problem
    cands = guess_candidates(pb)
    assert len(cands) > 1 and [c.proxy for c in cands] == sorted(c.proxy for c in cands)
    x, u = cands[0].x, cands[0].u
    np.testing.assert_array_equal(x[0], pb.x0)
    # the trailer angles, which the path does not set, are the model's response to its controls
    np.testing.assert_allclose(pb.step(x[:-1], u)[:, 4:], x[1:, 4:], atol=1e-9)
    assert np.all(u >= pb.u_lower) and np.all(u <= pb.u_upper)
