"""Plain descriptions of a physics world and vehicle: all that `physics/` needs from a scenario.

The app builds these from a scenario; `physics/` never sees the planner's objects.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_FRICTION = 0.9  # the paper's contact friction μ
DEFAULT_SUBSTEP_HZ = 240.0
DEFAULT_SOLVER_ITERATIONS = 20  # Bullet's default is 50; 20 tracks as well here and runs faster


@dataclass(frozen=True)
class VehicleSpec:
    """Which robot, its URDF, its model parameters, start state and control period and bounds."""

    kind: str  # a key of `physics.kinds.VEHICLES`
    urdf: Path
    params: dict[str, float]
    x0: np.ndarray
    control_period: float
    u_lower: np.ndarray
    u_upper: np.ndarray

    @property
    def noise_scale(self) -> np.ndarray:
        """σ of the paper's actuator noise ε·σ: each control's saturation magnitude ‖u_s‖∞."""
        return np.maximum(np.abs(self.u_lower), np.abs(self.u_upper))


@dataclass(frozen=True)
class WorldSpec:
    """Ground friction, static obstacle meshes (the planner's very files), and the physics rate."""

    obstacle_meshes: tuple[Path, ...] = ()
    friction: float = DEFAULT_FRICTION
    substep_hz: float = DEFAULT_SUBSTEP_HZ
    solver_iterations: int = DEFAULT_SOLVER_ITERATIONS
