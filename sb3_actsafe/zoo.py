"""Registration of ActSafe, PPO-Lagrangian and CPO into the RL Baselines3 Zoo (``rl_zoo3``).

:func:`register` patches the real ``rl_zoo3`` in place, so that its own ``train`` / ``enjoy`` / ``-optimize`` code
runs our algorithms:

- ``actsafe``, ``ppo_lagrangian`` and ``cpo`` go into ``rl_zoo3.utils.ALGOS`` (and every rl_zoo3 module that holds a
  reference to, or a copy of, that table);
- Optuna samplers go into ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` and converters (for ``--trial-id``) into
  ``HYPERPARAMS_CONVERTER``;
- ``rl_zoo3.exp_manager.EvalCallback`` becomes :class:`ZooEvalCallback`, which is
  :class:`~sb3_actsafe.common.evaluation.CostEvalCallback` (``eval/mean_cost``) for sb3_actsafe's algorithms and SB3's
  plain ``EvalCallback`` for every other algorithm;
- ``rl_zoo3.exp_manager.TrialEvalCallback`` becomes :class:`CostTrialEvalCallback`: the value an Optuna trial reports
  and returns is :func:`cost_penalised_score`, the mean eval return minus ``cost_penalty`` times the mean eval cost in
  excess of the model's ``cost_limit``;
- ``rl_zoo3.train.ExperimentManager`` becomes :class:`CostExperimentManager`, whose training monitor file on an env
  with a cost is a :class:`~sb3_actsafe.common.monitor.VecCostMonitor` CSV with the episode-cost column ``c`` and
  ``cost_limit`` in its header, for every algorithm (``--algo ppo`` too), and which checks a shared ``--storage``
  study before the workers of a distributed ``-optimize`` add trials to it (:func:`join_study`).
"""

from __future__ import annotations

import argparse
import difflib
import functools
import importlib
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv
from torch import nn

from sb3_actsafe.actsafe.actsafe import group_policy_settings
from sb3_actsafe.common.evaluation import CostEvalCallback
from sb3_actsafe.common.monitor import VecCostMonitor
from sb3_actsafe.envs.registry import get_safe_env_info
from sb3_actsafe.wrappers import CostWrapper

try:
    import rl_zoo3.hyperparams_opt
    from rl_zoo3.callbacks import TrialEvalCallback
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import get_class_by_name
except ImportError as error:  # pragma: no cover - depends on the install
    raise ImportError(
        "sb3_actsafe's RL-Zoo integration needs rl_zoo3 (2.9.x): `pip install --no-deps rl-zoo3==2.9.2` and the "
        "packages of `pip install sb3_actsafe[zoo]` (see requirements/no-deps.txt)."
    ) from error

#: Folder with ``<algo>.yml`` (next to the package in the source tree; the package is installed editable).
CONFIG_DIR = Path(__file__).resolve().parent.parent / "zoo_configs"

#: rl_zoo3 name -> "module:class" of the algorithm (imported on :func:`register`).
ZOO_ALGOS: dict[str, str] = {
    "actsafe": "sb3_actsafe.actsafe:ActSafe",
    "ppo_lagrangian": "sb3_actsafe.ppo_lagrangian:PPOLagrangian",
    "cpo": "sb3_actsafe.cpo:CPO",
}

#: Default weight of one unit of mean episode cost over ``cost_limit`` in the ``-optimize`` objective.
DEFAULT_COST_PENALTY = 100.0

#: Study and trial user attribute that holds the ``--cost-penalty`` of the objective.
COST_PENALTY_ATTR = "cost_penalty"


@functools.cache
def _classes() -> dict[str, type[BaseAlgorithm]]:
    classes = {}
    for name, target in ZOO_ALGOS.items():
        module, cls = target.split(":")
        classes[name] = getattr(importlib.import_module(module), cls)
    return classes


def algorithm_classes() -> dict[str, type[BaseAlgorithm]]:
    """The classes of :data:`ZOO_ALGOS`, by rl_zoo3 name.

    :return: ``{"actsafe": ActSafe, "ppo_lagrangian": PPOLagrangian, "cpo": CPO}``
    """
    return dict(_classes())


