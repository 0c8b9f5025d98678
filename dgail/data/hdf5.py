"""Demonstration files in HDF5 (format_version 1; the layout is documented in docs/datasets.md).

    /                 attrs: format_version, task, env_id, env_kwargs (JSON), episodes, steps,
                      success_rate, expert (JSON), expert_sha256, record_seed, exploration_noise,
                      only_success, attempted_episodes, dgail_version, created
    /data/demo_<i>/   observations (T+1, 25), achieved_goals (T+1, 3), desired_goals (T+1, 3),
                      actions (T, 4), rewards (T,), is_success (T,), eef_pos (T+1, 3)
                      attrs: seed, success, first_success_step (1-based; -1 if never), num_samples
    /data/demo_<i>/images/<camera>   (T+1, H, W, 3) uint8, frame t the scene at observation t;
                      only in camera recordings, listed by the file attribute cameras (JSON:
                      camera -> [H, W]); chunked one frame per chunk, gzip-compressed

Reading never fills in a missing key: a missing or malformed key is a DgailError that names the
file and the key.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dgail.errors import DgailError

FORMAT_VERSION = 1
# dataset name -> (per-step key in a rollout, has T+1 rows?, trailing shape from the task spec)
STEP_DATASETS = {
    "observations": ("observation", True, "obs"),
    "achieved_goals": ("achieved_goal", True, "goal"),
    "desired_goals": ("desired_goal", True, "goal"),
    "actions": ("action", False, "action"),
    "rewards": ("env_reward", False, None),
    "is_success": ("is_success", False, None),
    "eef_pos": (None, True, "eef"),
}
REQUIRED_FILE_ATTRS = ("format_version", "task", "env_id", "episodes", "steps")
REQUIRED_EPISODE_ATTRS = ("seed",)
SUCCESS_FROM_STEPS = "is_success"
"""The value of a read file's attrs["success_metadata"] when it held no success metadata (the
file's success_rate, or an episode's success or first_success_step): success is then the last
step's is_success."""


def _first_success(is_success: np.ndarray) -> int:
    """1-based step of an episode's first success, -1 if it never succeeds."""
    hits = np.flatnonzero(is_success > 0.5)
    return int(hits[0] + 1) if len(hits) else -1


@dataclass
class Demos:
    """Demonstrations as stacked arrays (Fetch episodes all have the same length T)."""

    path: Path
    attrs: dict[str, Any]
    observations: np.ndarray  # (N, T+1, obs)
    achieved_goals: np.ndarray  # (N, T+1, 3)
    desired_goals: np.ndarray  # (N, T+1, 3)
    actions: np.ndarray  # (N, T, act)
    rewards: np.ndarray  # (N, T)
    is_success: np.ndarray  # (N, T)
    eef_pos: np.ndarray  # (N, T+1, 3)
    seeds: np.ndarray  # (N,)
    success: np.ndarray = field(default=None)  # (N,) final-step success

    @property
    def task(self) -> str:
        return self.attrs["task"]

    @property
    def n_episodes(self) -> int:
        return len(self.actions)

    @property
    def success_rate(self) -> float:
        return float(self.attrs["success_rate"])

    @property
    def cameras(self) -> dict[str, tuple[int, int]]:
        """Camera -> (H, W) of the frames stored with the states (none: a state-only file);
        read them one episode at a time with dgail.data.load_frames(path, episode, camera)."""
        return {c: tuple(hw) for c, hw in (self.attrs.get("cameras") or {}).items()}

    def summary(self) -> dict[str, Any]:
        """What `dgail demos info` shows: size, success, action range and provenance."""
        first = np.array([_first_success(s) for s in self.is_success])
        expert = self.attrs.get("expert")
        return {
            "task": self.task, "env_id": self.attrs.get("env_id"),
            "episodes": self.n_episodes, "steps": int(self.actions.shape[0] * self.actions.shape[1]),
            "success_rate": self.success_rate,
            "mean_steps_to_success": float(first[first > 0].mean()) if (first > 0).any() else None,
            "action_min": self.actions.min(axis=(0, 1)).tolist(),
            "action_max": self.actions.max(axis=(0, 1)).tolist(),
            "expert": expert.get("name") if isinstance(expert, dict) else expert,
            "record_seed": self.attrs.get("record_seed"), "created": self.attrs.get("created"),
            "cameras": {c: list(hw) for c, hw in self.cameras.items()},
        }

    def episode_arrays(self) -> dict[str, np.ndarray]:
        """The keys a replay buffer stores (observation, achieved_goal, desired_goal, action)."""
        return {"observation": self.observations, "achieved_goal": self.achieved_goals,
                "desired_goal": self.desired_goals, "action": self.actions}


