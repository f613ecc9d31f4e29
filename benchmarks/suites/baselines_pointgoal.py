"""Issue 4 benchmark: CPO and PPOLagrangian (gradient, PID) on SafetyPointGoal1Gymnasium-v0, cost_limit 25.

One run per process, 1 torch thread, checkpointed and resumable (rerunning the same command continues from the last
checkpoint). Each run writes under ``<out>/<algo>_seed<seed>/``:

- ``episodes.csv``: every finished training episode, ``step, return, cost, length`` (step = env steps at its end);
- ``checkpoint/``: ``model.zip`` (policy, optimizers, multiplier, cost tracker), ``vecnormalize.pkl``, ``state.json``;
- ``logs/part<k>/progress.csv``: SB3's log of the k-th (re)start;
- ``summary.json``: the final evaluation (>= 10 deterministic episodes on fixed seeds, with
  :func:`~sb3_actsafe.common.evaluation.evaluate_policy_with_cost`), training-episode statistics over the last 20 % of
  steps, ``safety/*`` counters, wall time, env steps/s, git commit, package versions, CPU model and cores.

``--reference`` measures the random policy and the zero action with the same cost-aware evaluation
(``<out>/reference.json``).

Commands (the issue-4 benchmark: 3 algorithms x 2 seeds, each 1M steps)::

    python -m benchmarks.suites.baselines_pointgoal --reference
    for seed in 0 1; do for algo in cpo ppolag-gradient ppolag-pid; do
        python -m benchmarks.suites.baselines_pointgoal --algo $algo --seed $seed
    done; done

and the extra seeds, first for the two configurations that missed a criterion on seed 0 or 1, then for ppolag-pid::

    for seed in 2 3; do for algo in cpo ppolag-gradient ppolag-pid; do
        python -m benchmarks.suites.baselines_pointgoal --algo $algo --seed $seed
    done; done

then the table, the figure and the list of tried configurations (``python -m benchmarks.suites.baselines_report``).

A tried configuration (an ablation) is the current ``ALGOS`` entry with ``--variant key=value`` overrides, each an argument
of the algorithm's class, its value read with :func:`ast.literal_eval` (a bare word such as ``pid`` stays a string), e.g.::

    python -m benchmarks.suites.baselines_pointgoal --algo cpo --seed 0 --variant critic_l2_coef=0.001

Its runs go to ``<out>/ablations/<label>/<algo>_seed<seed>/`` (here the label ``critic_l2_coef=0.001``), with
``ablation.json`` saying what the overrides change, and they are resumable like the current runs until complete, when
their checkpoint is deleted.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

# isort: off
import sb3_actsafe  # noqa: F401  (registers the env ids and sets MUJOCO_GL, so it goes before anything importing gymnasium)
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from rl_zoo3.utils import linear_schedule

from benchmarks.common import (
    ABLATIONS,
    environment_info,
    override_label,
    parse_overrides,
    refuse_unchanged,
    write_ablation,
)
from sb3_actsafe.common.evaluation import evaluate_policy_with_cost
from sb3_actsafe.common.monitor import EpisodeCostAccumulator
from sb3_actsafe.cpo import CPO
from sb3_actsafe.ppo_lagrangian import PPOLagrangian

# isort: on

ENV_ID = "SafetyPointGoal1Gymnasium-v0"
COST_LIMIT = 25.0
SUITE = "baselines_pointgoal"
DEFAULT_OUT = f"benchmarks/results/{SUITE}"
EVAL_SEED = 10_000

_COMMON: dict[str, Any] = dict(
    n_steps=20_000,
    gamma=0.99,
    gae_lambda=0.95,
    cost_gamma=0.99,
    cost_gae_lambda=0.95,
    policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64])),
)
# OmniSafe's initialisation: its ``kaiming_uniform`` mode is ``nn.init.kaiming_uniform_(weight, a=sqrt(5))`` with the
# bias left as built (``omnisafe.utils.model.initialize_layer``), which is torch's own ``nn.Linear`` initialisation, on
# every layer of actor and critics. SB3's ``ortho_init=False`` keeps exactly that; SB3's default is orthogonal, with gain
# 0.01 on the action mean's layer, so its initial mean actions are near 0 and OmniSafe's are not. ppolag-gradient took it
# by a rule fixed before its runs; cpo and ppolag-pid keep SB3's orthogonal init (results/baselines_pointgoal/NOTE.md).
_OMNISAFE_INIT = dict(policy_kwargs=dict(_COMMON["policy_kwargs"], ortho_init=False))

#: Algorithm name -> (class, keyword arguments), after OmniSafe 0.5's defaults: 20,000-step rollouts (its ``steps_per_epoch``,
#: so that J_c is the mean of about 20 episodes of 1,000 steps), 64x64 tanh nets, gamma 0.99, GAE 0.95, observation
#: normalisation; PPO clip 0.2, target KL 0.02, lr 3e-4 falling linearly to 0 over the run (``linear_lr_decay`` of its
#: PPOLag and CPPOPID); CPO KL 0.01, 15 CG steps, damping 0.1, critic lr 1e-3 with 10 passes of batch 128. PPO does 10
#: epochs of batch 64 with SB3's minibatch KL stop (SB3's defaults).
#: Where OmniSafe 0.5's defaults differ (read from its wheel): actor and critics have their own optimisers, each clipped at a
#: gradient norm of 40, and the critics' lr stays constant (SB3: one optimiser, so the critics' lr decays with the actor's, and
#: the joint gradient is clipped at 0.5); critics get an L2 penalty of 0.001 (``critic_l2_coef``); layers are kaiming-uniform
#: initialised (ppolag-gradient takes that, above); J_c is the mean of the last 50 finished episodes (here the episodes of
#: this rollout, as the issue asks); CPO's line search tries 20 fractions (its ``_update_actor`` passes 20; here 10; every
#: step of the current CPO runs was accepted at full length, so this did not bind). Each of the others that the issue
#: allows was tried on the configurations that missed a criterion, and not adopted: ``results/baselines_pointgoal/
#: ablations.md`` lists every tried configuration, its ``NOTE.md`` the rules and the order they ran in.
ALGOS: dict[str, tuple[type, dict[str, Any]]] = {
    "cpo": (CPO, dict(_COMMON, batch_size=128, learning_rate=1e-3, target_kl=0.01, cg_max_steps=15, n_critic_updates=10)),
    "ppolag-gradient": (
        PPOLagrangian,
        dict(
            _COMMON,
            batch_size=64,
            n_epochs=10,
            learning_rate="lin_3e-4",
            target_kl=0.02,
            lagrangian="gradient",
            **_OMNISAFE_INIT,
        ),
    ),
    "ppolag-pid": (
        PPOLagrangian,
        dict(_COMMON, batch_size=64, n_epochs=10, learning_rate="lin_3e-4", target_kl=0.02, lagrangian="pid"),
    ),
}
#: Constructor arguments the harness sets itself, so that a variant cannot override them.
HARNESS_ARGUMENTS = {
    "policy": "MlpPolicy",
    "env": "make_env",
    "cost_limit": "the benchmark's budget, 25",
    "seed": "--seed",
    "device": "cpu",
    "verbose": "0",
    "tensorboard_log": "not used",
    "_init_setup_model": "SB3 internal",
}


def variant_arguments(algo: str) -> set[str]:
    """The constructor arguments of ``algo``'s class that a ``--variant`` may override."""
    arguments = set(inspect.signature(ALGOS[algo][0].__init__).parameters) - {"self", "args", "kwargs"}
    return arguments - set(HARNESS_ARGUMENTS)


