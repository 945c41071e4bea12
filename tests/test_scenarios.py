"""Scenario files: the bundled ones load, and every kind of bad file names its file and field."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w
import trimesh

from tpfc.app.scenarios import ScenarioError, bundled_dir, bundled_names, load_scenario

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


def test_the_five_required_scenarios_are_bundled() -> None:
    assert {"car", "trailers", "quadrotor", "car-paper", "trailers-paper"} <= set(bundled_names())


def test_car_paper_holds_the_authors_numbers() -> None:
    sc = load_scenario("car-paper")
    pb = sc.problem
    assert (pb.N, pb.model.dt, pb.model.params["L"]) == (229, 0.1, 0.335)
    np.testing.assert_array_equal(pb.u_upper, [0.7, 1.3])
    np.testing.assert_array_equal(np.diag(pb.cost.W_x), [12, 12, 2.2, 2.2])
    assert [b.rho for b in pb.cost.barriers] == [15, 15, 40, 15, 15]
    np.testing.assert_array_equal(pb.cost.barriers[0].ellipsoid.shape, [[4.8106, 0.859], [0.859, 4.8106]])


def test_trailers_paper_guards_car_and_both_trailers_with_one_ellipse() -> None:
    pb = load_scenario("trailers-paper").problem
    assert [b.point for b in pb.cost.barriers] == ["car", "trailer1", "trailer2"]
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
