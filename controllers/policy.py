"""What the episode runner needs of a controller: plan once, then act on a batch of states."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Policy(Protocol):
    """A feedback policy over many episodes at once; X is (M, n), the result (M, m)."""

    name: str

    def plan(self, x0: np.ndarray) -> None:
        """Offline work from the start state (the nominal, gains)."""

    def start(self, episodes: int) -> None:
        """Reset per-episode state for a batch of `episodes`."""

    def act(self, t: int, X: np.ndarray) -> np.ndarray:
        """Controls at step t for the batch's measured states."""

    def stats(self) -> dict[str, object]:
        """Counters for the results: replans per episode, solver times."""