def episode_stats(is_success: np.ndarray) -> tuple[int, int]:
    """(final success 0/1, 1-based first success step or -1) of one episode's is_success."""
    hits = np.flatnonzero(np.asarray(is_success) > 0.5)
    return int(is_success[-1] > 0.5), int(hits[0] + 1) if len(hits) else -1


def write_demos(path: str | Path, episodes: dict[str, np.ndarray], file_attrs: dict[str, Any],
                images: dict[str, Any] | None = None,
                episode_attrs: list[dict[str, Any]] | None = None) -> Path:
    """Write a complete file atomically (temp file + rename; an interrupted write leaves nothing
    at `path`). `episodes` holds rollout arrays (observation, achieved_goal, desired_goal,
    action, env_reward, is_success, seed); `images` maps a camera to its frames, indexable by
    episode: images[camera][i] is (T+1, H, W, 3); `episode_attrs[i]`, extra attributes of
    episode i (e.g. its provenance)."""
    import h5py

    path = Path(path)
    images = images or {}
    n, horizon = episodes["action"].shape[:2]
    final = (episodes["is_success"][:, -1] > 0.5).astype(np.int64)
    attrs = {
        "format_version": FORMAT_VERSION, "episodes": n, "steps": n * horizon,
        "success_rate": float(final.mean()) if n else 0.0, **file_attrs,
    }
    if images:
        attrs["cameras"] = {c: list(np.asarray(frames[0]).shape[1:3]) for c, frames in
                            images.items()}
    tmp = path.with_name(path.name + ".tmp")
    try:
        _write(tmp, h5py, attrs, episodes, images, episode_attrs, n, horizon)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    return path


def _write(tmp, h5py, attrs, episodes, images, episode_attrs, n, horizon) -> None:
    with h5py.File(tmp, "w") as f:
        for key, value in attrs.items():
            f.attrs[key] = json.dumps(value) if isinstance(value, (dict, list)) else value
        data = f.create_group("data")
        for i in range(n):
            group = data.create_group(f"demo_{i}")
            for name, (key, _, _) in STEP_DATASETS.items():
                value = episodes["observation"][i, :, :3] if name == "eef_pos" else episodes[key][i]
                group.create_dataset(name, data=np.asarray(value, np.float32))
            success, first = episode_stats(episodes["is_success"][i])
            group.attrs["seed"] = int(episodes["seed"][i])
            group.attrs["success"] = success
            group.attrs["first_success_step"] = first
            group.attrs["num_samples"] = horizon
            for key, value in (episode_attrs[i] if episode_attrs else {}).items():
                group.attrs[key] = value
            for camera, frames in images.items():
                value = np.asarray(frames[i], np.uint8)
                group.create_dataset(f"images/{camera}", data=value,
                                     chunks=(1, *value.shape[1:]), compression="gzip",
                                     compression_opts=4)


def _attrs(obj) -> dict[str, Any]:
    out = {}
    for key, value in obj.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, str) and value[:1] in "{[":
            try:
                value = json.loads(value)
            except json.JSONDecodeError:
                pass
        out[key] = value
    return out


