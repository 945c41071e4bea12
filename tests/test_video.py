"""Episode video: `tpfc run --link none --video` writes a playable MP4 or GIF, one frame a period."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from tpfc.app.api import run_episode
from tpfc.app.graphics.video import VideoWriter


def test_run_writes_a_playable_mp4_of_the_episode(tmp_path: Path) -> None:
    video = tmp_path / "run.mp4"
    out = subprocess.run(
        [sys.executable, "-m", "tpfc.app.cli", "run", "quadrotor", "--link", "none", "--eps", "0.05",
         "--video", str(video), "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert f"video: {video}" in out.stdout
    frames = iio.imread(video, index=None)  # decoded back by ffmpeg: the file plays
    assert frames.shape == (61, 480, 640, 3)  # the start and each of N = 60 periods
    assert not np.allclose(frames[0], frames[-1], atol=8)  # the picture changes as the vehicle moves


def test_a_gif_by_its_name_and_a_clear_error_for_other_names(tmp_path: Path) -> None:
    run = run_episode("quadrotor", "tpfc-active", plant="physics", eps=0.0, seed=0, video=tmp_path / "q.gif")
    assert bool(run.episode.reached[0])
    frames = iio.imread(tmp_path / "q.gif", index=None)
    assert frames.shape[0] == 61 and frames.shape[1:3] == (480, 640)
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        VideoWriter(tmp_path / "q.avi", 10.0)
    with pytest.raises(ValueError, match="physics plant"):
        run_episode("quadrotor", plant="model", video=tmp_path / "m.mp4")
