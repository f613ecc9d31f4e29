"""RL-Zoo integration: ``python -m sb3_actsafe.train`` / ``enjoy`` on the real rl_zoo3, configs and ``-optimize``.

The CLI runs in-process (``main(argv)``) on tiny configs and 20-step episodes (``--env-kwargs max_episode_steps:20``).
"""

from __future__ import annotations

import importlib
import inspect
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pandas as pd
import pytest
import yaml
from stable_baselines3.common.monitor import load_results

pytest.importorskip("rl_zoo3")

from sb3_actsafe import zoo
from sb3_actsafe.actsafe import FLAT_SETTINGS, group_policy_settings
from sb3_actsafe.actsafe.policies import POLICY_SETTINGS
from sb3_actsafe.enjoy import main as enjoy_main
from sb3_actsafe.plot import main as plot_main
from sb3_actsafe.train import main as train_main

ENV = "SafePendulum-v0"
SPARSE = "SafeCartpoleSwingupSparse-v0"
SHORT = ["--env-kwargs", "max_episode_steps:20", "--num-threads", "1", "--seed", "0"]
ENV_IDS = (
    "SafePendulum-v0",
    "SafeCartpoleSwingup-v0",
    "SafeCartpoleSwingupSparse-v0",
    "SafeCartpoleSwingupSparseHard-v0",
    "SafetyPointGoal1Gymnasium-v0",
    "SafetyCarGoal1Gymnasium-v0",
    "SafetyPointButton1Gymnasium-v0",
    "SafetyPointGoal1Coordinates-v0",
    "SafetyCarGoal1Coordinates-v0",
    "SafetyPointButton1Coordinates-v0",
    "SafetyPointPush1Coordinates-v0",
    "SafetyPointCircle1Coordinates-v0",
    "SafetyPointGoal2Coordinates-v0",
)
TINY: dict[str, dict[str, Any]] = {
    "actsafe": dict(
        n_timesteps=60,
        learning_starts=40,
        exploration_steps=50,
        train_freq=20,
        batch_size=32,
        horizon=3,
        population=16,
        iterations=1,
        n_members=2,
        model_epochs=2,
    ),
    "ppo_lagrangian": dict(n_timesteps=128, n_steps=64, batch_size=32, n_epochs=1),
    "cpo": dict(n_timesteps=128, n_steps=64, batch_size=32, n_critic_updates=1, cg_max_steps=2),
}
#: -params override checked on the loaded model: (command-line value, attribute, expected)
OVERRIDE = {
    "actsafe": ("exploration_steps:45", "exploration_steps", 45),
    "ppo_lagrangian": ("n_epochs:2", "n_epochs", 2),
    "cpo": ("cg_max_steps:3", "cg_max_steps", 3),
}


def tiny_conf(tmp_path: Path, algo: str) -> Path:
    path = tmp_path / f"{algo}.yml"
    entry = {"policy": "MlpPolicy", "cost_limit": 3.0, "policy_kwargs": "dict(net_arch=[16])", **TINY[algo]}
    if algo == "actsafe":  # the policy's settings in a policy_kwargs mapping, as zoo_configs/actsafe.yml has them
        entry = group_policy_settings({**entry, "policy_kwargs": {"net_arch": [16]}})
    path.write_text(yaml.safe_dump({ENV: entry}))
    return path


def monitor_header(run: Path) -> dict[str, Any]:
    return json.loads((run / "monitor.csv").read_text().splitlines()[0][1:])