def open_h5(path: Path):
    import h5py

    if not path.exists():
        raise DgailError(f"{path}: file not found")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise DgailError(f"{path}: not a readable HDF5 file ({exc})") from None


def _episode_names(f, path: Path) -> list[str]:
    if "data" not in f:
        raise DgailError(f"{path}: missing group 'data'")
    names = [k for k in f["data"].keys() if k.startswith("demo_")]
    try:
        return sorted(names, key=lambda k: int(k.split("_", 1)[1]))
    except ValueError:
        raise DgailError(f"{path}: episode groups must be named data/demo_<i>") from None


def count_demos(path: str | Path) -> int:
    """Episodes an HDF5 demonstration file holds, from its episode groups (no data read)."""
    path = Path(path)
    with open_h5(path) as f:
        return len(_episode_names(f, path))


def read_demos(path: str | Path, task: str | None = None,
               max_episodes: int | None = None) -> Demos:
    """Load and check a demonstration file; `task` (if given) must match the file's task.
    With `max_episodes` only the first that many episodes are read (all if the file holds fewer)."""
    from dgail.envs import task_spec

    path = Path(path)
    with open_h5(path) as f:
        attrs = _attrs(f)
        for key in REQUIRED_FILE_ATTRS:
            if key not in attrs:
                raise DgailError(f"{path}: missing file attribute '{key}'")
        if attrs["format_version"] != FORMAT_VERSION:
            raise DgailError(f"{path}: format_version {attrs['format_version']}, expected "
                             f"{FORMAT_VERSION}")
        if task is not None and attrs["task"] != task:
            raise DgailError(f"{path}: demonstrations are for task {attrs['task']!r}, not {task!r}")
        spec = task_spec(attrs["task"]) if isinstance(attrs["task"], str) else None
        if spec is None:
            raise DgailError(f"{path}: attribute 'task' must be a string")
        dims = {"obs": spec.obs_dim, "goal": spec.goal_dim, "action": spec.action_dim, "eef": 3}
        names = _episode_names(f, path)
        if not names:
            raise DgailError(f"{path}: no episodes in 'data'")
        names = names[:max_episodes]
        arrays: dict[str, list] = {name: [] for name in STEP_DATASETS}
        seeds, success = [], []
        bare = False  # an episode without first_success_step
        horizon = None
        for name in names:
            group = f["data"][name]
            if "actions" not in group:
                raise DgailError(f"{path}: missing dataset 'data/{name}/actions'")
            horizon = group["actions"].shape[0] if horizon is None else horizon
            for ds, (_, plus_one, dim) in STEP_DATASETS.items():
                key = f"data/{name}/{ds}"
                if ds not in group:
                    raise DgailError(f"{path}: missing dataset '{key}'")
                value = group[ds][()]
                shape = (horizon + (1 if plus_one else 0),) + ((dims[dim],) if dim else ())
                if value.shape != shape:
                    raise DgailError(f"{path}: dataset '{key}' has shape {value.shape}, "
                                     f"expected {shape}")
                if not np.issubdtype(value.dtype, np.floating):
                    raise DgailError(f"{path}: dataset '{key}' has dtype {value.dtype}, "
                                     f"expected float")
                if not np.all(np.isfinite(value)):
                    raise DgailError(f"{path}: dataset '{key}' holds NaN or infinite values")
                arrays[ds].append(value.astype(np.float32))
            ep_attrs = _attrs(group)
            for key in REQUIRED_EPISODE_ATTRS:
                if key not in ep_attrs:
                    raise DgailError(f"{path}: missing attribute '{key}' of 'data/{name}'")
            seeds.append(int(ep_attrs["seed"]))
            success.append(int(ep_attrs["success"]) if "success" in ep_attrs else None)
            bare = bare or "first_success_step" not in ep_attrs
    stacked = {k: np.stack(v) for k, v in arrays.items()}
    if bare or "success_rate" not in attrs or None in success:  # judged from the steps themselves
        last = (stacked["is_success"][:, -1] > 0.5).astype(np.int64)
        success = [last[i] if s is None else s for i, s in enumerate(success)]
        attrs = {**attrs, "success_metadata": SUCCESS_FROM_STEPS}
        attrs.setdefault("success_rate", float(np.mean(success)))
    return Demos(path=path, attrs=attrs, seeds=np.asarray(seeds, np.int64),
                 success=np.asarray(success, np.int64), **stacked)


