"""One person's recording: an env stepped by the controls, rendered offscreen, and the
kept episodes written as `dgail demos record` writes them.

Each episode starts from the next reset seed of the recording range (`task_seeds('record',
seed, ...)`, as `record` uses them); a kept episode goes to `<out>.parts/` at once (atomically,
one .npz per episode: dgail.data.parts), so a closed tab or a killed server loses only the
episode in progress, never a kept one, and `resume=True` continues. `finish()` assembles the
HDF5 file (temp file and rename) with `expert` = a human, the success rate and the mean steps to
success.
"""

from __future__ import annotations

import io
import shutil
import time
from pathlib import Path

import numpy as np

from dgail.versions import __version__
from dgail.data.hdf5 import write_demos
from dgail.data.parts import (IMAGE_PREFIX, KEYS, mean_steps_to_success, open_parts, parts_dir,
                              save_part)
from dgail.envs import EPISODE_STEPS, env_id, task_seeds
from dgail.errors import DgailError
from dgail.render import DEFAULT_CAMERA, EpisodeRenderer
from dgail.teleop.controls import CONTROLS, GRIPPER_CLOSED, GRIPPER_OPEN, control_action


class TeleopRecording:
    def __init__(self, task: str, out: str | Path, seed: int = 0, resume: bool = False,
                 force: bool = False, size: int = 480, cameras: tuple[str, ...] = (),
                 image_size: tuple[int, int] = (128, 128), person: str = "human"):
        env_id(task)
        self.task, self.out, self.seed, self.person = task, Path(out), seed, person
        if self.out.exists() and not force:
            raise DgailError(f"{self.out}: exists; pass --force to overwrite it")
        self.cameras, self.image_size = tuple(cameras), tuple(image_size)
        manifest = {"config": {"task": task, "seed": seed, "expert": "human",
                               "cameras": list(self.cameras), "image_size": list(image_size)},
                    "kind": "teleop"}
        self.parts = parts_dir(self.out)
        self.batches = open_parts(self.parts, manifest, resume, force)
        self.attempted = sum(int(b["attempted"]) for b in self.batches)
        self.viewer = EpisodeRenderer(task, [DEFAULT_CAMERA], (size, size))
        self.env = self.viewer.env
        self.reset()

    # ------------------------------------------------------------------ an episode
    @property
    def kept(self) -> int:
        return len(self.batches)

    def reset(self, same_task: bool = False) -> None:
        """Start the episode of the next task (or again the same one: redo)."""
        if not same_task:
            self.task_seed = int(task_seeds("record", self.seed, 1, start=self.attempted)[0])
        obs, _ = self.env.reset(seed=self.task_seed)
        self.gripper = GRIPPER_CLOSED
        self.episode = {k: [v.astype(np.float32)] for k, v in obs.items()}
        self.actions, self.rewards, self.success = [], [], []

    @property
    def step_count(self) -> int:
        return len(self.actions)

    @property
    def done(self) -> bool:
        return self.step_count >= EPISODE_STEPS

    def control(self, name: str) -> dict:
        """One control = one env step (refused once the episode has its 50 steps)."""
        if name not in CONTROLS:
            raise DgailError(f"unknown control {name!r}; controls: {', '.join(CONTROLS)}")
        if not self.done:
            if name == "gripper":
                self.gripper = GRIPPER_OPEN if self.gripper < 0 else GRIPPER_CLOSED
            action = control_action(name, self.gripper)  # always within [-1, 1]
            obs, reward, _, _, info = self.env.step(action)
            for k, v in obs.items():
                self.episode[k].append(v.astype(np.float32))
            self.actions.append(action)
            self.rewards.append(float(reward))
            self.success.append(float(info["is_success"]))
        return self.state()

    def state(self) -> dict:
        block = self.episode["achieved_goal"][-1]
        goal = self.episode["desired_goal"][-1]
        return {"task": self.task, "task_seed": self.task_seed, "step": self.step_count,
                "steps": EPISODE_STEPS, "done": self.done,
                "distance_cm": float(100 * np.linalg.norm(block - goal)),
                "success": bool(self.success[-1] > 0.5) if self.success else False,
                "gripper": "open" if self.gripper > 0 else "closed",
                "kept": self.kept, "attempted": self.attempted, "out": str(self.out)}

    def frame_png(self) -> bytes:
        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(self.viewer.frame()).save(buffer, format="PNG")
        return buffer.getvalue()

    # ------------------------------------------------------------------ keep, discard, redo
    def keep(self) -> dict:
        """Write the finished episode as a part (then the next task's episode begins)."""
        if not self.done:
            raise DgailError(f"the episode has {self.step_count} of {EPISODE_STEPS} steps; keep "
                             f"it when it is complete")
        batch = {"observation": np.stack(self.episode["observation"])[None],
                 "achieved_goal": np.stack(self.episode["achieved_goal"])[None],
                 "desired_goal": np.stack(self.episode["desired_goal"])[None],
                 "action": np.stack(self.actions)[None],
                 "env_reward": np.asarray(self.rewards, np.float32)[None],
                 "is_success": np.asarray(self.success, np.float32)[None],
                 "seed": np.asarray([self.task_seed], np.int64),
                 "attempted": np.asarray(1), "successes": np.asarray(int(self.success[-1] > .5))}
        if self.cameras:  # replayed from the seed and the actions, checked against the states
            from dgail.render import render_episodes

            frames = render_episodes(self.task, batch["seed"], batch["action"],
                                     batch["observation"], self.cameras, self.image_size)
            for camera, value in frames.items():
                batch[IMAGE_PREFIX + camera] = value
        save_part(self.parts, len(self.batches), batch)
        self.batches.append(batch)
        self.attempted += 1
        self.reset()
        return self.state()

    def discard(self) -> dict:
        """Drop the episode (the task counts as attempted) and start the next task."""
        self.attempted += 1
        self.reset()
        return self.state()

    def redo(self) -> dict:
        """Start the same task again."""
        self.reset(same_task=True)
        return self.state()

    def finish(self) -> Path:
        """Assemble the kept episodes into the HDF5 file (nothing kept: an error, no file)."""
        if not self.batches:
            raise DgailError("no episode kept yet; nothing written")
        episodes = {k: np.concatenate([b[k] for b in self.batches]) for k in KEYS}
        images = {c: np.concatenate([b[IMAGE_PREFIX + c] for b in self.batches])
                  for c in self.cameras}
        successes = sum(int(b["successes"]) for b in self.batches)
        attrs = {"task": self.task, "env_id": env_id(self.task), "env_kwargs": {},
                 "expert": {"name": self.person, "kind": "a person, through dgail demos teleop "
                                                        "(dgail.teleop.controls)"},
                 "record_seed": self.seed, "exploration_noise": 0.0, "only_success": False,
                 "attempted_episodes": self.attempted,
                 "expert_success_rate": successes / len(self.batches),
                 "mean_steps_to_success": mean_steps_to_success(episodes["is_success"]),
                 "dgail_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        write_demos(self.out, episodes, attrs, images=images)
        shutil.rmtree(self.parts)
        return self.out

    def close(self) -> None:
        self.viewer.close()