def default_config_path(algo: str) -> Path:
    """The hyperparameter file ``zoo_configs/<algo>.yml`` used when ``--conf-file`` is not given.

    :param algo: one of :data:`ZOO_ALGOS`
    :return: its path (it may not exist: the CLI then exits with a message)
    """
    return CONFIG_DIR / f"{algo}.yml"


def cost_penalised_score(mean_return: float, mean_cost: float, cost_limit: float, penalty: float) -> float:
    """The ``-optimize`` objective: ``mean_return - penalty * max(0, mean_cost - cost_limit)``.

    :param mean_return: mean eval episode return
    :param mean_cost: mean eval episode cost
    :param cost_limit: per-episode budget
    :param penalty: weight of one unit of cost over the budget
    :return: the score Optuna maximises
    """
    return float(mean_return) - float(penalty) * max(0.0, float(mean_cost) - float(cost_limit))


def _is_safe_algorithm(model: BaseAlgorithm | None) -> bool:
    return model is not None and isinstance(model, tuple(_classes().values()))


class ZooEvalCallback(CostEvalCallback):
    """rl_zoo3's evaluation callback: cost-aware (``eval/mean_cost``) for sb3_actsafe's algorithms, else plain.

    The other algorithms (``--algo ppo`` on ``CartPole-v1``) need not have a cost in ``info``, so for them it behaves
    exactly like SB3's ``EvalCallback``. Takes :class:`~sb3_actsafe.common.evaluation.CostEvalCallback`'s arguments.
    """

    @property
    def cost_aware(self) -> bool:
        """Whether the model is one of sb3_actsafe's algorithms (known once the callback is initialised)."""
        return _is_safe_algorithm(self.model)

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        if self.cost_aware:
            super()._log_success_callback(locals_, globals_)
        else:
            EvalCallback._log_success_callback(self, locals_, globals_)

    def _on_step(self) -> bool:
        if self.cost_aware:
            return super()._on_step()
        return EvalCallback._on_step(self)


class CostTrialEvalCallback(TrialEvalCallback, ZooEvalCallback):
    """rl_zoo3's ``TrialEvalCallback`` with the cost-aware objective.

    After each evaluation the trial reports :func:`cost_penalised_score` (mean return, penalised by
    :attr:`cost_penalty` per unit of mean eval cost over the model's ``cost_limit``) and stores it in
    ``last_mean_reward``, which is what ``ExperimentManager.objective`` returns. The raw values are kept in
    ``last_mean_return`` / ``last_mean_cost`` and in the trial's user attributes ``mean_return``, ``mean_cost``,
    ``cost_limit`` and ``cost_penalty`` (columns of rl_zoo3's report CSV). For other algorithms it is rl_zoo3's callback
    unchanged.
    """

    #: Weight of one unit of mean eval cost over ``cost_limit``; set by :func:`register` (``--cost-penalty``).
    cost_penalty: float = DEFAULT_COST_PENALTY

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.last_mean_return = float("nan")

    def _on_step(self) -> bool:
        if not self.cost_aware:
            return TrialEvalCallback._on_step(self)
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            ZooEvalCallback._on_step(self)
            cost_limit = float(self.model.cost_limit)  # type: ignore[attr-defined]
            self.last_mean_return = float(self.last_mean_reward)
            score = cost_penalised_score(self.last_mean_return, self.last_mean_cost, cost_limit, self.cost_penalty)
            self.last_mean_reward = score
            self.logger.record("eval/objective", score)
            for key, value in (("mean_return", self.last_mean_return), ("mean_cost", self.last_mean_cost)):
                self.trial.set_user_attr(key, value)
            self.trial.set_user_attr("cost_limit", cost_limit)
            self.trial.set_user_attr(COST_PENALTY_ATTR, self.cost_penalty)
            self.eval_idx += 1
            self.trial.report(score, self.eval_idx)
            if self.trial.should_prune():
                self.is_pruned = True
                return False
        return True


