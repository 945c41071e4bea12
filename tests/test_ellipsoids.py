"""MVEE by Khachiyan's algorithm: containment always, minimal volume where the answer is known."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from tpfc.app.domain.scenarios import bundled_dir
from tpfc.controllers.ellipsoids import ConvexBody, hull_points, mesh_ellipsoid, mvee

MESHES = sorted((bundled_dir().parent / "meshes").glob("*.stl"))


@pytest.mark.parametrize(("a", "b"), [(1.0, 1.0), (0.1, 1.75), (2.0, 0.5)])
def test_rectangle_mvee_is_the_sqrt2_scaled_ellipse(a: float, b: float) -> None:
    corners = np.array(list(itertools.product([-a, a], [-b, b]))) + [3.0, -1.0]
    ell = mvee(corners)
    np.testing.assert_allclose(ell.center, [3.0, -1.0], atol=1e-9)
    np.testing.assert_allclose(np.sort(ell.semi_axes), np.sort([a * np.sqrt(2), b * np.sqrt(2)]), rtol=1e-5)
    assert np.all(ell.level(corners) <= 1 + 1e-12)


def test_box_in_3d_has_semi_axes_sqrt3_times_half_edges() -> None:
    half = np.array([0.5, 1.0, 2.0])
    corners = np.array(list(itertools.product(*[[-h, h] for h in half])))
    ell = mvee(corners)
    np.testing.assert_allclose(np.sort(ell.semi_axes), np.sort(half * np.sqrt(3)), rtol=1e-5)


@pytest.mark.parametrize("sides", [3, 5, 8, 13])
def test_regular_polygon_mvee_is_its_circumcircle(sides: int) -> None:
    th = 2 * np.pi * np.arange(sides) / sides + 0.3
    pts = 0.7 * np.column_stack([np.cos(th), np.sin(th)]) + [1.0, 2.0]
    ell = mvee(pts)
    np.testing.assert_allclose(ell.semi_axes, [0.7, 0.7], rtol=1e-5)
    np.testing.assert_allclose(ell.center, [1.0, 2.0], atol=1e-6)


def test_points_of_a_sphere_give_the_sphere() -> None:
    rng = np.random.default_rng(4)
    pts = rng.standard_normal((400, 3))
    pts = 1.5 * pts / np.linalg.norm(pts, axis=1, keepdims=True)
    ell = mvee(pts)
    np.testing.assert_allclose(ell.semi_axes, [1.5] * 3, rtol=2e-3)
    assert ell.volume == pytest.approx(4 / 3 * np.pi * 1.5**3, rel=6e-3)


def test_random_clouds_are_enclosed_with_the_farthest_point_on_the_surface() -> None:
    rng = np.random.default_rng(0)
    for dim in (2, 3):
        pts = rng.standard_normal((60, dim)) @ rng.standard_normal((dim, dim))
        ell = mvee(pts)
        levels = ell.level(pts)
        assert levels.max() == pytest.approx(1.0, abs=1e-12)  # touching, not loose


@pytest.mark.parametrize("mesh", MESHES, ids=[m.stem for m in MESHES])
def test_every_hull_vertex_of_every_bundled_mesh_lies_inside_its_ellipsoid(mesh) -> None:
    dim = 3 if "quadrotor" in mesh.stem else 2
    ell = mesh_ellipsoid(mesh, dim)
    assert np.all(ell.level(hull_points(mesh, dim)) <= 1 + 1e-9)


def test_convex_body_contains_inside_points_only() -> None:
    body = ConvexBody.of_points(np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]]))
    assert body.contains(np.array([[1.0, 0.5], [1.99, 0.99]])).all()
    assert not body.contains(np.array([[2.01, 0.5], [-0.1, 0.2]])).any()


def test_a_diverged_point_is_in_no_body_and_raises_no_warning() -> None:
    body = ConvexBody.of_points(np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inside = body.contains(np.array([[1.0, 0.5], [np.nan, 0.5], [np.inf, 0.5], [1e308, 1e308]]))
    np.testing.assert_array_equal(inside, [True, False, False, False])


def test_too_few_points_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="at least 3"):
        mvee(np.array([[0.0, 0.0], [1.0, 1.0]]))
