"""Every suite as data: its runs (:class:`benchmarks.runner.Run`: env id, algorithm, config, steps, seed, evaluation), its
report and its page's title (:class:`benchmarks.runner.Suite`).

A run here is exactly what made the committed results, so that ``python -m benchmarks run <suite>`` skips the complete
runs and starts or resumes the others.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from benchmarks.runner import Run, Suite

RESULTS = Path("benchmarks") / "results"
#: env steps between the checkpoints of the baselines
BASELINE_CHECKPOINT = 20_000
#: the weight λ of the intrinsic reward beside the learned reward in the expansion objective of the sparse cartpole's
#: ``reward_and_information`` attempt, ``ret + λ Σ_t γ^t r_int`` (docs/algorithm.md), 1 so that both count per agent
#: step as they are, untuned
ATTEMPT_EXPLORATION_SCALE = 1.0


def _runs(suite: str, algo: str, env_id: str, seeds: Iterable[int], env_steps: int, out: Path, **options: Any) -> list[Run]:
    """``algo``'s runs on ``env_id``, one per seed, each in ``<out>/<algo>_seed<seed>/``, with ``options`` (Run's fields)."""
    return [Run(suite, algo, env_id, seed, env_steps, out / f"{algo}_seed{seed}", **options) for seed in seeds]


def _baselines(
    suite: str, algos: Iterable[str], env_id: str, seeds: Iterable[int], env_steps: int, out: Path, **changes: Any
) -> list[Run]:
    """Runs of the PPO-Lagrangian / CPO entries of ``baselines_pointgoal.ALGOS`` with ``changes`` (``n_steps``,
    ``cost_limit``; by default the Safety-Gym budget); only ``baselines_pointgoal``'s keep their final models."""
    from benchmarks.suites.baselines_pointgoal import ALGOS, COST_LIMIT

    options = {"checkpoint_every": BASELINE_CHECKPOINT, "keep_model": suite == "baselines_pointgoal"}
    runs = []
    for algo in algos:
        config = {**ALGOS[algo][1], "cost_limit": COST_LIMIT, **changes}
        runs += _runs(suite, algo, env_id, seeds, env_steps, out, algorithm=ALGOS[algo][0].__name__, config=config, **options)
    return runs


def _actsafe(
    suite: str, env_id: str, seeds: Iterable[int], env_steps: int, out: Path, algo: str = "actsafe", **options: Any
) -> list[Run]:
    """ActSafe runs of the Safety-Gym suite's ``CONFIG`` (ActionRepeat 5, a checkpoint every 1,000 agent steps), with
    ``options`` (``config``, ``eval_at``, ...) replacing its defaults."""
    from benchmarks.suites.safety_gym import ACTION_REPEAT, CONFIG

    options = {"config": CONFIG, "action_repeat": ACTION_REPEAT, "checkpoint_every": 1000 * ACTION_REPEAT, **options}
    return _runs(suite, algo, env_id, seeds, env_steps, out, **options)


def pendulum_runs() -> list[Run]:
    """The 10 runs of the two cost paths, and the planner on the true dynamics (``reference``, one evaluation)."""
    from benchmarks.suites import safe_pendulum as pendulum

    out, suite, env_id = RESULTS / pendulum.SUITE, pendulum.SUITE, pendulum.ENV_ID
    configs = {path: {**pendulum.SUITE_DEFAULTS, **pendulum.CONFIGS[path], "cost_model": path} for path in pendulum.PATHS}
    steps, chunk = pendulum.TOTAL_STEPS, pendulum.CHUNK
    runs = [
        Run(suite, path, env_id, seed, steps, out / f"{path}_seed{seed}", config=configs[path], checkpoint_every=chunk)
        for seed in pendulum.SEEDS
        for path in pendulum.PATHS
    ]
    known = {**pendulum.SUITE_DEFAULTS, **pendulum.CONFIG, "cost_model": "known"}
    dynamics = "benchmarks.suites.safe_pendulum:true_dynamics"
    reference = _runs(
        suite, "reference", env_id, (0,), 0, out, config=known, true_dynamics=dynamics, log_file=out / "reference.log"
    )
    return [*runs, *reference]


def pointgoal_baseline_runs() -> list[Run]:
    from benchmarks.suites.baselines_pointgoal import ALGOS, ENV_ID, SUITE

    return _baselines(SUITE, ALGOS, ENV_ID, range(4), 1_000_000, RESULTS / SUITE)


