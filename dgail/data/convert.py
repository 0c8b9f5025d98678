"""Demonstrations from one format to the other. To LeRobot: dgail.data.lerobot.export_lerobot
(through the official package). To Minari: `export_minari` (through the minari package; the
format in dgail.data.minari). To HDF5: `export_hdf5`, from any dataset dgail reads; camera
frames are rendered afresh by replaying each episode (seed and actions, checked against the
states), so the HDF5 copy holds every frame losslessly, the final one too."""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from dgail.data import load_demos
from dgail.data.hdf5 import write_demos
from dgail.errors import DgailError

COMPUTED = ("format_version", "episodes", "steps", "success_rate", "cameras")
"""File attributes write_demos derives from the data itself."""


def export_hdf5(source: str | Path, out: str | Path, force: bool = False,
                workers: int = 2) -> Path:
    """Write the demonstrations at `source` (a LeRobot directory or an .h5 file) as an HDF5
    file `out`, with the same camera frames (re-rendered at the recorded size)."""
    from dgail.data.record import FramePool

    source, out = Path(source), Path(out)
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to overwrite it")
    demos = load_demos(source)
    episodes = {"observation": demos.observations, "achieved_goal": demos.achieved_goals,
                "desired_goal": demos.desired_goals, "action": demos.actions,
                "env_reward": demos.rewards, "is_success": demos.is_success,
                "seed": demos.seeds}
    images = {}
    for camera, size in demos.cameras.items():
        pool = FramePool(demos.task, [camera], size, workers)
        try:
            images[camera] = pool(episodes)[camera]
        finally:
            pool.close()
    attrs = {k: v for k, v in demos.attrs.items() if k not in COMPUTED}
    attrs["source"] = str(source)
    out.parent.mkdir(parents=True, exist_ok=True)
    return write_demos(out, episodes, attrs, images=images)


def export_minari(source: str | Path, out: str | Path, dataset_id: str | None = None,
                  force: bool = False) -> Path:
    """Write the demonstrations at `source` (any dataset dgail reads) as the Minari dataset
    directory `out` (see the module doc). Built in a temporary directory beside `out` and moved
    into place at the end: an interrupted export leaves nothing at `out`."""
    from dgail.data.minari import _datasets_root, default_dataset_id, require_minari
    from dgail.envs import make_env

    out = Path(out)
    if out.exists() and not force:
        raise DgailError(f"{out}: exists; pass --force to replace it")
    demos = load_demos(source)  # camera frames stay in the source: Minari holds the states
    minari = require_minari()
    from minari.data_collector.episode_buffer import EpisodeBuffer

    dataset_id = dataset_id or default_dataset_id(out)
    env = make_env(demos.task)
    try:
        compute_reward = env.unwrapped.compute_reward
        buffers = []
        for i in range(demos.n_episodes):
            reset_success = 1.0 + float(compute_reward(demos.achieved_goals[i, 0],
                                                       demos.desired_goals[i, 0], {}))
            steps = demos.actions.shape[1]
            buffers.append(EpisodeBuffer(
                id=i, seed=int(demos.seeds[i]) if demos.seeds[i] >= 0 else None,
                observations={"observation": demos.observations[i].astype(np.float64),
                              "achieved_goal": demos.achieved_goals[i].astype(np.float64),
                              "desired_goal": demos.desired_goals[i].astype(np.float64)},
                actions=demos.actions[i].astype(np.float32),
                rewards=demos.rewards[i].astype(np.float64).tolist(),
                terminations=[False] * steps, truncations=[False] * (steps - 1) + [True],
                infos={"is_success": np.concatenate([[reset_success],
                                                     demos.is_success[i]]).astype(np.float64)}))
        out.parent.mkdir(parents=True, exist_ok=True)
        expert = demos.attrs.get("expert")
        with tempfile.TemporaryDirectory(dir=out.parent, prefix=f".{out.name}.") as tmp, \
                _datasets_root(Path(tmp)), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # minari's notes on unset metadata
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, author="dgail", eval_env=env.spec,
                algorithm_name=(expert.get("name") if isinstance(expert, dict) else str(expert)),
                description=f"dgail demonstrations of {demos.task} from {source}")
            built = Path(tmp) / dataset_id
            if out.exists():
                shutil.rmtree(out) if out.is_dir() else out.unlink()
            os.replace(built, out)
    finally:
        env.close()
    return out
