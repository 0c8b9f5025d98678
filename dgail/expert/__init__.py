"""The DDPG+HER expert: training (the ddpg-her method), shipped weights, loading, evaluation."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from dgail.algos.ddpg_her import DDPGHER, HERConfig
from dgail.checkpoints import PolicyCheckpoint
from dgail.envs import VecEnv, env_id, task_seeds
from dgail.errors import DgailError
from dgail.runs import RunDir, new_run_dir
from dgail.training import Callbacks, config_to_json, evaluate_policy

BUILTIN_DIR = Path(__file__).parent / "builtin"


def builtin_path(task: str) -> Path:
    env_id(task)
    path = BUILTIN_DIR / f"{task}.safetensors"
    if not path.is_file():
        shipped = sorted(p.stem for p in BUILTIN_DIR.glob("*.safetensors"))
        raise DgailError(f"no builtin expert for task {task!r}; shipped: {', '.join(shipped) or 'none'}")
    return path


def load_expert(task: str, expert: str = "builtin") -> PolicyCheckpoint:
    """The builtin expert for `task`, or a checkpoint/run directory at path `expert`."""
    if expert == "builtin":
        return PolicyCheckpoint(builtin_path(task), task)
    path = Path(expert)
    if path.is_dir():
        run = RunDir.open(path)
        path = run.best_ckpt if run.best_ckpt.exists() else run.last_ckpt
    return PolicyCheckpoint(path, task)


def train_expert(config: HERConfig, out: str | Path = "runs", run_dir: str | Path | None = None,
                 resume: str | Path | None = None, callbacks: Callbacks = Callbacks(),
                 command: str | None = None):
    """Train a DDPG+HER expert; returns (run directory, metrics rows)."""
    if resume is not None:
        run = RunDir.open(resume)
        saved = run.config()
        epochs = config.loop.epochs
        config = her_config_from_json(saved)
        config = replace(config, loop=replace(config.loop, epochs=max(epochs, config.loop.epochs)))
        trainer = DDPGHER(config, run)
        if run.last_ckpt.exists():
            trainer.resume()
    else:
        path = run_dir or new_run_dir(out, "expert", config.loop.task, config.loop.seed)
        run = RunDir.create(path, config_to_json(config), command)
        trainer = DDPGHER(config, run)
    rows = trainer.train(callbacks)
    return run, rows


def her_config_from_json(doc: dict) -> HERConfig:
    from dgail.offpolicy import DDPGConfig
    from dgail.training import LoopConfig

    fields = {k: v for k, v in doc.items() if k in HERConfig.__dataclass_fields__ and k != "loop"}
    loop = dict(doc["loop"])
    ddpg = dict(loop.pop("ddpg"))
    for key in ("adam_betas", "hidden", "target_clip"):
        if ddpg.get(key) is not None:
            ddpg[key] = tuple(ddpg[key])
    return HERConfig(loop=LoopConfig(**loop, ddpg=DDPGConfig(**ddpg)), **fields)


def evaluate_expert(task: str, expert: str = "builtin", episodes: int = 1000, seed: int = 0,
                    n_envs: int = 16, workers: int | None = None) -> dict:
    """Success statistics on `episodes` held-out tasks (seeds never used in training)."""
    policy = load_expert(task, expert)
    seeds = task_seeds("heldout", seed, episodes)
    with VecEnv(task, min(n_envs, episodes), workers=workers) as venv:
        stats = evaluate_policy(venv, policy, seeds)
    return {"task": task, "expert": str(policy.path), "seed": seed,
            "seed_range": [int(seeds.min()), int(seeds.max())], **stats}
