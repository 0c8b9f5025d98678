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

from dgail.versions import __version__
from dgail.data.hdf5 import write_demos
from dgail.envs import VecEnv, env_id, rollout, task_seeds
from dgail.errors import DgailError
from dgail.checkpoints import load_expert

IMAGE_PREFIX = "image."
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
    cameras: tuple[str, ...] = ()
    """Cameras to render frames from ('default' = the env's viewer; a model camera name); none:
    a state-only recording (the default, as fast as ever)."""
    image_size: tuple[int, int] = (128, 128)
    """Frame height, width in pixels."""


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
    policy = keyboard = None
    if config.expert == "keyboard":  # the scripted keyboard-style demonstrator
        from dgail.teleop import keyboard as keyboard_module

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
    batches = _open_parts(parts, manifest, resume, force)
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
                _save_part(parts, len(batches), batch)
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
    images = {camera: _Episodes([b[IMAGE_PREFIX + camera] for b in batches], config.n)
              for camera in config.cameras}
    attrs = {
        "task": config.task, "env_id": env_id(config.task), "env_kwargs": {},
        "expert": _expert_attrs(config, policy, keyboard, expert_file),
        "expert_sha256": manifest["expert_sha256"], "record_seed": config.seed,
        "exploration_noise": config.noise, "only_success": config.only_success,
        "attempted_episodes": attempted,
        "expert_success_rate": successes / attempted if attempted else 0.0,
        "mean_steps_to_success": _mean_steps_to_success(episodes["is_success"]),
        "dgail_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    write_demos(out, episodes, attrs, images=images)
    shutil.rmtree(parts)
    return out


def _expert_attrs(config: RecordConfig, policy, keyboard, expert_file: Path) -> dict:
    if keyboard is not None:
        from dgail.teleop import controls

        return {"name": "keyboard", "kind": "scripted keyboard-style demonstrator "
                "(dgail.teleop.keyboard: one axis at a time, the gripper as a toggle)",
                "path": str(expert_file), "step": controls.STEP,
                "reaction_steps": list(keyboard.REACTION_STEPS)}
    return {"name": config.expert, "path": str(policy.path),
            "measured": policy.meta.get("measured", {}).get("heldout", {}).get("success_rate")}


def _mean_steps_to_success(is_success: np.ndarray) -> float:
    """Mean 1-based step of the first success over the episodes that ever succeed (NaN: none)."""
    hits = np.asarray(is_success) > 0.5
    ever = hits.any(axis=1)
    return float((np.argmax(hits, axis=1) + 1)[ever].mean()) if ever.any() else float("nan")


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
            batch = {k: data[k] for k in data.files}
        for frames in sorted(parts.glob(f"{path.stem}.{IMAGE_PREFIX}*.npy")):
            # frames stay on disk (memory-mapped) until written into the final file
            batch[frames.stem.split(".", 1)[1]] = np.load(frames, mmap_mode="r")
        batches.append(batch)
    return batches


def _save_part(parts: Path, index: int, batch: dict) -> None:
    """A batch of episodes: states in batch_<i>.npz, each camera's frames in their own
    batch_<i>.image.<camera>.npy (written first: the .npz marks the batch complete)."""
    name = f"batch_{index:06d}"
    for key, value in batch.items():
        if key.startswith(IMAGE_PREFIX):
            tmp = parts / f"{name}.{key}.tmp.npy"
            np.save(tmp, value)
            os.replace(tmp, parts / f"{name}.{key}.npy")
    tmp = parts / f"{name}.tmp.npz"
    np.savez(tmp, **{k: v for k, v in batch.items() if not k.startswith(IMAGE_PREFIX)})
    os.replace(tmp, parts / f"{name}.npz")


class _Episodes:
    """Episode i of a list of per-batch arrays, without concatenating them in memory."""

    def __init__(self, arrays: list, n: int):
        self.index = [(a, j) for a in arrays for j in range(len(a))][:n]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> np.ndarray:
        array, j = self.index[i]
        return np.asarray(array[j])


_RENDERER = None
"""The render env of this process (one per FramePool worker)."""


def _render_init(task, cameras, size):
    global _RENDERER
    from dgail.render import EpisodeRenderer

    _RENDERER = EpisodeRenderer(task, cameras, size)


def _render_one(seed, actions, observations):
    return _RENDERER.frames(seed, actions, observations)


class FramePool:
    """Camera frames of recorded episodes, replayed in `workers` processes (0: this one)."""

    def __init__(self, task: str, cameras, size, workers: int):
        self.cameras = list(cameras)
        self.pool = None
        if workers > 0:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(workers, mp.get_context("spawn"), _render_init,
                                            (task, self.cameras, tuple(size)))
        else:
            _render_init(task, self.cameras, tuple(size))

    def __call__(self, batch: dict) -> dict[str, np.ndarray]:
        args = list(zip(batch["seed"], batch["action"], batch["observation"]))
        if self.pool is None:
            episodes = [_render_one(*a) for a in args]
        else:
            episodes = list(self.pool.map(_render_one, *zip(*args)))
        return {c: np.stack([e[c] for e in episodes]) for c in self.cameras}

    def close(self) -> None:
        global _RENDERER
        if self.pool is not None:
            self.pool.shutdown()
        elif _RENDERER is not None:
            _RENDERER.close()
            _RENDERER = None
