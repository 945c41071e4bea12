"""Random worlds in the bundled scenarios' style: a scenario file and its obstacle meshes.

A bundled scenario whose guess seed happens to work proves little about the files users write,
so the tests (and anyone checking their own changes) plan on worlds drawn here: box prisms for
the ground vehicles, upright cylinders for the quadrotor, start and goal kept clear, and some
worlds with an obstacle right in front of the start. Weights, bounds and horizons are those of
the bundled files; the goal heading is drawn in (−π, π].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from tpfc.app.domain.vehicles import MODELS

KINDS = MODELS  # the order seeds each kind's worlds


@dataclass(frozen=True)
class Style:
    """What a bundled scenario of one model fixes: model block, horizon, bounds, weights."""

    model: str
    N: int
    u_lower: tuple[float, ...]
    u_upper: tuple[float, ...]
    W_x: tuple[float, ...]
    W_u: tuple[float, ...]
    W_f: tuple[float, ...]
    rho: float
    gamma: float
    margin: float
    steering_limit: bool
    reach_m: tuple[float, float]  # distance of the goal from the start


STYLES = {
    "car": Style(
        'name = "car"\ndt = 0.1\nparams = { L = 0.335 }', 229, (-0.7, -1.3), (0.7, 1.3),
        (12.0, 12.0, 2.2, 2.2), (200.0, 200.0), (5e4,) * 4, 15, 50, 0.35, True, (5.0, 7.5),
    ),
    "trailers": Style(
        'name = "trailers"\ndt = 0.1\nparams = { L = 0.5, d1 = 1.0, d2 = 1.0 }',
        180, (-0.7, -1.3), (0.7, 1.3),
        (10.0, 10.0, 15.0, 15.0, 30.0, 30.0), (350.0, 250.0), (1e5, 1e5, 1e5, 1e5, 1.5e5, 1.5e5),
        25, 50, 0.2, True, (5.5, 8.0),
    ),
    "quadrotor": Style(
        'name = "quadrotor"\ndt = 0.1', 60, (0.0, -1.0, -1.0, -1.0), (20.0, 1.0, 1.0, 1.0),
        (5.0, 5.0, 5.0) + (1.0,) * 9, (0.1, 10.0, 10.0, 10.0), (2000.0,) * 3 + (500.0,) * 6 + (100.0,) * 3,
        10, 1, 0.3, False, (3.0, 4.0),
    ),
}  # fmt: skip


def _vector(values: np.ndarray | tuple[float, ...]) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def _clear(centre: np.ndarray, radius: float, keep_out: list[np.ndarray], room: float) -> bool:
    return all(np.linalg.norm(centre - k) > radius + room for k in keep_out)


def _obstacles(kind: str, rng: np.random.Generator, start: np.ndarray, goal: np.ndarray, blocked: bool):
    """Meshes (trimesh) placed between start and goal, none within reach of either."""
    meshes: list[trimesh.Trimesh] = []
    keep_out = [start[:2], goal[:2]]
    lo, hi = np.minimum(start[:2], goal[:2]) - 1.0, np.maximum(start[:2], goal[:2]) + 1.0
    room = 1.2 if kind == "trailers" else 0.8
    if blocked:  # an obstacle close ahead of the start, across its heading
        size = np.array([0.3, rng.uniform(0.8, 1.6)])
        meshes.append(_box(np.array([rng.uniform(0.9, 1.3), rng.uniform(-0.3, 0.3)]), size, 0.0, kind))
    target = int(rng.integers(1, 3)) if kind == "quadrotor" else int(rng.integers(2, 6))
    for _ in range(200):
        if len(meshes) >= target + blocked:
            break
        centre = rng.uniform(lo, hi)
        if kind == "quadrotor":
            radius = rng.uniform(0.15, 0.35)
            if _clear(centre, radius, keep_out, room):
                pillar = trimesh.creation.cylinder(radius=radius, height=3.0, sections=24)
                pillar.apply_translation([centre[0], centre[1], 1.5])
                meshes.append(pillar)
        else:
            size = rng.uniform([0.2, 0.2], [1.0, 1.0])
            if _clear(centre, 0.5 * float(np.linalg.norm(size)), keep_out, room):
                meshes.append(_box(centre, size, rng.uniform(0, np.pi), kind))
    return meshes


def _box(centre: np.ndarray, size: np.ndarray, yaw: float, kind: str) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=[size[0], size[1], 0.5])
    box.apply_transform(trimesh.transformations.rotation_matrix(yaw, [0, 0, 1]))
    box.apply_translation([centre[0], centre[1], 0.25])
    return box


def generate_world(kind: str, seed: int, out: Path, blocked: bool | None = None) -> Path:
    """Write `world-<kind>-<seed>.toml` and its meshes into `out`; returns the scenario's path.

    `blocked` puts an obstacle right ahead of the start (ground vehicles; default: every third
    seed)."""
    if kind not in STYLES:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    style, rng = STYLES[kind], np.random.default_rng([seed, KINDS.index(kind)])
    blocked = (seed % 3 == 0) if blocked is None else blocked
    blocked = blocked and kind != "quadrotor"
    angle, reach = rng.uniform(0.0, np.pi / 2), rng.uniform(*style.reach_m)
    nx = len(style.W_x)
    start, goal = np.zeros(nx), np.zeros(nx)
    goal[:2] = reach * np.array([np.cos(angle), np.sin(angle)])
    if kind == "quadrotor":
        start[2], goal[2] = 0.08, rng.uniform(1.0, 2.0)
    else:
        heading = rng.uniform(-np.pi, np.pi)
        goal[2] = heading
        if kind == "trailers":
            goal[4] = goal[5] = heading  # trailers aligned behind the car
    out.mkdir(parents=True, exist_ok=True)
    name = f"world-{kind}-{seed}"
    lines = [
        f'name = "{name}"',
        f'description = "generated {kind} world, seed {seed}{", blocked start" if blocked else ""}"',
        "",
        "[model]",
        style.model,
        "",
        "[problem]",
        f"N = {style.N}",
        f"x0 = {_vector(start)}",
        f"goal = {_vector(goal)}",
        "goal_tolerance = 0.2",
        f"u_lower = {_vector(style.u_lower)}",
        f"u_upper = {_vector(style.u_upper)}",
        "",
        "[cost]",
        f"W_x = {_vector(style.W_x)}",
        f"W_u = {_vector(style.W_u)}",
        f"W_f = {_vector(style.W_f)}",
    ]
    for i, mesh in enumerate(_obstacles(kind, rng, start, goal, blocked)):
        mesh_file = f"{name}-{i}.stl"
        mesh.export(out / mesh_file)
        lines += ["", "[[obstacles]]", f'mesh = "{mesh_file}"', f"rho = {style.rho:g}"]
        lines += [f"gamma = {style.gamma:g}", f"margin = {style.margin:g}"]
    if style.steering_limit:
        lines += ["", "[[state_limits]]", 'state = "phi"', "lower = -0.7", "upper = 0.7", "rho = 20"]
    path = out / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path