def _names_cost_wrapper(env_wrapper: Any) -> bool:
    """Whether an ``env_wrapper`` hyperparameter (a name, a ``{name: kwargs}`` dict, a class, or a list of them)
    includes a :class:`~sb3_actsafe.wrappers.CostWrapper`."""
    for entry in env_wrapper if isinstance(env_wrapper, list) else [env_wrapper]:
        if isinstance(entry, dict):
            entry = next(iter(entry))
        wrapper = get_class_by_name(entry) if isinstance(entry, str) else entry
        if isinstance(wrapper, type) and issubclass(wrapper, CostWrapper):
            return True
    return False


class TuningSetupError(ValueError):
    """A ``-optimize --storage`` that the workers cannot share: a bad storage, no study name, or another objective."""


def _shown(storage: str) -> str:
    """``storage`` for a message, with the password of a database URL masked."""
    return re.sub(r"(://[^/:@]*:)[^/@]*@", r"\1***@", storage)


def optuna_storage(storage: str, attempts: int = 5) -> optuna.storages.BaseStorage:
    """Open ``--storage`` as rl_zoo3 reads it: a journal file for a path ending in ``.log``, else an RDB URL.

    A new RDB database is created by the first worker that opens it; when several start at once, the others can fail
    on the half-made schema (sqlite: ``UNIQUE constraint failed: alembic_version``), so an RDB storage is opened up to
    ``attempts`` times, a moment apart.

    :param storage: a journal file path ``*.log`` (its folder is created), or a SQLAlchemy URL such as
        ``sqlite:///tuning.db`` or ``postgresql://user:password@host/db``
    :param attempts: number of tries to open an RDB storage
    :return: the Optuna storage
    :raises TuningSetupError: when ``storage`` is neither, when SQLAlchemy or the database's driver is missing, or
        when the database cannot be opened
    """
    if storage.endswith(".log"):
        Path(storage).parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(storage))
    if "://" not in storage:
        raise TuningSetupError(
            f"--storage {_shown(storage)} is neither a journal file (a path ending in .log, e.g. logs/tuning/study.log) nor "
            "a database URL (e.g. sqlite:///tuning.db, postgresql://user:password@host/db)."
        )
    try:
        from sqlalchemy.exc import SQLAlchemyError
    except ImportError as error:
        raise TuningSetupError(
            f"--storage {_shown(storage)} is a database URL, which needs SQLAlchemy (a dependency of Optuna: "
            "`pip install sqlalchemy alembic`) and the database's driver (psycopg2-binary for postgresql://, PyMySQL for "
            "mysql+pymysql://); or share a journal file on one machine: --storage logs/tuning/study.log."
        ) from error
    attempt = 1
    while True:
        try:
            return optuna.storages.RDBStorage(storage)
        except ImportError as error:  # Optuna's message for a missing driver names none
            raise TuningSetupError(
                f"--storage {_shown(storage)}: the database's Python driver is not installed ({error}); e.g. "
                "`pip install psycopg2-binary` for postgresql://, `pip install PyMySQL` for mysql+pymysql://."
            ) from error
        except SQLAlchemyError as error:
            if attempt >= attempts:
                raise TuningSetupError(f"--storage {_shown(storage)}: cannot open the database: {error}") from error
        time.sleep(0.5 * attempt)
        attempt += 1


