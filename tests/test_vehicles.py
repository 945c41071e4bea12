"""The vehicle kinds: their MAVLink wire codes are pinned (vehicles and companions of different
releases must agree on them), each kind's planning model and PyBullet vehicle load and agree, and
a code this version does not know is no kind."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import scenario
from tpfc.app.domain.scenarios import bundled_names
from tpfc.app.domain.vehicles import VehicleKind
from tpfc.app.mavlink.scenario_id import describe, shape
from tpfc.app.plants.physics import physics_specs
from tpfc.physics.plant import PhysicsPlant
from tpfc.physics.spec import WorldSpec

# SCN_SHAPE as a vehicle of each bundled scenario announces it (kind code << 16 | states << 8 |
# controls), written out: reordering, renumbering or reusing a kind's code fails here
SCN_SHAPE = {
    "car": 1026,
    "car-paper": 1026,
    "car-paper-exact": 1026,
    "trailers": 67074,
    "trailers-paper": 67074,
    "quadrotor": 134148,
}
HEADING = {"car": "theta", "trailers": "theta", "quadrotor": "yaw"}


def test_the_wire_codes_are_those_the_first_mavlink_release_sent() -> None:
    assert {kind.model: kind.code for kind in VehicleKind} == {"car": 0, "trailers": 1, "quadrotor": 2}


def test_every_bundled_scenario_announces_its_pinned_shape() -> None:
    assert {name: shape(scenario(name)) for name in bundled_names()} == SCN_SHAPE
    assert describe(134148) == "a quadrotor model (12 states, 4 controls)"


def test_a_code_this_version_does_not_know_is_no_kind() -> None:
    assert VehicleKind.of_code(3) is None and VehicleKind.of_code(-1) is None
    assert [VehicleKind.of_code(c) for c in (0, 1, 2)] == list(VehicleKind)
    assert describe(3 << 16 | 5 << 8 | 1) == "a kind 3 model (5 states, 1 controls)"


@pytest.mark.parametrize("kind", list(VehicleKind), ids=lambda k: k.model)
def test_each_kind_loads_its_model_and_its_physics_vehicle_and_they_agree(kind: VehicleKind) -> None:
    """The builder makes the model of the kind's name, whose heading sits where the kind says; the
    physics class drives a vehicle in a PyBullet world that reports states of the model's size,
    starting where the scenario starts."""
    model = kind.builder().build(0.1)
    assert model.name == kind.model and model.state_names[kind.yaw_index] == HEADING[kind.model]
    assert model.point_dim == kind.position_dims
    sc = scenario(kind.model)
    vehicle, _ = physics_specs(sc)
    assert vehicle.vehicle is kind.physics_vehicle()
    plant = PhysicsPlant(vehicle, WorldSpec())
    x = plant.reset(0)
    plant.close()
    assert x.shape == (model.nx,)
    np.testing.assert_allclose(x[: kind.position_dims], sc.problem.x0[: kind.position_dims], atol=0.05)