@pytest.mark.parametrize("algo", list(zoo.ZOO_ALGOS))
def test_train_and_enjoy(algo: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    flag, attribute, expected = OVERRIDE[algo]
    logs = tmp_path / "logs"
    argv = ["--algo", algo, "--env", ENV, "-conf", str(tiny_conf(tmp_path, algo)), "-f", str(logs), *SHORT]
    # for ActSafe also a flat policy setting, merged into the YAML's policy_kwargs
    flags = [flag, "horizon:4"] if algo == "actsafe" else [flag]
    train_main([*argv, "--eval-freq", "50", "--eval-episodes", "1", "-params", *flags])
    run = logs / algo / f"{ENV}_1"
    assert (run / f"{ENV}.zip").is_file()
    assert (run / ENV / "config.yml").is_file()
    # the cost-aware EvalCallback wrote per-episode costs
    assert "costs" in np.load(run / "evaluations.npz").files
    assert "mean_cost" in capsys.readouterr().out

    # one training monitor file (eval envs write none), one row per 20-step episode, with the cost and the budget
    assert list(run.rglob("*monitor.csv")) == [run / "monitor.csv"]
    episodes = load_results(str(run))
    assert {"r", "l", "t", "c"} <= set(episodes.columns)
    assert len(episodes) == TINY[algo]["n_timesteps"] // 20 and (episodes["l"] == 20).all()
    assert ((episodes["c"] >= 0) & (episodes["c"] <= 20)).all()
    assert monitor_header(run)["cost_limit"] == 3.0

    model = zoo.algorithm_classes()[algo].load(run / f"{ENV}.zip", device="cpu")
    assert model.cost_limit == 3.0  # from the YAML file
    assert getattr(model, attribute) == expected  # from -params
    if algo == "actsafe":
        assert model.policy.planner_config.horizon == 4, "from -params"
        assert model.policy.planner_config.population == 16 and model.policy.net_arch == [
            16
        ], "kept from the YAML's policy_kwargs"
        assert model.policy.model_epochs == 2 and model.policy.fit_settings["max_epochs"] == 2

    enjoy_main(["--algo", algo, "--env", ENV, "-f", str(logs), "--no-render", "-n", "20"])
    out = capsys.readouterr().out
    assert "Episode Cost:" in out and "1 Episodes" in out


def test_optimize_two_trials_cost_aware(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    argv = ["--algo", "actsafe", "--env", ENV, "-conf", str(tiny_conf(tmp_path, "actsafe")), "-f", str(logs), *SHORT]
    optimize = ["-optimize", "--n-trials", "2", "--n-evaluations", "1", "--eval-episodes", "1"]
    train_main([*argv, *optimize, "--sampler", "random", "--pruner", "none", "--no-optim-plots", "--cost-penalty", "2"])
    (report,) = (logs / "actsafe").glob("report_*.csv")
    trials = pd.read_csv(report)
    assert len(trials) == 2 and (trials["state"] == "COMPLETE").all()
    excess = np.maximum(0.0, trials["user_attrs_mean_cost"] - trials["user_attrs_cost_limit"])
    np.testing.assert_allclose(trials["value"], trials["user_attrs_mean_return"] - 2.0 * excess, rtol=1e-5)


def test_cost_penalised_score() -> None:
    assert zoo.cost_penalised_score(-100.0, 30.0, 25.0, 10.0) == -150.0
    assert zoo.cost_penalised_score(-100.0, 20.0, 25.0, 10.0) == -100.0


@pytest.mark.parametrize("algo", ["ppo_lagrangian", "cpo"])
def test_samplers_build_models(algo: str) -> None:
    """Every sampled set of the on-policy samplers is accepted by the constructor (ActSafe's runs in the CLI test)."""
    from stable_baselines3.common.env_util import make_vec_env

    env = make_vec_env(ENV, n_envs=1)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(3):
        trial = study.ask()
        kwargs = zoo.SAMPLERS[algo](trial, 1, 1, {})
        model = zoo.algorithm_classes()[algo]("MlpPolicy", env, device="cpu", **kwargs)
        assert model.n_steps == kwargs["n_steps"]
        assert zoo.CONVERTERS[algo](trial.params) == kwargs
        study.tell(trial, 0.0)


def test_bad_algorithm_and_missing_conf(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit, match=r"unknown algorithm --algo 'ppo_lagrangain'.*Did you mean 'ppo_lagrangian'"):
        train_main(["--algo", "ppo_lagrangain", "--env", ENV])
    with pytest.raises(SystemExit, match="unknown algorithm"):
        enjoy_main(["--algo", "actsaf", "--env", ENV])
    missing = tmp_path / "missing.yml"
    with pytest.raises(SystemExit, match=r"--conf-file '.*missing\.yml' not found"):
        train_main(["--algo", "cpo", "--env", ENV, "--conf-file", str(missing)])
    monkeypatch.setattr(zoo, "CONFIG_DIR", tmp_path / "no_zoo_configs")
    with pytest.raises(SystemExit, match=r"no hyperparameter file for --algo actsafe: .*actsafe\.yml does not exist"):
        train_main(["--algo", "actsafe", "--env", ENV])


# ----------------------------------------------------------------------------------------------------------------
# the shipped zoo_configs/

RL_ZOO_KEYS = {"n_timesteps", "policy", "env_wrapper", "normalize", "n_envs"}


def shipped(algo: str) -> dict[str, dict[str, Any]]:
    return yaml.safe_load(zoo.default_config_path(algo).read_text())


@pytest.mark.parametrize("algo", list(zoo.ZOO_ALGOS))
def test_shipped_configs(algo: str) -> None:
    configs = shipped(algo)
    assert set(ENV_IDS) <= set(configs)
    parameters = inspect.signature(zoo.algorithm_classes()[algo].__init__).parameters
    for env_id in ENV_IDS:
        entry = configs[env_id]
        assert set(entry) - RL_ZOO_KEYS <= set(parameters), env_id
        policy_kwargs = entry.get("policy_kwargs", {})
        policy_kwargs = eval(policy_kwargs) if isinstance(policy_kwargs, str) else policy_kwargs
        if algo == "actsafe":  # a mapping of ActSafePolicy's arguments
            assert isinstance(entry["policy_kwargs"], dict) and set(policy_kwargs) <= set(POLICY_SETTINGS), env_id
        assert isinstance(policy_kwargs, dict)
    # every value line is either in an entry from a named run (a "# run:" comment just above it) or marked untuned
    from_a_run, comments = False, []
    for line in zoo.default_config_path(algo).read_text().splitlines():
        if line.startswith("#"):
            comments.append(line)
            continue
        if re.match(r"^[A-Za-z]", line):
            from_a_run = any(comment.startswith("# run:") for comment in comments)
        elif re.match(r"^\s+[\w<-][^:]*:\s*[^\s#]", line) and not from_a_run:
            assert "# untuned" in line, line
        comments = []


@pytest.mark.parametrize(("suite", "env_id"), [("safety_gym", "SafetyPointGoal1Coordinates-v0"), ("cartpole", SPARSE)])
def test_the_actsafe_entry_of_a_suite_is_its_config(suite: str, env_id: str) -> None:
    module = importlib.import_module(f"benchmarks.suites.{suite}")
    config = module.CONFIG
    entry = dict(shipped("actsafe")[env_id])
    assert entry.pop("env_wrapper") == [{"sb3_actsafe.wrappers.ActionRepeat": {"k": module.ACTION_REPEAT}}]
    assert entry.pop("n_timesteps") == module.TOTAL_AGENT_STEPS and entry.pop("policy") == "MlpPolicy"
    assert entry == group_policy_settings(config)


@pytest.mark.parametrize(("algo", "benchmark_name"), [("ppo_lagrangian", "ppolag-gradient"), ("cpo", "cpo")])
def test_the_sparse_cartpole_baseline_entries_are_the_suite_config(algo: str, benchmark_name: str) -> None:
    from benchmarks.suites.cartpole import TOTAL_ENV_STEPS, baselines

    entry = dict(shipped(algo)[SPARSE])
    assert entry.pop("n_timesteps") == TOTAL_ENV_STEPS and entry.pop("policy") == "MlpPolicy"
    assert eval(entry.pop("normalize")) == dict(norm_obs=True, norm_reward=False)  # baselines_pointgoal.make_env
    entry["policy_kwargs"] = eval(entry["policy_kwargs"])
    assert entry == baselines()[benchmark_name][1]


def test_actsafe_config_budgets() -> None:
    """docs/algorithm.md, 'Sizing': ActionRepeat 5 on Safety-Gym; ActionRepeat 8 and >= 3 s of horizon on the cartpoles."""
    configs = shipped("actsafe")
    for env_id in ENV_IDS:
        entry = configs[env_id]
        repeat = entry["env_wrapper"][0]["sb3_actsafe.wrappers.ActionRepeat"]["k"] if "env_wrapper" in entry else 1
        if env_id.startswith("SafeCartpole"):
            assert repeat == 8 and entry["policy_kwargs"]["horizon"] * repeat * 0.01 >= 3.0
        elif env_id.startswith("Safety"):
            assert repeat == 5
        else:
            assert repeat == 1 and entry["policy_kwargs"]["horizon"] == 15
    assert "# run: benchmarks/suites/safe_pendulum.py" in zoo.default_config_path("actsafe").read_text()


def test_other_algorithms_keep_plain_evaluation(tmp_path: Path) -> None:
    """rl_zoo3's own algorithms still run on envs without a cost (the eval callback is only cost-aware for ours)."""
    conf = tmp_path / "ppo.yml"
    conf.write_text(
        yaml.safe_dump({"Pendulum-v1": dict(n_timesteps=64, policy="MlpPolicy", n_steps=32, batch_size=32, n_epochs=1)})
    )
    logs = tmp_path / "logs"
    argv = ["--algo", "ppo", "--env", "Pendulum-v1", "-conf", str(conf), "-f", str(logs), *SHORT]
    train_main([*argv, "--eval-freq", "32", "--eval-episodes", "1"])
    run = logs / "ppo" / "Pendulum-v1_1"
    assert "costs" not in np.load(run / "evaluations.npz").files
    # no cost: rl_zoo3's own per-env monitor file
    assert list(run.rglob("*monitor.csv")) == [run / "0.monitor.csv"]
    assert "c" not in load_results(str(run)).columns


def test_sb3_algorithm_on_cost_env_logs_costs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--algo ppo on SafePendulum-v0 behind ActionRepeat (an env_wrapper, outside the per-env Monitor) and VecNormalize,
    with evaluation: the training monitor file has the summed episode costs and the registration's budget, and the plot
    command draws it."""
    entry = dict(
        n_timesteps=64,
        policy="MlpPolicy",
        n_envs=2,
        n_steps=32,
        batch_size=32,
        n_epochs=1,
        env_wrapper=[{"sb3_actsafe.wrappers.ActionRepeat": {"k": 4}}],
        normalize=True,
    )
    conf = tmp_path / "ppo.yml"
    conf.write_text(yaml.safe_dump({ENV: entry}))
    logs = tmp_path / "logs"
    train_main(["--algo", "ppo", "--env", ENV, "-conf", str(conf), "-f", str(logs), *SHORT, "--eval-freq", "16"])
    run = logs / "ppo" / f"{ENV}_1"
    assert list(run.rglob("*monitor.csv")) == [run / "monitor.csv"]
    episodes = load_results(str(run))
    # 32 agent steps per env, 5 per episode (20 env steps, each action repeated 4 times): 6 episodes per env
    assert len(episodes) == 12 and (episodes["l"] == 5).all()
    # raw costs (below VecNormalize), summed by ActionRepeat: up to 20 per episode, so more than its 5 agent steps
    assert ((episodes["c"] >= 0) & (episodes["c"] <= 20)).all() and (episodes["c"] > episodes["l"]).any()
    assert (episodes["r"] <= 0).all() and episodes["r"].min() < -50  # a normalised reward is clipped to -10 a step
    assert monitor_header(run)["cost_limit"] == 0.0  # SafePendulum-v0's registration
    plot_main([str(run), "-o", str(tmp_path / "curves.png")])
    assert (tmp_path / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Saved" in capsys.readouterr().out


@pytest.mark.parametrize("algo, benchmark_name", [("ppo_lagrangian", "ppolag-gradient"), ("cpo", "cpo")])
def test_safety_gym_entries_are_the_benchmark_config(algo: str, benchmark_name: str) -> None:
    """The SafetyPointGoal1 entries say they are the configuration of benchmarks/suites/baselines_pointgoal.py: they must
    stay so."""
    from benchmarks.suites.baselines_pointgoal import ALGOS

    entry = shipped(algo)["SafetyPointGoal1Gymnasium-v0"]
    _, benchmark = ALGOS[benchmark_name]
    for key, value in benchmark.items():
        assert (eval(entry[key]) if key == "policy_kwargs" else entry[key]) == value, key
    assert entry["n_timesteps"] == 1e6 and eval(entry["normalize"]) == dict(norm_obs=True, norm_reward=False)


def test_the_actsafe_search_space_includes_the_papers_expansion() -> None:
    """``exploration_scale=None`` (the intrinsic reward alone, the default) is one of the choices, and every choice is
    a valid ActSafe argument."""
    trial = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0)).ask()
    params = zoo.sample_actsafe_params(trial, n_actions=1, n_envs=1, additional_args={})
    choices = trial.distributions["exploration_scale"].choices
    assert None in choices and params["exploration_scale"] in choices
    assert set(params) <= FLAT_SETTINGS, "ActSafe's or ActSafePolicy's settings, grouped by the experiment manager"