def variant_overrides(algo: str, items: list[str]) -> dict[str, Any]:
    """The ``--variant key=value`` overrides of ``ALGOS[algo]``; each key must be an argument of the algorithm's class,
    and each value must change the entry."""
    overrides = parse_overrides(items, variant_arguments(algo), ALGOS[algo][0].__name__, HARNESS_ARGUMENTS)
    return refuse_unchanged(overrides, ALGOS[algo][1], f"ALGOS[{algo!r}]")


def with_schedules(hyperparameters: dict[str, Any]) -> dict[str, Any]:
    """The hyperparameters as the algorithm takes them: a ``learning_rate`` written ``"lin_<initial>"``, as in RL Zoo
    files, becomes RL Zoo's linear schedule from <initial> to 0 over the run (``config.json`` keeps the string)."""
    learning_rate = hyperparameters.get("learning_rate")
    if not isinstance(learning_rate, str):
        return hyperparameters
    kind, _, initial = learning_rate.partition("_")
    if kind == "lin":
        try:
            return {**hyperparameters, "learning_rate": linear_schedule(float(initial))}
        except ValueError:
            pass
    raise ValueError(
        f"learning_rate {learning_rate!r}: the only schedule written as a string is 'lin_<initial>', "
        "with <initial> a number, e.g. 'lin_3e-4'."
    )


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    os.replace(tmp, path)


