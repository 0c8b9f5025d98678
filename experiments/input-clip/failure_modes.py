"""Where a pick-and-place policy fails: final vs ever success, goals in the air vs on the table,
and per failed task how the block moved after its closest approach.

    python experiments/input-clip/failure_modes.py POLICY EPISODES
        (validation tasks: held-out seed 1)
"""
import sys

import numpy as np

from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
from dgail.envs import VecEnv, rollout_tasks, task_seeds


def main(path: str, episodes: int) -> None:
    policy = PolicyCheckpoint(resolve_policy_path(path))
    seeds = task_seeds("heldout", 1, episodes)
    n_envs = min(20, episodes)
    with VecEnv(policy.spec.task, n_envs, workers=1) as venv:
        ep = rollout_tasks(venv, policy, seeds, keys=("desired_goal", "achieved_goal",
                                                       "is_success"))
    final, ever = ep["is_success"][:, -1] > 0.5, ep["is_success"].max(1) > 0.5
    goal, block = ep["desired_goal"][:, 0], ep["achieved_goal"]
    table_z = block[:, 0, 2].mean()
    air = goal[:, 2] > table_z + 0.01
    print(f"final success {100 * final.mean():.1f} %, ever {100 * ever.mean():.1f} %; goals in "
          f"the air: {100 * air.mean():.0f} % (success {100 * final[air].mean():.1f} %), on the "
          f"table: success {100 * final[~air].mean():.1f} %")
    for i in np.where(~final)[0]:
        dist = np.linalg.norm(block[i, 1:] - ep["desired_goal"][i, 1:], axis=1)
        print(f"  seed {seeds[i]}: goal {goal[i, 2] - table_z:+.2f} m over the table, closest "
              f"{100 * dist.min():.1f} cm at step {dist.argmin() + 1}, final {100 * dist[-1]:.1f} cm,"
              f" block at {block[i, -1, 2] - table_z:+.2f} m")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
