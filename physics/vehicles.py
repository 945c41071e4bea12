"""Vehicles in a PyBullet world: actuation from model controls, state back in model coordinates.

Ground vehicles: the speed command drives the rear wheels (velocity motors with a torque limit,
each wheel at the speed its turning radius asks); the steering-rate command is integrated into
a steering angle, split into Ackermann angles and held by position servos. Quadrotor: the
mixer turns (thrust, τx, τy, τz) into rotor speeds, each rotor follows its command through a
first-order lag, and thrust k_f ω² and drag torque k_m ω² act on the body at the rotors.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from tpfc.physics.spec import VehicleSpec

WHEEL_RADIUS = 0.05  # matches assets/urdf/generate.py
TRACK = 0.24
STEER_LIMIT = 0.8  # rad, mechanical stop; the scenarios keep φ within a soft 0.7
DRIVE_TORQUE = 2.0  # N m per rear wheel
STEER_FORCE = 20.0
# PyBullet's position servo closes this fraction of the error each 1/240 s step (its default
# gain at its default rate); the gain is scaled to the world's step to keep that time constant
SERVO_GAIN_240HZ = 0.1
ROTOR_MAX = 1200.0  # rad/s


def _wrap_near(angle: float, previous: float) -> float:
    """The representative of `angle` (mod 2π) closest to `previous`: a continuous, unwrapped angle."""
    return previous + (angle - previous + np.pi) % (2 * np.pi) - np.pi


def _joints(client: int, body: int) -> dict[str, int]:
    return {
        p.getJointInfo(body, j, physicsClientId=client)[1].decode(): j
        for j in range(p.getNumJoints(body, physicsClientId=client))
    }


def _links(client: int, body: int) -> dict[str, int]:
    return {
        p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
        for j in range(p.getNumJoints(body, physicsClientId=client))
    }


def base_frame_position(client: int, body: int) -> np.ndarray:
    """World position of the base link's URDF frame (PyBullet reports its centre of mass)."""
    com, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
    offset = p.getDynamicsInfo(body, -1, physicsClientId=client)[3]
    R = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return np.asarray(com) - R @ np.asarray(offset)


def bicycle_angle(left: float, right: float) -> float:
    """The single-track steering angle of two Ackermann wheel angles: tan φ = 2 t_l t_r / (t_l + t_r)."""
    tl, tr = np.tan(left), np.tan(right)
    return float(np.arctan(2 * tl * tr / (tl + tr))) if abs(tl + tr) > 1e-12 else 0.0


class GroundVehicle:
    """Car (4 states) or car with two trailers (6 states) on rear drive and front steering."""

    update_hz = 60.0  # servo and motor targets persist between updates, as in an RC servo loop

    def __init__(self, client: int, spec: VehicleSpec) -> None:
        self.client, self.spec = client, spec
        self.L = spec.params["L"]
        x0 = spec.x0
        self.body = p.loadURDF(
            str(spec.urdf),
            [x0[0], x0[1], WHEEL_RADIUS],
            p.getQuaternionFromEuler([0, 0, x0[2]]),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        self.joint = _joints(client, self.body)
        self.link = _links(client, self.body)
        for name, j in self.joint.items():
            if not name.endswith(("_drive", "_steer")):  # passive: rolling wheels and hitches
                p.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, force=0, physicsClientId=client)
        for k, name in ((4, "hitch1"), (5, "hitch2")):
            if name in self.joint:  # start the trailers at their initial hitch angles
                rel = x0[k] - (x0[2] if k == 4 else x0[4])
                p.resetJointState(self.body, self.joint[name], rel, physicsClientId=client)
        step = p.getPhysicsEngineParameters(physicsClientId=client)["fixedTimeStep"]
        self.servo_gain = 1.0 - (1.0 - SERVO_GAIN_240HZ) ** (240.0 * step)
        self.steer = float(x0[3])
        self._set_steering(self.steer, reset=True)
        self._angles = x0[[2] + list(range(4, len(x0)))].astype(float).copy()

    # scalar math (not numpy's) in the per-update code: it runs at 60 Hz in every episode
    def _set_steering(self, phi: float, reset: bool = False) -> None:
        t = math.tan(phi)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            angle = math.atan2(self.L * t, self.L - sign * TRACK / 2 * t)
            j = self.joint[f"front_{side}_steer"]
            if reset:
                p.resetJointState(self.body, j, angle, physicsClientId=self.client)
            p.setJointMotorControl2(
                self.body,
                j,
                p.POSITION_CONTROL,
                targetPosition=angle,
                positionGain=self.servo_gain,
                force=STEER_FORCE,
                physicsClientId=self.client,
            )

    def apply(self, u: np.ndarray, dt: float) -> None:
        """Set the motors for the next `dt` seconds of the (speed, steering rate) command."""
        v, rate = float(u[0]), float(u[1])
        self.steer = min(max(self.steer + rate * dt, -STEER_LIMIT), STEER_LIMIT)
        self._set_steering(self.steer)
        curvature = math.tan(self.steer) / self.L
        for side, sign in (("left", 1.0), ("right", -1.0)):
            wheel = v * (1 - sign * TRACK / 2 * curvature) / WHEEL_RADIUS
            p.setJointMotorControl2(
                self.body,
                self.joint[f"rear_{side}_drive"],
                p.VELOCITY_CONTROL,
                targetVelocity=wheel,
                force=DRIVE_TORQUE,
                physicsClientId=self.client,
            )

    def _yaw(self, link: int) -> float:
        if link < 0:
            q = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)[1]
        else:
            q = p.getLinkState(self.body, link, physicsClientId=self.client)[5]
        return p.getEulerFromQuaternion(q)[2]

    def state(self) -> np.ndarray:
        pos = base_frame_position(self.client, self.body)
        left, right = (
            p.getJointState(self.body, self.joint[f"front_{s}_steer"], physicsClientId=self.client)[0]
            for s in ("left", "right")
        )
        phi = bicycle_angle(left, right)
        yaws = [self._yaw(-1)] + [
            self._yaw(self.link[f"trailer{i}"]) for i in (1, 2) if f"trailer{i}" in self.link
        ]
        self._angles = np.array([_wrap_near(a, b) for a, b in zip(yaws, self._angles, strict=True)])
        return np.array([pos[0], pos[1], self._angles[0], phi, *self._angles[1:]])


