"""ActSafe on SB3: smoke runs, save/load, determinism, callbacks, schedule and refusals (sb3-contrib style)."""

from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_actsafe import ActSafe
from sb3_actsafe.actsafe import group_policy_settings
from sb3_actsafe.actsafe.policies import policy_default
from sb3_actsafe.common.costs import CostError
from sb3_actsafe.common.evaluation import CostEvalCallback
from sb3_actsafe.envs.safe_pendulum import cost_fn as pendulum_cost_fn

SMALL = dict(
    learning_starts=100,
    exploration_steps=200,
    train_freq=100,
    batch_size=64,
    policy_kwargs={"net_arch": [32, 32], "horizon": 5, "population": 32, "iterations": 2, "n_members": 3, "model_epochs": 3},
)


def small_model(env="SafePendulum-v0", **kwargs):
    """SMALL with ``kwargs``, ActSafe's or its policy's settings."""
    return ActSafe("MlpPolicy", env, **group_policy_settings({**SMALL, **kwargs}))


@pytest.mark.parametrize("n_envs", [1, 2])
@pytest.mark.parametrize("cost_model", ["known", "learned"])
def test_run(n_envs, cost_model):
    env = make_vec_env("SafePendulum-v0", n_envs=n_envs, seed=0)
    model = small_model(env, cost_model=cost_model, seed=0)
    model.learn(300)
    assert model.num_timesteps >= 300
    assert model.model_fitted
    assert model.uses_known_cost == (cost_model == "known")
    assert model.phase == 2
    tracker = model.cost_tracker
    assert tracker.episodes >= n_envs and tracker.cumulative_cost >= tracker.warmup_cumulative_cost
    assert model.replay_buffer.costs.sum() == pytest.approx(tracker.cumulative_cost)


def test_logger_keys(tmp_path):
    from stable_baselines3.common.logger import configure

    model = small_model(seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, log_interval=1)
    import pandas as pd

    progress = pd.read_csv(tmp_path / "progress.csv")
    for key in [
        "train/phase",
        "plan/feasible_frac",
        "plan/pred_cost",
        "plan/pred_return",
        "plan/epistemic",
        "plan/infeasible_steps",
        "rollout/ep_cost_mean",
        "safety/cumulative_cost",
        "safety/violating_episodes",
        "safety/warmup_cumulative_cost",
        "safety/warmup_violating_episodes",
    ]:
        assert key in progress.columns, key
    assert set(progress["train/phase"].dropna()) <= {0, 1, 2}
    assert progress["train/phase"].iloc[-1] == 2


def test_save_load_equal_params_and_actions(tmp_path):
    model = small_model(seed=1)
    model.learn(200)
    model.save(tmp_path / "actsafe.zip")
    loaded = ActSafe.load(tmp_path / "actsafe.zip")  # no env
    for (name, p1), (_, p2) in zip(model.policy.state_dict().items(), loaded.policy.state_dict().items()):
        torch.testing.assert_close(p1, p2, msg=name)
    assert loaded.cost_fn is pendulum_cost_fn and loaded.cost_limit == 0.0 and loaded.episode_length == 200
    obs = np.array([[np.cos(0.5), np.sin(0.5), 1.0], [-1.0, 0.0, -2.0]], dtype=np.float32)
    start = np.ones(2, dtype=bool)
    a1, _ = model.predict(obs, episode_start=start, deterministic=True)
    a2, _ = loaded.predict(obs, episode_start=start, deterministic=True)
    np.testing.assert_allclose(a1, a2, atol=1e-5)
    assert np.all(np.abs(a1) <= 2.0)
    # continue training from the loaded model with an env
    loaded.set_env(make_vec_env("SafePendulum-v0", n_envs=1))
    loaded.learn(100, reset_num_timesteps=False)


def test_save_replay_buffer_keeps_costs(tmp_path):
    model = small_model(seed=0, learning_starts=250)
    model.learn(200)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    other = small_model(seed=0)
    other.load_replay_buffer(tmp_path / "buffer.pkl")
    np.testing.assert_array_equal(other.replay_buffer.costs, model.replay_buffer.costs)
    assert model.replay_buffer.costs.sum() == model.cost_tracker.cumulative_cost
    assert not other.model_fitted


