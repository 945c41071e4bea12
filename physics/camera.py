"""Headless pictures of a PyBullet world: a camera that follows one body, rendered by TinyRenderer.

TinyRenderer is Bullet's software rasteriser: it draws in DIRECT mode with no display and no GPU,
so episodes can be filmed on a server. The camera looks down at the body from behind its
heading, far enough back that the obstacles around it are in view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    """Image size (pixels; multiples of 16 suit video codecs) and where the camera sits."""

    width: int = 640
    height: int = 480
    distance_m: float = 5.0
    pitch_deg: float = -50.0
    fov_deg: float = 60.0


class FollowCamera:
    """Renders RGB frames (height, width, 3) of the world centred on `body`."""

    def __init__(self, client: int, body: int, spec: CameraSpec | None = None) -> None:
        self.client, self.body, self.spec = client, body, spec or CameraSpec()
        s = self.spec
        self._projection = p.computeProjectionMatrixFOV(s.fov_deg, s.width / s.height, 0.1, 100.0)

    def frame(self) -> np.ndarray:
        s, c = self.spec, self.client
        position, orientation = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        heading = np.degrees(p.getEulerFromQuaternion(orientation)[2])
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=position,
            distance=s.distance_m,
            yaw=heading - 90.0,  # PyBullet's camera yaw 0 looks along +y: behind the body is heading − 90°
            pitch=s.pitch_deg,
            roll=0.0,
            upAxisIndex=2,
        )
        _, _, rgba, _, _ = p.getCameraImage(
            s.width, s.height, view, self._projection, renderer=p.ER_TINY_RENDERER, physicsClientId=c
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(s.height, s.width, 4)[:, :, :3]
