"""Record expert demonstrations, crash-safe and resumable.

Completed batches of episodes go to `<out>.parts/` (one .npz per batch, each written atomically),
so a Ctrl-C or SIGKILL loses at most the batch in flight; `resume=True` continues from the parts.
The final file is assembled from the parts into a temp file and renamed over `out`: an existing
output is never touched before a complete new one exists (and only with `force`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from dgail import __version__
from dgail.data.hdf5 import write_demos
from dgail.envs import VecEnv, env_id, rollout, task_seeds
from dgail.errors import DgailError
from dgail.checkpoints import load_expert

KEYS = ("observation", "achieved_goal", "desired_goal", "action", "env_reward", "is_success", "seed")


@dataclass(frozen=True)
class RecordConfig:
    task: str = "push"
    n: int = 1000
    """Episodes to keep."""
    expert: str = "builtin"
    seed: int = 0
    noise: float = 0.0
    """Gaussian exploration noise on the expert's actions (std as a fraction of the bound)."""
    only_success: bool = False
    """Keep only successful episodes (off: the paper keeps failures and reports the rate)."""
    n_envs: int = 20
    workers: int = 2


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def record_demos(config: RecordConfig, out: str | Path, force: bool = False, resume: bool = False,
                 on_batch: Callable[[int, int, int], None] = lambda kept, tried, ok: None) -> Path:
    """Record `config.n` episodes into the HDF5 file `out`; returns its path.

    on_batch(kept, attempted, successful) is called after each batch (for progress)."""
    out = Path(out)
    env_id(config.task)
    if config.n <= 0:
        raise DgailError(f"--n must be positive, not {config.n}")
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to overwrite it")
    policy = load_expert(config.task, config.expert)
    manifest = {"config": {k: v for k, v in asdict(config).items() if k not in ("n", "workers")},
                "expert_sha256": sha256(policy.path)}
    parts = parts_dir(out)
    batches = _open_parts(parts, manifest, resume, force)
    kept = sum(len(b["seed"]) for b in batches)
    attempted = sum(int(b["attempted"]) for b in batches)
    successes = sum(int(b["successes"]) for b in batches)
    rng = np.random.default_rng([config.seed, attempted])
    act = policy  # deterministic: runs inside the env workers
    if config.noise > 0:
        def act(obs, goal):
            a = policy.act(obs, goal)
            return np.clip(a + config.noise * rng.standard_normal(a.shape), -1, 1).astype(np.float32)
    on_batch(kept, attempted, successes)
    if kept < config.n:
        with VecEnv(config.task, config.n_envs, workers=config.workers) as venv:
            while kept < config.n:
                seeds = task_seeds("record", config.seed, config.n_envs, start=attempted)
                episodes = rollout(venv, act, seeds)
                final = episodes["is_success"][:, -1] > 0.5
                keep = final if config.only_success else np.ones(len(seeds), bool)
                batch = {k: episodes[k][keep] for k in KEYS}
                batch["attempted"] = np.asarray(len(seeds))
                batch["successes"] = np.asarray(int(final.sum()))
                _save_part(parts, len(batches), batch)
                batches.append(batch)
                kept += int(keep.sum())
                attempted += len(seeds)
                successes += int(final.sum())
                on_batch(kept, attempted, successes)
                if config.only_success and attempted >= 20 * config.n and kept < config.n:
                    raise DgailError(f"only {kept} successful episodes in {attempted} attempts; "
                                     f"the expert rarely succeeds on {config.task!r}")
    episodes = {k: np.concatenate([b[k] for b in batches])[: config.n] for k in KEYS}
    attrs = {
        "task": config.task, "env_id": env_id(config.task), "env_kwargs": {},
        "expert": {"name": config.expert, "path": str(policy.path),
                   "measured": policy.meta.get("measured", {}).get("heldout", {}).get("success_rate")},
        "expert_sha256": manifest["expert_sha256"], "record_seed": config.seed,
        "exploration_noise": config.noise, "only_success": config.only_success,
        "attempted_episodes": attempted,
        "expert_success_rate": successes / attempted if attempted else 0.0,
        "dgail_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_demos(out, episodes, attrs)
    shutil.rmtree(parts)
    return out


def _open_parts(parts: Path, manifest: dict, resume: bool, force: bool) -> list[dict]:
    if parts.exists() and not resume:
        if not force:
            raise DgailError(f"{parts}: an interrupted recording is here; pass --resume to finish "
                             f"it, or --force to discard it")
        shutil.rmtree(parts)
    if not parts.exists():
        if resume:
            raise DgailError(f"{parts}: nothing to resume")
        parts.mkdir(parents=True)
        (parts / "manifest.json").write_text(json.dumps(manifest, indent=2))
        return []
    saved = json.loads((parts / "manifest.json").read_text())
    if saved != manifest:
        raise DgailError(f"{parts}: was recorded with other settings ({saved['config']}); "
                         f"use the same options or --force to start over")
    batches = []
    for path in sorted(parts.glob("batch_*.npz")):
        if ".tmp" in path.name:
            continue
        with np.load(path, allow_pickle=False) as data:
            batches.append({k: data[k] for k in data.files})
    return batches


def _save_part(parts: Path, index: int, batch: dict) -> None:
    tmp = parts / f"batch_{index:06d}.tmp.npz"
    np.savez(tmp, **batch)
    os.replace(tmp, parts / f"batch_{index:06d}.npz")