def test_seeded_determinism():
    actions = []
    for _ in range(2):
        model = small_model(seed=3)
        model.learn(250)
        obs = np.array([[1.0, 0.0, 0.0]], dtype=np.float32)
        actions.append(model.predict(obs, deterministic=True)[0])
        actions.append(model.replay_buffer.actions[:250].copy())
    np.testing.assert_array_equal(actions[0], actions[2])
    np.testing.assert_array_equal(actions[1], actions[3])


def test_callbacks(tmp_path):
    eval_env = make_vec_env("SafePendulum-v0", n_envs=1, seed=5)
    callbacks = [
        EvalCallback(eval_env, eval_freq=150, n_eval_episodes=1),
        CheckpointCallback(save_freq=150, save_path=str(tmp_path / "ckpt")),
        CostEvalCallback(make_vec_env("SafePendulum-v0", n_envs=1, seed=6), eval_freq=150, n_eval_episodes=1),
    ]
    model = small_model(seed=0, horizon=3, population=16, iterations=1)
    model.learn(300, callback=callbacks, progress_bar=True)
    assert callbacks[0].last_mean_reward < 0
    assert list((tmp_path / "ckpt").glob("*.zip"))
    assert np.isfinite(callbacks[2].last_mean_cost)


def test_resumed_learn_keeps_phase():
    model = small_model(seed=0, learning_starts=150, exploration_steps=250)
    model.learn(200)
    assert model.phase == 1
    model.learn(100, reset_num_timesteps=False)
    assert model.num_timesteps == 300 and model.phase == 2
    assert model.cost_tracker.episodes == 1


@pytest.mark.parametrize("warmup", ["zero", "policy"])
def test_warmup_options(warmup):
    class Constant:
        def predict(self, obs, deterministic=False):
            return np.full((len(obs), 1), 0.5), None

    model = small_model(seed=0, warmup=Constant() if warmup == "policy" else "zero")
    model.learn(100)
    expected = 0.0 if warmup == "zero" else 0.25  # buffer actions live in [-1, 1]; the box is [-2, 2]
    np.testing.assert_allclose(model.replay_buffer.actions[:100], expected)