class Quadrotor:
    """Body with four rotors ('+' layout: 0 front, 1 left, 2 back, 3 right; 0 and 2 spin CCW)."""

    update_hz = math.inf  # external forces last one substep in PyBullet: reapply every substep

    def __init__(self, client: int, spec: VehicleSpec) -> None:
        self.client, self.spec = client, spec
        q = spec.params
        self.kf, self.km, self.arm, self.tau = q["kf"], q["km"], q["arm"], q["motor_tau"]
        self.kd = q["kd"]
        x0 = spec.x0
        self.body = p.loadURDF(
            str(spec.urdf),
            x0[0:3],
            p.getQuaternionFromEuler(x0[3:6]),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        p.resetBaseVelocity(self.body, x0[6:9], self._rotation(x0[3:6]) @ x0[9:12], physicsClientId=client)
        arm = self.arm
        self.rotors = np.array([[arm, 0, 0], [0, arm, 0], [-arm, 0, 0], [0, -arm, 0]])
        self.spin = np.array([1.0, -1.0, 1.0, -1.0])  # +1: counter-clockwise seen from above
        # wrench = mix @ ω²: rows thrust, τx, τy, τz
        self.mix = np.vstack(
            [
                np.full(4, self.kf),
                self.kf * self.rotors[:, 1],
                -self.kf * self.rotors[:, 0],
                -self.km * self.spin,
            ]
        )
        self.speeds = np.full(4, self.hover_speed() if x0[2] > 0.1 else 0.0)
        self._yaw = float(x0[5])

    @staticmethod
    def _rotation(euler: np.ndarray) -> np.ndarray:
        return np.array(p.getMatrixFromQuaternion(p.getQuaternionFromEuler(list(euler)))).reshape(3, 3)

    def hover_speed(self) -> float:
        return float(np.sqrt(self.spec.params["mass"] * self.spec.params["g"] / (4 * self.kf)))

    def rotor_commands(self, u: np.ndarray) -> np.ndarray:
        """Mixer: (thrust, τx, τy, τz) → rotor speeds, clamped to what the rotors can do."""
        sq = np.linalg.solve(self.mix, np.asarray(u, dtype=float))
        return np.sqrt(np.clip(sq, 0.0, ROTOR_MAX**2))

    def wrench(self, speeds: np.ndarray) -> np.ndarray:
        """Inverse of the mixer: rotor speeds → (thrust, τx, τy, τz)."""
        return self.mix @ speeds**2

    def apply(self, u: np.ndarray, dt: float) -> None:
        """One substep: motor lag towards the mixer's speeds, then rotor forces, yaw torque, drag."""
        target = self.rotor_commands(u)
        self.speeds += (target - self.speeds) * min(1.0, dt / self.tau)
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        R = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        thrusts = self.kf * self.speeds**2
        for r, f in zip(self.rotors, thrusts, strict=True):
            p.applyExternalForce(
                self.body,
                -1,
                (R @ [0, 0, f]).tolist(),
                (np.array(pos) + R @ r).tolist(),
                p.WORLD_FRAME,
                physicsClientId=self.client,
            )
        yaw_torque = -self.km * np.dot(self.spin, self.speeds**2)
        p.applyExternalTorque(
            self.body, -1, (R @ [0, 0, yaw_torque]).tolist(), p.WORLD_FRAME, physicsClientId=self.client
        )
        vel = np.array(p.getBaseVelocity(self.body, physicsClientId=self.client)[0])
        p.applyExternalForce(
            self.body, -1, (-self.kd * vel).tolist(), list(pos), p.WORLD_FRAME, physicsClientId=self.client
        )

    def state(self) -> np.ndarray:
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        vel, ang = p.getBaseVelocity(self.body, physicsClientId=self.client)
        roll, pitch, yaw = p.getEulerFromQuaternion(orn)
        self._yaw = _wrap_near(yaw, self._yaw)
        R = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.r_[pos, roll, pitch, self._yaw, vel, R.T @ np.asarray(ang)]
