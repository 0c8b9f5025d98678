"""Success of one saved policy under different input clips (inference only), on the same
held-out tasks: does the normaliser's clip hide states the policy needs to see?

    python experiments/input-clip/clip_probe.py POLICY EPISODES [CLIP ...]
        (CLIP 0: the clip it was saved with), e.g.
    python experiments/input-clip/clip_probe.py \
        dgail/builtin/expert-pick-and-place.safetensors 500 0 5 10

Tasks: `--seed 1` held-out seeds (the validation tasks of docs/RESULTS.md, disjoint from the
seed-0 test tasks that `dgail eval` uses by default).
"""
import sys

import numpy as np

from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
from dgail.envs import VecEnv, rollout_tasks, task_seeds


def main(path: str, episodes: int, clips: list[float]) -> None:
    seeds = task_seeds("heldout", 1, episodes)
    for clip in clips or [0.0]:
        policy = PolicyCheckpoint(resolve_policy_path(path))
        if clip > 0:
            policy.obs_norm.clip = policy.goal_norm.clip = clip
        n_envs = min(20, episodes)
        with VecEnv(policy.spec.task, n_envs, workers=1) as venv:
            out = rollout_tasks(venv, policy, seeds, keys=("observation", "is_success"))
        final = out["is_success"][:, -1]
        obs = out["observation"].reshape(-1, policy.spec.obs_dim)
        clipped = (np.abs(policy.obs_norm.normalize(obs)) >= policy.obs_norm.clip - 1e-6).any(1)
        print(f"clip {policy.obs_norm.clip:g}: success {100 * final.mean():.1f} % of {len(final)}"
              f"  observations with a clipped entry {100 * clipped.mean():.2f} %")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), [float(c) for c in sys.argv[3:]])