def test_cost_limit_from_registration_and_budget_lines():
    model = small_model()
    assert model.cost_limit == 0.0 and model.episode_length == 200 and model.cost_upper == 1.0
    cartpole = make_vec_env(
        "SafeCartpoleSwingup-v0", n_envs=1, wrapper_class=lambda e: __import__("sb3_actsafe").ActionRepeat(e, 8)
    )
    model = ActSafe("MlpPolicy", cartpole, **SMALL)
    assert model.cost_limit == 100.0 and model.episode_length == 125
    # the known cost of an agent step sums 8 inner steps: charged 8x the end state's cost, and clipped at 8, not 1
    assert model.action_repeat == 8 and model.cost_upper == 8.0 and float(model.policy.cost_clip_max) == 8.0
    states = torch.tensor([[0.6, 1.0, 0.0, 0.0, 0.0], [0.1, 1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(model.policy.transition_cost_fn(states, torch.zeros(2, 1), states).numpy(), [8.0, 0.0])


class NoCostEnv(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, seed=None, options=None):
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.zeros(2, np.float32), 0.0, False, False, {"other": 1}


class DictObsEnv(NoCostEnv):
    observation_space = gym.spaces.Dict({"position": gym.spaces.Box(-1, 1, (2,), np.float32)})


def test_refusals():
    unbounded = gym.make("SafePendulum-v0")
    unbounded.action_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
    with pytest.raises(ValueError, match="bounded action space"):
        small_model(unbounded)
    with pytest.raises(ValueError, match="flat Box observation"):
        small_model(DictObsEnv(), cost_limit=1.0, episode_length=10)
    with pytest.raises(AssertionError):
        small_model(gym.make("CartPole-v1"), cost_limit=1.0)  # Discrete actions: SB3's own check
    with pytest.raises(ValueError, match="VecNormalize"):
        small_model(VecNormalize(make_vec_env("SafePendulum-v0", n_envs=1)))
    with pytest.raises(ValueError, match="known reward_fn expects raw observations"):
        small_model(VecNormalize(make_vec_env("SafePendulum-v0", n_envs=1)), cost_model="learned")
    small_model(VecNormalize(make_vec_env("SafePendulum-v0", n_envs=1)), cost_model="learned", reward_model="learned")
    with pytest.raises(ValueError, match="cost_limit=None"):
        small_model(NoCostEnv(), episode_length=10)
    with pytest.warns(UserWarning, match="does not know the episode length"):
        assert small_model(NoCostEnv(), cost_limit=1.0).episode_length is None
    with pytest.raises(ValueError, match=r"episode_length must be an int >= 1 \(agent steps per episode\), got 0"):
        small_model(NoCostEnv(), cost_limit=1.0, episode_length=0)
    with pytest.raises(ValueError, match=r"cost_model=.known. needs a cost function"):
        small_model(NoCostEnv(), cost_limit=1.0, episode_length=10, cost_model="known")
    with pytest.raises(ValueError, match="cost_model"):
        small_model(cost_model="magic")
    model = small_model(NoCostEnv(), cost_limit=1.0, episode_length=10, learning_starts=5)
    with pytest.raises(CostError, match=r"no cost.*'cost'.*env index 0.*'other'"):
        model.learn(10)
    assert model.num_timesteps == 1


def test_predict_without_spent_uses_fixed_share():
    model = small_model(cost_limit=4.0)
    state = model.policy.new_state(1, track_spent=False)
    state.t[:] = 195
    budget, horizon_left = model.policy.budget(state)
    assert horizon_left.item() == 5
    assert budget.item() == pytest.approx(4.0 * 5 / 200 + 0.1)
    state = model.policy.new_state(1, track_spent=True)
    state.t[:] = 195
    state.spent[:] = 3.0
    budget, _ = model.policy.budget(state)
    assert budget.item() == pytest.approx(1.0 * 5 / 5 + 0.1)


def test_remaining_budget_allocation_and_its_fallback_without_spent():
    with pytest.raises(ValueError, match="budget_allocation must be one of"):
        small_model(budget_allocation="front")
    model = small_model(cost_limit=4.0, budget_allocation="remaining")
    state = model.policy.new_state(1, track_spent=True)
    state.t[:] = 100
    state.spent[:] = 1.5
    budget, _ = model.policy.budget(state)
    assert budget.item() == pytest.approx(4.0 - 1.5 + 0.1)
    # unknown spent: the whole budget at every step would not bound the episode's cost, so the fixed share
    budget, _ = model.policy.budget(model.policy.new_state(1, track_spent=False))
    assert budget.item() == pytest.approx(4.0 * 5 / 200 + 0.1)


def test_a_capped_tolerance_reaches_the_planner_and_survives_save_and_load(tmp_path):
    with pytest.raises(ValueError, match="cap_tolerance must be True or False"):
        small_model(cap_tolerance="yes")
    model = small_model(cost_limit=1.0, cap_tolerance=True)
    state = model.policy.new_state(1, track_spent=True)
    state.t[:] = 100
    budget, _ = model.policy.budget(state)
    assert budget.item() == pytest.approx(2 * 1.0 * 5 / 100), "the tolerance 0.1 capped at the share 0.05"
    state.spent[:] = 1.0
    assert model.policy.budget(state)[0].item() == 0.0, "nothing once d is spent"
    model.save(tmp_path / "capped.zip")
    loaded = ActSafe.load(tmp_path / "capped.zip")
    assert loaded.cap_tolerance and loaded.policy.episode_budget.cap_tolerance


@pytest.mark.parametrize("bad", [0, -0.5, True, "0.2"])
def test_a_bad_refit_growth_is_refused(bad):
    with pytest.raises(ValueError, match="refit_growth must be None or a number > 0"):
        small_model(refit_growth=bad)


def test_refit_growth_refits_as_the_data_grow_and_survives_save_and_load(tmp_path):
    # one rollout of train_freq = 400 steps: the fits are the first one, refit_growth's and SB3's train() at its end
    plain = small_model(train_freq=400, seed=0).learn(400)
    assert plain._n_updates == 2
    model = small_model(train_freq=400, refit_growth=0.5, seed=0).learn(400)
    # fitted at 100 steps, then each time the data have grown by half: 150, 225, 338 (225 + 112.5, rounded up); 400
    assert model._n_updates == 5 and model.timesteps_at_fit == 400
    model.save(tmp_path / "growth.zip")
    loaded = ActSafe.load(tmp_path / "growth.zip", env=make_vec_env("SafePendulum-v0", n_envs=1, seed=1))
    assert loaded.refit_growth == 0.5
    loaded.learn(400, reset_num_timesteps=False)
    assert loaded._n_updates == 7, "the schedule goes on from the saved fit: at 600 (400 + 200), then train() at 800"


class EarlyEndEnv(NoCostEnv):
    """Terminates after 5 steps, with a cost in its infos."""

    def reset(self, seed=None, options=None):
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.zeros(2, np.float32), 0.0, self.t >= 5, False, {"cost": 0.0}


class ActionCostEnv(EarlyEndEnv):
    """Terminates after 5 steps; each step costs |action|."""

    def step(self, action):
        observation, reward, terminated, truncated, _ = super().step(action)
        return observation, reward, terminated, truncated, {"cost": float(np.abs(action).sum())}


@pytest.mark.parametrize("n_envs", [1, 2])
def test_cost_evaluation_reports_each_steps_cost_to_the_planner(n_envs):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_actsafe.common.evaluation import evaluate_policy_with_cost

    model = small_model(ActionCostEnv(), cost_limit=1.0, episode_length=5, budget_allocation="remaining")
    with pytest.raises(RuntimeError, match="call predict first"):
        model.policy.record_cost(0, 1.0)
    env = DummyVecEnv([ActionCostEnv] * n_envs)
    _, _, costs = evaluate_policy_with_cost(
        model, env, n_eval_episodes=n_envs, deterministic=True, return_episode_rewards=True, warn=False
    )
    assert min(costs) > 0
    # each env ran one episode; nothing reset the spent since its end
    assert sorted(model.policy.predict_state.spent.tolist()) == pytest.approx(sorted(costs))
    model.predict(env.reset(), episode_start=np.ones(n_envs, dtype=bool), deterministic=True)
    assert model.policy.predict_state.spent.tolist() == [0.0] * n_envs


def is_done(obs, action, next_obs):
    return torch.zeros(next_obs.shape[:-1], dtype=torch.bool)


def test_termination_warning_once_and_termination_fn():
    model = small_model(EarlyEndEnv(), cost_limit=1.0, episode_length=5, learning_starts=5)
    with pytest.warns(UserWarning, match="termination_fn") as record:
        model.learn(20)
    assert sum("termination_fn" in str(w.message) for w in record) == 1
    model = small_model(EarlyEndEnv(), cost_limit=1.0, episode_length=5, learning_starts=5, termination_fn=is_done)
    assert model.termination_fn_name.endswith(":is_done")
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*termination_fn.*")
        model.learn(20)


def test_deterministic_predict_plans_with_the_training_rule_and_is_reproducible(monkeypatch):
    """predict(deterministic=True) samples and confirms as training does; its generator is seeded with the prediction
    state and again when every env starts an episode, so two evaluations of one model give equal actions."""
    model = small_model(seed=2, confirm_draws=2)
    model.learn(200)
    calls = []
    plan = model.policy.planner.plan

    def recording_plan(*args, **kwargs):
        calls.append(kwargs["deterministic"])
        return plan(*args, **kwargs)

    monkeypatch.setattr(model.policy.planner, "plan", recording_plan)
    obs = np.array([[np.cos(2.0), np.sin(2.0), 0.5]], dtype=np.float32)

    def episode():
        return [model.predict(obs, episode_start=np.array([t == 0]), deterministic=True)[0] for t in range(4)]

    first, second = episode(), episode()
    np.testing.assert_array_equal(np.stack(first), np.stack(second))
    assert calls and not any(calls), "the model samples (TS-∞ draws) and the finalists are confirmed"
    assert not all(np.array_equal(first[0], a) for a in first[1:]), "fresh noise at every call, not one reseeded draw"


def test_exploration_strategy_uniform_executes_no_plan_in_expansion():
    model = small_model(seed=0, exploration_strategy="uniform", learning_starts=50, exploration_steps=250)
    model.learn(200)
    assert [episode["planned_steps"] for episode in model.diagnostics.finished] == [0] and model.phase == 1
    model.learn(200, reset_num_timesteps=False)
    assert model.phase == 2 and model.model_fitted
    assert model.diagnostics.finished[-1]["planned_steps"] == 150, "planned from exploration_steps = 250 on"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(exploration_strategy="random"), "exploration_strategy must be one of"),
        (dict(reward_likelihood="laplace"), "reward_likelihood must be one of"),
    ],
)
def test_refusals_of_the_exploration_and_reward_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        small_model(**kwargs)


