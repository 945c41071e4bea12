"""Obstacles as minimum-volume enclosing ellipsoids (MVEE), from point sets or mesh files.

An ellipsoid is `{p : (p − c)ᵀ E (p − c) ≤ 1}`. Khachiyan's algorithm gives a (1 + tol)-approximate
MVEE; the result is then scaled so that every input point lies inside (the farthest on the surface).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

KHACHIYAN_TOL = 1e-6  # stop when all weighted points have Mahalanobis level within (d+1)(1 ± tol)


@dataclass(frozen=True)
class Ellipsoid:
    """`(p − c)ᵀ E (p − c) ≤ 1`, in 2-D (ground footprint) or 3-D."""

    center: np.ndarray
    shape: np.ndarray

    @property
    def dim(self) -> int:
        return self.center.shape[0]

    @property
    def semi_axes(self) -> np.ndarray:
        return 1.0 / np.sqrt(np.linalg.eigvalsh(self.shape))

    @property
    def volume(self) -> float:
        """Lebesgue measure (area in 2-D)."""
        unit = np.pi if self.dim == 2 else 4.0 / 3.0 * np.pi
        return float(unit / np.sqrt(np.linalg.det(self.shape)))

    def inflated(self, margin: float) -> Ellipsoid:
        """The same ellipsoid with every semi-axis longer by `margin` (a clearance for the body)."""
        if margin == 0:
            return self
        vals, vecs = np.linalg.eigh(self.shape)
        axes = 1.0 / np.sqrt(vals) + margin
        return Ellipsoid(self.center, (vecs / axes**2) @ vecs.T)

    def level(self, points: np.ndarray) -> np.ndarray:
        """`(p − c)ᵀ E (p − c)` for points of shape (..., d): < 1 inside."""
        d = points - self.center
        return np.einsum("...i,ij,...j->...", d, self.shape, d)


@dataclass(frozen=True)
class ConvexBody:
    """A convex polytope `{p : A p + b ≤ 0}` (a mesh's hull, or its ground footprint)."""

    halfspaces: np.ndarray  # rows (a, b) as scipy's ConvexHull.equations

    @classmethod
    def of_points(cls, points: np.ndarray) -> ConvexBody:
        return cls(ConvexHull(points).equations)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Which points lie inside; a non-finite point (a diverged episode's) is in none."""
        A, b = self.halfspaces[:, :-1], self.halfspaces[:, -1]
        with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf rows compare False, quietly
            return np.all(points @ A.T + b <= 0.0, axis=-1)


def mvee(points: np.ndarray, tol: float = KHACHIYAN_TOL, max_iter: int = 100_000) -> Ellipsoid:
    """Minimum-volume enclosing ellipsoid of `points` (n × d): Khachiyan's algorithm with the
    Todd–Yildirim away steps, which make it converge linearly on thin sets (walls)."""
    pts = np.asarray(points, dtype=float)
    n, d = pts.shape
    if n <= d:
        raise ValueError(f"MVEE needs at least {d + 1} affinely independent points, got {n}")
    Q = np.vstack([pts.T, np.ones(n)])
    u = np.full(n, 1.0 / n)
    for _ in range(max_iter):
        M = np.einsum("ij,ji->i", Q.T, np.linalg.solve((Q * u) @ Q.T, Q))
        up = int(np.argmax(M))
        support = np.flatnonzero(u > 0)
        down = int(support[np.argmin(M[support])])
        if M[up] <= (d + 1) * (1 + tol) and M[down] >= (d + 1) * (1 - tol):
            break
        j = up if M[up] - (d + 1) >= (d + 1) - M[down] else down
        step = (M[j] - d - 1) / ((d + 1) * (M[j] - 1))
        if j == down:
            step = max(step, -u[j] / (1 - u[j]))
        u *= 1 - step
        u[j] += step
        u[u < 0] = 0.0
    else:
        raise RuntimeError(f"Khachiyan's algorithm did not reach tol={tol} in {max_iter} steps")
    c = pts.T @ u
    cov = (pts.T * u) @ pts - np.outer(c, c)
    E = np.linalg.inv(cov) / d
    ell = Ellipsoid(c, E)
    return Ellipsoid(c, E / float(ell.level(pts).max()))


def hull_points(mesh_path: Path, dim: int) -> np.ndarray:
    """Vertices of the mesh's convex hull: 3-D, or its footprint on the ground plane in 2-D."""
    mesh = trimesh.load_mesh(mesh_path, force="mesh")
    verts = np.asarray(mesh.convex_hull.vertices)
    if dim == 3:
        return verts
    xy = verts[:, :2]
    return xy[ConvexHull(xy).vertices]


def mesh_ellipsoid(mesh_path: Path, dim: int) -> Ellipsoid:
    """MVEE of a mesh obstacle (its ground footprint for dim = 2)."""
    return mvee(hull_points(mesh_path, dim))
