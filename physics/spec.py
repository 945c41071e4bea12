"""Plain descriptions of a physics world and vehicle: all that `physics/` needs from a scenario.

The app builds these from a scenario; `physics/` never sees the planner's objects.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tpfc.physics.protocol import PhysicsVehicle

DEFAULT_FRICTION = 0.9  # the paper's contact friction μ
# 120 Hz (PyBullet's default is 240): rolling at ≤ 0.7 m/s moves a wheel 6 mm a substep; the
# vehicles track their nominals as closely as at 240 Hz, at twice the speed
DEFAULT_SUBSTEP_HZ = 120.0
DEFAULT_SOLVER_ITERATIONS = 20  # Bullet's default is 50; 20 tracks as well here and runs faster
# Bullet keeps a contact point until the bodies part by more than this (its default is 2 cm). A
# rolling wheel leaves a trail of stale points behind it, each a row in the solver, until they
# are this far off the ground: at 2 mm a wheel holds one or two points instead of four.
DEFAULT_CONTACT_THRESHOLD = 0.002  # m


@dataclass(frozen=True, kw_only=True)
class VehicleSpec:
    """Which robot, its URDF, its model parameters, start state and control period and bounds."""

    vehicle: VehicleFactory  # the vehicle class built in each episode's world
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


# a vehicle class: (PyBullet client, spec) → the vehicle in that world
VehicleFactory = Callable[[int, VehicleSpec], PhysicsVehicle]


@dataclass(frozen=True, kw_only=True)
class WorldSpec:
    """Ground friction, static obstacle meshes (the planner's very files), and the physics rate.

    `contact_threshold` is also how close a body must come to an obstacle to count as touching it.
    """

    obstacle_meshes: tuple[Path, ...] = ()
    friction: float = DEFAULT_FRICTION
    substep_hz: float = DEFAULT_SUBSTEP_HZ
    solver_iterations: int = DEFAULT_SOLVER_ITERATIONS
    contact_threshold: float = DEFAULT_CONTACT_THRESHOLD