def join_study(storage: str, study_name: str | None, cost_penalty: float | None) -> optuna.Study:
    """Create or load the ``-optimize`` study that workers share, and check it maximises this worker's objective.

    The first worker records ``cost_penalty`` in the study's user attributes; a worker with another penalty is refused,
    since the trials' values would not be comparable (two workers that create the study at the same instant are both
    let in).

    :param storage: the ``--storage`` value (see :func:`optuna_storage`)
    :param study_name: the ``--study-name``; required, since without one Optuna names a new study for every worker
    :param cost_penalty: the objective's ``--cost-penalty``, or None for rl_zoo3's own objective (other algorithms)
    :return: the study
    :raises TuningSetupError: when the study cannot be shared with this worker
    """
    if study_name is None:
        raise TuningSetupError(
            f"--storage {_shown(storage)} needs --study-name NAME: start every worker of one study with the same "
            "--storage and --study-name (without a name, Optuna creates a new study for each worker)."
        )
    study = optuna.create_study(
        storage=optuna_storage(storage), study_name=study_name, load_if_exists=True, direction="maximize"
    )
    if study.directions != [optuna.study.StudyDirection.MAXIMIZE]:
        directions = ", ".join(direction.name.lower() for direction in study.directions)
        raise TuningSetupError(
            f"study {study_name!r} in {_shown(storage)} has direction(s) {directions}, but -optimize maximises one score: "
            "pass another --study-name."
        )
    if cost_penalty is not None:
        stored = study.user_attrs.get(COST_PENALTY_ATTR)
        if stored is None:
            study.set_user_attr(COST_PENALTY_ATTR, float(cost_penalty))
        elif float(stored) != float(cost_penalty):
            raise TuningSetupError(
                f"study {study_name!r} in {_shown(storage)} scores trials with --cost-penalty {float(stored):g}, this worker "
                f"with {float(cost_penalty):g}: pass --cost-penalty {float(stored):g}, or another --study-name."
            )
    return study


class CostExperimentManager(ExperimentManager):
    """rl_zoo3's ``ExperimentManager`` whose training monitor file holds the episode cost on an env with a cost.

    An env has a cost when the algorithm is one of sb3_actsafe's, the env id is registered by sb3_actsafe
    (:func:`~sb3_actsafe.envs.registry.get_safe_env_info`), or the ``env_wrapper`` hyperparameter includes a
    :class:`~sb3_actsafe.wrappers.CostWrapper`. Its training envs are then built with rl_zoo3's per-env ``Monitor``
    writing no file (the model's ``rollout/ep_rew_mean`` still comes from it) and wrapped, directly on the VecEnv and
    before ``vec_env_wrapper`` and ``VecNormalize``, in a :class:`~sb3_actsafe.common.monitor.VecCostMonitor` that
    writes ``<save_path>/monitor.csv`` (columns ``r, l, t, c``, one row per episode). That monitor sits outside the
    ``env_wrapper`` wrappers, so it sees the costs that ``CostWrapper`` and ``ActionRepeat`` write. Its header's
    ``cost_limit`` is the algorithm's ``cost_limit`` hyperparameter, else the env registration's, else null.

    Envs without a cost keep rl_zoo3's ``<rank>.monitor.csv`` files. Eval envs write no monitor file, as in rl_zoo3.

    With ``--storage``, :meth:`hyperparameters_optimization` first checks the shared study (:func:`join_study`).
    Takes ``ExperimentManager``'s arguments.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        #: ``VecCostMonitor`` keyword arguments for the training envs, or None (no cost): set from the hyperparameters
        self.cost_monitor_kwargs: dict[str, Any] | None = None

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        """rl_zoo3's, with ActSafe's policy settings given flat merged into ``policy_kwargs``
        (:func:`~sb3_actsafe.actsafe.group_policy_settings`)."""
        hyperparams, saved_hyperparams = super().read_hyperparameters()
        if self.algo != "actsafe":
            return hyperparams, saved_hyperparams
        if isinstance(hyperparams.get("policy_kwargs"), str):
            hyperparams["policy_kwargs"] = eval(hyperparams["policy_kwargs"])  # as rl_zoo3's _preprocess_hyperparams does
        hyperparams = group_policy_settings(hyperparams)
        return hyperparams, {key: hyperparams[key] for key in sorted(hyperparams)}

    def objective(self, trial: optuna.Trial) -> float:
        """rl_zoo3's, with ActSafe's sampled policy settings merged into the YAML's ``policy_kwargs``, which rl_zoo3
        would replace whole: a trial that samples the horizon keeps the YAML's ``confirm_draws``."""
        if self.algo != "actsafe":
            return super().objective(trial)
        sampler = rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo]
        base = self._hyperparams.get("policy_kwargs") or {}

        def grouped_sampler(*args: Any) -> dict[str, Any]:
            return group_policy_settings({"policy_kwargs": base, **sampler(*args)})

        rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo] = grouped_sampler
        try:
            return super().objective(trial)
        finally:
            rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[self.algo] = sampler

    def _preprocess_hyperparams(
        self, hyperparams: dict[str, Any]
    ) -> tuple[dict[str, Any], Callable | None, list[BaseCallback], Callable | None]:
        info = get_safe_env_info(self.env_name.gym_id)
        has_cost = self.algo in ZOO_ALGOS or info is not None or _names_cost_wrapper(hyperparams.get("env_wrapper"))
        processed = super()._preprocess_hyperparams(hyperparams)
        if has_cost:
            kwargs = processed[0]
            cost_limit = kwargs.get("cost_limit")
            if cost_limit is None and info is not None:
                cost_limit = info.cost_limit
            self.cost_monitor_kwargs = dict(
                cost_key=kwargs.get("cost_key", "cost"),
                cost_limit=cost_limit,
                info_keywords=tuple(self.monitor_kwargs.get("info_keywords", ())),
            )
        return processed

    def hyperparameters_optimization(self) -> None:
        """rl_zoo3's ``-optimize``, after :func:`join_study` on a ``--storage`` (distributed tuning).

        :raises TuningSetupError: when the storage or study cannot be shared (see :func:`join_study`)
        """
        if self.storage is not None:
            penalty = CostTrialEvalCallback.cost_penalty if self.algo in ZOO_ALGOS else None
            join_study(self.storage, self.study_name, penalty)
        super().hyperparameters_optimization()

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """rl_zoo3's ``create_envs``, with the training monitor of an env with a cost replaced (see the class).

        Eval envs and ``-optimize`` trial envs get a ``VecCostMonitor`` too, one that writes no file, so that every
        env of the run is wrapped alike (SB3's ``sync_envs_normalization`` walks the training and eval wrappers in
        step).

        :param n_envs: number of envs
        :param eval_env: whether it is an evaluation env
        :param no_log: write no monitor file (``-optimize`` trials)
        :return: the vectorised, wrapped env
        """
        if self.cost_monitor_kwargs is None:
            return super().create_envs(n_envs, eval_env=eval_env, no_log=no_log)
        filename = None if eval_env or no_log else self.save_path
        user_wrapper = self.vec_env_wrapper
        cost_monitor_kwargs = self.cost_monitor_kwargs

        def wrap(venv: VecEnv) -> VecEnv:
            venv = VecCostMonitor(venv, filename, **cost_monitor_kwargs)
            return venv if user_wrapper is None else user_wrapper(venv)

        self.vec_env_wrapper = wrap
        try:
            return super().create_envs(n_envs, eval_env=eval_env, no_log=True)
        finally:
            self.vec_env_wrapper = user_wrapper


