"""Camera frames of Fetch episodes: offscreen MuJoCo rendering, MP4 videos and GIF previews.

Frames are rendered by *replaying* an episode: the env is reset with the episode's task seed and
stepped with its recorded actions (Fetch envs are deterministic), so the fast state-only
rollouts stay as they are and every frame is verifiably the state it belongs to: the replay
checks that it reproduces the recorded observations. Frame t is the scene at observation t
(T+1 frames for T actions), the goal marker shown as the env draws it.

Rendering needs an OpenGL backend for MuJoCo: EGL on a headless Linux machine (`MUJOCO_GL=egl`;
Debian packages libegl1 and libgl1-mesa-dri), OSMesa (`MUJOCO_GL=osmesa`, libosmesa6) or a
display (glfw). With `MUJOCO_GL` unset, gymnasium tries glfw, then EGL, then OSMesa.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from dgail.envs import GL_HELP, import_mujoco
from dgail.errors import DgailError
from dgail.video import FPS, read_video, write_gif, write_mp4  # noqa: F401 (re-exported)

DEFAULT_CAMERA = "default"
"""The env's own viewer camera (a free camera looking at the table), as `env.render()` uses."""


class NoRendering(DgailError):
    """No OpenGL backend could render (a user error: exit code 2, naming what to install)."""


def camera_names(task: str) -> list[str]:
    """Cameras a task can render from: DEFAULT_CAMERA and the model's own cameras."""
    mujoco = import_mujoco()

    from dgail.envs import make_env

    env = make_env(task)
    try:
        model = env.unwrapped.model
        return [DEFAULT_CAMERA] + [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i)
                                   for i in range(model.ncam)]
    finally:
        env.close()