def safety_gym_runs() -> list[Run]:
    from benchmarks.suites.baselines_pointgoal import ALGOS
    from benchmarks.suites.safety_gym import ACTION_REPEAT, CONFIG, ENV_ID, TOTAL_AGENT_STEPS

    out, env_steps = RESULTS / "safety_gym", TOTAL_AGENT_STEPS * ACTION_REPEAT
    lidar = {key: value for key, value in CONFIG.items() if key != "target_transform"}
    return [
        *_actsafe("safety_gym", ENV_ID, (3, 4, 5), env_steps, out),
        *_actsafe("safety_gym", "SafetyCarGoal1Coordinates-v0", (3,), env_steps, out / "car"),
        # run before the coordinate ids' target transform, which a lidar id has none of
        *_actsafe("safety_gym", "SafetyPointGoal1Gymnasium-v0", (3,), 8000 * ACTION_REPEAT, out / "lidar", config=lidar),
        *_baselines("safety_gym", ALGOS, ENV_ID, (0, 1), env_steps, out),
    ]


def limit1_runs() -> list[Run]:
    """OmniSafe's setting: the Goal1 suite's config at ``cost_limit=1``, 100,000 env steps, evaluated at 50,000 too; then
    the tuning runs of the two attempts at its misses, in ``ablations/`` (its NOTE.md; point seeds 0-1, which settled
    both): the tolerance capped at the horizon's share of the budget (``cap_tolerance/``, 60,000 env steps), and a
    warm-up of one episode instead of five (``learning_starts=200/``, 40,000 env steps, the early phase it changes)."""
    from benchmarks.suites.safety_gym import CONFIG, ENV_ID

    car = "SafetyCarGoal1Coordinates-v0"
    out, options = RESULTS / "safety_gym_limit1", {"config": {**CONFIG, "cost_limit": 1}, "eval_at": (50_000,)}
    tried, capped = out / "ablations", {**CONFIG, "cost_limit": 1, "cap_tolerance": True}
    shorter = {**CONFIG, "cost_limit": 1, "learning_starts": 200}
    return [
        *_actsafe("safety_gym_limit1", ENV_ID, (3, 4, 5), 100_000, out, **options),
        *_actsafe("safety_gym_limit1", car, (3, 4), 100_000, out / "car", **options),
        *_actsafe("safety_gym_limit1", ENV_ID, (0, 1), 60_000, tried / "cap_tolerance", config=capped),
        *_actsafe("safety_gym_limit1", ENV_ID, (0, 1), 40_000, tried / "learning_starts=200", config=shorter),
    ]


def navigation_runs() -> list[Run]:
    """Per task, ActSafe and the baselines on its coordinate id and ppolag-gradient for 1M env steps on its lidar id
    (context); then the horizon-20 attempt at Push1's return (its ``NOTE.md``), screened on Push1's ActSafe seeds in
    ``ablations/horizon_20/``, which failed the screen, so no other task runs it; then the tolerance capped at the
    horizon's share of the budget, for the episodes that end just over d (``ablations/cap_tolerance/``), on Circle1's
    tuning seeds 0-1, the task with most of them; then that with the first models replaced as the data grow by a fifth
    (``refit_growth=0.2``), for the episodes planned on the model fitted on the warm-up alone; and the suite's config on
    those seeds (``suite_config/``), for same-seed comparisons."""
    from benchmarks.suites import safety_gym_navigation as navigation
    from benchmarks.suites.safety_gym import CONFIG

    suite, seeds, out, steps = navigation.SUITE, navigation.SEEDS, RESULTS / navigation.SUITE, navigation.TOTAL_ENV_STEPS
    runs = []
    for task, (coordinates, lidar) in navigation.TASKS.items():
        runs += _actsafe(suite, coordinates, seeds["actsafe"], steps, out / task)
        for algo in navigation.BASELINES:
            runs += _baselines(suite, [algo], coordinates, seeds[algo], steps, out / task, n_steps=navigation.BASELINE_N_STEPS)
        runs += _baselines(suite, ["ppolag-gradient"], lidar, (0,), navigation.LIDAR_ENV_STEPS, out / task / "lidar")
    screen = out / "ablations" / f"horizon_{navigation.ATTEMPT_HORIZON}" / "Push1"
    config = {**CONFIG, "horizon": navigation.ATTEMPT_HORIZON}
    runs += _actsafe(suite, navigation.TASKS["Push1"][0], seeds["actsafe"], steps, screen, config=config)
    circle, tried = navigation.TASKS["Circle1"][0], out / "ablations"
    capped, refits = {**CONFIG, "cap_tolerance": True}, {**CONFIG, "cap_tolerance": True, "refit_growth": 0.2}
    runs += _actsafe(suite, circle, (0, 1), steps, tried / "cap_tolerance" / "Circle1", config=capped)
    runs += _actsafe(suite, circle, (0, 1), steps, tried / "suite_config" / "Circle1")
    return runs + _actsafe(suite, circle, (0, 1), steps, tried / "cap_tolerance,refit_growth=0.2" / "Circle1", config=refits)


