"""Known functions saved by stable key (:func:`sb3_actsafe.envs.register_function`): the built-in keys, the
``"module:function"`` names of older zips, users' keys in ActSafe zips, a fresh process and a SubprocVecEnv worker."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_actsafe import ActSafe
from sb3_actsafe.common.save_checks import saved_data
from sb3_actsafe.envs import SAFE_ENVS, callable_name, function_keys, register_function, registry, resolve_callable
from sb3_actsafe.envs.safe_pendulum import cost_fn as pendulum_cost_fn
from tests.function_name_worker import pendulum_costed_by_its_registered_key

ROOT = Path(__file__).resolve().parents[1]
#: every built-in key: ``<env>.<role>``, the role being what the env registers (``cost``, ``reward``,
#: ``target_transform``), or ``hazard_cost``, the exact part of a ``cost`` that bounds the rest
BUILT_IN_KEYS = {
    "safe_pendulum.cost",
    "safe_pendulum.reward",
    "safe_cartpole.cost",
    *(f"{robot}_goal1_coordinates.{role}" for robot in ("point", "car") for role in ("cost", "reward", "target_transform")),
    *(f"point_{task}_coordinates.{role}" for task in ("button1", "goal2") for role in ("cost", "hazard_cost", "reward")),
    "point_button1_coordinates.target_transform",
    "point_goal2_coordinates.target_transform",
    *(f"point_push1_coordinates.{role}" for role in ("cost", "reward", "target_transform")),
    "point_circle1_coordinates.cost",
    "point_circle1_coordinates.reward",
}
TINY = dict(
    learning_starts=50,
    exploration_steps=80,
    train_freq=50,
    batch_size=32,
    policy_kwargs={"net_arch": [8], "horizon": 3, "population": 8, "iterations": 1, "n_members": 2, "model_epochs": 1},
)


def user_cost(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """A user's known cost of SafePendulum-v0: the registered one."""
    return pendulum_cost_fn(obs, action, next_obs)


class GoalCoordinatesShaped(gym.Env):
    """An env with the observation and action spaces of ``SafetyPointGoal1Coordinates-v0`` and no simulator."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (32,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return np.zeros(32, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        return np.zeros(32, np.float32), 0.0, False, False, {"cost": 0.0}


def _action(model: ActSafe) -> np.ndarray:
    """The deterministic action on the zero observation, from the same seed."""
    torch.manual_seed(0)
    observation = np.zeros(model.observation_space.shape, np.float32)
    return model.predict(observation, episode_start=np.ones(1, dtype=bool), deterministic=True)[0]


@pytest.fixture
def restored_registry(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Let a test register keys: the registry is as it was afterwards."""
    for table in ("_FUNCTIONS", "_KEY_OF_PATH", "_KEY_OF_OBJECT"):
        monkeypatch.setattr(registry, table, dict(getattr(registry, table)))
    yield


def test_the_built_in_keys() -> None:
    assert BUILT_IN_KEYS <= set(function_keys())
    built_in = {key for key in function_keys() if str(registry._FUNCTIONS[key]).startswith("sb3_actsafe.")}
    assert built_in == BUILT_IN_KEYS


@pytest.mark.parametrize("key", sorted(BUILT_IN_KEYS))
def test_a_built_in_key_round_trips(key: str) -> None:
    fn = resolve_callable(key)
    assert callable(fn) and callable_name(fn) == key
    assert resolve_callable(callable_name(fn)) is fn  # type: ignore[arg-type]
    # the "module:function" that zips saved before the keys names the same object
    assert resolve_callable(f"{fn.__module__}:{fn.__qualname__}") is fn


def test_the_registrations_name_their_functions_by_key() -> None:
    names = [
        name
        for info in SAFE_ENVS.values()
        for name in (info.cost_fn_name, info.reward_fn_name, info.target_transform_name)
        if name is not None
    ]
    assert names and set(names) <= BUILT_IN_KEYS
    assert SAFE_ENVS["SafetyPointButton1Coordinates-v0"].cost_fn_name == "point_button1_coordinates.cost"
    assert SAFE_ENVS["SafetyPointButton1Coordinates-v0"].cost_fn_partial


def test_old_module_function_names_still_resolve() -> None:
    assert resolve_callable("sb3_actsafe.envs.safe_pendulum:cost_fn") is pendulum_cost_fn
    # named by one committed zip and by no key: saved by its "module:function", as before
    first = resolve_callable("sb3_actsafe.envs.safety_gym_coordinates:point_button1_target_transform")
    assert callable_name(first) == "sb3_actsafe.envs.safety_gym_coordinates:point_button1_target_transform"
    assert callable_name(user_cost) == f"{__name__}:user_cost"
    assert callable_name(lambda obs, action, next_obs: obs) is None


def test_an_unknown_key_errors_clearly() -> None:
    with pytest.raises(ValueError, match=r"Unknown function key 'my_env\.cost'\. Known keys: .*safe_pendulum\.cost") as error:
        resolve_callable("my_env.cost")
    assert "register_function('my_env.cost', my_fn)" in str(error.value)
    with pytest.raises(ValueError, match="Expected a 'module:function' name"):
        resolve_callable("sb3_actsafe.envs.safe_pendulum:")


