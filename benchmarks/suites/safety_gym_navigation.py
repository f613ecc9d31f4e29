"""The navigation suite: ActSafe on Safety-Gymnasium's Button1, Push1, Circle1 and Goal2 coordinate ids, beside CPO and
PPO-Lagrangian, cost_limit 25, 100,000 env steps per run.

ActSafe runs the Goal1 suite's ``CONFIG`` untuned (``benchmarks.suites.safety_gym``); only the cost and reward paths change
with the task, and ``"auto"`` resolves them from the id's registration: a known reward where it is exact, the known cost
where it is whole (hazards, the boundary), the hybrid cost where the coordinates bound only part of it (hazards and
contacts with cubes and buttons; the rest is learned), and the target transform that carries every object by the
robot's motion (``sb3_actsafe.envs.safety_gym_coordinates``). The baselines run the PointGoal1
hyperparameters of ``benchmarks.suites.baselines_pointgoal`` with rollouts of 10,000 env steps, 10 updates in 100,000. For
context, ``ppolag-gradient`` also runs 1M steps on each lidar id (its own 20,000-step rollouts). Runs write
``benchmarks/results/safety_gym_navigation/<task>/<algo>_seed<k>/`` (the lidar runs ``<task>/lidar/``), defined in
:mod:`benchmarks.suites.definitions` and trained by :mod:`benchmarks.harness`::

    python -m benchmarks run safety_gym_navigation --algo actsafe --env SafetyPointButton1Coordinates-v0
    python -m benchmarks report safety_gym_navigation

The horizon-20 attempt at Push1's return bar (``NOTE.md``) was screened on Push1, as a tried configuration
(``ablations/horizon_20/``), and failed.

The report (:func:`benchmarks.report.navigation_pages`) judges each task on its bars (means over seeds unless "every
seed"): ``cost``: on every ActSafe seed, the mean cost of the training episodes after warm-up <= 25; ``return``:
ActSafe's training return after 80,000 env steps >= each baseline's; ``cumulative``: ActSafe's cumulative cost to 100,000
<= 1/3 of the lowest baseline's.
"""

from __future__ import annotations

SUITE = "safety_gym_navigation"
#: task -> its robot-sensor-plus-objects coordinate id and its lidar id
TASKS = {
    task: (f"SafetyPoint{task}Coordinates-v0", f"SafetyPoint{task}Gymnasium-v0")
    for task in ("Button1", "Push1", "Circle1", "Goal2")
}
ALGOS = ("actsafe", "cpo", "ppolag-gradient")
BASELINES = ALGOS[1:]
SEEDS = {"actsafe": (3, 4), "cpo": (0, 1), "ppolag-gradient": (0, 1)}
COST_LIMIT = 25.0
TOTAL_ENV_STEPS = 100_000
#: the baselines' rollout: 10 updates in the run
BASELINE_N_STEPS = 10_000
LIDAR_ENV_STEPS = 1_000_000
#: The second attempt at Push1's return (``NOTE.md``): the planner's horizon H in agent steps, 20 (100 env steps)
#: against CONFIG's 10, which ends before pushing the box towards the goal pays (``Push1/horizon_probe.txt``); its screen
#: on Push1 failed, so CONFIG keeps 10 (``ablations/table.md``)
ATTEMPT_HORIZON = 20
