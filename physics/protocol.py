"""What the physics plant needs of a vehicle: the protocol every PyBullet vehicle class follows.

A vehicle lives for one episode: the plant rebuilds the world at every reset and constructs the
vehicle with `VehicleSpec.vehicle`, a `spec.VehicleFactory` (the class the application chose
for the scenario's kind).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class PhysicsVehicle(Protocol):
    """One vehicle in one PyBullet world: actuation from model controls, state in model coordinates."""

    body: int  # PyBullet body id (for contacts, friction and cameras)
    update_hz: float  # how often `apply` refreshes the actuators (at most every substep)

    def apply(self, u: np.ndarray, dt: float) -> None:
        """Set the actuators for the next `dt` seconds of the model control u."""
        ...

    def state(self) -> np.ndarray:
        """The vehicle's state in the planning model's coordinates."""
        ...
