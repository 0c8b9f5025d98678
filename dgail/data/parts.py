"""A recording in progress, on disk: the crash-safe, resumable parts of a demonstration file.

Completed batches of episodes go to `<out>.parts/` (one .npz per batch, each written atomically;
camera frames beside it, one .npy per camera), so a Ctrl-C or SIGKILL loses at most the batch in
flight, and a recording opened again with `resume=True` continues from the parts. A manifest of
the recording's settings guards the resume (other settings are refused). The final file is
assembled from the parts (`write_demos`: a temp file renamed over `out`) by the recorder, which
then removes the parts: `dgail demos record` (dgail.recording.experts) and `dgail demos teleop`
(dgail.teleop.recording) both write this way.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from dgail.errors import DgailError

IMAGE_PREFIX = "image."
"""A batch's key for one camera's frames: image.<camera>."""
KEYS = ("observation", "achieved_goal", "desired_goal", "action", "env_reward", "is_success",
        "seed")
"""The per-episode arrays of a batch, as `write_demos` takes them."""


def parts_dir(out: Path) -> Path:
    return out.with_name(out.name + ".parts")


def open_parts(parts: Path, manifest: dict, resume: bool, force: bool) -> list[dict]:
    """The batches kept so far in `parts` (a fresh, empty directory unless `resume`): refused
    when an interrupted recording is there and neither `resume` nor `force` is given, when there
    is nothing to resume, or when `manifest` differs from the one it was started with."""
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


def save_part(parts: Path, index: int, batch: dict) -> None:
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


class PartEpisodes:
    """Episode i of a list of per-batch arrays, without concatenating them in memory (the first
    `n` episodes; a camera's frames as `write_demos` takes them)."""

    def __init__(self, arrays: list, n: int):
        self.index = [(a, j) for a in arrays for j in range(len(a))][:n]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> np.ndarray:
        array, j = self.index[i]
        return np.asarray(array[j])


def mean_steps_to_success(is_success: np.ndarray) -> float:
    """The file attribute mean_steps_to_success: the mean 1-based step of the first success over
    the episodes that ever succeed (NaN: none)."""
    hits = np.asarray(is_success) > 0.5
    ever = hits.any(axis=1)
    return float((np.argmax(hits, axis=1) + 1)[ever].mean()) if ever.any() else float("nan")
