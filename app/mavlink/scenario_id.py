"""Which scenario a vehicle flies, as it tells its companion: model, sizes and a digest.

Every heartbeat round carries NAMED_VALUE_INT `SCN_SHAPE` (the model's kind, state size and
control count) and `SCN_HASH` (a digest of the scenario file's problem, costs and obstacles; its
name and description aside). A companion started with another scenario would plan a problem the
vehicle does not have and fail in misleading ways (an RRT that finds no path), so it compares both
first and refuses with a line that says which scenario each side has.
"""

from __future__ import annotations

import hashlib
import json

from tpfc.app.domain.scenarios import Scenario
from tpfc.app.domain.vehicles import VehicleKind, vehicle_kind

SHAPE, DIGEST = "SCN_SHAPE", "SCN_HASH"


def shape(sc: Scenario) -> int:
    """The kind's wire code << 16 | state size << 8 | control count."""
    model = sc.problem.model
    return vehicle_kind(model.name).code << 16 | model.nx << 8 | model.nu


def describe(code: int) -> str:
    kind = VehicleKind.of_code(code >> 16)
    name = kind.model if kind is not None else f"kind {code >> 16}"
    return f"a {name} model ({code >> 8 & 0xFF} states, {code & 0xFF} controls)"


def digest(sc: Scenario) -> int:
    """31 bits of the SHA-256 of the scenario's content (a NAMED_VALUE_INT is an int32); how the
    companion solves it (`[solver]`, `--solver`) is the companion's own business."""
    spec = sc.spec.model_dump(mode="json", exclude={"name", "description", "solver"})
    raw = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).digest()
    return int.from_bytes(raw[:4], "little") & 0x7FFFFFFF


def mismatch(sc: Scenario, vehicle_shape: int, vehicle_digest: int) -> str | None:
    """Why a companion of scenario `sc` must not fly this vehicle, or None if it may."""
    if vehicle_shape != shape(sc):
        return (
            f"the vehicle flies {describe(vehicle_shape)}, but --scenario {sc.name} is "
            f"{describe(shape(sc))}: start the companion with the vehicle's scenario"
        )
    if vehicle_digest != digest(sc):
        return (
            f"the vehicle's scenario (digest {vehicle_digest:08x}) is not --scenario {sc.name} "
            f"(digest {digest(sc):08x}): start the companion with the vehicle's scenario file"
        )
    return None