def _with_data(source_zip, target_zip, edit):
    """Copy an SB3 zip with its ``data`` JSON changed by ``edit``."""
    import json
    import zipfile

    with zipfile.ZipFile(source_zip) as source, zipfile.ZipFile(target_zip, "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                edit(data)
                content = json.dumps(data).encode()
            target.writestr(item, content)


def test_a_zip_saved_before_the_settings_were_the_policys_loads_with_the_settings_it_planned_with(tmp_path):
    """Before, ActSafe took the planner's and the ensemble's settings itself and saved them as its attributes and in
    ``policy_kwargs["planner_kwargs"]``, ``n_elites`` as ``n_model_elites``; older zips lack settings that came later."""
    model = small_model(seed=0, reward_likelihood="gaussian", confirm_draws=0, n_elites=2)
    model.save(tmp_path / "new.zip")
    planner = asdict(model.policy.planner_config)

    def old_format(data):
        settings = data.pop("policy_kwargs")
        # a zip from before reward_likelihood, confirm_draws, min_std and target_transform were settings
        for key in ("reward_likelihood", "confirm_draws", "min_std", "target_transform"):
            settings.pop(key, None)
        old_planner = {key: planner[key] for key in planner if key not in ("confirm_draws", "min_std")}
        data["policy_kwargs"] = {
            "net_arch": settings["net_arch"],
            "n_members": 3,
            "n_model_elites": 2,
            "cost_likelihood": "bernoulli",
            "planner_kwargs": old_planner,
        }
        data.update(planner_kwargs=old_planner, n_members=3, n_model_elites=2, cost_pessimism=1.0, pessimism="mean_std")
        # and the ensemble's fit settings were ActSafe's attributes
        data.update(model_epochs=3, model_patience=4, holdout_fraction=0.2, weight_decay=1e-4)
        for key in ("exploration_strategy", "step_planned"):
            data.pop(key, None)

    _with_data(tmp_path / "new.zip", tmp_path / "old.zip", old_format)
    old = ActSafe.load(tmp_path / "old.zip")
    assert asdict(old.policy.planner_config) == planner and old.policy.dynamics.n_elites == 2
    assert old.policy.fit_settings == {"max_epochs": 3, "patience": 4, "holdout_fraction": 0.2, "weight_decay": 1e-4}
    assert old.policy.dynamics.reward_likelihood == "gaussian" and old.policy.dynamics.transform is None
    assert old.exploration_strategy == "intrinsic"
    assert not any(hasattr(old, name) for name in ("planner_kwargs", "n_model_elites", "model_epochs", "weight_decay"))
    obs = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -1.0]], dtype=np.float32)
    assert np.array_equal(old.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    old.save(tmp_path / "resaved.zip")
    assert "planner_kwargs" not in ActSafe.load(tmp_path / "resaved.zip").policy_kwargs
    assert ActSafe.load(tmp_path / "new.zip").policy.dynamics.reward_likelihood == "gaussian"


def _committed_actsafe_zips():
    from sb3_actsafe.common.save_checks import saved_data

    results = Path(__file__).resolve().parents[1] / "benchmarks" / "results"

    def by_actsafe(data):  # zips from before ActSafe wrote saved_by hold the planner's settings in planner_kwargs
        return data.get("saved_by") == "ActSafe" or "planner_kwargs" in (data.get("policy_kwargs") or {})

    return [path for path in sorted(results.rglob("*.zip")) if by_actsafe(saved_data(path) or {})]


@pytest.mark.parametrize("path", _committed_actsafe_zips(), ids=lambda path: str(path.parent.name))
def test_every_committed_actsafe_zip_loads_with_the_settings_it_saved(path):
    from sb3_actsafe.common.save_checks import saved_data

    data = saved_data(path)
    saved = data["policy_kwargs"]
    model = ActSafe.load(path, device="cpu")
    for setting in ("model_epochs", "model_patience", "holdout_fraction", "weight_decay"):
        # zips of before issue 33 hold the setting as ActSafe's attribute, later ones in policy_kwargs unless it is the default
        assert getattr(model.policy, setting) == data.get(setting, saved.get(setting, policy_default(setting))), setting
    for key, value in saved.get("planner_kwargs", {}).items():
        assert getattr(model.policy.planner_config, key) == value, key
    for old, new in (("n_members", "n_members"), ("n_model_elites", "n_elites"), ("net_arch", "net_arch")):
        if old in saved:
            assert getattr(model.policy, new) == saved[old], old
    # a zip lacking it planned with its format's default: a learned variance before the planner's settings were arguments
    legacy = "planner_kwargs" in saved
    assert model.policy.reward_likelihood == saved.get(
        "reward_likelihood", "gaussian" if legacy else policy_default("reward_likelihood")
    )
