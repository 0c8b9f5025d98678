"""LeRobot datasets (v3.0 format): export through the official `lerobot` package, import anywhere.

Export (needs the optional extra `dgail[lerobot]`) writes one LeRobot frame per step t < T:
    observation.state (25), observation.goal (3), observation.achieved_goal (3),
    observation.eef_pos (3), action (4), next.reward (1), next.success (1), next.done (1),
    next.observation.state (25), next.observation.achieved_goal (3), next.observation.eef_pos (3),
    episode_seed (1, int64: the env reset seed, so the task can be replayed)
and, for a camera recording, observation.images.<camera> (H, W, 3): LeRobot video features,
encoded by lerobot's own writer, frame t the scene at observation t (the HDF5 file's last frame,
after the final action, has no LeRobot frame),
at fps 25 with a task string per episode, and `meta/dgail.json` with the source file's attributes
(task, env id, success rate, expert, ...). The `next.observation.*` features keep the state after
the last action, so an export -> import round trip is lossless.

Import reads the parquet files with pyarrow only, so `dgail train --demos DIR` and `dgail demos
info DIR` work without `lerobot` installed.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from dgail.data.hdf5 import Demos, episode_stats, read_demos, read_frames
from dgail.errors import DgailError
from dgail.video import FPS
META_FILE = "dgail.json"
IMAGE_KEY = "observation.images."
TASK_TEXT = {
    "push": "push the block to the goal",
    "pick-and-place": "pick up the block and place it at the goal",
    "reach": "move the gripper to the goal",
    "slide": "slide the puck to the goal",
}


def require_lerobot():
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as exc:
        raise DgailError(f"LeRobot export needs the optional extra: pip install 'dgail[lerobot]' "
                         f"({exc})") from None
    return LeRobotDataset


def check_export_target(out: Path, force: bool) -> None:
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to replace it")


def _features(obs_dim: int, goal_dim: int, act_dim: int) -> dict:
    def f(shape, dtype="float32"):
        return {"dtype": dtype, "shape": (shape,), "names": None}

    return {
        "observation.state": f(obs_dim), "observation.goal": f(goal_dim),
        "observation.achieved_goal": f(goal_dim), "observation.eef_pos": f(3),
        "action": f(act_dim), "next.reward": f(1), "next.success": f(1), "next.done": f(1),
        "next.observation.state": f(obs_dim), "next.observation.achieved_goal": f(goal_dim),
        "next.observation.eef_pos": f(3), "episode_seed": f(1, "int64"),
    }


def export_lerobot(h5_path: str | Path, out: str | Path, repo_id: str | None = None,
                   force: bool = False) -> Path:
    """Write the HDF5 demonstrations at `h5_path` as a LeRobot dataset in directory `out`."""
    LeRobotDataset = require_lerobot()
    try:
        import datasets

        datasets.disable_progress_bars()  # its per-episode "Map" bars drown our output
    except ImportError:
        pass
    demos = read_demos(h5_path)
    out = Path(out)
    check_export_target(out, force)
    tmp = out.with_name(out.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    n, horizon, act_dim = demos.actions.shape
    features = _features(demos.observations.shape[-1], demos.desired_goals.shape[-1], act_dim)
    for camera, (height, width) in demos.cameras.items():
        features[IMAGE_KEY + camera] = {"dtype": "video", "shape": (height, width, 3),
                                        "names": ["height", "width", "channels"]}
    dataset = LeRobotDataset.create(
        repo_id=repo_id or f"dgail/{demos.task}", fps=FPS, root=tmp, robot_type="fetch",
        features=features, use_videos=bool(demos.cameras))
    text = TASK_TEXT.get(demos.task, demos.task)
    for i in range(n):
        images = {IMAGE_KEY + c: read_frames(h5_path, i, c) for c in demos.cameras}
        for t in range(horizon):
            dataset.add_frame({
                **{key: frames[t] for key, frames in images.items()},
                "observation.state": demos.observations[i, t],
                "observation.goal": demos.desired_goals[i, t],
                "observation.achieved_goal": demos.achieved_goals[i, t],
                "observation.eef_pos": demos.eef_pos[i, t],
                "action": demos.actions[i, t],
                "next.reward": demos.rewards[i, t: t + 1],
                "next.success": demos.is_success[i, t: t + 1],
                "next.done": np.array([t == horizon - 1], np.float32),
                "next.observation.state": demos.observations[i, t + 1],
                "next.observation.achieved_goal": demos.achieved_goals[i, t + 1],
                "next.observation.eef_pos": demos.eef_pos[i, t + 1],
                "episode_seed": np.array([demos.seeds[i]], np.int64),
                "task": text,
            })
        dataset.save_episode()
    dataset.finalize()
    attrs = {k: v for k, v in demos.attrs.items()}
    attrs["source"] = str(demos.path)
    (tmp / "meta" / META_FILE).write_text(json.dumps(attrs, indent=2, default=str) + "\n")
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return out


def _read_frames(root: Path) -> dict[str, np.ndarray]:
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise DgailError("reading LeRobot datasets needs pyarrow: pip install pyarrow") from None
    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        raise DgailError(f"{root}: no parquet files under data/")
    columns: dict[str, list] = {}
    for path in files:
        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for corrupt files
            raise DgailError(f"{path}: unreadable parquet file ({exc})") from None
        for name in table.column_names:
            columns.setdefault(name, []).append(table.column(name).to_pylist())
    frames = {}
    for name, parts in columns.items():
        values = [v for part in parts for v in part]
        try:
            frames[name] = np.asarray(values)
        except ValueError:
            raise DgailError(f"{root}: column '{name}' has rows of different shapes") from None
    return frames


def read_lerobot(root: str | Path, task: str | None = None,
                 max_episodes: int | None = None) -> Demos:
    """Demonstrations from a LeRobot directory written by `export_lerobot` (or shaped like it);
    with `max_episodes`, the first that many episodes only."""
    from dgail.envs import task_spec

    root = Path(root)
    meta_path = root / "meta" / META_FILE
    if not meta_path.is_file():
        raise DgailError(f"{root}: missing meta/{META_FILE} (task and success metadata)")
    attrs = json.loads(meta_path.read_text())
    if "task" not in attrs:
        raise DgailError(f"{meta_path}: missing key 'task'")
    if task is not None and attrs["task"] != task:
        raise DgailError(f"{root}: demonstrations are for task {attrs['task']!r}, not {task!r}")
    spec = task_spec(attrs["task"])
    frames = _read_frames(root)
    need = list(_features(spec.obs_dim, spec.goal_dim, spec.action_dim)) + ["episode_index",
                                                                             "frame_index"]
    for key in need:
        if key not in frames:
            raise DgailError(f"{root}: missing feature '{key}'")
    order = np.lexsort((frames["frame_index"], frames["episode_index"]))
    frames = {k: v[order] for k, v in frames.items()}
    episodes, counts = np.unique(frames["episode_index"], return_counts=True)
    if len(set(counts)) != 1:
        raise DgailError(f"{root}: episodes have different lengths {sorted(set(counts))}")
    n, horizon = len(episodes), int(counts[0])
    if max_episodes is not None and max_episodes < n:
        n, keep = max_episodes, frames["episode_index"] <= episodes[max_episodes - 1]
        frames = {k: v[keep] for k, v in frames.items()}

    def get(key, dim):
        value = np.asarray(frames[key], np.float64 if key == "episode_seed" else np.float32)
        value = value.reshape(n, horizon, -1)
        if value.shape[-1] != dim:
            raise DgailError(f"{root}: feature '{key}' has size {value.shape[-1]}, expected {dim}")
        if not np.all(np.isfinite(value)):
            raise DgailError(f"{root}: feature '{key}' holds NaN or infinite values")
        return value

    def with_next(key, dim):
        return np.concatenate([get(f"observation.{key}", dim),
                               get(f"next.observation.{key}", dim)[:, -1:]], axis=1)

    goal = get("observation.goal", spec.goal_dim)
    is_success = get("next.success", 1)[..., 0]
    demos = Demos(
        path=root, attrs=attrs,
        observations=with_next("state", spec.obs_dim),
        achieved_goals=with_next("achieved_goal", spec.goal_dim),
        desired_goals=np.concatenate([goal, goal[:, -1:]], axis=1),
        actions=get("action", spec.action_dim), rewards=get("next.reward", 1)[..., 0],
        is_success=is_success, eef_pos=with_next("eef_pos", 3),
        seeds=get("episode_seed", 1)[:, 0, 0].astype(np.int64),
        success=np.array([episode_stats(s)[0] for s in is_success], np.int64))
    return demos


def _video_index(root: Path, camera: str) -> tuple[dict, list[dict]]:
    """The info.json feature of a camera, and per episode (in order) its video file and the
    [from, to) timestamps of its frames there (meta/episodes/*.parquet)."""
    import pyarrow.parquet as pq

    info = json.loads((root / "meta" / "info.json").read_text())
    key = IMAGE_KEY + camera
    feature = info.get("features", {}).get(key)
    if feature is None or feature.get("dtype") != "video":
        raise DgailError(f"{root}: no video feature '{key}' in meta/info.json")
    files = sorted((root / "meta" / "episodes").glob("**/*.parquet"))
    rows = [r for path in files for r in pq.read_table(path).to_pylist()]
    rows.sort(key=lambda r: r["episode_index"])
    episodes = []
    for r in rows:
        try:
            chunk, file = r[f"videos/{key}/chunk_index"], r[f"videos/{key}/file_index"]
            span = (r[f"videos/{key}/from_timestamp"], r[f"videos/{key}/to_timestamp"])
        except KeyError as exc:
            raise DgailError(f"{root}: meta/episodes lacks {exc} for episode "
                             f"{r['episode_index']}") from None
        path = root / info["video_path"].format(video_key=key, chunk_index=chunk, file_index=file)
        episodes.append({"path": path, "span": span, "length": r["length"]})
    return feature, episodes


def read_lerobot_frames(root: str | Path, episode: int, camera: str) -> np.ndarray:
    """Frames (T, H, W, 3) uint8 of one episode's camera video (decoded with PyAV): frame t
    is the scene at observation t, one per action."""
    from dgail.video import read_video

    root = Path(root)
    _, episodes = _video_index(root, camera)
    if not 0 <= episode < len(episodes):
        raise DgailError(f"{root}: no episode {episode} (it holds {len(episodes)})")
    ep = episodes[episode]
    if not ep["path"].is_file():
        raise DgailError(f"{root}: missing video file {ep['path']}")
    frames = read_video(ep["path"])
    first = int(round(ep["span"][0] * FPS))
    return frames[first: first + ep["length"]]


def validate_lerobot(root: str | Path) -> list[str]:
    """Every problem found (empty: valid): the states as read_lerobot checks them, the success
    rate, and for each camera a video file per episode whose span holds one frame per step."""
    root = Path(root)
    try:
        demos = read_lerobot(root)
    except DgailError as exc:
        return [str(exc)]
    problems = []
    rate = float(demos.success.mean())
    if "success_rate" in demos.attrs and abs(rate - float(demos.attrs["success_rate"])) > 1e-9:
        problems.append(f"{root}: meta/{META_FILE} success_rate {demos.attrs['success_rate']} "
                        f"but the episodes give {rate}")
    horizon = demos.actions.shape[1]
    for camera, (height, width) in demos.cameras.items():
        try:
            feature, episodes = _video_index(root, camera)
        except DgailError as exc:
            problems.append(str(exc))
            continue
        if list(feature["shape"]) != [height, width, 3]:
            problems.append(f"{root}: feature '{IMAGE_KEY + camera}' has shape "
                            f"{feature['shape']}, expected {[height, width, 3]}")
        if len(episodes) != demos.n_episodes:
            problems.append(f"{root}: {len(episodes)} episodes of camera {camera!r} videos, "
                            f"{demos.n_episodes} of states")
        for i, ep in enumerate(episodes):
            frames = round((ep["span"][1] - ep["span"][0]) * FPS)
            if not ep["path"].is_file():
                problems.append(f"{root}: missing video file {ep['path']}")
            elif frames != horizon:
                problems.append(f"{root}: episode {i} of camera {camera!r} spans {frames} "
                                f"frames, expected {horizon}")
    return problems
