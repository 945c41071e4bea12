"""Gymnasium environments on the scenarios' PyBullet worlds: `tpfc/Car-v0`, `tpfc/Trailers-v0`,
`tpfc/Quadrotor-v0`, so that a user's own controller or learner meets the very worlds, noise and
costs that T-PFC and its baselines are scored on.

Observation: the model state (the planner's coordinates). Action: the controls normalised to
[−1, 1] (−1 the lower bound, +1 the upper). Reward: minus the stage cost of the state and the
applied control, and at the horizon minus the terminal cost too, so an episode's return is
minus the cost `tpfc mc` and `tpfc run` report. Terminated when the goal is reached or a
guarded point touches an obstacle; truncated at the scenario's horizon N. Actuator noise ε·σ
is drawn from the environment's seeded generator.

The ids are registered by `import tpfc` (see `tpfc.app.gym.ids`).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from tpfc.app.domain.scenarios import Scenario, load_scenario
from tpfc.app.plants.physics import physics_specs
from tpfc.physics.camera import FollowCamera
from tpfc.physics.plant import PhysicsPlant


class TPFCWorldEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One scenario's PyBullet world as a Gymnasium environment (see the module docstring)."""

    # Gymnasium reads `metadata` on the class (render modes) and the instance (its own frame rate)
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Scenario = "car",
        eps: float = 0.0,
        friction: float | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        pb = self.scenario.problem
        self.problem, self.render_mode = pb, render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / pb.model.dt)}
        self._plant = PhysicsPlant(*physics_specs(self.scenario, friction), eps=eps)
        self._lower, self._upper = pb.u_lower.astype(float), pb.u_upper.astype(float)
        self.observation_space = spaces.Box(-np.inf, np.inf, (pb.model.nx,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (pb.model.nu,), np.float32)
        self._camera: FollowCamera | None = None
        self._t = 0
        self._x = pb.x0.astype(float)

    def controls(self, action: np.ndarray) -> np.ndarray:
        """The controls an action in [−1, 1] stands for (clipped to the box first)."""
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return self._lower + 0.5 * (a + 1.0) * (self._upper - self._lower)

    def action_of(self, u: np.ndarray) -> np.ndarray:
        """The normalised action of controls u (the inverse of `controls`), for a model-based policy."""
        span = np.where(self._upper > self._lower, self._upper - self._lower, 1.0)
        return (2.0 * (np.asarray(u, dtype=float) - self._lower) / span - 1.0).astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        noise_seed = [int(v) for v in self.np_random.integers(0, 2**32, size=2)]
        self._x = self._plant.reset(noise_seed)
        self._t, self._camera = 0, None
        return self._x.copy(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        pb, x = self.problem, self._x
        self._x = self._plant.step(self.controls(action))
        applied = self._plant.applied
        self._t += 1
        with np.errstate(all="ignore"):
            cost = float(pb.stage_costs(x[None], applied[None])[0])
            if self._t >= pb.N:
                cost += float(pb.terminal_costs(self._x[None])[0])
        finite = bool(np.all(np.isfinite(self._x)))
        info = self._info()
        terminated = info["reached_goal"] or info["collided"] or not finite
        truncated = self._t >= pb.N and not terminated
        reward = -cost if np.isfinite(cost) else -np.finfo(float).max
        return np.nan_to_num(self._x), reward, bool(terminated), bool(truncated), info

    def _info(self) -> dict[str, Any]:
        pb = self.problem
        distance = float(pb.goal_distance(self._x)) if np.all(np.isfinite(self._x)) else float("inf")
        return {
            "t": self._t,
            "goal_distance_m": distance,
            "reached_goal": distance < pb.goal_tolerance,
            "collided": bool(self._plant.collided),
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        vehicle = self._plant.vehicle
        if vehicle is None:
            raise RuntimeError("call reset() before render()")
        if self._camera is None:
            self._camera = FollowCamera(self._plant.client, vehicle.body)
        return self._camera.frame()

    def close(self) -> None:
        self._plant.close()