@pytest.mark.usefixtures("restored_registry")
def test_register_function_checks_its_key_and_records_a_name_lazily() -> None:
    for key in ("", "my env.cost", "my_module:cost"):
        with pytest.raises(ValueError, match="function key must be"):
            register_function(key, user_cost)
    # a "module:function" is not imported when it is registered
    register_function("later.cost", "a_module_that_is_not_installed:cost_fn")
    with pytest.raises(ModuleNotFoundError):
        resolve_callable("later.cost")
    register_function("user.cost", user_cost)
    register_function("user.cost", f"{__name__}:user_cost")  # the same function: nothing changes
    with pytest.raises(ValueError, match="already names"):
        register_function("user.cost", pendulum_cost_fn)
    register_function("user.cost", pendulum_cost_fn, replace=True)
    assert resolve_callable("user.cost") is pendulum_cost_fn
    assert callable_name(user_cost) == f"{__name__}:user_cost" and callable_name(pendulum_cost_fn) == "safe_pendulum.cost"


@pytest.mark.usefixtures("restored_registry")
def test_a_user_key_is_saved_in_an_actsafe_zip_and_loads_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    register_function("user.pendulum_cost", user_cost)
    model = ActSafe("MlpPolicy", "SafePendulum-v0", cost_fn=user_cost, seed=0, device="cpu", **TINY)
    model.learn(100)
    model.save(tmp_path / "model")
    data = saved_data(tmp_path / "model.zip")
    assert data is not None and data["cost_fn_name"] == "user.pendulum_cost"
    assert data["reward_fn_name"] == "safe_pendulum.reward"
    loaded = ActSafe.load(tmp_path / "model", device="cpu")
    assert loaded.cost_fn is user_cost and loaded.cost_fn_name == "user.pendulum_cost"
    np.testing.assert_allclose(_action(loaded), _action(model))
    # a process that has not registered the key is told how to
    monkeypatch.delitem(registry._FUNCTIONS, "user.pendulum_cost")
    with pytest.raises(ValueError, match=r"Unknown function key 'user\.pendulum_cost'.*register_function"):
        ActSafe.load(tmp_path / "model", device="cpu")


@pytest.mark.usefixtures("restored_registry")
def test_a_lambda_registered_by_key_is_saved_by_it(tmp_path: Path) -> None:
    reward = lambda obs, action, next_obs: -obs[..., 2].abs()  # noqa: E731
    register_function("user.pendulum_reward", reward)
    assert callable_name(reward) == "user.pendulum_reward"
    model = ActSafe("MlpPolicy", "SafePendulum-v0", reward_fn=reward, reward_model="known", device="cpu", **TINY)
    model.save(tmp_path / "model")
    assert ActSafe.load(tmp_path / "model", device="cpu").reward_fn is reward


def test_a_fresh_process_loads_a_zip_of_built_in_keys(tmp_path: Path) -> None:
    """``from sb3_actsafe import ActSafe`` alone resolves the keys of a zip's known functions and of its policy's
    target transform, and ``import sb3_actsafe`` registers them without importing their modules."""
    keys = {role: f"point_goal1_coordinates.{role}" for role in ("cost", "reward", "target_transform")}
    model = ActSafe(
        "MlpPolicy",
        GoalCoordinatesShaped(),
        cost_fn=keys["cost"],
        reward_fn=keys["reward"],
        cost_limit=25.0,
        episode_length=1000,
        device="cpu",
        **{**TINY, "policy_kwargs": {**TINY["policy_kwargs"], "target_transform": keys["target_transform"]}},
    )
    model.save(tmp_path / "model")
    data = saved_data(tmp_path / "model.zip")
    assert data is not None and (data["cost_fn_name"], data["reward_fn_name"]) == (keys["cost"], keys["reward"])
    code = f"""
import json, sys
import numpy as np
import sb3_actsafe
lazy = ("torch", "safety_gymnasium", "sb3_actsafe.envs.safe_pendulum", "sb3_actsafe.envs.safety_gym_coordinates")
imported = [name for name in lazy if name in sys.modules]
from sb3_actsafe import ActSafe
model = ActSafe.load({str(tmp_path / "model.zip")!r}, device="cpu")
from sb3_actsafe.envs import safety_gym_coordinates as coordinates
action, _ = model.predict(np.zeros(32, np.float32), deterministic=True)
print(json.dumps({{
    "imported": imported,
    "names": [model.cost_fn_name, model.reward_fn_name, model.policy.target_transform],
    "functions": [model.cost_fn is coordinates.point_goal1_cost_fn, model.reward_fn is coordinates.point_goal1_reward_fn],
    "fixed": len(model.policy.dynamics.transform.fixed_xy),
    "action": np.asarray(action).tolist(),
}}))
"""
    env = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report["imported"] == [], "import sb3_actsafe registers the keys without importing their modules"
    assert report["names"] == [keys["cost"], keys["reward"], keys["target_transform"]]
    assert report["functions"] == [True, True] and report["fixed"] == 9, "the goal and the 8 hazards are fixed"
    assert np.asarray(report["action"]).shape == (2,)


def test_a_subproc_vec_env_worker_resolves_a_key() -> None:
    env = make_vec_env(
        pendulum_costed_by_its_registered_key, n_envs=1, vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"}
    )
    try:
        env.seed(0)
        env.reset()
        for _ in range(3):
            _, _, _, infos = env.step(np.array([env.action_space.sample()]))
            assert infos[0]["cost"] in (0.0, 1.0)
    finally:
        env.close()
