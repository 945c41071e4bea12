"""The model plant: the paper's discrete model with process noise, many episodes at once.

`x_{t+1} = F(x_t, u_t) + ε √dt ω_t`, ω ~ N(0, I). Each episode's noise comes from its own
stream, seeded by (seed, episode index): the same seed gives every method the same draws
(common random numbers), and an episode's draws do not depend on which batch it ran in.

With `antithetic`, episodes come in mirrored pairs: episode 2k draws ω from stream (seed, k) and
episode 2k + 1 draws −ω. Each episode's noise is still N(0, I), so every statistic estimates the
same thing, but the mean over a pair cancels every term of a cost expansion that is odd in ω —
the ε and ε³ terms whose zero mean the Monte Carlo error would otherwise have to resolve. The
sweep uses it to measure the mean cost gaps of the paper's fingerprint; episodes of a pair are
not independent, so its statistics resample pairs (`pair_of`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tpfc.controllers.problem import Problem


def episode_noise(seed: int, episode: int, steps: int, dim: int, *, antithetic: bool = False) -> np.ndarray:
    """Standard normal draws (steps, dim) of one episode (the mirror of its pair's if antithetic)."""
    if not antithetic:
        return np.random.default_rng([seed, episode]).standard_normal((steps, dim))
    sign = -1.0 if episode % 2 else 1.0
    return sign * np.random.default_rng([seed, pair_of(episode)]).standard_normal((steps, dim))


def pair_of(episode: int) -> int:
    """The antithetic pair an episode belongs to."""
    return episode // 2


class ModelPlant:
    """Batched stochastic plant on the planning model."""

    name = "model"

    def __init__(self, problem: Problem, eps: float, seed: int = 0, antithetic: bool = False) -> None:
        if eps < 0 or not np.isfinite(eps):
            raise ValueError(f"noise level eps must be a finite number ≥ 0, got {eps}")
        self.problem, self.eps, self.seed, self.antithetic = problem, eps, seed, antithetic
        self._scale = eps * np.sqrt(problem.model.dt)

    def reset(self, episodes: Sequence[int]) -> np.ndarray:
        """Start the episodes with these indices; returns their initial states (M, n)."""
        N, n = self.problem.N, self.problem.model.nx
        self._noise = np.stack(
            [episode_noise(self.seed, e, N, n, antithetic=self.antithetic) for e in episodes], axis=1
        )
        self._t = 0
        self._X = np.tile(self.problem.x0, (len(episodes), 1))
        return self._X.copy()

    def step(self, U: np.ndarray) -> np.ndarray:
        """Apply controls (M, m) for one period; returns the next states (M, n)."""
        self.applied = np.asarray(U, dtype=float).copy()
        with np.errstate(all="ignore"):
            self._X = self.problem.step(self._X, U) + self._scale * self._noise[self._t]
        self._t += 1
        return self._X.copy()

    def collided(self, X: np.ndarray) -> np.ndarray:
        """A guarded point entered an obstacle's solid at some step: X (M, T, n) -> (M,)."""
        return np.asarray(self.problem.collisions(X).any(axis=1))