class EpisodeRenderer:
    """One render env of `task`: replays episodes and returns their frames per camera."""

    def __init__(self, task: str, cameras: Sequence[str] = (DEFAULT_CAMERA,),
                 size: tuple[int, int] = (128, 128)):
        mujoco = import_mujoco()

        from dgail.envs import make_env

        height, width = size
        if height < 1 or width < 1:
            raise DgailError(f"image size must be positive, not {height} x {width}")
        self.task, self.cameras, self.size = task, list(cameras), (height, width)
        self.env = make_env(task, render_mode="rgb_array", width=width, height=height)
        model = self.env.unwrapped.model
        self._saved = mujoco.MjData(model)
        self.camera_ids = {}
        for name in self.cameras:
            cid = -1 if name == DEFAULT_CAMERA else mujoco.mj_name2id(
                model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if name != DEFAULT_CAMERA and cid < 0:
                self.env.close()
                raise DgailError(f"task {task} has no camera {name!r}; cameras: "
                                 f"{', '.join(camera_names(task))}")
            self.camera_ids[name] = cid

    def _frame(self, camera: str) -> np.ndarray:
        mujoco = import_mujoco()

        env = self.env.unwrapped
        env.mujoco_renderer.camera_id = self.camera_ids[camera]
        # env.render() moves the goal marker and runs mj_forward, which refreshes derived
        # quantities (body positions) that the next step reads (Fetch's mocap control starts
        # from the gripper body's xpos): the whole MjData is put back, so the replay steps
        # exactly as the recording did
        mujoco.mj_copyData(self._saved, env.model, env.data)
        try:
            frame = np.asarray(self.env.render(), np.uint8).copy()
        except Exception as exc:  # the GL backends raise many kinds of errors
            backend = os.environ.get("MUJOCO_GL", "unset")
            raise NoRendering(f"rendering failed with MUJOCO_GL={backend} "
                              f"({type(exc).__name__}: {exc}); {GL_HELP}") from None
        mujoco.mj_copyData(env.data, env.model, self._saved)
        return frame

    def frame(self, camera: str | None = None) -> np.ndarray:
        """(H, W, 3) uint8: the env's current state from `camera` (the first one by default),
        without changing what the next step computes."""
        return self._frame(camera or self.cameras[0])

    def frames(self, seed: int, actions: np.ndarray,
               observations: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """(T+1, H, W, 3) uint8 frames per camera of the episode reset with `seed` and stepped
        with `actions` (T, act). With `observations` (T+1, obs) the replay must reproduce them
        (else a DgailError: the frames would not be of the recorded states)."""
        obs, _ = self.env.reset(seed=int(seed))
        out = {c: np.empty((len(actions) + 1, *self.size, 3), np.uint8) for c in self.cameras}
        for t in range(len(actions) + 1):
            if observations is not None and not np.allclose(obs["observation"], observations[t],
                                                            rtol=0, atol=1e-5):
                raise DgailError(f"replaying task seed {seed} does not reproduce its recorded "
                                 f"observation at step {t}: the episode was not recorded from "
                                 f"this seed and these actions with this simulator")
            for camera in self.cameras:
                out[camera][t] = self._frame(camera)
            if t < len(actions):
                obs, *_ = self.env.step(np.asarray(actions[t], np.float32))
        return out

    def close(self) -> None:
        self.env.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def render_episodes(task: str, seeds: np.ndarray, actions: np.ndarray,
                    observations: np.ndarray | None = None,
                    cameras: Sequence[str] = (DEFAULT_CAMERA,),
                    size: tuple[int, int] = (128, 128)) -> dict[str, np.ndarray]:
    """Frames (N, T+1, H, W, 3) per camera of N episodes (seeds (N,), actions (N, T, act)),
    replayed in this process (checked against `observations` (N, T+1, obs) if given)."""
    with EpisodeRenderer(task, cameras, size) as renderer:
        per_episode = [renderer.frames(s, a, None if observations is None else observations[i])
                       for i, (s, a) in enumerate(zip(seeds, actions))]
    return {c: np.stack([e[c] for e in per_episode]) for c in cameras}


def demo_video(demos_path: str | Path, episode: int, out: str | Path, size: int = 480,
               camera: str = DEFAULT_CAMERA) -> Path:
    """An MP4 of recorded episode `episode` of a dataset (any format dgail reads), rendered by
    replaying its reset seed and actions (checked against its recorded observations)."""
    from dgail.data import load_demos

    demos = load_demos(demos_path)
    if not 0 <= episode < demos.n_episodes:
        raise DgailError(f"{demos_path}: no episode {episode} (it holds {demos.n_episodes})")
    if demos.seeds[episode] < 0:
        raise DgailError(f"{demos_path}: episode {episode} has no reset seed to replay it from")
    frames = render_episodes(demos.task, demos.seeds[episode:episode + 1],
                             demos.actions[episode:episode + 1],
                             demos.observations[episode:episode + 1], cameras=[camera],
                             size=(size, size))[camera][0]
    return write_mp4(out, frames)


def video_name(task: str, index: int, seed: int, first_success: int) -> str:
    """`<task>-<index>-task<seed>-success-step<k>.mp4`, or `...-fail.mp4` if never completed."""
    outcome = f"success-step{first_success}" if first_success > 0 else "fail"
    return f"{task}-{index:03d}-task{seed}-{outcome}.mp4"


def policy_videos(policy: str, out_dir: str | Path, episodes: int = 4, seed: int = 0,
                  task: str | None = None, size: int = 480, camera: str = DEFAULT_CAMERA,
                  preview: bool = True) -> list[Path]:
    """MP4s of a saved policy ('builtin:NAME', a checkpoint or a run directory) on the first
    `episodes` held-out tasks of `seed` (the tasks `dgail eval` scores first), named by task
    seed and outcome (video_name), and with `preview` an animated GIF of the first one."""
    from dgail.checkpoints import PolicyCheckpoint, resolve_policy_path
    from dgail.data.hdf5 import episode_stats
    from dgail.envs import VecEnv, rollout_tasks, task_seeds

    if episodes < 1:
        raise DgailError(f"--video-episodes must be >= 1, not {episodes}")
    loaded = PolicyCheckpoint(resolve_policy_path(policy), task)
    seeds = task_seeds("heldout", seed, episodes)
    with VecEnv(loaded.spec.task, min(episodes, 8), workers=0) as venv:
        ep = rollout_tasks(venv, loaded, seeds, keys=("observation", "action", "is_success"))
    frames = render_episodes(loaded.spec.task, seeds, ep["action"], ep["observation"],
                             cameras=[camera], size=(size, size))[camera]
    out_dir = Path(out_dir)
    paths = []
    for i, task_seed in enumerate(seeds):
        first = episode_stats(ep["is_success"][i])[1]
        paths.append(write_mp4(out_dir / video_name(loaded.spec.task, i, int(task_seed), first),
                               frames[i]))
    if preview:
        paths.append(write_gif(out_dir / f"{loaded.spec.task}-preview.gif", frames[0]))
    return paths