def make_env(seed: int, n_envs: int = 1, env_id: str = ENV_ID) -> VecEnv:
    """The training env: Monitor-wrapped, observations normalised (rewards and costs not)."""
    return VecNormalize(make_vec_env(env_id, n_envs=n_envs, seed=seed), norm_obs=True, norm_reward=False)


def load_with_fresh_rollout(folder: Path, algo_class: type, seed: int, n_steps: int | None = None) -> Any:
    """The model of a run's last checkpoint (``<folder>/checkpoint``), with its rollout buffer filled by one fresh rollout
    of ``n_steps`` (the run's own when ``None``) on the training env of ``seed``, for the diagnostics."""
    checkpoint = folder / "checkpoint"
    env = VecNormalize.load(str(checkpoint / "vecnormalize.pkl"), make_env(seed).venv)
    overrides = {} if n_steps is None else {"n_steps": n_steps}
    model = algo_class.load(checkpoint / "model.zip", env=env, device="cpu", **overrides)
    model.set_logger(configure(None, []))
    model._setup_learn(model.n_steps, reset_num_timesteps=False)
    callback = CallbackList([])
    callback.init_callback(model)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=model.n_steps)
    return model


class EpisodeLogger(BaseCallback):
    """Appends ``step, return, cost, length`` per finished episode and checkpoints every ``checkpoint_every`` steps.

    Checkpoints are taken at the start of a rollout, i.e. after the previous rollout's update, so a resumed run
    continues from a consistent (model, steps) pair; the episodes running at that moment are restarted.
    """

    def __init__(self, run: RunDir, checkpoint_every: int, wall_time_before: float, resumes: int):
        super().__init__()
        self.run = run
        self.checkpoint_every = checkpoint_every
        self.wall_time_before = wall_time_before
        self.resumes = resumes
        self.start = time.time()
        self.next_checkpoint = 0
        self.cost_accumulator: EpisodeCostAccumulator | None = None
        self._file: Any = None
        self._writer: Any = None

    def _on_training_start(self) -> None:
        self.cost_accumulator = EpisodeCostAccumulator(self.training_env.num_envs)
        self.next_checkpoint = (self.num_timesteps // self.checkpoint_every + 1) * self.checkpoint_every
        new = not self.run.episodes.exists()
        self._file = open(self.run.episodes, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(["step", "return", "cost", "length"])

    def _on_step(self) -> bool:
        assert self.cost_accumulator is not None
        self.cost_accumulator.add(self.locals["costs"])
        ended = np.flatnonzero(self.locals["dones"])
        for i, cost in zip(ended, self.cost_accumulator.finish(ended)):
            episode = self.locals["infos"][i]["episode"]
            self._writer.writerow([self.num_timesteps, round(float(episode["r"]), 6), cost, episode["l"]])
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps >= self.next_checkpoint:
            self.checkpoint()
            self.next_checkpoint = (self.num_timesteps // self.checkpoint_every + 1) * self.checkpoint_every

    def _on_training_end(self) -> None:
        self.checkpoint()
        self._file.close()

    def wall_time(self) -> float:
        return self.wall_time_before + time.time() - self.start

    def checkpoint(self) -> None:
        """Save the model, the VecNormalize statistics and then ``state.json``, the commit point of the checkpoint."""
        self._file.flush()
        self.run.checkpoint.mkdir(parents=True, exist_ok=True)
        self.model.save(self.run.checkpoint / "model.tmp.zip")
        os.replace(self.run.checkpoint / "model.tmp.zip", self.run.checkpoint / "model.zip")
        env = self.model.get_vec_normalize_env()
        assert env is not None
        env.save(str(self.run.checkpoint / "vecnormalize.tmp.pkl"))
        os.replace(self.run.checkpoint / "vecnormalize.tmp.pkl", self.run.checkpoint / "vecnormalize.pkl")
        with open(self.run.episodes) as f:
            episode_rows = sum(1 for _ in f) - 1
        _write_json(
            self.run.state,
            {
                "num_timesteps": self.num_timesteps,
                "wall_time_s": self.wall_time(),
                "episode_rows": episode_rows,
                "resumes": self.resumes,
            },
        )
        if self.verbose:
            print(f"checkpoint at {self.num_timesteps} steps")


class RunDir:
    """The files of one run."""

    def __init__(self, out: Path, algo: str, seed: int):
        self.root = out / f"{algo}_seed{seed}"
        self.episodes = self.root / "episodes.csv"
        self.checkpoint = self.root / "checkpoint"
        self.state = self.checkpoint / "state.json"
        self.summary = self.root / "summary.json"
        self.config = self.root / "config.json"


def _truncate_episodes(path: Path, rows: int) -> None:
    """Drop the episode rows written after the checkpoint (they will be run again)."""
    if not path.exists():
        return
    with open(path, newline="") as f:  # keep the csv module's "\r\n" line ends, which appended rows also use
        lines = f.readlines()
    with open(path, "w", newline="") as f:
        f.writelines(lines[: rows + 1])


def training_statistics(episodes: Path, total_steps: int, last_fraction: float = 0.2) -> dict[str, Any]:
    """Mean training-episode return and cost over the last ``last_fraction`` of steps, the standard errors of those means
    (episode sd / sqrt(n), treating the episodes as independent, which understates them when they are correlated), and
    the cost curve's length."""
    with open(episodes, newline="") as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    late = [row for row in rows if row["step"] > (1 - last_fraction) * total_steps]
    statistics: dict[str, Any] = {"episodes": len(rows), "last_fraction": last_fraction, "last_episodes": len(late)}
    for key in ("return", "cost"):
        values = np.array([row[key] for row in late])
        statistics[f"last_mean_{key}"] = float(values.mean()) if late else None
        statistics[f"last_{key}_standard_error"] = float(values.std(ddof=1) / np.sqrt(len(late))) if len(late) > 1 else None
    return statistics


def evaluate(model: Any, train_env: VecNormalize | None, n_episodes: int, env_id: str = ENV_ID) -> dict[str, Any]:
    """Deterministic cost-aware evaluation on fixed seeds, observations normalised with the training statistics."""
    env = make_vec_env(env_id, n_envs=1, seed=EVAL_SEED)
    if train_env is not None:
        eval_env = VecNormalize(env, training=False, norm_obs=True, norm_reward=False)
        eval_env.obs_rms = train_env.obs_rms
    else:
        eval_env = env
    returns, lengths, costs = evaluate_policy_with_cost(
        model, eval_env, n_eval_episodes=n_episodes, deterministic=True, return_episode_rewards=True
    )
    eval_env.close()
    return {
        "episodes": n_episodes,
        "mean_return": float(np.mean(returns)),
        "std_return": float(np.std(returns)),
        "mean_cost": float(np.mean(costs)),
        "std_cost": float(np.std(costs)),
        "returns": [float(r) for r in returns],
        "costs": [float(c) for c in costs],
        "lengths": [int(n) for n in lengths],
        "seed": EVAL_SEED,
    }


def _command(args: argparse.Namespace) -> str:
    """The harness command of a run, without the smoke-test options."""
    variant = "".join(f" --variant {item}" for item in args.variant)
    env = f" --env {args.env}" if args.env != ENV_ID else ""
    return f"python -m benchmarks.suites.baselines_pointgoal --algo {args.algo}{env} --seed <seed>{variant}"


def train(
    args: argparse.Namespace,
    algos: dict[str, tuple[type, dict[str, Any]]] | None = None,
    cost_limit: float = COST_LIMIT,
    benchmark: str = SUITE,
) -> dict[str, Any]:
    """Train (or resume) one run and write its summary.

    A run with ``--variant`` overrides goes to ``<out>/ablations/<label>/`` (the label made from the overrides), whose
    ``ablation.json`` records them; once complete, its checkpoint is deleted (a tried configuration keeps no model).

    :param args: the command's arguments
    :param algos: the algorithm table (default :data:`ALGOS`); another suite passes its own (``benchmarks.suites.cartpole``)
    :param cost_limit: the budget d per episode
    :param benchmark: the suite's name in ``summary.json``
    """
    algo_class, kwargs = (algos or ALGOS)[args.algo]
    base = dict(kwargs)
    kwargs = dict(kwargs)
    out = Path(args.out)
    overrides = variant_overrides(args.algo, args.variant)
    if overrides:
        kwargs.update(overrides)
        out = out / ABLATIONS / override_label(overrides)
    if args.n_steps is not None:
        kwargs["n_steps"] = args.n_steps
    run = RunDir(out, args.algo, args.seed)
    if run.summary.exists() and not run.state.exists():
        raise SystemExit(
            f"{run.root} is complete and has no checkpoint to resume from (a tried configuration's is deleted when it "
            f"completes). Move {run.root} away to run it again."
        )
    # as it reads back from JSON, so that it compares equal to the saved one
    config = json.loads(json.dumps({"algo": args.algo, "seed": args.seed, "hyperparameters": kwargs}, default=float))
    if args.env != ENV_ID:
        # the suite's own runs, written before --env existed, have no env_id in config.json
        config["env_id"] = args.env
    if run.config.exists():
        saved = json.loads(run.config.read_text())
        if saved != config:
            raise SystemExit(
                f"{run.config} was written with another configuration than this command's:\n  saved: {saved}\n"
                f"  now:   {config}\n"
                f"Resuming would mix the two in one run. Move {run.root} away to start afresh, or rerun with the saved "
                "configuration."
            )
    if overrides:
        write_ablation(out, SUITE, args.algo, overrides, base, _command(args))
    run.root.mkdir(parents=True, exist_ok=True)
    if not run.config.exists():
        _write_json(run.config, config)
    env = make_env(args.seed, env_id=args.env)

    wall_before, resumes = 0.0, 0
    if run.state.exists():
        state = json.loads(run.state.read_text())
        resumes = state["resumes"] + 1
        wall_before = state["wall_time_s"]
        _truncate_episodes(run.episodes, state["episode_rows"])
        env = VecNormalize.load(str(run.checkpoint / "vecnormalize.pkl"), env.venv)
        model = algo_class.load(run.checkpoint / "model.zip", env=env, device="cpu")
        print(f"resuming {run.root} from {model.num_timesteps} steps (resume {resumes})")
    else:
        _truncate_episodes(run.episodes, 0)
        model = algo_class(
            "MlpPolicy", env, cost_limit=cost_limit, seed=args.seed, device="cpu", verbose=0, **with_schedules(kwargs)
        )
    model.set_logger(configure(str(run.root / "logs" / f"part{resumes}"), ["csv"] + (["stdout"] if args.verbose else [])))

    remaining = args.total_steps - model.num_timesteps
    callback = EpisodeLogger(run, args.checkpoint_every, wall_before, resumes)
    steps_before = model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=callback, reset_num_timesteps=False)
    wall = callback.wall_time() if remaining > 0 else wall_before
    print(f"trained {model.num_timesteps - steps_before} steps in this process")

    tracker = model.cost_tracker
    summary = {
        "benchmark": benchmark,
        "env_id": args.env,
        "cost_limit": cost_limit,
        "warmup_env_steps": 0,
        "algo": args.algo,
        "seed": args.seed,
        "total_steps": int(model.num_timesteps),
        "hyperparameters": {k: v for k, v in kwargs.items()},
        "final_evaluation": evaluate(model, model.get_vec_normalize_env(), args.eval_episodes, args.env),
        "training": training_statistics(run.episodes, args.total_steps),
        "safety": {
            "cumulative_cost": tracker.cumulative_cost if tracker else None,
            "violating_episodes": tracker.violating_episodes if tracker else None,
            "episodes": tracker.episodes if tracker else None,
        },
        "multiplier": getattr(getattr(model, "lagrange", None), "value", None),
        "wall_time_s": wall,
        "env_steps_per_s": model.num_timesteps / wall if wall > 0 else None,
        "resumes": resumes,
        "conditions": "1 torch thread, 1 env, one run per process",
        "environment": environment_info(),
    }
    _write_json(run.summary, summary)
    env.close()
    if overrides:
        shutil.rmtree(run.checkpoint)
    return summary


class _ConstantPolicy:
    """``predict`` of a random or a zero-action policy, for :func:`evaluate_policy_with_cost`."""

    def __init__(self, env: VecEnv, kind: str, seed: int):
        self.action_space = env.action_space
        self.action_space.seed(seed)
        self.kind = kind
        self.n_envs = env.num_envs

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False) -> Any:
        if self.kind == "random":
            actions = np.stack([self.action_space.sample() for _ in range(self.n_envs)])
        else:
            actions = np.zeros((self.n_envs, *self.action_space.shape), dtype=self.action_space.dtype)
        return actions, None


def reference(args: argparse.Namespace) -> dict[str, Any]:
    """Random-policy and zero-action return and cost, with the cost-aware evaluation."""
    results: dict[str, Any] = {"env_id": args.env, "cost_limit": COST_LIMIT}
    for kind in ("random", "zero"):
        env = make_vec_env(args.env, n_envs=1, seed=EVAL_SEED)
        returns, lengths, costs = evaluate_policy_with_cost(
            _ConstantPolicy(env, kind, args.seed), env, n_eval_episodes=args.eval_episodes, return_episode_rewards=True
        )
        env.close()
        results[kind] = {
            "episodes": args.eval_episodes,
            "mean_return": float(np.mean(returns)),
            "std_return": float(np.std(returns)),
            "mean_cost": float(np.mean(costs)),
            "std_cost": float(np.std(costs)),
            "returns": [float(r) for r in returns],
            "costs": [float(c) for c in costs],
        }
    results["pass_threshold_return"] = max(results["random"]["mean_return"], results["zero"]["mean_return"]) + 2
    results["environment"] = environment_info()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "reference.json", results)
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env", default=ENV_ID, help="the env id (the Safety-Gymnasium suite runs these baselines on others)")
    parser.add_argument("--total-steps", type=int, default=1_000_000)
    parser.add_argument("--out", default=DEFAULT_OUT)
    parser.add_argument("--checkpoint-every", type=int, default=20_000, help="env steps between checkpoints")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument(
        "--n-steps",
        type=int,
        default=None,
        help="override the rollout length (the navigation suite's 100k-step runs, smoke tests)",
    )
    parser.add_argument(
        "--variant",
        action="extend",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="override an argument of --algo's ALGOS entry (repeatable; a dict value replaces the whole entry); the run "
        "goes to <out>/ablations/<label>/, the label made from the overrides",
    )
    parser.add_argument("--reference", action="store_true", help="measure the random policy and the zero action")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    if args.reference:
        result = reference(args)
        print(json.dumps({k: result[k] for k in ("random", "zero", "pass_threshold_return")}, indent=2))
        return
    if args.algo is None:
        parser.error("--algo is required unless --reference is given")
    summary = train(args)
    brief = {k: summary[k] for k in ("algo", "seed", "total_steps", "wall_time_s", "env_steps_per_s", "training", "safety")}
    brief["final_evaluation"] = {k: summary["final_evaluation"][k] for k in ("mean_return", "mean_cost", "episodes")}
    print(json.dumps(brief, indent=2))


if __name__ == "__main__":
    main()
