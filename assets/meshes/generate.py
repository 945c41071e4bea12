"""Regenerate the obstacle meshes of the bundled scenarios (run once; the STL files are committed).

The car world's polygons are those of the authors' published code, extruded to 0.5 m prisms.
"""

from pathlib import Path

import numpy as np
import trimesh
from shapely.geometry import Polygon

HERE = Path(__file__).parent
HEIGHT = 0.5

CAR_WORLD = [
    [(0.5, 1.25), (0.75, 1.25), (0.75, 1), (1, 1), (1, 1.5), (0.5, 1.5)],
    [(2, 0), (2, 3.5), (2.2, 3.5), (2.2, 0)],
    [(3.2, 1.5), (3.4, 1.5), (3.4, 5), (3.2, 5)],
    [(1.2, 4.4), (1.6, 4), (2, 4.4), (1.6, 4.8)],
    [(4, 1), (4.4, 1), (4.4, 0.8), (4.9, 0.8), (4.9, 0.1), (4, 0.1)],
    [(4, 3), (4, 4), (5, 4), (5, 3)],
]
TRAILER_WORLD = [
    [(1.0, -3.0), (1.4, -3.0), (1.4, 2.0), (1.0, 2.0)],
    [(3.2, 1.5), (4.4, 1.5), (4.4, 2.3), (3.2, 2.3)],
    [(0.2, 4.2), (1.4, 4.2), (1.4, 5.0), (0.2, 5.0)],
    [(5.6, 2.6), (6.4, 2.6), (6.4, 3.6), (5.6, 3.6)],
]


def prism(points: list[tuple[float, float]]) -> trimesh.Trimesh:
    return trimesh.creation.extrude_polygon(Polygon(points), HEIGHT)


def main() -> None:
    for i, poly in enumerate(CAR_WORLD):
        prism(poly).export(HERE / f"car_world_{i}.stl")
    for i, poly in enumerate(TRAILER_WORLD):
        prism(poly).export(HERE / f"trailer_world_{i}.stl")
    pillar = trimesh.creation.cylinder(radius=0.25, height=3.0, sections=32)
    pillar.apply_translation(np.array([1.3, 1.2, 1.5]))
    pillar.export(HERE / "quadrotor_pillar.stl")


if __name__ == "__main__":
    main()
