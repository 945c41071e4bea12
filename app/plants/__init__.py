"""The plants an episode runs on: the paper's noisy model (batched) and the PyBullet world built
from a scenario; and the names every command, record and store uses for where an episode ran."""

from __future__ import annotations

from typing import Literal, get_args

Plant = Literal["model", "physics"]  # the noisy planning model, or the PyBullet world
Link = Literal["mavlink", "none"]  # across a MAVLink link, or the policy in the plant's process
PLANTS: tuple[Plant, ...] = get_args(Plant)
LINKS: tuple[Link, ...] = get_args(Link)
