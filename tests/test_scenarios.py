"""Scenario files: the bundled ones load, and every kind of bad file names its file and field."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
import trimesh

from tpfc.app.domain.scenarios import (
    ScenarioError,
    bundled_dir,
    bundled_names,
    load_scenario,
    with_overrides,
    with_solver,
)

# The authors' car-world polygons, transcribed here on their own: the reference the generated
# meshes are checked against, so not imported from assets/meshes/generate.py, which it checks.
CAR_WORLD = [
    [(0.5, 1.25), (0.75, 1.25), (0.75, 1), (1, 1), (1, 1.5), (0.5, 1.5)],
    [(2, 0), (2, 3.5), (2.2, 3.5), (2.2, 0)],
    [(3.2, 1.5), (3.4, 1.5), (3.4, 5), (3.2, 5)],
    [(1.2, 4.4), (1.6, 4), (2, 4.4), (1.6, 4.8)],
    [(4, 1), (4.4, 1), (4.4, 0.8), (4.9, 0.8), (4.9, 0.1), (4, 0.1)],
    [(4, 3), (4, 4), (5, 4), (5, 3)],
]


def test_the_required_scenarios_are_bundled() -> None:
    required = {"car", "trailers", "quadrotor", "car-paper", "car-paper-exact", "trailers-paper"}
    assert required <= set(bundled_names())


def test_car_paper_holds_the_authors_numbers() -> None:
    sc = load_scenario("car-paper")
    pb = sc.problem
    assert (pb.N, pb.model.dt, pb.model.params["L"]) == (229, 0.1, 0.335)
    np.testing.assert_array_equal(pb.u_upper, [0.7, 1.3])
    np.testing.assert_array_equal(np.diag(pb.cost.W_x), [12, 12, 2.2, 2.2])
    assert [b.rho for b in pb.cost.barriers] == [15, 15, 40, 15, 15]
    np.testing.assert_array_equal(pb.cost.barriers[0].ellipsoid.shape, [[4.8106, 0.859], [0.859, 4.8106]])


def test_trailers_paper_holds_the_authors_weights() -> None:
    pb = load_scenario("trailers-paper").problem
    np.testing.assert_array_equal(np.diag(pb.cost.W_f), [1e5, 1e5, 1e5, 1e5, 1.5e5, 1.5e5])


@pytest.mark.parametrize("index", range(6))
def test_car_world_meshes_are_prisms_of_the_authors_polygons(index: int) -> None:
    mesh = trimesh.load_mesh(bundled_dir().parent / "meshes" / f"car_world_{index}.stl")
    foot = {tuple(np.round(v[:2], 6)) for v in mesh.vertices}
    assert foot == {tuple(map(float, p)) for p in CAR_WORLD[index]}
    np.testing.assert_allclose(sorted({round(z, 6) for z in mesh.vertices[:, 2]}), [0.0, 0.5])


def write(tmp_path: Path, base: str, edit) -> Path:
    """A copy of a bundled scenario, edited as a dict, with its mesh paths made absolute."""
    raw = tomllib.loads((bundled_dir() / f"{base}.toml").read_text())
    for obstacle in raw.get("obstacles", []):
        for key in ("mesh", "collision_mesh"):
            if key in obstacle:
                obstacle[key] = str((bundled_dir() / obstacle[key]).resolve())
    edit(raw)
    path = tmp_path / f"{base}-edited.toml"
    path.write_bytes(tomli_w.dumps(raw).encode())
    return path


@pytest.fixture
def broken(tmp_path: Path):
    return lambda base, edit: write(tmp_path, base, edit)


@pytest.mark.parametrize(
    ("edit", "field", "expected"),
    [
        (lambda r: r["cost"].update(W_xx=[1.0]), "cost.W_xx", "Extra inputs"),
        (lambda r: r["problem"].update(x0=[0.0, 0.0]), "problem.x0", "expected 4 values"),
        (lambda r: r["problem"].update(N="ten"), "problem.N", "valid integer"),
        (lambda r: r.update(replan={"threshold": 500.0}), "replan.threshold", "500 outside (0, 100]"),
        (lambda r: r["cost"].update(W_u=[1.0, 2.0, 3.0]), "cost.W_u", "2 diagonal entries"),
        (lambda r: r["problem"].update(u_lower=[1.0, -1.3]), "problem.u_lower", "below u_upper"),
        (lambda r: r["problem"].update(goal=[0.8, 1.3, 0.0, 0.0]), "problem.goal", "inside an obstacle"),
        (lambda r: r["obstacles"][0].update(E=[[1, 2], [2, 1]]), "obstacles[0].E", "positive definite"),
        (
            lambda r: r["obstacles"][0].update(collision_mesh="nope.stl"),
            "obstacles[0].collision_mesh",
            "does not exist",
        ),
        (lambda r: r["model"].update(params={"wheelbase": 1.0}), "model.params", "unknown ['wheelbase']"),
        (lambda r: r["model"].update(name="boat"), "model.name", "expected one of"),
        (lambda r: r["obstacles"][0].pop("E"), "obstacles.0", "either `mesh` or both"),
    ],
)
def test_bad_scenarios_name_file_field_and_expectation(broken, edit, field: str, expected: str) -> None:
    path = broken("car-paper", edit)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    msg = str(info.value)
    assert str(path) in msg and field in msg and expected in msg, msg


def test_malformed_toml_and_unknown_names_are_clear_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[model\n")
    with pytest.raises(ScenarioError, match=r"bad\.toml: not valid TOML"):
        load_scenario(str(bad))
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'; bundled: car"):
        load_scenario("nope")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(str(tmp_path / "missing.toml"))


def test_car_paper_exact_is_car_paper_without_the_steering_limit() -> None:
    exact, limited = load_scenario("car-paper-exact").problem, load_scenario("car-paper").problem
    assert exact.cost.limits == () and len(limited.cost.limits) == 1
    assert exact.cost.wrapped == limited.cost.wrapped == ()  # the authors' plain quadratic
    for field in ("W_x", "W_u", "W_f", "goal"):
        np.testing.assert_array_equal(getattr(exact.cost, field), getattr(limited.cost, field))
    assert [b.ellipsoid.center.tolist() for b in exact.cost.barriers] == [
        b.ellipsoid.center.tolist() for b in limited.cost.barriers
    ]


def test_headings_are_wrapped_by_default_and_a_goal_2pi_away_is_the_same_goal(broken) -> None:
    pb = load_scenario("car").problem
    names = [pb.model.state_names[i] for i in pb.cost.wrapped]
    assert names == ["theta", "phi"]  # periodic in the dynamics; x and y are not
    turned = load_scenario(str(broken("car", lambda r: r["problem"].update(goal=[5.0, 5.0, 2 * np.pi, 0.0]))))
    x = np.array([[1.0, 2.0, 0.3, 0.1], [4.0, 4.5, -2.9, -0.2]])
    u = np.zeros((2, 2))
    np.testing.assert_allclose(turned.problem.stage_costs(x, u), pb.stage_costs(x, u), rtol=1e-12)
    q = load_scenario("quadrotor").problem
    assert [q.model.state_names[i] for i in q.cost.wrapped] == ["roll", "pitch", "yaw"]
    t = load_scenario("trailers").problem
    assert [t.model.state_names[i] for i in t.cost.wrapped] == ["theta", "phi", "theta1", "theta2"]


def test_an_unwrapped_heading_goal_more_than_pi_away_is_refused(broken) -> None:
    path = broken("car-paper", lambda r: r["problem"].update(goal=[5.0, 5.0, 2 * np.pi, 0.0]))
    with pytest.raises(ScenarioError, match=r"problem\.goal: theta = 6\.28319 is more than π from x0"):
        load_scenario(str(path))
    path = broken("car-paper", lambda r: r["cost"].update(wrap=["heading"]))
    with pytest.raises(ScenarioError, match=r"cost\.wrap: unknown \['heading'\]"):
        load_scenario(str(path))


def test_trailers_paper_guards_the_authors_trailer_points() -> None:
    """l_cr + L/2 = 1.25 m behind the point each trailer follows, along its own heading."""
    pb = load_scenario("trailers-paper").problem
    assert [b.point for b in pb.cost.barriers] == ["car", "trailer1_mid", "trailer2_mid"]
    x = np.array([2.0, 3.0, 0.4, 0.1, 0.5, -0.3])
    pos = pb.point_positions(x[None])
    np.testing.assert_allclose(pos["trailer1_mid"][0], x[:2] - 1.25 * np.array([np.cos(0.5), np.sin(0.5)]))
    np.testing.assert_allclose(
        pos["trailer2_mid"][0], pos["trailer1_mid"][0] - 1.25 * np.array([np.cos(-0.3), np.sin(-0.3)])
    )
    assert list(pb.model.points)[:3] == ["car", "trailer1", "trailer2"]  # the model's own come first


@pytest.mark.parametrize(
    ("point", "field", "expected"),
    [
        ({"name": "car", "of": "car", "heading": "theta1", "behind": 1.0}, "points[0].name", "is taken"),
        ({"name": "p", "of": "boat", "heading": "theta1", "behind": 1.0}, "points[0].of", "expected one of"),
        ({"name": "p", "of": "car", "heading": "yaw", "behind": 1.0}, "points[0].heading", "expected one of"),
    ],
)
def test_bad_points_name_their_field(broken, point: dict, field: str, expected: str) -> None:
    path = broken("trailers-paper", lambda r: r.update(points=[point]) or r["obstacles"][0].pop("points"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert field in str(info.value) and expected in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("update", "field", "expected"),
    [
        # a mission's waypoint (mavlink.vehicle.mission): the goal alone
        ({"goal": np.array([0.8, 1.3, 0.0, 0.0])}, "problem.goal", "inside an obstacle"),
        ({"goal": np.array([5.0, 5.0])}, "problem.goal", "expected 4 values"),
        # an episode's configuration (mavlink.vehicle.core): the goal and the control bounds
        (
            {"goal": np.array([5.0, 5.0, 0, 0]), "u_lower": np.array([1.0, -1.3]), "u_upper": np.ones(2)},
            "problem.u_lower",
            "below u_upper",
        ),
        # the companion's plan (mavlink.companion.episodes): goal, bounds and the replan threshold
        (
            {"goal": np.array([5.0, 5.0, 0, 0]), "u_lower": np.array([-0.7, -1.3]), "replan_threshold": -5.0},
            "replan.threshold",
            "greater than 0",
        ),
        ({"replan_threshold": 500.0}, "replan.threshold", "500 outside (0, 100]"),
    ],
)
def test_overrides_are_validated_as_a_file_is(update: dict, field: str, expected: str) -> None:
    sc = load_scenario("car-paper")
    with pytest.raises(ScenarioError) as info:
        with_overrides(sc, **update)
    msg = str(info.value)
    assert str(sc.path) in msg and field in msg and expected in msg, msg


def test_overrides_change_what_they_name_and_nothing_else() -> None:
    sc = load_scenario("car-paper")
    goal, lo, hi = sc.problem.cost.goal + 0.1, np.array([-0.5, -1.0]), np.array([0.6, 1.1])
    out = with_overrides(sc, goal=goal, u_lower=lo, u_upper=hi, replan_threshold=0.25)
    pb = out.problem
    np.testing.assert_array_equal(pb.cost.goal, goal)
    np.testing.assert_array_equal(pb.u_lower, lo)
    np.testing.assert_array_equal(pb.u_upper, hi)
    assert out.spec.replan.threshold == 0.25 and out.spec.replan.min_interval == sc.spec.replan.min_interval
    rest = {"problem", "replan"}
    assert out.spec.model_dump(exclude=rest) == sc.spec.model_dump(exclude=rest)
    assert out.spec.problem.x0 == sc.spec.problem.x0 and sc.spec.replan.threshold != 0.25  # sc is as it was


def test_another_solver_shares_the_problem_built_already() -> None:
    sc = load_scenario("quadrotor")
    other = with_solver(sc, "ipopt")
    assert other.spec.solver.name == "ipopt" and other.problem is sc.problem
    assert other.spec.model_dump(exclude={"solver"}) == sc.spec.model_dump(exclude={"solver"})
