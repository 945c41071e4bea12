"""The vehicle kinds: what the application knows of each model beyond its equations.

One entry per model name of `tpfc.controllers.models`; everything that behaves differently for a
flying and a ground vehicle (MAVLink type, waypoint dimensions, heading index, failsafe,
take-off and landing) reads it from here instead of comparing model names.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink


@dataclass(frozen=True)
class VehicleKind:
    """How the application treats one model."""

    name: str
    mav_type: int  # HEARTBEAT type
    airborne: bool  # hovers then lands on failsafe; takes NAV_TAKEOFF / NAV_LAND
    position_dims: int  # state indices 0 … d−1 are the position a waypoint sets (ENU metres)
    yaw_index: int  # the heading's index in the model state (radians, ENU)
    # the state starts with position, roll-pitch-yaw, velocity and FLU body rates (a free body);
    # otherwise it starts with x, y and heading on the ground plane, and the twist is differenced
    rigid_body: bool


KINDS: dict[str, VehicleKind] = {
    "car": VehicleKind("car", mavlink.MAV_TYPE_GROUND_ROVER, False, 2, 2, False),
    "trailers": VehicleKind("trailers", mavlink.MAV_TYPE_GROUND_ROVER, False, 2, 2, False),
    "quadrotor": VehicleKind("quadrotor", mavlink.MAV_TYPE_QUADROTOR, True, 3, 5, True),
}


def vehicle_kind(model: str) -> VehicleKind:
    """The kind of a model name; ValueError naming the known ones otherwise."""
    try:
        return KINDS[model]
    except KeyError:
        raise ValueError(f"unknown vehicle kind {model!r}; expected one of {', '.join(KINDS)}") from None
