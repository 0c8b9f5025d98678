"""The DDPG+HER expert: training (the ddpg-her method) and evaluation; its shipped weights and
loading live in dgail.checkpoints (dgail.recording records with them and needs no trainer)."""

from __future__ import annotations

from pathlib import Path

from dgail.algos.ddpg_her import DDPGHER, HERConfig
from dgail.envs import env_id
from dgail.evaluation import evaluate_checkpoint
from dgail.loop import Callbacks, launch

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
