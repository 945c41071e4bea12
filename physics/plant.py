"""The physics plant: one PyBullet world (DIRECT mode) behind `reset(seed)` / `step(u)`.

A control is held for one control period, split into substeps at the world's rate; actuator
noise ε·σ·ξ (σ each control's saturation magnitude) is drawn once per period from the seed's
stream, then the noisy control is clipped to the bounds (actuators saturate). Everything is
deterministic: the same seed gives the same trajectory bit for bit.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data

from tpfc.physics.protocol import PhysicsVehicle
from tpfc.physics.spec import VehicleSpec, WorldSpec

GROUND_URDF = Path(pybullet_data.getDataPath()) / "plane_implicit.urdf"


class PhysicsPlant:
    """PyBullet simulation of one vehicle among static mesh obstacles."""

    name = "physics"

    def __init__(self, vehicle: VehicleSpec, world: WorldSpec, eps: float = 0.0) -> None:
        if eps < 0 or not np.isfinite(eps):
            raise ValueError(f"noise level eps must be a finite number ≥ 0, got {eps}")
        self.vehicle_spec, self.world, self.eps = vehicle, world, eps
        self.substeps = max(1, round(vehicle.control_period * world.substep_hz))
        self.client = p.connect(p.DIRECT)
        self.vehicle: PhysicsVehicle | None = None  # built by each reset
        self.sim_time = 0.0

    def close(self) -> None:
        """Disconnect once: PyBullet reuses client ids, so a later close must not hit a new world."""
        if self.client >= 0 and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = -1

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown pybullet may be gone already
            self.close()

    def _build(self) -> PhysicsVehicle:
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / self.world.substep_hz, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=self.world.solver_iterations,
            contactBreakingThreshold=self.world.contact_threshold,
            physicsClientId=c,
        )
        # an infinite static plane, cheaper to collide with than plane.urdf's 200 m × 200 m × 10 m box
        plane = p.loadURDF(str(GROUND_URDF), useFixedBase=True, physicsClientId=c)
        p.changeDynamics(plane, -1, lateralFriction=self.world.friction, physicsClientId=c)
        self.obstacles = []
        for mesh in self.world.obstacle_meshes:
            # the convex hull, as the planner's collision check uses: also far cheaper than a trimesh
            shape = p.createCollisionShape(p.GEOM_MESH, fileName=str(mesh), physicsClientId=c)
            visual = p.createVisualShape(p.GEOM_MESH, fileName=str(mesh), physicsClientId=c)
            self.obstacles.append(p.createMultiBody(0, shape, visual, physicsClientId=c))
        self._obstacle_ids = frozenset(self.obstacles)
        vehicle = self.vehicle_spec.vehicle(c, self.vehicle_spec)
        for link in range(-1, p.getNumJoints(vehicle.body, physicsClientId=c)):
            p.changeDynamics(vehicle.body, link, lateralFriction=self.world.friction, physicsClientId=c)
        return vehicle

    def _running(self) -> PhysicsVehicle:
        if self.vehicle is None:
            raise RuntimeError("reset() must run before the vehicle is stepped")
        return self.vehicle

    def reset(self, seed: int | list[int] = 0) -> np.ndarray:
        """Rebuild the world and start the vehicle at x0; the seed (an int or a list of ints, as
        numpy's SeedSequence takes) fixes the actuator noise."""
        self.vehicle = vehicle = self._build()
        self.rng = np.random.default_rng(seed)
        self.sim_time, self.collided = 0.0, False
        return vehicle.state()

    def step(self, u: np.ndarray) -> np.ndarray:
        """Hold the control for one period; returns the state in model coordinates."""
        spec, vehicle = self.vehicle_spec, self._running()
        u = np.asarray(u, dtype=float)
        if not np.all(np.isfinite(u)):
            raise ValueError(f"non-finite control {u}")
        self.applied = noisy = np.clip(
            u + self.eps * spec.noise_scale * self.rng.standard_normal(u.shape), spec.u_lower, spec.u_upper
        )
        dt = 1.0 / self.world.substep_hz
        every = max(1, round(self.world.substep_hz / vehicle.update_hz))
        for i in range(self.substeps):
            if i % every == 0:
                vehicle.apply(noisy, dt * min(every, self.substeps - i))
            p.stepSimulation(physicsClientId=self.client)
            self.collided |= self.in_contact()
        self.sim_time += self.substeps * dt
        return vehicle.state()

    def in_contact(self) -> bool:
        """True while the vehicle touches any obstacle."""
        contacts = p.getContactPoints(self._running().body, physicsClientId=self.client)
        return any(c[2] in self._obstacle_ids for c in contacts)  # c[2]: the other body