def read_frames(path: str | Path, episode: int, camera: str) -> np.ndarray:
    """Frames (T+1, H, W, 3) uint8 of episode `episode` from camera `camera` of an HDF5 file."""
    path = Path(path)
    with open_h5(path) as f:
        cameras = _attrs(f).get("cameras") or {}
        if camera not in cameras:
            raise DgailError(f"{path}: no frames of camera {camera!r} (cameras: "
                             f"{', '.join(cameras) or 'none, a state-only file'})")
        key = f"data/demo_{episode}/images/{camera}"
        if key not in f:
            raise DgailError(f"{path}: missing dataset '{key}'")
        return f[key][()]


def _image_problems(path: Path, f, cameras: dict, names: list[str]) -> list[str]:
    """Every camera dataset present with (T+1, H, W, 3) uint8 frames, T from the actions."""
    problems = []
    for name in names:
        frames_expected = f["data"][name]["actions"].shape[0] + 1
        for camera, (height, width) in cameras.items():
            key = f"data/{name}/images/{camera}"
            if key not in f:
                problems.append(f"{path}: missing dataset '{key}'")
                continue
            shape, expected = f[key].shape, (frames_expected, height, width, 3)
            if shape != expected:
                problems.append(f"{path}: dataset '{key}' has shape {shape}, expected {expected}")
            if f[key].dtype != np.uint8:
                problems.append(f"{path}: dataset '{key}' has dtype {f[key].dtype}, "
                                f"expected uint8")
    return problems


def validate_demos(path: str | Path) -> list[str]:
    """Every problem found in a file (empty list: valid). Loads it fully, then cross-checks."""
    path = Path(path)
    try:
        demos = read_demos(path)
    except DgailError as exc:
        return [str(exc)]
    problems = []
    if demos.attrs.get("success_metadata") == SUCCESS_FROM_STEPS:
        problems.append(f"{path}: no success metadata (the file's 'success_rate', or an "
                        f"episode's 'success' or 'first_success_step' attribute): reading takes "
                        f"it from the last step's is_success")
    final = (demos.is_success[:, -1] > 0.5).astype(np.int64)
    if not np.array_equal(final, demos.success):
        bad = int(np.flatnonzero(final != demos.success)[0])
        problems.append(f"{path}: attribute 'success' of 'data/demo_{bad}' disagrees with its "
                        f"is_success")
    rate = float(final.mean())
    if abs(rate - demos.success_rate) > 1e-9:
        problems.append(f"{path}: attribute 'success_rate' is {demos.success_rate}, but the "
                        f"episodes give {rate}")
    if int(demos.attrs["episodes"]) != demos.n_episodes:
        problems.append(f"{path}: attribute 'episodes' is {demos.attrs['episodes']}, file holds "
                        f"{demos.n_episodes}")
    if int(demos.attrs["steps"]) != demos.actions.shape[0] * demos.actions.shape[1]:
        problems.append(f"{path}: attribute 'steps' is {demos.attrs['steps']}, file holds "
                        f"{demos.actions.shape[0] * demos.actions.shape[1]}")
    if not np.allclose(demos.eef_pos, demos.observations[..., :3]):
        problems.append(f"{path}: 'eef_pos' differs from observations[..., :3]")
    if np.abs(demos.actions).max() > 1.0 + 1e-6:
        problems.append(f"{path}: 'actions' outside [-1, 1]")
    if demos.cameras:
        with open_h5(path) as f:
            problems += _image_problems(path, f, demos.cameras, _episode_names(f, path))
    return problems