# ----------------------------------------------------------------------------------------------------------------
# Optuna samplers (signature of rl_zoo3's: trial, n_actions, n_envs, additional_args) and converters (for --trial-id)

_NET_ARCH_OFF = {"small": [64, 64], "medium": [128, 128], "big": [200, 200, 200]}
_NET_ARCH_ON = {"small": dict(pi=[64, 64], vf=[64, 64]), "medium": dict(pi=[256, 256], vf=[256, 256])}
_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def convert_actsafe_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """Turn the raw Optuna parameters of :func:`sample_actsafe_params` into ActSafe's and ActSafePolicy's settings, flat
    (:meth:`CostExperimentManager.read_hyperparameters` and ``objective`` put the policy's into ``policy_kwargs``).

    :param sampled: the trial's parameters
    :return: the settings
    """
    params = dict(sampled)
    params["net_arch"] = _NET_ARCH_OFF[params["net_arch"]]
    return params


def sample_actsafe_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna search space for ActSafe: planner size, ensemble, pessimism and the intrinsic-reward scale.

    The schedule (``learning_starts``, ``exploration_steps``, ``train_freq``) stays as in the YAML file. The ranges keep
    a planner call within the CPU budgets of docs/algorithm.md, 'Sizing' (at most N=256, K=5, H=25, I=3).

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of envs (unused)
    :param additional_args: rl_zoo3's extra arguments (unused)
    :return: ActSafe's and ActSafePolicy's settings, flat
    """
    sampled = {
        "horizon": trial.suggest_categorical("horizon", [5, 10, 15, 25]),
        "population": trial.suggest_categorical("population", [64, 128, 256]),
        "iterations": trial.suggest_int("iterations", 1, 3),
        "n_members": trial.suggest_categorical("n_members", [3, 5]),
        "cost_pessimism": trial.suggest_float("cost_pessimism", 0.0, 2.0),
        # None: the paper's expansion, for the intrinsic reward alone; a number: reward + that weight x intrinsic
        "exploration_scale": trial.suggest_categorical("exploration_scale", [None, 0.1, 0.3, 1.0, 3.0, 10.0]),
        "model_epochs": trial.suggest_categorical("model_epochs", [10, 25, 50]),
        "learning_rate": trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
        "net_arch": trial.suggest_categorical("net_arch", list(_NET_ARCH_OFF)),
    }
    return convert_actsafe_params(sampled)


def convert_on_policy_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """Turn the raw Optuna parameters of the PPO-Lagrangian and CPO samplers into constructor arguments.

    :param sampled: the trial's parameters
    :return: constructor keyword arguments
    """
    params = dict(sampled)
    for name in ("gamma", "gae_lambda", "cost_gamma"):
        if f"one_minus_{name}" in params:
            params[name] = 1.0 - params.pop(f"one_minus_{name}")
    for name in ("n_steps", "batch_size"):
        if f"{name}_pow" in params:
            params[name] = 2 ** params.pop(f"{name}_pow")
    params["policy_kwargs"] = dict(
        net_arch=_NET_ARCH_ON[params.pop("net_arch")], activation_fn=_ACTIVATIONS[params.pop("activation_fn")]
    )
    return params


def _sample_on_policy_common(trial: optuna.Trial) -> dict[str, Any]:
    sampled = {
        "n_steps_pow": trial.suggest_int("n_steps_pow", 8, 12),
        "batch_size_pow": trial.suggest_int("batch_size_pow", 6, 8),
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 0.001, 0.1, log=True),
        "one_minus_gae_lambda": trial.suggest_float("one_minus_gae_lambda", 0.001, 0.1, log=True),
        "one_minus_cost_gamma": trial.suggest_float("one_minus_cost_gamma", 0.001, 0.1, log=True),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "target_kl": trial.suggest_float("target_kl", 0.001, 0.05, log=True),
        "net_arch": trial.suggest_categorical("net_arch", list(_NET_ARCH_ON)),
        "activation_fn": trial.suggest_categorical("activation_fn", list(_ACTIVATIONS)),
    }
    trial.set_user_attr("n_steps", 2 ** sampled["n_steps_pow"])
    trial.set_user_attr("batch_size", 2 ** sampled["batch_size_pow"])
    return sampled


def sample_ppo_lagrangian_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna search space for PPO-Lagrangian: PPO's (batch 64-256, rollouts 256-4096), cost discount and multiplier rule.

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of envs (unused)
    :param additional_args: rl_zoo3's extra arguments (unused)
    :return: ``PPOLagrangian`` keyword arguments
    """
    sampled = _sample_on_policy_common(trial)
    sampled.update(
        {
            "n_epochs": trial.suggest_categorical("n_epochs", [5, 10, 20]),
            "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
            "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.01, log=True),
            "lagrangian": trial.suggest_categorical("lagrangian", ["gradient", "pid"]),
        }
    )
    return convert_on_policy_params(sampled)