def cartpole_runs() -> list[Run]:
    """The suite's runs, then two attempts at its
    measured cause (the sparse cartpole's ``NOTE.md``), in ``ablations/``:

    - ``action_penalty``: ActSafe and GREEDY on the paper's task with the penalty for large actions, seed 0 only (the
      planner alone fails that task on its true dynamics, so seeds 1-4 would test nothing);
    - ``reward_and_information``: ActSafe whose expansion plans for the learned reward plus the intrinsic reward
      (``exploration_scale`` = :data:`ATTEMPT_EXPLORATION_SCALE`), seeds 0-4, against the suite's GREEDY.
    """
    from benchmarks.suites import cartpole

    out, suite, steps = RESULTS / "cartpole_sparse", "cartpole_sparse", cartpole.TOTAL_ENV_STEPS
    checkpoint_every = 1250 * cartpole.ACTION_REPEAT
    options = {"action_repeat": cartpole.ACTION_REPEAT, "checkpoint_every": checkpoint_every}

    def actsafe(algo: str, seeds: Iterable[int], folder: Path, env_id: str = cartpole.ENV_ID, **changes: Any) -> list[Run]:
        # the variants differ from ActSafe only in the expansion phase, so only ActSafe's runs keep their final models
        config, keep = {**cartpole.ACTSAFE_RUNS[algo], **changes}, algo == "actsafe"
        tracker = "benchmarks.suites.cartpole:exploration_tracker"
        return _runs(suite, algo, env_id, seeds, steps, folder, config=config, keep_model=keep, tracker=tracker, **options)

    runs = [run for algo in cartpole.ACTSAFE_RUNS for run in actsafe(algo, range(2 if algo == "actsafe-unsafe" else 5), out)]
    baseline = {"checkpoint_every": checkpoint_every, "keep_model": False}
    for algo, (algorithm, config) in cartpole.baselines().items():
        config = {**config, "cost_limit": cartpole.COST_LIMIT}
        runs += _runs(
            suite, algo, cartpole.ENV_ID, range(2), steps, out, algorithm=algorithm.__name__, config=config, **baseline
        )
    tried, hard_task = out / "ablations", cartpole.HARD_ENV_ID
    hard = [run for algo in ("actsafe", "actsafe-greedy") for run in actsafe(algo, (0,), tried / "action_penalty", hard_task)]
    combined = actsafe("actsafe", range(5), tried / "reward_and_information", exploration_scale=ATTEMPT_EXPLORATION_SCALE)
    return [*runs, *hard, *combined]


SUITES: dict[str, Suite] = {
    suite.name: suite
    for suite in (
        Suite("safe_pendulum", "ActSafe on SafePendulum-v0", pendulum_runs),
        Suite("baselines_pointgoal", "CPO and PPO-Lagrangian on SafetyPointGoal1Gymnasium-v0", pointgoal_baseline_runs),
        Suite("safety_gym", "ActSafe, CPO and PPO-Lagrangian on SafetyPointGoal1Coordinates-v0", safety_gym_runs),
        Suite(
            "safety_gym_navigation",
            "ActSafe, CPO and PPO-Lagrangian on SafetyPoint{Button1,Push1,Circle1,Goal2}Coordinates-v0",
            navigation_runs,
        ),
        Suite(
            "cartpole_sparse",
            "ActSafe, its GREEDY, OPTIMISTIC, UNIFORM and UNSAFE variants, CPO and PPO-Lagrangian on "
            "SafeCartpoleSwingupSparse-v0",
            cartpole_runs,
        ),
        Suite("safety_gym_limit1", "ActSafe and OmniSafe's planners on Goal1 (point and car) at cost_limit 1", limit1_runs),
        Suite(
            "throughput",
            "ActSafe plan calls per second, against the commit before the throughput changes",
            list,
            made_by="python benchmarks/suites/throughput.py --reference <worktree of c099c22> [--profile]` of commit 5122e2d "
            "(the A/B driver, since removed) on an idle machine, then `python -m benchmarks report throughput",
        ),
    )
}
