"""The DDPG+HER expert: training (the ddpg-her method), shipped weights, loading, evaluation."""

from __future__ import annotations

from pathlib import Path

from dgail.algos.ddpg_her import DDPGHER, HERConfig
from dgail.checkpoints import PolicyCheckpoint, builtin_policy, resolve_policy_path
from dgail.envs import env_id
from dgail.evaluation import evaluate_checkpoint
from dgail.training import Callbacks, launch

def builtin_path(task: str) -> Path:
    """The shipped expert for `task` (dgail/builtin/expert-<task>.safetensors)."""
    env_id(task)
    return builtin_policy(f"expert-{task}")


def load_expert(task: str, expert: str = "builtin") -> PolicyCheckpoint:
    """The builtin expert for `task`, or a checkpoint/run directory at path `expert`."""
    if expert == "builtin":
        return PolicyCheckpoint(builtin_path(task), task)
    return PolicyCheckpoint(resolve_policy_path(expert), task)


def train_expert(config: HERConfig, out: str | Path = "runs", run_dir: str | Path | None = None,
                 resume: str | Path | None = None, callbacks: Callbacks = Callbacks(),
                 command: str | None = None):
    """Train a DDPG+HER expert; returns (run directory, metrics rows)."""
    return launch(DDPGHER, config, "expert", out, run_dir, resume, callbacks, command)


def evaluate_expert(task: str, expert: str = "builtin", episodes: int = 1000, seed: int = 0,
                    n_envs: int = 20, workers: int | None = None) -> dict:
    """Success statistics on `episodes` held-out tasks (seeds never used in training)."""
    env_id(task)
    spec = f"builtin:expert-{task}" if expert == "builtin" else expert
    return evaluate_checkpoint(spec, episodes, seed, task=task, n_envs=n_envs, workers=workers)
