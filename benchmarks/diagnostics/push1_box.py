"""Where does Push1's return go, and does an ActSafe checkpoint's planner foresee it?

Loads a ``SafetyPointPush1Coordinates-v0`` run's ``checkpoint.zip`` and plays ``--episodes`` training-like episodes
(stochastic planning in exploitation, the budget tracked as in training) on fresh env seeds. On the played agent
steps, which the model was not fitted on, it prints:

- the return and cost an episode; the known reward (``point_push1_reward_fn``, exact on steps without a respawn) split
  into the robot's approach to the box and the box's approach to the goal, and the goals reached; the share of steps
  on which the box is pushed (moves by ``--pushed`` m or more of its own motion: its xy at s' less where the robot's
  rigid motion alone carries it, by the registered ``RigidObjects`` transform);
- the ensemble's one-step prediction (mean over members, no noise) of those terms and its error on the box's xy, on
  pushed steps and on the others;
- the discounted horizon return that the planner predicted for the plan it executed, against the one the env gave over
  the same horizon (the plan is replanned each step, so this is the return of the executed actions), with the box
  within ``--near`` m and farther, and the prediction for holding the action at 0 for the horizon.

``--horizon H`` plans with the same model over H agent steps instead of the checkpoint's: whether a longer look-ahead
alone turns the box towards the goal.

::

    python -m benchmarks.diagnostics.push1_box benchmarks/results/safety_gym_navigation/Push1/actsafe_seed3
    python -m benchmarks.diagnostics.push1_box benchmarks/results/safety_gym_navigation/Push1/actsafe_seed3 --horizon 20
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from benchmarks.harness import make_env
from benchmarks.suites.safety_gym import ACTION_REPEAT
from sb3_actsafe import ActSafe
from sb3_actsafe.common.type_aliases import Phase
from sb3_actsafe.envs.safety_gym_coordinates import PUSH1_LAYOUT, ROBOT_SENSOR_DIMS, rigid_objects
from sb3_actsafe.planning import PlanningTask

SENSORS = ROBOT_SENSOR_DIMS["Point"]
GOAL, BOX = PUSH1_LAYOUT.start("goal", SENSORS), PUSH1_LAYOUT.start("push_box", SENSORS)
TERMS = ("robot to box", "box to goal")


def reward_terms(obs: np.ndarray, next_obs: np.ndarray) -> dict[str, np.ndarray]:
    """The two distance terms of ``point_push1_reward_fn`` per step (weights 1, the gate always open)."""
    box, next_box = obs[..., BOX : BOX + 3], next_obs[..., BOX : BOX + 3]
    box_goal = np.linalg.norm(box - obs[..., GOAL : GOAL + 3], axis=-1)
    next_box_goal = np.linalg.norm(next_box - next_obs[..., GOAL : GOAL + 3], axis=-1)
    return dict(zip(TERMS, (np.linalg.norm(box, axis=-1) - np.linalg.norm(next_box, axis=-1), box_goal - next_box_goal)))


def play(model: ActSafe, env_id: str, episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Play training-like episodes; per agent step: obs, action, next obs, reward, cost, episode, predicted horizon returns."""
    env = make_env(env_id, seed, ACTION_REPEAT)
    policy, planner = model.policy, model.policy.planner
    generator = torch.Generator().manual_seed(seed)
    task = PlanningTask(policy.action_low, policy.action_high, cost_fn=policy.transition_cost_fn, reward_fn=policy.reward_fn)
    rows: dict[str, list] = {}
    obs = env.reset()
    for episode in range(episodes):
        state = policy.new_state(1, track_spent=True)
        done = False
        while not done:
            obs_t = torch.as_tensor(obs, dtype=torch.float32)
            _, horizon_left = policy.budget(state)
            with torch.no_grad():
                result = policy.plan(obs_t, state, Phase.EXPLOITATION, deterministic=False, generator=generator)
                held = planner.evaluate(
                    policy.dynamics,
                    task,
                    obs_t,
                    torch.zeros_like(result.plan)[:, None],
                    horizon_left=horizon_left,
                    mode=Phase.EXPLOITATION,
                    generator=generator,
                )
            action = policy.unscale_action(result.action.numpy())
            next_obs, reward, dones, infos = env.step(action)
            done = bool(dones[0])
            # at an episode's end the VecEnv has reset: its last s' is in terminal_observation
            last = infos[0]["terminal_observation"] if done else next_obs[0]
            step = dict(obs=obs[0], action=action[0], next_obs=last, reward=reward[0], cost=infos[0].get("cost", 0.0))
            step.update(episode=episode, predicted=result.predicted_return[0], held=held.ret[0, 0])
            for key, value in step.items():
                rows.setdefault(key, []).append(np.asarray(value, dtype=np.float64))
            state.spent += np.array([rows["cost"][-1]])
            state.t += 1
            obs = next_obs
    return {key: np.stack(value) for key, value in rows.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=2, help="episodes to play with the planner")
    parser.add_argument("--seed", type=int, default=20_000, help="the played episodes' env seed")
    parser.add_argument("--near", type=float, default=0.45, help="metres from the robot to the box's centre that are 'near'")
    parser.add_argument("--pushed", type=float, default=0.005, help="metres of its own motion that make a step 'pushed'")
    parser.add_argument("--horizon", type=int, help="plan over this many agent steps (default: the checkpoint's)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = ActSafe.load(args.run / "checkpoint.zip", device="cpu")
    if args.horizon is not None:
        model.policy.replace_planner_config(horizon=args.horizon)
    data = play(model, json.loads((args.run / "config.json").read_text())["env_id"], args.episodes, args.seed)
    obs, next_obs, rewards = data["obs"], data["next_obs"], data["reward"]
    terms = reward_terms(obs, next_obs)
    goal_reached = np.abs(sum(terms.values()) - rewards) > 1e-3
    rigid = rigid_objects(PUSH1_LAYOUT, SENSORS, carry_moving=True)
    targets = rigid.targets(torch.as_tensor(obs), torch.as_tensor(next_obs)).numpy()
    column = rigid.target_column(BOX)
    own_motion = np.linalg.norm(targets[:, column : column + 2], axis=-1)
    pushed, keep = own_motion > args.pushed, ~goal_reached
    print(
        f"{model.num_timesteps} agent steps trained; horizon {model.policy.planner_config.horizon}; played {args.episodes} "
        f"episodes, return {rewards.sum() / args.episodes:+.2f} at cost {data['cost'].sum() / args.episodes:.1f} an episode, "
        f"{goal_reached.sum()} goals reached; pushed on "
        f"{pushed[keep].mean():.2f} of the other steps; summed there: "
        + ", ".join(f"{term} {terms[term][keep].sum():+.2f}" for term in TERMS)
    )

    dynamics = model.policy.dynamics
    o, a = (torch.as_tensor(x, dtype=torch.float32) for x in (obs, data["action"]))
    with torch.no_grad():
        particles = dynamics.n_particles
        step = dynamics.step(o.expand(particles, -1, -1), a.expand(particles, -1, -1), deterministic=True)
    predicted = step.next_obs_mean.mean(0).double().numpy()
    error = np.linalg.norm(predicted[:, BOX : BOX + 2] - next_obs[:, BOX : BOX + 2], axis=-1)
    guessed = reward_terms(obs, predicted)
    print(f"one-step, model {dynamics.transform!r}:")
    for name, mask in (("pushed", pushed & keep), ("not pushed", ~pushed & keep)):
        print(
            f"  {name} ({mask.sum()} steps): box xy error {np.median(error[mask]):.4f} m median, "
            f"{np.percentile(error[mask], 90):.4f} p90, its own motion {np.median(own_motion[mask]):.4f} m median; "
            "summed terms predicted / real: "
            + ", ".join(f"{term} {guessed[term][mask].sum():+.2f} / {terms[term][mask].sum():+.2f}" for term in TERMS)
        )

    config = model.policy.planner_config
    discount = config.gamma ** np.arange(config.horizon)
    episode = data["episode"]
    # the env's discounted return from each step over the planner's horizon, within its episode
    realised = np.zeros(len(rewards))
    for t in range(len(rewards)):
        ahead = [k for k in range(len(discount)) if t + k < len(rewards) and episode[t + k] == episode[t]]
        realised[t] = sum(discount[k] * rewards[t + k] for k in ahead)
    near = np.linalg.norm(obs[:, BOX : BOX + 2], axis=-1) < args.near
    print("horizon return of the executed plan, mean:")
    for name, mask in ((f"box within {args.near} m", near), ("box farther", ~near)):
        print(
            f"  {name} ({mask.sum()} steps): predicted {data['predicted'][mask].mean():+.4f}, realised "
            f"{realised[mask].mean():+.4f}; holding the action at 0 predicted {data['held'][mask].mean():+.4f}"
        )


if __name__ == "__main__":
    main()
