"""Record an expert's demonstrations (`dgail demos record`), crash-safe and resumable.

The expert is a policy file (the builtin experts, a checkpoint, a run directory) or the scripted
keyboard demonstrator (dgail.teleop.keyboard), stepped through the vectorised envs; with cameras,
each batch's frames are rendered by replaying it (dgail.recording.cameras). Completed batches go
to `<out>.parts/` (dgail.data.parts: one .npz per batch, each written atomically), so a Ctrl-C
or SIGKILL loses at most the batch in flight; `resume=True` continues from the parts. The final
file is assembled from the parts into a temp file and renamed over `out`: an existing output is
never touched before a complete new one exists (and only with `force`).
"""

from __future__ import annotations

import hashlib
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from dgail.versions import __version__
from dgail.checkpoints import load_expert
from dgail.data.hdf5 import write_demos
from dgail.data.parts import (IMAGE_PREFIX, KEYS, PartEpisodes, mean_steps_to_success,
                              open_parts, parts_dir, save_part)
from dgail.envs import VecEnv, env_id, rollout, task_seeds
from dgail.errors import DgailError
from dgail.recording.cameras import FramePool
from dgail.teleop import controls, keyboard as keyboard_module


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
    cameras: tuple[str, ...] = ()
    """Cameras to render frames from ('default' = the env's viewer; a model camera name); none:
    a state-only recording (the default, as fast as ever)."""
    image_size: tuple[int, int] = (128, 128)
    """Frame height, width in pixels."""


def sha256(path: Path) -> str:
    """The file's SHA-256 (hex): an expert file's, recorded as expert_sha256 and in the cached
    demonstrations' names (dgail.methods.default_demos_path)."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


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
    policy = keyboard = None
    if config.expert == "keyboard":  # the scripted keyboard-style demonstrator
        keyboard, expert_file = keyboard_module, Path(keyboard_module.__file__)
    else:
        policy = load_expert(config.task, config.expert)
        expert_file = policy.path
    if config.cameras and min(config.image_size) < 1:
        raise DgailError(f"--image-size must be positive, not {config.image_size}")
    manifest = {"config": {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in asdict(config).items() if k not in ("n", "workers")},
                "expert_sha256": sha256(expert_file)}
    parts = parts_dir(out)
    batches = open_parts(parts, manifest, resume, force)
    kept = sum(len(b["seed"]) for b in batches)
    attempted = sum(int(b["attempted"]) for b in batches)
    successes = sum(int(b["successes"]) for b in batches)
    rng = np.random.default_rng([config.seed, attempted])
    if keyboard is not None:  # its reaction delays drawn from this recording's seed
        policy = keyboard.KeyboardDemonstrator(config.task, seed=config.seed + attempted)
    def noisy(obs, goal):
        a = policy.act(obs, goal)
        return np.clip(a + config.noise * rng.standard_normal(a.shape), -1, 1).astype(np.float32)

    # the deterministic expert runs inside the env workers
    act = noisy if config.noise > 0 else policy
    on_batch(kept, attempted, successes)
    renderer = FramePool(config.task, config.cameras, config.image_size, config.workers) \
        if config.cameras and kept < config.n else None
    if kept < config.n:
        with VecEnv(config.task, config.n_envs, workers=config.workers) as venv:
            while kept < config.n:
                seeds = task_seeds("record", config.seed, config.n_envs, start=attempted)
                episodes = rollout(venv, act, seeds)
                final = episodes["is_success"][:, -1] > 0.5
                keep = final if config.only_success else np.ones(len(seeds), bool)
                batch = {k: episodes[k][keep] for k in KEYS}
                if renderer is not None:  # replayed and checked against the recorded states
                    for camera, frames in renderer(batch).items():
                        batch[IMAGE_PREFIX + camera] = frames
                batch["attempted"] = np.asarray(len(seeds))
                batch["successes"] = np.asarray(int(final.sum()))
                save_part(parts, len(batches), batch)
                batches.append(batch)
                kept += int(keep.sum())
                attempted += len(seeds)
                successes += int(final.sum())
                on_batch(kept, attempted, successes)
                if config.only_success and attempted >= 20 * config.n and kept < config.n:
                    raise DgailError(f"only {kept} successful episodes in {attempted} attempts; "
                                     f"the expert rarely succeeds on {config.task!r}")
    if renderer is not None:
        renderer.close()
    episodes = {k: np.concatenate([b[k] for b in batches])[: config.n] for k in KEYS}
    images = {camera: PartEpisodes([b[IMAGE_PREFIX + camera] for b in batches], config.n)
              for camera in config.cameras}
    attrs = {
        "task": config.task, "env_id": env_id(config.task), "env_kwargs": {},
        "expert": _expert_attrs(config, policy, keyboard, expert_file),
        "expert_sha256": manifest["expert_sha256"], "record_seed": config.seed,
        "exploration_noise": config.noise, "only_success": config.only_success,
        "attempted_episodes": attempted,
        "expert_success_rate": successes / attempted if attempted else 0.0,
        "mean_steps_to_success": mean_steps_to_success(episodes["is_success"]),
        "dgail_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_demos(out, episodes, attrs, images=images)
    shutil.rmtree(parts)
    return out


def _expert_attrs(config: RecordConfig, policy, keyboard, expert_file: Path) -> dict:
    if keyboard is not None:
        return {"name": "keyboard", "kind": "scripted keyboard-style demonstrator "
                "(dgail.teleop.keyboard: one axis at a time, the gripper as a toggle)",
                "path": str(expert_file), "step": controls.STEP,
                "reaction_steps": list(keyboard.REACTION_STEPS)}
    return {"name": config.expert, "path": str(policy.path),
            "measured": policy.meta.get("measured", {}).get("heldout", {}).get("success_rate")}
