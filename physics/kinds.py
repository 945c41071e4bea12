"""What the physics plant needs of a vehicle, and which class simulates each vehicle kind.

A vehicle lives for one episode: the plant rebuilds the world at every reset and constructs the
vehicle of `VehicleSpec.kind` in it from this registry.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from tpfc.physics.spec import VehicleSpec
from tpfc.physics.vehicles import GroundVehicle, Quadrotor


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


VEHICLES: dict[str, Callable[[int, VehicleSpec], PhysicsVehicle]] = {
    "car": GroundVehicle,
    "trailers": GroundVehicle,
    "quadrotor": Quadrotor,
}


def make_vehicle(client: int, spec: VehicleSpec) -> PhysicsVehicle:
    """The vehicle of `spec.kind` in the world of `client`; ValueError naming the known kinds otherwise."""
    try:
        kind = VEHICLES[spec.kind]
    except KeyError:
        raise ValueError(
            f"unknown vehicle kind {spec.kind!r}; expected one of {', '.join(VEHICLES)}"
        ) from None
    return kind(client, spec)