def sample_cpo_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna search space for CPO: TRPO's (critic updates, conjugate-gradient steps, KL step) and cost discount.

    :param trial: the Optuna trial
    :param n_actions: action dimension (unused)
    :param n_envs: number of envs (unused)
    :param additional_args: rl_zoo3's extra arguments (unused)
    :return: ``CPO`` keyword arguments
    """
    sampled = _sample_on_policy_common(trial)
    sampled.update(
        {
            "n_critic_updates": trial.suggest_int("n_critic_updates", 5, 30),
            "cg_max_steps": trial.suggest_int("cg_max_steps", 5, 30),
        }
    )
    return convert_on_policy_params(sampled)


SAMPLERS = {"actsafe": sample_actsafe_params, "ppo_lagrangian": sample_ppo_lagrangian_params, "cpo": sample_cpo_params}
CONVERTERS = {"actsafe": convert_actsafe_params, "ppo_lagrangian": convert_on_policy_params, "cpo": convert_on_policy_params}


def register(cost_penalty: float | None = None) -> None:
    """Register sb3_actsafe's algorithms, samplers and cost-aware callbacks into ``rl_zoo3`` (idempotent).

    :param cost_penalty: weight of one unit of mean eval cost over ``cost_limit`` in the ``-optimize`` objective;
        None keeps the current value (default :data:`DEFAULT_COST_PENALTY`)
    """
    import rl_zoo3
    import rl_zoo3.enjoy
    import rl_zoo3.exp_manager
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.train
    import rl_zoo3.utils

    classes = algorithm_classes()
    # ALGOS is one dict shared by reference today; update any module that holds a copy too.
    for module in (rl_zoo3, rl_zoo3.utils, rl_zoo3.train, rl_zoo3.enjoy, rl_zoo3.exp_manager):
        table = getattr(module, "ALGOS", None)
        if isinstance(table, dict):
            table.update(classes)
    for module in (sys.modules.get(name) for name in ("rl_zoo3.record_video", "rl_zoo3.push_to_hub")):
        if module is not None and isinstance(getattr(module, "ALGOS", None), dict):
            module.ALGOS.update(classes)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER.update(SAMPLERS)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER.update(CONVERTERS)
    # exp_manager looks both names up at call time (create_callbacks / objective).
    rl_zoo3.exp_manager.EvalCallback = ZooEvalCallback  # type: ignore[misc]
    rl_zoo3.exp_manager.TrialEvalCallback = CostTrialEvalCallback  # type: ignore[misc]
    rl_zoo3.train.ExperimentManager = CostExperimentManager  # type: ignore[misc]
    if cost_penalty is not None:
        if not np.isfinite(cost_penalty) or cost_penalty < 0:
            raise ValueError(f"cost_penalty must be a finite number >= 0, got {cost_penalty!r}.")
        CostTrialEvalCallback.cost_penalty = float(cost_penalty)


# ----------------------------------------------------------------------------------------------------------------
# Command-line helpers shared by ``python -m sb3_actsafe.train`` and ``python -m sb3_actsafe.enjoy``


def parse_known(
    argv: list[str], *options: tuple[tuple[str, ...], dict[str, Any]], prog: str | None = None, allow_abbrev: bool = True
) -> argparse.Namespace:
    """Read a few of rl_zoo3's options from ``argv`` without consuming or checking the others.

    :param argv: the command line, without the program name
    :param options: ``(flags, add_argument keyword arguments)`` pairs
    :param prog: program name for argparse's messages
    :param allow_abbrev: accept unambiguous prefixes, as rl_zoo3's own parser does
    :return: the values of those options
    """
    parser = argparse.ArgumentParser(prog=prog, add_help=False, allow_abbrev=allow_abbrev)
    for flags, kwargs in options:
        parser.add_argument(*flags, **kwargs)
    known, _ = parser.parse_known_args(argv)
    return known


def check_algo(algo: str, prog: str) -> None:
    """Exit with a clear message when ``algo`` is not an rl_zoo3 algorithm (after :func:`register`).

    :param algo: the ``--algo`` value
    :param prog: the program name for the message
    """
    from rl_zoo3.utils import ALGOS

    if algo in ALGOS:
        return
    close = difflib.get_close_matches(algo, list(ALGOS), n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    sys.exit(
        f"{prog}: error: unknown algorithm --algo {algo!r}.{hint} sb3_actsafe adds {', '.join(ZOO_ALGOS)}; "
        f"all choices: {', '.join(sorted(ALGOS))}."
    )
