"""The Gymnasium environments: registered ids, the env checker, seeded noise, T-PFC driving one."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tpfc  # noqa: F401 - registers the ids
from tests.helpers import planned, python


def test_make_without_importing_the_project_passes_the_checker(tmp_path) -> None:
    """`gymnasium.make("tpfc:…")` in a fresh interpreter: Gymnasium itself imports `tpfc`; and after
    `import tpfc` in either order the bare id works."""
    code = (
        "import gymnasium; from gymnasium.utils.env_checker import check_env; "
        "env = gymnasium.make('tpfc:tpfc/Car-v0'); check_env(env.unwrapped); "
        "print(env.spec.id, env.observation_space.shape, env.action_space.shape)"
    )
    out = python(code, tmp_path, 120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[0] == "tpfc/Car-v0"
    code = (
        "import tpfc, gymnasium; gymnasium.register_envs(tpfc); "
        "print(gymnasium.make('tpfc/Quadrotor-v0').spec.id)"
    )
    out = python(code, tmp_path, 120)
    assert out.stdout.strip() == "tpfc/Quadrotor-v0", out.stderr


@pytest.mark.parametrize(("env_id", "nx", "nu"), [("tpfc/Trailers-v0", 6, 2), ("tpfc/Quadrotor-v0", 12, 4)])
def test_every_id_passes_the_checker_with_rendering(env_id: str, nx: int, nu: int) -> None:
    env = gymnasium.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.observation_space.shape == (nx,) and env.action_space.shape == (nu,)
    env.reset(seed=1)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 10  # a picture
    env.close()


def test_actions_map_to_the_bounds_and_noise_follows_the_seed() -> None:
    env = gymnasium.make("tpfc/Car-v0", eps=0.2).unwrapped
    pb = env.problem
    assert np.allclose(env.controls(-np.ones(2)), pb.u_lower) and np.allclose(
        env.controls(np.ones(2)), pb.u_upper
    )
    assert np.allclose(env.controls(env.action_of(np.array([0.3, -0.5]))), [0.3, -0.5])

    def rollout(seed: int) -> np.ndarray:
        env.reset(seed=seed)
        return np.array([env.step(np.array([0.5, 0.1], dtype=np.float32))[0] for _ in range(20)])

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    env.close()


def test_a_custom_scenario_file_through_the_keyword(tmp_path) -> None:
    from tpfc.app.domain.scenarios import bundled_dir

    meshes = f'"{bundled_dir().parent / "meshes"}/'
    text = (
        (bundled_dir() / "car.toml").read_text().replace("N = 229", "N = 40").replace('"../meshes/', meshes)
    )
    path = tmp_path / "short.toml"
    path.write_text(text)
    env = gymnasium.make("tpfc/Car-v0", scenario=str(path))
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
        assert not terminated
    assert steps == 40  # the file's horizon, not the bundled one
    env.close()


def test_tpfc_drives_the_car_environment_to_the_goal() -> None:
    policy = planned("car", "tpfc-active")
    env = gymnasium.make("tpfc/Car-v0").unwrapped
    obs, _ = env.reset(seed=0)
    policy.start(1)
    total, done, t, info = 0.0, False, 0, {}
    while not done:
        action = env.action_of(policy.act(t, obs[None])[0])
        obs, reward, terminated, truncated, info = env.step(action)
        total, done, t = total + reward, terminated or truncated, t + 1
    assert info["reached_goal"] and not info["collided"], info
    assert 0.9 * policy.nominal.cost < -total < 1.2 * policy.nominal.cost  # the return is minus the cost
    env.close()
