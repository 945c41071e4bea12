"""Figures: a trajectory over the world (ellipsoids and mesh footprints) and its controls."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tpfc.controllers.ellipsoids import Ellipsoid, hull_points
from tpfc.controllers.problem import Problem


def ellipse_outline(ell: Ellipsoid, axes: tuple[int, int] = (0, 1), samples: int = 200) -> np.ndarray:
    """Boundary of the ellipsoid's cross-section through its centre on two axes: (samples, 2)."""
    i, j = axes
    shape = ell.shape[np.ix_([i, j], [i, j])]
    root = np.linalg.cholesky(np.linalg.inv(shape))
    th = np.linspace(0, 2 * np.pi, samples)
    return (ell.center[[i, j]][:, None] + root @ np.vstack([np.cos(th), np.sin(th)])).T


def _world(ax: plt.Axes, problem: Problem, meshes: list[Path]) -> None:
    seen: set[int] = set()
    for b in problem.cost.barriers:
        if id(b.ellipsoid) in seen:
            continue
        seen.add(id(b.ellipsoid))
        ax.plot(*ellipse_outline(b.ellipsoid).T, color="tab:red", lw=1)
    for path in meshes:
        foot = hull_points(path, 2)
        ax.fill(foot[:, 0], foot[:, 1], color="0.6", alpha=0.8, lw=0)


# axis labels of the bundled models' controls (the models name their controls, not their units)
CONTROL_UNITS = {"v": "m/s", "omega": "rad/s", "thrust": "N", "tau_x": "N·m", "tau_y": "N·m", "tau_z": "N·m"}


def control_label(name: str) -> str:
    """A control's axis label with its unit, e.g. `v [m/s]`."""
    unit = CONTROL_UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def plot_run(
    problem: Problem,
    meshes: list[Path],
    nominal_x: np.ndarray,
    nominal_u: np.ndarray,
    *,
    out: Path,
    driven_x: np.ndarray | None = None,
    driven_u: np.ndarray | None = None,
    title: str = "",
) -> Path:
    """Path over the world (top view) and each control against time; PNG at `out`."""
    model = problem.model
    t = np.arange(problem.N) * model.dt
    fig = plt.figure(figsize=(11, 5.5), constrained_layout=True)
    grid = fig.add_gridspec(model.nu, 2, width_ratios=[1.2, 1])
    ax = fig.add_subplot(grid[:, 0])
    _world(ax, problem, meshes)
    pos = problem.point_positions(nominal_x)
    for name, p in pos.items():
        ax.plot(p[:, 0], p[:, 1], lw=2 if name == next(iter(pos)) else 1, label=f"nominal {name}")
    if driven_x is not None:  # every episode, fainter the more there are
        for k, xs in enumerate(driven_x):
            p = problem.point_positions(xs)[next(iter(pos))]
            ax.plot(
                p[:, 0],
                p[:, 1],
                color="k",
                lw=0.6,
                alpha=min(0.4, 8 / len(driven_x)),
                label="closed loop" if k == 0 else None,
            )
    ax.plot(*problem.x0[:2], "go", label="start")
    ax.plot(*problem.cost.goal[:2], "r*", ms=12, label="goal")
    span = np.vstack([p[:, :2] for p in pos.values()] + [problem.cost.goal[None, :2]])
    ax.set_xlim(span[:, 0].min() - 1.0, span[:, 0].max() + 1.0)
    ax.set_ylim(span[:, 1].min() - 1.0, span[:, 1].max() + 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or model.name)
    for i, name in enumerate(model.control_names):
        cax = fig.add_subplot(grid[i, 1])
        cax.plot(t, nominal_u[:, i], label="nominal")
        if driven_u is not None:
            cax.plot(t, driven_u[..., i].mean(axis=0), "--", label="closed loop (mean)")
        cax.axhline(problem.u_lower[i], color="0.5", lw=0.8, ls=":")
        cax.axhline(problem.u_upper[i], color="0.5", lw=0.8, ls=":")
        cax.set_ylabel(control_label(name))
        if i == 0:
            cax.legend(fontsize=7)
    cax.set_xlabel("t [s]")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
