"""Episode video: frames from a following camera, written as MP4 (ffmpeg) or GIF by the file name.

ffmpeg comes inside the imageio-ffmpeg wheel and GIFs are written by Pillow, so nothing is
downloaded and no display is needed. Frames are streamed to the file as they are rendered.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import imageio.v2 as imageio
import numpy as np

from tpfc.controllers.policy import BatchPlant
from tpfc.physics.camera import FollowCamera
from tpfc.physics.plant import PhysicsPlant

VIDEO_SUFFIXES = (".mp4", ".gif")


class VideoWriter:
    """Appends RGB frames to an .mp4 or .gif at `fps` frames per second; a context manager."""

    def __init__(self, path: Path, fps: float) -> None:
        suffix = path.suffix.lower()
        if suffix not in VIDEO_SUFFIXES:
            raise ValueError(f"--video {path}: expected a name ending in {' or '.join(VIDEO_SUFFIXES)}")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path, self.frames = path, 0
        options: dict[str, Any] = (
            {"fps": fps, "codec": "libx264", "quality": 7, "macro_block_size": 16}
            if suffix == ".mp4"
            else {"duration": 1000.0 / fps, "loop": 0}
        )
        self._writer = imageio.get_writer(path, mode="I", **options)

    def append(self, frame: np.ndarray) -> None:
        self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


class FilmedPlant:
    """A one-episode physics plant that renders a frame after the reset and after every step."""

    def __init__(self, inner: BatchPlant, physics: PhysicsPlant, video: VideoWriter) -> None:
        self.inner, self.physics, self.video = inner, physics, video
        self.name, self.seed = inner.name, inner.seed
        self._camera: FollowCamera | None = None

    def _film(self) -> None:
        if self._camera is None:
            vehicle = self.physics.vehicle
            if vehicle is None:
                raise RuntimeError("the physics world has no vehicle yet")
            self._camera = FollowCamera(self.physics.client, vehicle.body)
        self.video.append(self._camera.frame())

    def reset(self, episodes: Sequence[int]) -> np.ndarray:
        X = self.inner.reset(episodes)
        self._camera = None  # the reset rebuilt the world: the vehicle has a new body id
        self._film()
        return X

    def step(self, U: np.ndarray) -> np.ndarray:
        X = self.inner.step(U)
        self._film()
        return X

    @property
    def applied(self) -> np.ndarray:
        return self.inner.applied

    def collided(self, X: np.ndarray) -> np.ndarray:
        return self.inner.collided(X)
